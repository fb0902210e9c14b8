//! The legend of the 3D view: what each colour means, with a colour bar for the
//! heatmap and for colour-coded cells. The app draws it over the view, and exports
//! (`accelscope render`, "Export view") draw the same legend into the image.

use super::plots::{colour_map_rgb, palette_colour};
use super::render::draw_data::{CANDIDATE_COLOUR, INTERSECTION_COLOUR, RAY_COLOUR};
use super::render::{palette, CellColour, CellFilter, ColourMap, Layers};
use eframe::egui::{self, Color32, RichText};

/// The heatmap part of a legend.
#[derive(Clone, Debug, PartialEq)]
pub struct HeatLegend {
    /// The counter shown ("n_i").
    pub metric: String,
    /// Its colour map.
    pub map: ColourMap,
    /// The value at the top of the map (larger ones saturate).
    pub max: f32,
}

/// What a legend explains: the layers drawn and how they are coloured.
#[derive(Clone, Debug, PartialEq)]
pub struct LegendSpec {
    /// Lines above the keys (exports: the scene, the scheme, the ray's counters).
    pub caption: Vec<String>,
    /// A heatmap replaces the shaded objects.
    pub heat: Option<HeatLegend>,
    /// A ray is selected.
    pub ray: bool,
    /// A cell is pinned.
    pub pinned: bool,
    /// The layers drawn.
    pub layers: Layers,
    /// How the cells are coloured.
    pub cell_colour: CellColour,
    /// The deepest leaf (the depth colour bar's top).
    pub max_depth: u32,
    /// The most objects in one leaf (the occupancy colour bar's top).
    pub max_occupancy: u32,
}

/// Width of a colour bar in points.
const BAR_WIDTH: f32 = 200.0;
/// Text size of the keys in points.
const KEY_SIZE: f32 = 12.0;

fn key_text(text: impl Into<String>) -> RichText {
    RichText::new(text.into())
        .color(Color32::from_gray(230))
        .size(KEY_SIZE)
}

/// A colour square and its meaning.
fn swatch(ui: &mut egui::Ui, c: Color32, text: &str) {
    ui.horizontal(|ui| {
        let (r, _) = ui.allocate_exact_size(egui::vec2(9.0, 9.0), egui::Sense::hover());
        ui.painter().rect_filled(r, 2.0, c);
        ui.label(key_text(text));
    });
}

/// A labelled colour bar: `colour(x)` for x in 0..1, `lo` and `hi` under its ends.
fn colour_bar(ui: &mut egui::Ui, title: &str, colour: impl Fn(f32) -> Color32, lo: &str, hi: &str) {
    ui.label(key_text(title));
    let (r, _) = ui.allocate_exact_size(egui::vec2(BAR_WIDTH, 12.0), egui::Sense::hover());
    // One strip of quads with the colour at each edge: a smooth gradient, without the
    // seams that separately anti-aliased rectangles leave.
    const STEPS: u32 = 64;
    let mut mesh = egui::Mesh::default();
    for i in 0..=STEPS {
        let x = i as f32 / STEPS as f32;
        let px = r.min.x + r.width() * x;
        let c = colour(x);
        mesh.colored_vertex(egui::pos2(px, r.min.y), c);
        mesh.colored_vertex(egui::pos2(px, r.max.y), c);
        if i > 0 {
            let k = 2 * i;
            mesh.add_triangle(k - 2, k - 1, k);
            mesh.add_triangle(k - 1, k + 1, k);
        }
    }
    ui.painter().add(mesh);
    let (t, _) =
        ui.allocate_exact_size(egui::vec2(BAR_WIDTH, KEY_SIZE + 2.0), egui::Sense::hover());
    let font = egui::FontId::proportional(KEY_SIZE);
    let c = Color32::from_gray(230);
    ui.painter()
        .text(t.left_top(), egui::Align2::LEFT_TOP, lo, font.clone(), c);
    ui.painter()
        .text(t.right_top(), egui::Align2::RIGHT_TOP, hi, font, c);
}

/// A packed RGBA8 draw colour without its alpha, for a swatch.
fn opaque(rgba: u32) -> Color32 {
    let [r, g, b, _] = rgba.to_le_bytes();
    Color32::from_rgb(r, g, b)
}

