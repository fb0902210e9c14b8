//! The egui panels: Scene, Scheme, Ray, View on the left; Results, Step-through and
//! Cell inspector on the right; Plots at the bottom; the 3D view in the middle.

use super::render::{CellColour, CellFilter, ColourMap, FrameParams, HeatParams, Layers};
use super::state::{RaySpec, SceneKind, SchemeKind, Settings, PRESETS};
use super::worker::{Built, JobKind};
use super::{AccelApp, Command};
use crate::engine::batch::MeanCi;
use crate::engine::predict::PaperValues;
use crate::engine::schemes::{Inclusion, KdSplit, StructureStats};
use crate::engine::trace::TraceEvent;
use eframe::egui::{self, Color32, RichText};
use glam::{Vec2, Vec3};

/// Text buffers and other UI-only state (not persisted).
pub struct UiState {
    /// Typed ρ.
    pub rho: String,
    /// Typed r.
    pub radius: String,
    /// Why the typed ρ is refused.
    pub rho_error: Option<String>,
    /// Why the typed r is refused.
    pub radius_error: Option<String>,
    /// Why the scene settings are refused.
    pub scene_error: Option<String>,
    /// Typed ray origin and direction.
    pub ray_text: [String; 6],
    /// Why the typed ray is refused.
    pub ray_error: Option<String>,
    /// Scene file path.
    pub path: String,
    /// Session file path.
    pub session_path: String,
    /// Folder for exports.
    pub export_dir: String,
    /// Seed counter for "random ray".
    pub random_seed: u64,
    /// Which plot is shown.
    pub plot: PlotTab,
    /// Whether the plots panel is open.
    pub plots_open: bool,
}

/// The plot tabs.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum PlotTab {
    /// Figure 7.
    Figure7,
    /// Figure 8.
    Figure8,
    /// Histogram.
    Histogram,
}

impl UiState {
    /// Buffers showing `s`.
    pub fn from_settings(s: &Settings) -> Self {
        let mut u = Self {
            rho: s.scene.rho.to_string(),
            radius: s.scene.radius.to_string(),
            rho_error: None,
            radius_error: None,
            scene_error: None,
            ray_text: Default::default(),
            ray_error: None,
            path: s.scene.path.clone(),
            session_path: super::state::default_session_path().display().to_string(),
            export_dir: std::env::temp_dir().display().to_string(),
            random_seed: 0,
            plot: PlotTab::Figure7,
            plots_open: true,
        };
        if let Some(r) = s.ray {
            u.sync_ray_fields(&r);
        }
        u
    }

    /// Shows `r` in the typed-ray fields.
    pub fn sync_ray_fields(&mut self, r: &RaySpec) {
        for i in 0..3 {
            self.ray_text[i] = format!("{:.4}", r.origin[i]);
            self.ray_text[i + 3] = format!("{:.4}", r.dir[i]);
        }
        self.ray_error = None;
    }
}

/// Theory for the current settings.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Theory {
    /// E[N_I]: (lower, upper); equal for a value.
    pub n_i: Option<(f64, f64)>,
    /// E[N_S]: (lower, upper).
    pub n_s: Option<(f64, f64)>,
    /// The refinement level d = a/r the theory uses.
    pub d: Option<f64>,
    /// ρ and r of the model.
    pub rho_r: Option<(f64, f64)>,
}

impl Theory {
    /// The closed forms that apply to the built structure and the configuration it was
    /// built from ([`PaperValues::of`]: none for a SAH kd-tree, a BVH or a non-Poisson
    /// scene).
    pub fn of(built: Option<&Built>) -> Self {
        let Some(b) = built else {
            return Self::default();
        };
        let Some(p) = PaperValues::of(&b.scene, &b.config, &b.accel) else {
            return Self {
                rho_r: b.scene.model.map(|m| (m.rho, m.radius)),
                ..Self::default()
            };
        };
        let (rho, r, d) = p.params();
        Theory {
            n_i: Some(p.n_i()),
            n_s: Some(p.n_s()),
            d: Some(d),
            rho_r: Some((rho, r)),
        }
    }
}

fn fmt_bounds(b: Option<(f64, f64)>) -> String {
    match b {
        None => "—".into(),
        Some((l, u)) if (l - u).abs() <= 1e-12 * l.abs().max(1.0) => format!("{l:.3}"),
        Some((l, u)) => format!("{l:.3} … {u:.3}"),
    }
}

/// A collapsing section of a side panel, open at start.
fn section_ui<R>(ui: &mut egui::Ui, title: &str, add_contents: impl FnOnce(&mut egui::Ui) -> R) {
    egui::CollapsingHeader::new(title)
        .default_open(true)
        .show(ui, add_contents);
}

/// Draws the whole UI; returns whether the view is being dragged.
pub fn app_ui(app: &mut AccelApp, ui: &mut egui::Ui, commands: &mut Vec<Command>) -> bool {
    egui::Panel::top("top").show(ui, |ui| top_bar_ui(app, ui, commands));
    egui::Panel::bottom("status").show(ui, |ui| status_ui(app, ui));
    egui::Panel::left("left")
        .resizable(true)
        .default_size(290.0)
        .show(ui, |ui| {
            egui::ScrollArea::vertical().show(ui, |ui| {
                section_ui(ui, "Scene", |ui| scene_ui(app, ui, commands));
                section_ui(ui, "Scheme", |ui| scheme_ui(app, ui));
                section_ui(ui, "Ray", |ui| ray_ui(app, ui, commands));
                section_ui(ui, "View", |ui| view_settings_ui(app, ui, commands));
            });
        });
    egui::Panel::right("right")
        .resizable(true)
        .default_size(320.0)
        .show(ui, |ui| {
            egui::ScrollArea::vertical().show(ui, |ui| {
                if !app.settings.note.is_empty() {
                    section_ui(ui, "About this preset", |ui| ui.label(&app.settings.note));
                }
                section_ui(ui, "Results", |ui| results_ui(app, ui, commands));
                section_ui(ui, "Step-through", |ui| step_ui(app, ui, commands));
                section_ui(ui, "Cell inspector", |ui| inspector_ui(app, ui));
            });
        });
    if app.ui.plots_open {
        egui::Panel::bottom("plots")
            .resizable(true)
            .default_size(230.0)
            .show(ui, |ui| plots_ui(app, ui, commands));
    }
    let mut dragging = false;
    egui::CentralPanel::default()
        .frame(egui::Frame::NONE)
        .show(ui, |ui| dragging = view_ui(app, ui, commands));
    dragging
}

