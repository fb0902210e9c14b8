//! The 3D view: the paint callback, camera input, picking, and the legend.

use super::*;

/// The 3D view: the paint callback, camera input, picking and the legend.
pub(super) fn view_ui(app: &mut AccelApp, ui: &mut egui::Ui, commands: &mut Vec<Command>) -> bool {
    let rect = ui.max_rect();
    let resp = ui.allocate_rect(rect, egui::Sense::click_and_drag());
    let ppp = ui.ctx().pixels_per_point();
    let size_px = [
        (rect.width() * ppp).round().max(1.0) as u32,
        (rect.height() * ppp).round().max(1.0) as u32,
    ];
    app.view_size_px = size_px;
    let to_px = |p: egui::Pos2| Vec2::new((p.x - rect.min.x) * ppp, (p.y - rect.min.y) * ppp);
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
        // Towards the point under the cursor, by e^0.0015 per point of smooth scroll:
        // a wheel notch of 50 points moves 8% closer, six about 1.6×. F fits.
        let scroll = ui.input(|i| i.smooth_scroll_delta.y);
        if scroll != 0.0 {
            let factor = (scroll * 0.0015).exp();
            match resp.hover_pos() {
                Some(p) => {
                    let (_, dir) = app.camera.ray_through_pixel(to_px(p), size_px);
                    app.camera.zoom_towards(factor, dir);
                }
                None => app.camera.zoom(factor),
            }
        }
        if !ui.ctx().egui_wants_keyboard_input() && ui.input(|i| i.key_pressed(egui::Key::F)) {
            app.fit_camera();
        }
    }
    if resp.clicked() {
        if let Some(p) = resp.interact_pointer_pos() {
            commands.push(Command::ShootPixel(to_px(p)));
        }
    }
    // Cell inspector: the leaf in which the eye ray under the pointer finds its hit.
    app.hovered_leaf = None;
    if let (Some(p), Some(b)) = (resp.hover_pos(), app.built()) {
        let (o, d) = app.camera.ray_through_pixel(to_px(p), size_px);
        if let Ok(rec) = crate::app::headless::trace_record(&b.scene, &b.accel, o, d, false) {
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
    let heat_on = v.heatmap && app.heat.upload.is_some();
    let heat_max = match (&app.heat.values, v.heat_max) {
        (_, m) if m > 0.0 => m,
        (Some((_, h)), _) => h.max(v.heat_metric),
        _ => 1.0,
    };
    let frame = FrameParams {
        cursor: app.selected.cursor as u32,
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
        let cb = crate::app::view3d::ViewCallback {
            frame,
            scene: app
                .structure
                .built
                .as_ref()
                .map(|(g, b)| (*g, b.draw.clone())),
            wires: app.structure.wires.clone(),
            ray: app.selected.draw.clone(),
            heat: if heat_on {
                app.heat.upload.clone()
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
            crate::app::NO_ADAPTER,
            egui::FontId::proportional(16.0),
            Color32::LIGHT_RED,
        );
    }
    legend_ui(app, ui, rect, heat_on, heat_max);
    dragging
}

pub(super) fn swatch(ui: &mut egui::Ui, c: Color32, text: &str) {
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

pub(super) fn legend_ui(
    app: &AccelApp,
    ui: &mut egui::Ui,
    rect: egui::Rect,
    heat_on: bool,
    heat_max: f32,
) {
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
                        let c = crate::app::plots::colour_map_rgb(
                            v.colour_map,
                            (i as f32 + 0.5) / 50.0,
                        );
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
                use crate::app::plots::{colour_map_rgb, palette_colour};
                use crate::app::render::draw_data::{
                    CANDIDATE_COLOUR, INTERSECTION_COLOUR, RAY_COLOUR,
                };
                use crate::app::render::palette;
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
                    // A first cell of about ten: turbo at 1/10.
                    colour_map_rgb(ColourMap::Turbo, 0.1),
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
pub(super) fn opaque(rgba: u32) -> Color32 {
    let [r, g, b, _] = rgba.to_le_bytes();
    Color32::from_rgb(r, g, b)
}

/// The layers a frame draws: `layers`, without the leaf wireframes when `hide_cells`
/// (a big scene while the camera moves). The selected ray's visited cells stay.
pub(super) fn frame_layers(layers: Layers, hide_cells: bool) -> Layers {
    let keep = !hide_cells || layers.cells == CellFilter::Visited;
    Layers {
        cells: if keep { layers.cells } else { CellFilter::Off },
        ..layers
    }
}