/// The keys of `spec`, one per line.
pub fn contents(ui: &mut egui::Ui, spec: &LegendSpec) {
    ui.spacing_mut().item_spacing.y = 1.0;
    ui.spacing_mut().interact_size.y = 13.0;
    for line in &spec.caption {
        ui.label(
            RichText::new(line)
                .color(Color32::WHITE)
                .size(KEY_SIZE + 1.0)
                .strong(),
        );
    }
    if let Some(h) = &spec.heat {
        colour_bar(
            ui,
            &format!("heatmap: {} per pixel", h.metric),
            |x| colour_map_rgb(h.map, x),
            "0",
            &format!("{:.0}+", h.max),
        );
        return;
    }
    let l = &spec.layers;
    if l.objects {
        if spec.ray {
            swatch(ui, palette_colour(palette::OBJECT_CLOSEST), "closest hit");
            swatch(
                ui,
                palette_colour(palette::OBJECT_BEYOND),
                "intersected, not closest",
            );
            swatch(ui, palette_colour(palette::OBJECT_MISSED), "tested, missed");
            if !l.tested_only {
                swatch(ui, palette_colour(palette::OBJECT_UNTESTED), "not tested");
            }
        } else {
            swatch(ui, palette_colour(palette::OBJECT_IDLE), "objects");
        }
    }
    if spec.ray && l.ray {
        swatch(ui, opaque(RAY_COLOUR), "ray (orange: inside visited cells)");
    }
    if spec.ray && l.visited_cells {
        swatch(
            ui,
            // A first cell of about ten: turbo at 1/10.
            colour_map_rgb(ColourMap::Turbo, 0.1),
            "visited cells: first (blue) … last (red)",
        );
    }
    if spec.ray && l.candidate_space {
        swatch(
            ui,
            opaque(CANDIDATE_COLOUR),
            "candidate space: cell + ball r",
        );
    }
    if spec.ray && l.intersection_space {
        swatch(
            ui,
            opaque(INTERSECTION_COLOUR),
            "intersection space: cylinder r",
        );
    }
    if spec.pinned {
        swatch(ui, palette_colour(palette::PINNED_CELL), "pinned cell");
    }
    let cells = match l.cells {
        CellFilter::Off => return,
        CellFilter::All => "cells",
        CellFilter::NonEmpty => "non-empty cells",
        CellFilter::Visited if spec.ray => "visited cells",
        CellFilter::Visited => return,
    };
    let receding = if l.cells_recede(spec.ray) && l.cells != CellFilter::Visited {
        " (faint: not visited)"
    } else {
        ""
    };
    match spec.cell_colour {
        // A grid's cells all have depth 0: one colour, no bar.
        CellColour::Depth if spec.max_depth == 0 => swatch(
            ui,
            colour_map_rgb(ColourMap::Turbo, 0.1),
            &format!("{cells}{receding}"),
        ),
        CellColour::Depth => colour_bar(
            ui,
            &format!("{cells} by depth{receding}"),
            // The shader's depth colour: turbo over 0.1–0.9.
            |x| colour_map_rgb(ColourMap::Turbo, 0.1 + 0.8 * x),
            "0",
            &spec.max_depth.to_string(),
        ),
        CellColour::Occupancy => colour_bar(
            ui,
            &format!("{cells} by objects held (log scale; grey: empty){receding}"),
            // The shader's log2(n + 1) scale on viridis over 0.15–1.
            |x| palette_colour(palette::colour_map(ColourMap::Viridis, 0.15 + 0.85 * x)),
            "0",
            &spec.max_occupancy.max(1).to_string(),
        ),
        CellColour::VisitOrder if spec.ray => colour_bar(
            ui,
            &format!("{cells} by visit order (grey: not visited)"),
            |x| colour_map_rgb(ColourMap::Turbo, x),
            "first",
            "last",
        ),
        CellColour::VisitOrder => swatch(
            ui,
            Color32::from_gray(128),
            "cells (no ray: no visit order)",
        ),
    }
}

/// The legend in a translucent frame, its lower left corner at `corner`. A
/// `collapsible` one (the app's) folds to its title with a click, so that it does not
/// cover the scene.
pub fn show(
    ctx: &egui::Context,
    id: egui::Id,
    corner: egui::Pos2,
    spec: &LegendSpec,
    collapsible: bool,
) -> egui::Response {
    egui::Area::new(id)
        .fixed_pos(corner)
        .pivot(egui::Align2::LEFT_BOTTOM)
        .order(egui::Order::Foreground)
        .interactable(collapsible)
        // Exports paint one still frame: no fade-in animation.
        .fade_in(false)
        .show(ctx, |ui| {
            egui::Frame::popup(ui.style())
                .fill(Color32::from_rgba_unmultiplied(20, 22, 28, 210))
                .show(ui, |ui| {
                    if collapsible {
                        egui::CollapsingHeader::new(key_text("legend"))
                            .id_salt("legend open")
                            .default_open(true)
                            .show(ui, |ui| contents(ui, spec));
                    } else {
                        contents(ui, spec);
                    }
                });
        })
        .response
}