fn top_bar_ui(app: &mut AccelApp, ui: &mut egui::Ui, commands: &mut Vec<Command>) {
    ui.horizontal_wrapped(|ui| {
        ui.strong("accelscope");
        egui::ComboBox::from_label("preset")
            .selected_text(app.settings.preset.clone().unwrap_or_else(|| "Presets…".into()))
            .width(260.0)
            .show_ui(ui, |ui| {
                for p in PRESETS {
                    if ui.selectable_label(app.settings.preset.as_deref() == Some(p.name), p.name).clicked() {
                        commands.push(Command::Preset(p.name.to_string()));
                    }
                }
            });
        ui.separator();
        let l = ui.label("Session:");
        ui.add(egui::TextEdit::singleline(&mut app.ui.session_path).desired_width(170.0))
            .labelled_by(l.id);
        if ui.button("Save").on_hover_text("Write the settings and camera to this JSON file").clicked() {
            commands.push(Command::SaveSession(app.ui.session_path.clone().into()));
        }
        if ui.button("Load").on_hover_text("Read settings from this JSON file; a corrupt file gives defaults and a message").clicked() {
            commands.push(Command::LoadSession(app.ui.session_path.clone().into()));
        }
        ui.separator();
        let l = ui.label("Export to:");
        ui.add(egui::TextEdit::singleline(&mut app.ui.export_dir).desired_width(120.0))
            .labelled_by(l.id);
        if ui.button("Save screenshot").on_hover_text("The whole window as PNG").clicked() {
            commands.push(Command::SaveScreenshot);
        }
        let [w, h] = &mut app.settings.view.export_size;
        ui.add(egui::DragValue::new(w).range(16..=7680).suffix(" w"));
        ui.add(egui::DragValue::new(h).range(16..=4320).suffix(" h"));
        if ui.button("Export view").on_hover_text("Render only the 3D view offscreen at this size (up to 7680×4320)").clicked() {
            commands.push(Command::ExportView(app.settings.view.export_size));
        }
        if ui.button("Export stats").on_hover_text("accelscope-results.csv (means, CIs, theory) and accelscope-rays.csv (per-ray records)").clicked() {
            commands.push(Command::ExportStats);
        }
        ui.checkbox(&mut app.ui.plots_open, "Plots");
    });
}

fn status_ui(app: &mut AccelApp, ui: &mut egui::Ui) {
    ui.horizontal(|ui| {
        if let Some(r) = app.worker.running(super::worker::JobKind::Build) {
            let done = r.progress.done.load(std::sync::atomic::Ordering::Relaxed);
            ui.add(
                egui::ProgressBar::new(done as f32 / r.total.max(1) as f32)
                    .desired_width(160.0)
                    .show_percentage(),
            );
            ui.label(&r.what);
        } else if let Some(r) = app.worker.running(super::worker::JobKind::Heat) {
            let done = r.progress.done.load(std::sync::atomic::Ordering::Relaxed);
            ui.add(
                egui::ProgressBar::new(done as f32 / r.total.max(1) as f32)
                    .desired_width(160.0)
                    .show_percentage(),
            );
            ui.label(&r.what);
        }
        if app.frame_secs > 0.0 {
            // egui draws only when something changes: an idle view is not a frozen one.
            if app.idle() && !ui.ctx().has_requested_repaint() {
                ui.label("idle")
                    .on_hover_text("The view redraws when something changes");
            } else {
                ui.label(format!("{:.0} fps", 1.0 / app.frame_secs.max(1e-4)));
            }
        }
        if let Some(m) = app.messages.last() {
            let colour = if m.error {
                Color32::from_rgb(255, 110, 110)
            } else {
                ui.visuals().text_color()
            };
            ui.label(RichText::new(&m.text).color(colour));
        }
    });
}

/// What a number field shows and accepts.
struct NumberField<'a> {
    /// The label before the field, also used in its error messages.
    label: &'a str,
    /// The hover text of the label and the field.
    tip: &'a str,
    /// Whether 0 is valid (otherwise the value must be > 0).
    allow_zero: bool,
}

/// A slider (drawn by `slider_ui`) with a number field under it for typing the value:
/// moving the slider rewrites the field's text and clears its error.
fn slider_with_field_ui(
    ui: &mut egui::Ui,
    slider_ui: impl FnOnce(&mut egui::Ui, &mut f64),
    field: NumberField<'_>,
    text: &mut String,
    error: &mut Option<String>,
    target: &mut f64,
) {
    let before = *target;
    slider_ui(ui, target);
    if *target != before {
        *text = target.to_string();
        *error = None;
    }
    number_field_ui(ui, field, text, error, target);
}

/// A text field for a positive number: marks itself red and says why when the text is
/// not a valid value, and writes `target` only when it is.
fn number_field_ui(
    ui: &mut egui::Ui,
    field: NumberField<'_>,
    text: &mut String,
    error: &mut Option<String>,
    target: &mut f64,
) {
    let NumberField {
        label,
        tip,
        allow_zero,
    } = field;
    ui.horizontal(|ui| {
        let l = ui.label(label).on_hover_text(tip);
        let mut edit = egui::TextEdit::singleline(text).desired_width(80.0);
        if error.is_some() {
            edit = edit.text_color(Color32::from_rgb(255, 110, 110));
        }
        let resp = ui.add(edit).labelled_by(l.id).on_hover_text(tip);
        if resp.changed() {
            *error = match text.trim().parse::<f64>() {
                Err(_) => Some(format!("{label}: '{text}' is not a number")),
                Ok(v) if !v.is_finite() => Some(format!("{label} must be finite, got {v}")),
                Ok(v) if v < 0.0 || (!allow_zero && v == 0.0) => Some(format!(
                    "{label} must be {} 0, got {v}",
                    if allow_zero { "≥" } else { ">" }
                )),
                Ok(v) => {
                    *target = v;
                    None
                }
            };
        }
    });
    if let Some(e) = error {
        ui.colored_label(
            Color32::from_rgb(255, 110, 110),
            format!("{e}; keeping the last good scene"),
        );
    }
}

fn scene_ui(app: &mut AccelApp, ui: &mut egui::Ui, commands: &mut Vec<Command>) {
    let s = &mut app.settings.scene;
    ui.horizontal(|ui| {
        ui.selectable_value(&mut s.kind, SceneKind::Poisson, "Poisson spheres")
            .on_hover_text(
                "§3: sphere centres from a Poisson point process of intensity ρ, radius r",
            );
        ui.selectable_value(&mut s.kind, SceneKind::Triangles, "Triangles")
            .on_hover_text("§6.1: random triangles with vertices on spheres of random size");
        ui.selectable_value(&mut s.kind, SceneKind::File, "File");
    });
    match s.kind {
        SceneKind::Poisson => {
            ui.add(
                egui::Slider::new(&mut s.n, 1..=200_000)
                    .logarithmic(true)
                    .text("n"),
            )
            .on_hover_text("Number of spheres n; the centres fill a cube of volume n/ρ");
            slider_with_field_ui(
                ui,
                |ui, v| {
                    ui.add(egui::Slider::new(v, 1e-4..=1.0).logarithmic(true).text("ρ"))
                        .on_hover_text("Intensity ρ: expected sphere centres per unit volume (§3, Poisson law Pr{N(A)=k} = (ρV)^k e^{−ρV}/k!)");
                },
                NumberField {
                    label: "ρ =",
                    tip: "Type ρ (> 0)",
                    allow_zero: false,
                },
                &mut app.ui.rho,
                &mut app.ui.rho_error,
                &mut s.rho,
            );
            slider_with_field_ui(
                ui,
                |ui, v| {
                    ui.add(egui::Slider::new(v, 0.0..=5.0).text("r"))
                        .on_hover_text("Sphere radius r");
                },
                NumberField {
                    label: "r =",
                    tip: "Type r (≥ 0)",
                    allow_zero: true,
                },
                &mut app.ui.radius,
                &mut app.ui.radius_error,
                &mut s.radius,
            );
            let side = (s.n as f64 / s.rho.max(1e-12)).cbrt();
            ui.label(format!("box edge (n/ρ)^(1/3) = {side:.2}"))
                .on_hover_text("The centres fill a cube of volume n/ρ");
            ui.add(egui::DragValue::new(&mut s.seed).prefix("seed "));
        }
        SceneKind::Triangles => {
            ui.add(
                egui::Slider::new(&mut s.tri_n, 1..=200_000)
                    .logarithmic(true)
                    .text("n"),
            );
            ui.add(
                egui::Slider::new(&mut s.tri_rho, 1e-6..=1e-1)
                    .logarithmic(true)
                    .text("ρ"),
            )
            .on_hover_text("Triangle centres per unit volume (§6.1)");
            ui.add(egui::Slider::new(&mut s.size_min, 0.0..=100.0).text("size min"));
            ui.add(egui::Slider::new(&mut s.size_max, 0.01..=100.0).text("size max"));
            ui.add(egui::DragValue::new(&mut s.seed).prefix("seed "));
        }
        SceneKind::File => {
            let l = ui.label("OBJ or NFF file (or drop one on the window):");
            ui.horizontal(|ui| {
                ui.add(egui::TextEdit::singleline(&mut app.ui.path).desired_width(180.0))
                    .labelled_by(l.id);
                if ui.button("Open").clicked() {
                    commands.push(Command::OpenFile(app.ui.path.clone().into()));
                }
            });
        }
    }
    if let Some(e) = &app.ui.scene_error {
        ui.colored_label(
            Color32::from_rgb(255, 110, 110),
            format!("{e}; keeping the last good scene"),
        );
    }
    if let Some(b) = app.built() {
        ui.label(format!(
            "{}: {} objects",
            b.scene.name,
            b.scene.objects.len()
        ));
    }
}

fn scheme_ui(app: &mut AccelApp, ui: &mut egui::Ui) {
    let s = &mut app.settings.scheme;
    egui::ComboBox::from_label("scheme")
        .selected_text(s.kind.label())
        .show_ui(ui, |ui| {
            for k in SchemeKind::ALL {
                ui.selectable_value(&mut s.kind, k, k.label());
            }
        });
    if s.paper_regime {
        ui.colored_label(
            ui.visuals().warn_fg_color,
            "paper's assumptions on (Results): exact inclusion, mailbox, refined octree leaves and §4.3 kd-tree splits are used whatever is set below",
        );
    }
    match s.kind {
        SchemeKind::Grid => {
            ui.add(egui::Slider::new(&mut s.grid_d, 0.25..=8.0).text("a/r"))
                .on_hover_text("Refinement level d = a/r: cubic cells of edge a = d·r (§4.1)");
        }
        SchemeKind::Octree => {
            ui.add(egui::Slider::new(&mut s.octree_max_depth, 0..=10).text("max depth"))
                .on_hover_text("Leaves at the maximum depth have edge a = root/2^depth; a/r is shown in Results");
            ui.add(egui::Slider::new(&mut s.octree_leaf_size, 0..=16).text("leaf size"))
                .on_hover_text("A node with at most this many objects becomes a leaf (0 = refine every non-empty node)");
            ui.checkbox(&mut s.refine_to_min, "refine non-empty leaves to max depth")
                .on_hover_text("§4.2: the octree the paper analyses, refined to cells of edge a wherever non-empty");
        }
        SchemeKind::KdTree => {
            ui.horizontal(|ui| {
                ui.selectable_value(&mut s.kd_split, KdSplit::Sah, "SAH");
                ui.selectable_value(&mut s.kd_split, KdSplit::Extrema, "extrema (§4.3)");
            });
            ui.add(egui::Slider::new(&mut s.kd_max_depth, 0..=40).text("max depth (0 auto)"));
            ui.add(egui::Slider::new(&mut s.empty_bonus, 0.0..=0.95).text("empty bonus"));
            ui.add(
                egui::Slider::new(&mut s.intersection_cost, 0.1..=10.0).text("intersection cost"),
            );
        }
        SchemeKind::Bvh => {
            ui.label("obvhs BVH (no closed form in the paper)");
        }
    }
    ui.horizontal(|ui| {
        ui.label("inclusion:");
        ui.selectable_value(&mut s.inclusion, Inclusion::BBox, "bbox")
            .on_hover_text(
                "An object belongs to every cell its bounding box overlaps (the paper's rule)",
            );
        ui.selectable_value(&mut s.inclusion, Inclusion::Exact, "exact")
            .on_hover_text("An object belongs to the cells it overlaps itself");
    });
    ui.checkbox(&mut s.mailbox, "mailboxing")
        .on_hover_text("Test each object at most once per ray");
    ui.add(
        egui::Slider::new(&mut app.settings.batch_rays, 100..=100_000)
            .logarithmic(true)
            .text("batch rays"),
    )
    .on_hover_text(
        "Random rays (origin uniform in the scene box, direction uniform) for the Results",
    );
}

fn ray_ui(app: &mut AccelApp, ui: &mut egui::Ui, commands: &mut Vec<Command>) {
    ui.label("Click in the view to shoot a ray through that pixel.");
    ui.horizontal(|ui| {
        if ui.button("Random ray").clicked() {
            commands.push(Command::RandomRay);
        }
        if ui.button("View along ray").clicked() {
            commands.push(Command::ViewAlongRay);
        }
    });
    for (row, name) in ["origin", "direction"].iter().enumerate() {
        ui.label(*name);
        ui.horizontal(|ui| {
            for (c, axis) in ["x", "y", "z"].iter().enumerate() {
                let l = ui.label(*axis);
                ui.add(
                    egui::TextEdit::singleline(&mut app.ui.ray_text[row * 3 + c])
                        .desired_width(56.0),
                )
                .labelled_by(l.id);
            }
        });
    }
    if ui.button("Shoot typed ray").clicked() {
        let vals: Result<Vec<f32>, String> = app
            .ui
            .ray_text
            .iter()
            .map(|t| {
                t.trim()
                    .parse::<f32>()
                    .map_err(|_| format!("'{t}' is not a number"))
            })
            .collect();
        match vals {
            Ok(v)
                if v.iter().all(|x| x.is_finite())
                    && (v[3] != 0.0 || v[4] != 0.0 || v[5] != 0.0) =>
            {
                app.ui.ray_error = None;
                commands.push(Command::SetRay(RaySpec {
                    origin: [v[0], v[1], v[2]],
                    dir: [v[3], v[4], v[5]],
                }));
            }
            Ok(_) => {
                app.ui.ray_error =
                    Some("the values must be finite and the direction non-zero".into())
            }
            Err(e) => app.ui.ray_error = Some(e),
        }
    }
    if let Some(e) = &app.ui.ray_error {
        ui.colored_label(Color32::from_rgb(255, 110, 110), e);
    }
}

fn view_settings_ui(app: &mut AccelApp, ui: &mut egui::Ui, commands: &mut Vec<Command>) {
    let v = &mut app.settings.view;
    ui.horizontal(|ui| {
        if ui.button("Fit").clicked() {
            commands.push(Command::Fit);
        }
        for (name, d) in [
            ("+x", Vec3::X),
            ("−x", Vec3::NEG_X),
            ("+z", Vec3::Z),
            ("−z", Vec3::NEG_Z),
            ("top", Vec3::NEG_Y),
        ] {
            if ui
                .button(name)
                .on_hover_text(format!("Look along {name}"))
                .clicked()
            {
                commands.push(Command::ViewAlong(d));
            }
        }
    });
    ui.checkbox(&mut v.layers.objects, "objects");
    ui.checkbox(
        &mut v.layers.tested_only,
        "only tested objects (with a ray)",
    );
    egui::ComboBox::from_label("cells")
        .selected_text(format!("{:?}", v.layers.cells))
        .show_ui(ui, |ui| {
            ui.selectable_value(&mut v.layers.cells, CellFilter::Off, "Off");
            ui.selectable_value(&mut v.layers.cells, CellFilter::All, "All");
            ui.selectable_value(&mut v.layers.cells, CellFilter::NonEmpty, "NonEmpty");
            ui.selectable_value(&mut v.layers.cells, CellFilter::Visited, "Visited");
        });
    egui::ComboBox::from_label("cell colour")
        .selected_text(format!("{:?}", v.cell_colour))
        .show_ui(ui, |ui| {
            ui.selectable_value(&mut v.cell_colour, CellColour::Depth, "Depth");
            ui.selectable_value(&mut v.cell_colour, CellColour::Occupancy, "Occupancy");
            ui.selectable_value(&mut v.cell_colour, CellColour::VisitOrder, "VisitOrder");
        });
    ui.add(egui::Slider::new(&mut v.cell_alpha, 0.02..=1.0).text("cell opacity"));
    ui.add(egui::Slider::new(&mut v.moving_scale, 0.25..=1.0).text("resolution while moving"))
        .on_hover_text("Scenes of more than 20 000 objects render at this fraction of the resolution while the camera moves");
    ui.checkbox(&mut v.cells_while_moving, "cells while moving")
        .on_hover_text("Scenes of more than 20 000 objects hide the leaf wireframes while the camera moves unless this is on: on a CPU renderer they cost most of a frame");
    ui.checkbox(
        &mut v.layers.visited_cells,
        "visited cells (traversal order)",
    );
    ui.checkbox(&mut v.layers.ray, "selected ray");
    ui.checkbox(&mut v.layers.candidate_space, "candidate space (cell + ball of radius r)")
        .on_hover_text("§4: the centres of spheres that a visited non-empty cell makes us test: the cell's Minkowski sum with a ball of radius r");
    ui.checkbox(&mut v.layers.intersection_space, "intersection space (cylinder r)")
        .on_hover_text("§4: the centres of spheres the ray can hit before its hit point: the set within r of the ray segment");
    ui.separator();
    let before = (v.heatmap, v.heat_metric);
    ui.checkbox(&mut v.heatmap, "heatmap of camera rays");
    ui.horizontal(|ui| {
        ui.selectable_value(&mut v.heat_metric, super::heatmap::HeatMetric::NI, "n_i");
        ui.selectable_value(&mut v.heat_metric, super::heatmap::HeatMetric::NS, "n_s");
        ui.selectable_value(
            &mut v.heat_metric,
            super::heatmap::HeatMetric::NInner,
            "n_inner",
        );
    });
    ui.horizontal(|ui| {
        ui.selectable_value(&mut v.colour_map, ColourMap::Turbo, "turbo");
        ui.selectable_value(&mut v.colour_map, ColourMap::Viridis, "viridis");
    });
    ui.add(egui::Slider::new(&mut v.heat_max, 0.0..=200.0).text("max (0 = auto)"))
        .on_hover_text("Values above the max saturate");
    if before != (v.heatmap, v.heat_metric) {
        app.update_heat_upload();
    }
}

fn results_ui(app: &mut AccelApp, ui: &mut egui::Ui, commands: &mut Vec<Command>) {
    let th = app.theory();
    let regime_tip = "The paper's assumptions (docs/THEORY.md §1): exact inclusion, each object tested at most once per ray (mailbox), the octree refined to the minimum cell, the kd-tree built by §4.3's extrema planes, and rays that start deep inside the Poisson field outside every sphere: isotropic directions for N_I (§4 averages over directions), axis-parallel ones for N_S (§5 counts cells along an axis). Overrides those settings while on.";
    let poisson = app.built().is_some_and(|b| b.scene.model.is_some());
    ui.add_enabled_ui(poisson || app.settings.scheme.paper_regime, |ui| {
        ui.checkbox(&mut app.settings.scheme.paper_regime, "paper's assumptions")
            .on_hover_text(regime_tip)
            .on_disabled_hover_text("The paper's regime needs Poisson spheres");
    });
    if let Some((rho, r)) = th.rho_r {
        ui.label(format!(
            "ρ = {rho}, r = {r}, a/r = {}",
            th.d.map(|d| format!("{d:.3}")).unwrap_or("—".into())
        ))
        .on_hover_text("The model's parameters and the refinement level d = a/r the theory uses");
    }
    let running = app.worker.running(JobKind::Build).is_some();
    let (batch, stale) = match (&app.results, app.previous_results()) {
        (Some(b), _) => (Some(b.clone()), false),
        (None, Some(p)) if running => (Some(p.clone()), true),
        _ => (None, false),
    };
    if running && app.results.is_none() {
        ui.horizontal(|ui| {
            ui.spinner();
            ui.label("tracing the batch…");
            if ui.button("Cancel").clicked() {
                commands.push(Command::CancelBatch);
            }
        });
    }
    let Some(b) = batch else {
        if !running {
            ui.label("no batch results (cancelled, or a trace failed); change a parameter to run it again");
        }
        cost_ui(app, ui);
        return;
    };
    let analysis = if stale {
        app.previous_analysis()
    } else {
        app.analysis()
    };
    let s = b.summary;
    let n_s_measured = b.n_s_set.as_ref().map_or(s.n_s, |(_, m)| m.n_s);
    let weak = ui.visuals().weak_text_color();
    let measured_text = |m: MeanCi| {
        let t = egui::RichText::new(format!("{:.3} ± {:.3}", m.mean, m.ci95));
        if stale {
            t.color(weak).italics()
        } else {
            t
        }
    };
    let predicted = analysis.and_then(|a| a.predicted.clone());
    let bound = predicted.as_ref().is_some_and(|p| p.upper_bound);
    egui::Grid::new("results").num_columns(4).striped(true).show(ui, |ui| {
        ui.strong("");
        ui.strong("measured (95% CI)")
            .on_hover_text("Traced by the engine: every test and every leaf counted");
        ui.strong("predicted").on_hover_text(
            "Derived for these settings and rays, not measured: each ray walks the structure's leaves and each leaf is weighted by the probability that a ray of the Poisson model reaches it (docs/THEORY.md §2, eq. P1–P5); lines use Crofton's surface-area sums (eq. C1–C2)",
        );
        ui.strong("paper").on_hover_text("The paper's closed forms (§4–5); — where none applies");
        ui.end_row();
        let mut row = |name: &str, tip: &str, m: MeanCi, p: Option<f64>, paper: String| {
            ui.label(name).on_hover_text(tip);
            ui.label(measured_text(m));
            let pt = egui::RichText::new(p.map_or("—".to_string(), |v| {
                format!("{}{v:.3}", if bound { "≤ " } else { "" })
            }));
            ui.label(if stale { pt.color(weak).italics() } else { pt });
            ui.label(paper);
            ui.end_row();
        };
        row(
            "E[N_I]",
            "Ray–object tests per ray.\nGrid/octree §4.1–4.2: (1/π)d² + (4/π)d + 1 ≤ E[N_I] ≤ (√3/π)d² + (6/π)d + 1.\nkd-tree §4.3: 6/π.",
            s.n_i,
            predicted.as_ref().map(|p| p.n_i),
            fmt_bounds(th.n_i),
        );
        row(
            "E[N_S]",
            "Leaves visited per ray (in the paper's regime: the axis-parallel set).\nGrid §5.1: 1/(aρπr²).\nOctree §5.2: (1 − e^{−ρV₁})/(aρπr²) … (1 − e^{−ρV₁}/2)/(aρπr²).\nkd-tree §5.3: (6ρ)^{1/3}/(ρπr²).\n§5 counts boundaries crossed: a measured N_S holds one more leaf, the one the ray starts in.",
            n_s_measured,
            predicted.as_ref().map(|p| p.n_s),
            fmt_bounds(th.n_s),
        );
        row(
            "empty leaves",
            "Empty leaves visited per ray (Havran's N_EETS)",
            s.n_empty,
            None,
            String::new(),
        );
        row(
            "inner nodes",
            "Interior nodes visited per ray; n_inner + N_S is Havran's N_TS",
            s.n_inner,
            None,
            String::new(),
        );
    });
    if stale {
        ui.colored_label(
            weak,
            "measured and predicted values are stale: they belong to the previous settings",
        );
    }
    if app.settings.scheme.paper_regime && b.n_s_set.is_none() && !stale {
        ui.colored_label(
            ui.visuals().warn_fg_color,
            "the paper's regime needs Poisson spheres with room outside them for its origins: these rays are random",
        );
    }
    let left = if b.n_s_set.is_some() {
        format!(
            "; paper's regime: {:.1}% of the rays left the field before a hit",
            100.0 * s.left_fraction()
        )
    } else {
        String::new()
    };
    ui.label(format!("{} rays, {} hit{left}", s.count, s.hits));
    match analysis {
        Some(a) => effects_ui(ui, a),
        None if running && !stale => {
            ui.horizontal(|ui| {
                ui.spinner();
                ui.label("deriving the prediction…");
            });
        }
        None => {}
    }
    cost_ui(app, ui);
    if let Some(b) = app.built() {
        let st: StructureStats = b.accel.stats();
        ui.separator();
        egui::Grid::new("structure").num_columns(2).show(ui, |ui| {
            let mut row = |k: &str, tip: &str, v: String| {
                ui.label(k).on_hover_text(tip);
                ui.label(v);
                ui.end_row();
            };
            row("scheme", "", b.accel.name().to_string());
            row("interior nodes", "N_IN", st.interior.to_string());
            row("leaves", "N_V", st.leaves.to_string());
            row("empty leaves", "N_EV", st.empty_leaves.to_string());
            row(
                "references",
                "N_OIV: object references in leaves",
                st.references.to_string(),
            );
            row("max depth", "", st.max_depth.to_string());
            if let Some(r) = st.resolution {
                row("resolution", "", format!("{}×{}×{}", r[0], r[1], r[2]));
            }
            row(
                "memory",
                "",
                format!("{:.2} MiB", st.bytes as f64 / (1 << 20) as f64),
            );
            row("build time", "", format!("{:.1} ms", st.build_secs * 1e3));
        });
    }
}

/// The steps from the paper's regime to the current settings, each with its sign and
/// size; hovering gives the equation and its section in `docs/THEORY.md`.
fn effects_ui(ui: &mut egui::Ui, a: &crate::engine::predict::Analysis) {
    let Some(r) = &a.regime else {
        if let Some(p) = &a.predicted {
            ui.label(format!("model: {}", p.model));
        }
        return;
    };
    // A step that changes nothing here (the grid has no leaf rule) is left out.
    let steps: Vec<_> = a
        .effects
        .iter()
        .filter(|e| e.n_i.abs() >= 0.005 || e.n_s.abs() >= 0.005)
        .collect();
    if steps.is_empty() {
        ui.label(format!(
            "No assumption differs from the paper's regime here: the model gives N_I {:.2}, N_S {:.2}; where that is not the paper's value, the closed form is an approximation (docs/THEORY.md §1).",
            r.n_i, r.n_s
        ));
        return;
    }
    ui.label(format!(
        "Why measured differs from the paper: the model in the paper's regime gives N_I {:.2}, N_S {:.2}; then, one assumption at a time:",
        r.n_i, r.n_s
    ))
    .on_hover_text("Each step switches one assumption from the paper's regime to the current settings, in a fixed order; the regime's value plus every step is the prediction. Effects interact, so another order would split the total differently.");
    egui::Grid::new("effects").num_columns(3).show(ui, |ui| {
        // A step that changes nothing here (the grid has no leaf rule) is left out.
        for e in a
            .effects
            .iter()
            .filter(|e| e.n_i.abs() >= 0.005 || e.n_s.abs() >= 0.005)
        {
            let tip = crate::engine::predict::STEPS
                .iter()
                .find(|(k, _)| *k == e.name)
                .map_or("", |(_, t)| t);
            ui.label(&e.label).on_hover_text(tip);
            ui.label(format!("{:+.2} tests", e.n_i)).on_hover_text(tip);
            ui.label(format!("{:+.2} steps", e.n_s)).on_hover_text(tip);
            ui.end_row();
        }
    });
}

/// The paper's cost model T = T_o + N_I·T_I + N_S·T_S as measured for the current
/// structure, its prediction against the measured time per ray, and the grid a/r it
/// recommends.
fn cost_ui(app: &mut AccelApp, ui: &mut egui::Ui) {
    if app.results.is_none() {
        return;
    }
    ui.separator();
    let Some(c) = app.cost else {
        if app.worker.running(JobKind::Build).is_none() {
            ui.label("cost model: could not be fitted (too few rays)");
        } else {
            ui.horizontal(|ui| {
                ui.spinner();
                ui.label("measuring the cost model…");
            });
        }
        return;
    };
    let f = c.fit;
    ui.label(format!(
        "cost model (ns): T_o {:.0}, T_I {:.1}, T_S {:.1}",
        f.t_o_ns, f.t_i_ns, f.t_s_ns
    ))
    .on_hover_text(
        "The paper's §1 model T = T_o + N_I·T_I + N_S·T_S, measured on this machine on one \
         thread: T_I by timing object tests, T_o and T_S by least squares over the batch's \
         rays grouped by N_S (interior steps of the trees are folded into T_S)",
    );
    ui.label(format!(
        "time per ray: predicted {:.0} ns, measured {:.0} ns (fit error {:.1}%)",
        f.predicted_ns,
        f.heldout_measured_ns,
        f.rms_error * 100.0
    ))
    .on_hover_text(format!(
        "Held out: the model fitted to every other group of rays (sorted by N_S) predicts \
         the mean time of the groups it did not see, from their N_I and N_S. The fit error \
         is the RMS relative error of the full fit over all the groups. Measured over all \
         the rays: {:.0} ns.",
        f.measured_ns
    ));
    if let Some(d) = c.optimal_d {
        ui.horizontal(|ui| {
            ui.strong(format!("optimal a/r ≈ {d:.2}")).on_hover_text(
                "The grid refinement d = a/r that minimises T_o + E[N_I](d)·T_I + \
                     E[N_S](d)·T_S, with the grid's measured costs and the theory's E[N_I] \
                     (§4.1, midpoint of the bounds) and E[N_S] (§5.1) at this ρ and r",
            );
            if ui
                .button("use it")
                .on_hover_text("Switch to the grid at this a/r")
                .clicked()
            {
                app.settings.scheme.kind = SchemeKind::Grid;
                app.settings.scheme.grid_d = ((d * 100.0).round() / 100.0).clamp(0.25, 8.0);
            }
        });
    }
}

fn step_ui(app: &mut AccelApp, ui: &mut egui::Ui, commands: &mut Vec<Command>) {
    let Some(rec) = &app.record else {
        ui.label("No ray selected.");
        return;
    };
    let n = rec.events.len();
    ui.horizontal(|ui| {
        if ui.button("Back").clicked() {
            commands.push(Command::Step(-1));
        }
        if app.playing {
            if ui.button("Pause").clicked() {
                commands.push(Command::Play(false));
            }
        } else if ui.button("Play").clicked() {
            commands.push(Command::Play(true));
        }
        if ui.button("Step").clicked() {
            commands.push(Command::Step(1));
        }
    });
    ui.add(
        egui::Slider::new(&mut app.settings.view.play_speed, 0.25..=30.0)
            .logarithmic(true)
            .text("cells/s"),
    );
    let mut c = app.cursor;
    if ui
        .add(egui::Slider::new(&mut c, 0..=n).text("events"))
        .changed()
    {
        commands.push(Command::SetCursor(c));
    }
    let sum = super::render::draw_data::StepSummary::at(&rec.events, app.cursor);
    ui.label(format!(
        "running n_i = {}, n_s = {} (empty {}), inner = {}",
        sum.n_i, sum.n_s, sum.n_empty, sum.n_inner
    ))
    .on_hover_text(
        "Counters over the events shown so far; at the end they equal the ray's N_I and N_S",
    );
    if let Some((leaf, t0, t1)) = sum.leaf {
        ui.label(format!(
            "cell {leaf} entered at t = {t0:.3}, left at t = {t1:.3}"
        ));
        if sum.tests.is_empty() && sum.skipped.is_empty() {
            ui.label("no tests here (empty cell)");
        }
        for (o, t) in &sum.tests {
            match t {
                Some(t) => ui.colored_label(
                    Color32::from_rgb(120, 230, 120),
                    format!("test object {o}: hit at t = {t:.3}"),
                ),
                None => ui.colored_label(
                    Color32::from_rgb(240, 120, 110),
                    format!("test object {o}: miss"),
                ),
            };
        }
        for o in &sum.skipped {
            ui.label(format!("object {o}: skipped (mailbox)"));
        }
    }
    let o = &rec.outcome;
    ui.separator();
    match o.hit {
        Some(h) => ui.label(format!(
            "hit object {} at t = {:.3}; N_I = {}, N_S = {}",
            h.object, h.t, o.counters.n_i, o.counters.n_s
        )),
        None => ui.label(format!(
            "no hit; N_I = {}, N_S = {}",
            o.counters.n_i, o.counters.n_s
        )),
    };
}

fn inspector_ui(app: &mut AccelApp, ui: &mut egui::Ui) {
    let Some(b) = app.built() else { return };
    let leaf = app.hovered_leaf.or_else(|| app.current_leaf());
    let Some(l) = leaf else {
        ui.label("Hover over an object in the view to inspect the cell where its eye ray hits.");
        return;
    };
    let Some(cell) = b.leaves.get(l as usize) else {
        return;
    };
    ui.label(if app.hovered_leaf.is_some() {
        "cell under the pointer"
    } else {
        "cell of the current step"
    });
    ui.label(format!("leaf {l}, depth {}", cell.depth));
    let (mn, mx) = (cell.bounds.min, cell.bounds.max);
    ui.label(format!("min ({:.3}, {:.3}, {:.3})", mn.x, mn.y, mn.z));
    ui.label(format!("max ({:.3}, {:.3}, {:.3})", mx.x, mx.y, mx.z));
    let ids: Vec<String> = cell
        .objects
        .iter()
        .take(40)
        .map(|o| o.to_string())
        .collect();
    ui.label(format!(
        "{} objects: {}{}",
        cell.objects.len(),
        ids.join(", "),
        if cell.objects.len() > 40 { ", …" } else { "" }
    ));
    if let Some(r) = &app.results {
        let v = r.leaf_rays.get(l as usize).copied().unwrap_or(0);
        ui.label(format!("visited by {v} of {} batch rays", r.summary.count));
    }
}

fn plots_ui(app: &mut AccelApp, ui: &mut egui::Ui, commands: &mut Vec<Command>) {
    ui.horizontal(|ui| {
        ui.selectable_value(&mut app.ui.plot, PlotTab::Figure7, "Figure 7: E[N_I] vs a/r");
        ui.selectable_value(&mut app.ui.plot, PlotTab::Figure8, "Figure 8: E[N_S] vs ρa³");
        ui.selectable_value(&mut app.ui.plot, PlotTab::Histogram, "n_i histogram");
        let running = app.worker.running(super::worker::JobKind::Sweep).is_some();
        if ui.add_enabled(!running, egui::Button::new("Run sweep")).on_hover_text("Measure grid points for Figure 7 (a/r = 0.5…8) and grid and kd-tree points for Figure 8").clicked() {
            commands.push(Command::RunSweep);
        }
        if running {
            ui.spinner();
        }
    });
    let th = app.theory();
    let name = app.settings.scheme.kind.label();
    let current_ni = match (&app.results, th.d) {
        (Some(b), Some(d)) => Some((
            name,
            super::plots::Measured {
                x: d,
                mean: b.summary.n_i.mean,
                ci95: b.summary.n_i.ci95,
            },
        )),
        _ => None,
    };
    match app.ui.plot {
        PlotTab::Figure7 => super::plots::figure7_ui(ui, current_ni, app.sweep.as_ref()),
        PlotTab::Figure8 => {
            let r = th.rho_r.map(|x| x.1).unwrap_or(1.0);
            // The current point belongs on Figure 8 only at a/r = 2.
            let current = match (&app.results, th.d, th.rho_r) {
                (Some(b), Some(d), Some((rho, r))) if (d - 2.0).abs() < 1e-6 => {
                    let a = d * r;
                    Some((
                        name,
                        super::plots::Measured {
                            x: rho * a * a * a,
                            mean: b.summary.n_s.mean,
                            ci95: b.summary.n_s.ci95,
                        },
                    ))
                }
                _ => None,
            };
            super::plots::figure8_ui(ui, r, current, app.sweep.as_ref());
        }
        PlotTab::Histogram => {
            // §4's geometric law assumes each test succeeds with one probability s,
            // independently: the paper's regime. Elsewhere no law fits, and none is drawn.
            let mut s_values = Vec::new();
            if app.settings.scheme.paper_regime {
                if let Some((lo, hi)) = th.n_i {
                    if (lo - hi).abs() > 1e-9 {
                        s_values.push(("s upper (ray along an axis)".to_string(), 1.0 / lo));
                        s_values.push(("s lower (ray along a diagonal)".to_string(), 1.0 / hi));
                    } else {
                        s_values.push(("s (theory)".to_string(), 1.0 / lo));
                    }
                }
                if let Some(p) = app.analysis().and_then(|a| a.predicted.as_ref()) {
                    if p.n_i >= 1.0 {
                        s_values.push(("s = 1/predicted N_I".to_string(), 1.0 / p.n_i));
                    }
                }
            } else {
                ui.label("No law drawn: with these settings the tests are not one geometric sequence (cells hold several objects, bbox inclusion and repeated tests change s from cell to cell, and rays leave the box). Tick \"paper's assumptions\" in Results for §4's geometric law.");
            }
            let outcomes = app.results.as_ref().map_or(&[][..], |b| &b.outcomes[..]);
            super::plots::histogram_ui(ui, outcomes, &s_values);
        }
    }
}

/// The 3D view: the paint callback, camera input, picking and the legend.
fn view_ui(app: &mut AccelApp, ui: &mut egui::Ui, commands: &mut Vec<Command>) -> bool {
    let rect = ui.max_rect();
    let resp = ui.allocate_rect(rect, egui::Sense::click_and_drag());
    let ppp = ui.ctx().pixels_per_point();
    let size_px = [
        (rect.width() * ppp).round().max(1.0) as u32,
        (rect.height() * ppp).round().max(1.0) as u32,
    ];
    app.view_size_px = size_px;
    // Camera input.
    if resp.dragged_by(egui::PointerButton::Primary) {
        let d = resp.drag_delta();
        app.camera.orbit(Vec2::new(d.x, d.y));
    }
    if resp.dragged_by(egui::PointerButton::Secondary)
        || resp.dragged_by(egui::PointerButton::Middle)
    {
        let d = resp.drag_delta();
        app.camera.pan(Vec2::new(d.x, d.y), rect.height());
    }
    if resp.hovered() {
        let scroll = ui.input(|i| i.smooth_scroll_delta.y);
        if scroll != 0.0 {
            app.camera.zoom((scroll * 0.0025).exp());
        }
    }
    let to_px = |p: egui::Pos2| Vec2::new((p.x - rect.min.x) * ppp, (p.y - rect.min.y) * ppp);
    if resp.clicked() {
        if let Some(p) = resp.interact_pointer_pos() {
            commands.push(Command::ShootPixel(to_px(p)));
        }
    }
    // Cell inspector: the leaf in which the eye ray under the pointer finds its hit.
    app.hovered_leaf = None;
    if let (Some(p), Some(b)) = (resp.hover_pos(), app.built()) {
        let (o, d) = app.camera.ray_through_pixel(to_px(p), size_px);
        if let Ok(rec) = super::headless::trace_record(&b.scene, &b.accel, o, d, false) {
            let hit = rec.outcome.hit.map(|h| h.object);
            let mut leaf = None;
            let mut found = None;
            for e in &rec.events {
                match *e {
                    TraceEvent::Leaf { leaf: l, .. } => leaf = Some(l),
                    TraceEvent::Test { object, t: Some(_) } if Some(object) == hit => found = leaf,
                    _ => {}
                }
            }
            app.hovered_leaf = found;
        }
    }
    let dragging = resp.dragged();
    let scrolling = resp.hovered() && ui.input(|i| i.smooth_scroll_delta.y != 0.0);
    // While the camera moves, a big scene renders at a lower resolution and the blit
    // stretches it: a CPU rasteriser is fragment-bound with 10⁵ impostors.
    let big = app
        .built()
        .is_some_and(|b| b.draw.spheres.len() + b.draw.mesh.len() / 3 > 20_000);
    let moving = big && (dragging || scrolling);
    if moving {
        // The frame after the motion ends draws the full view again, even when
        // nothing else asks for one (the last smooth-scroll step does not).
        ui.ctx().request_repaint();
    }
    let scale = if moving {
        app.settings.view.moving_scale.clamp(0.1, 1.0)
    } else {
        1.0
    };
    let render_px = [
        ((size_px[0] as f32 * scale) as u32).max(1),
        ((size_px[1] as f32 * scale) as u32).max(1),
    ];
    let bounds = app.built().map(|b| b.scene.bounds).unwrap_or_default();
    let v = &app.settings.view;
    let heat_on = v.heatmap && app.heat_upload.is_some();
    let heat_max = match (&app.heat, v.heat_max) {
        (_, m) if m > 0.0 => m,
        (Some((_, h)), _) => h.max(v.heat_metric),
        _ => 1.0,
    };
    let frame = FrameParams {
        cursor: app.cursor as u32,
        current_leaf: app.current_leaf(),
        layers: frame_layers(v.layers, moving && !v.cells_while_moving),
        cell_colour: v.cell_colour,
        cell_alpha: v.cell_alpha,
        heat: heat_on.then_some(HeatParams {
            max: heat_max,
            map: v.colour_map,
        }),
        ..FrameParams::new(
            &app.camera,
            &bounds,
            size_px[0] as f32 / size_px[1] as f32,
            render_px,
        )
    };
    if app.gpu {
        let cb = super::view3d::ViewCallback {
            frame,
            scene: app.built.as_ref().map(|(g, b)| (*g, b.draw.clone())),
            wires: app.wires.clone(),
            ray: app.ray_draw.clone(),
            heat: if heat_on {
                app.heat_upload.clone()
            } else {
                None
            },
        };
        ui.painter()
            .add(eframe::egui_wgpu::Callback::new_paint_callback(rect, cb));
    } else {
        ui.painter()
            .rect_filled(rect, 0.0, Color32::from_rgb(23, 26, 33));
        ui.painter().text(
            rect.center(),
            egui::Align2::CENTER_CENTER,
            super::NO_ADAPTER,
            egui::FontId::proportional(16.0),
            Color32::LIGHT_RED,
        );
    }
    legend_ui(app, ui, rect, heat_on, heat_max);
    dragging
}

fn swatch(ui: &mut egui::Ui, c: Color32, text: &str) {
    ui.horizontal(|ui| {
        let (r, _) = ui.allocate_exact_size(egui::vec2(9.0, 9.0), egui::Sense::hover());
        ui.painter().rect_filled(r, 2.0, c);
        ui.label(
            RichText::new(text)
                .color(Color32::from_gray(230))
                .size(12.0),
        );
    });
}

fn legend_ui(app: &AccelApp, ui: &mut egui::Ui, rect: egui::Rect, heat_on: bool, heat_max: f32) {
    let area = egui::Area::new(egui::Id::unique("accelscope legend"))
        .fixed_pos(rect.left_bottom() + egui::vec2(8.0, -8.0))
        .pivot(egui::Align2::LEFT_BOTTOM)
        .order(egui::Order::Foreground);
    area.show(ui.ctx(), |ui| {
        egui::Frame::popup(ui.style())
            .fill(Color32::from_rgba_unmultiplied(20, 22, 28, 210))
            .show(ui, |ui| {
                ui.spacing_mut().item_spacing.y = 0.0;
                ui.spacing_mut().interact_size.y = 13.0;
                if heat_on {
                    let v = &app.settings.view;
                    ui.label(
                        RichText::new(format!("heatmap: {} per pixel", v.heat_metric.name()))
                            .color(Color32::WHITE),
                    );
                    let (r, _) =
                        ui.allocate_exact_size(egui::vec2(200.0, 14.0), egui::Sense::hover());
                    for i in 0..50 {
                        let x0 = r.min.x + r.width() * i as f32 / 50.0;
                        let x1 = r.min.x + r.width() * (i + 1) as f32 / 50.0;
                        let c = super::plots::colour_map_rgb(v.colour_map, (i as f32 + 0.5) / 50.0);
                        ui.painter().rect_filled(
                            egui::Rect::from_min_max(
                                egui::pos2(x0, r.min.y),
                                egui::pos2(x1, r.max.y),
                            ),
                            0.0,
                            c,
                        );
                    }
                    ui.horizontal(|ui| {
                        ui.label(RichText::new("0").color(Color32::WHITE));
                        ui.add_space(160.0);
                        ui.label(RichText::new(format!("{heat_max:.0}+")).color(Color32::WHITE));
                    });
                    return;
                }
                use super::plots::{colour_map_rgb, palette_colour};
                use super::render::draw_data::{CANDIDATE_COLOUR, INTERSECTION_COLOUR, RAY_COLOUR};
                use super::render::palette;
                swatch(ui, palette_colour(palette::OBJECT_CLOSEST), "closest hit");
                swatch(
                    ui,
                    palette_colour(palette::OBJECT_BEYOND),
                    "intersected, not closest",
                );
                swatch(ui, palette_colour(palette::OBJECT_MISSED), "tested, missed");
                if !app.settings.view.layers.tested_only {
                    swatch(ui, palette_colour(palette::OBJECT_UNTESTED), "not tested");
                }
                swatch(ui, opaque(RAY_COLOUR), "ray (orange: inside visited cells)");
                swatch(
                    ui,
                    colour_map_rgb(ColourMap::Turbo, 0.0),
                    "visited cells: first (blue) … last (red)",
                );
                swatch(
                    ui,
                    opaque(CANDIDATE_COLOUR),
                    "candidate space: cell + ball r",
                );
                swatch(
                    ui,
                    opaque(INTERSECTION_COLOUR),
                    "intersection space: cylinder r",
                );
            });
    });
}

/// A packed RGBA8 draw colour without its alpha, for a legend swatch.
fn opaque(rgba: u32) -> Color32 {
    let [r, g, b, _] = rgba.to_le_bytes();
    Color32::from_rgb(r, g, b)
}

/// The layers a frame draws: `layers`, without the leaf wireframes when `hide_cells`
/// (a big scene while the camera moves). The selected ray's visited cells stay.
fn frame_layers(layers: Layers, hide_cells: bool) -> Layers {
    let keep = !hide_cells || layers.cells == CellFilter::Visited;
    Layers {
        cells: if keep { layers.cells } else { CellFilter::Off },
        ..layers
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// While a big scene's camera moves only the leaf wireframes go, and the visited
    /// cells of the selected ray stay; a still camera draws every layer asked for.
    #[test]
    fn moving_hides_only_the_leaf_wireframes() {
        for cells in [CellFilter::All, CellFilter::NonEmpty, CellFilter::Off] {
            let l = Layers {
                cells,
                ..Default::default()
            };
            assert_eq!(frame_layers(l, false), l);
            let moving = frame_layers(l, true);
            assert_eq!(moving.cells, CellFilter::Off);
            assert_eq!(Layers { cells, ..moving }, l);
        }
        let visited = Layers {
            cells: CellFilter::Visited,
            ..Default::default()
        };
        assert_eq!(frame_layers(visited, true), visited);
    }
}
