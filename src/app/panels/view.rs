//! The 3D view: the paint callback, camera input, picking, and the legend.

use super::*;

/// The 3D view: the paint callback, camera input, picking and the legend. `slot` 0 is
/// the main view; slot 1 is compare mode's second scheme, drawn in `rect` beside it
/// with the same camera (its input moves the camera of both).
pub(super) fn view_ui(
    app: &mut AccelApp,
    ui: &mut egui::Ui,
    rect: egui::Rect,
    slot: usize,
    commands: &mut Vec<Command>,
) -> bool {
    let second = slot == 1;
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
    if !second {
        app.hovered_leaf = None;
    }
    if let (Some(p), Some(b), false) = (resp.hover_pos(), app.built(), second) {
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
    let big = app.built().is_some_and(|b| {
        b.draw.spheres.len() + b.draw.mesh.len() / 3 > crate::app::visible::MIN_OBJECTS
    });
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
    // The heatmap belongs to the main scheme.
    let heat_on = v.heatmap && app.heat.upload.is_some() && !second;
    let heat_max = match (&app.heat.values, v.heat_max) {
        (_, m) if m > 0.0 => m,
        (Some((_, h)), _) => h.max(v.heat_metric),
        _ => 1.0,
    };
    // The second view shows its ray's whole record; the step cursor and the pin
    // belong to the main one (leaf numbers differ between structures).
    let cursor = if second {
        app.compare.record.as_ref().map_or(0, |r| r.events.len())
    } else {
        app.selected.cursor
    };
    let frame = FrameParams {
        cursor: cursor as u32,
        current_leaf: if second { None } else { app.current_leaf() },
        pinned: app
            .structure
            .pinned
            .filter(|_| !second)
            .and_then(|l| app.built()?.leaves.get(l as usize).map(|c| c.bounds)),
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
    let visible = if second {
        None
    } else {
        let set = visible_set(app, ui.ctx(), &frame, big && !moving);
        app.visible.drawn = set.as_ref().map(|s| s.0);
        set
    };
    if app.view_samples.is_some() {
        let cb = crate::app::view3d::ViewCallback {
            slot,
            frame,
            scene: if second {
                let g = app.compare.generation;
                app.compare
                    .result
                    .as_ref()
                    .map(|c| (g, c.built.draw.clone()))
            } else {
                app.structure
                    .built
                    .as_ref()
                    .map(|(g, b)| (*g, b.draw.clone()))
            },
            // The subdivision's wireframe is made for the main structure only; the
            // second view draws its leaf boxes.
            wires: app.structure.wires.clone().filter(|_| !second),
            ray: if second {
                app.compare.draw.clone()
            } else {
                app.selected.draw.clone()
            },
            heat: if heat_on {
                app.heat.upload.clone()
            } else {
                None
            },
            visible,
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
    if app.settings.compare.is_some() {
        compare_caption_ui(app, ui, rect, slot);
    }
    if app.settings.view.legend && !second {
        let spec = legend_spec(app, heat_on, heat_max, Vec::new());
        legend::show(
            ui.ctx(),
            egui::Id::unique("accelscope legend"),
            rect.left_bottom() + egui::vec2(8.0, -8.0),
            &spec,
            true,
        );
    }
    dragging
}

/// The visible set for `frame` of the main view, asked for when the view has none for
/// it: only for a big scene drawn at one sample per pixel with every object shown (the
/// set is exact there, and a full frame is slow), never for the heatmap, and only once
/// two frames in a row (the second at most a tenth of a second after the first) have
/// the same camera, so that a camera that keeps changing does not start a set per
/// frame. A job making a set for other frames is cancelled. When only the list of
/// cells (or its colour mode) changed, the current set draws until the new one comes.
fn visible_set(
    app: &mut AccelApp,
    ctx: &egui::Context,
    frame: &FrameParams,
    big: bool,
) -> Option<(u64, std::sync::Arc<crate::app::visible::VisibleDraw>)> {
    let l = frame.layers;
    let eligible = big
        && app.view_samples == Some(1)
        && app.settings.view.visible_set
        && l.objects
        && !l.only_tested(app.selected.draw.is_some())
        && frame.heat.is_none();
    let built = app.structure.built.as_ref().filter(|_| eligible);
    let key = built.map(|(g, _)| {
        // The renderer draws the wireframe once it has the structure's own.
        let wires = app.structure.wires.as_ref().filter(|w| w.0 == *g);
        let wireframe = wires.is_some_and(|w| !w.1.rects.is_empty() || !w.1.lines.is_empty());
        crate::app::visible::VisibleKey {
            scene: *g,
            wires: wires.map(|w| w.0),
            clip_from_world: frame.clip_from_world,
            size_px: frame.size_px,
            cells: {
                use crate::app::render::{CellColour, CellList};
                let list = CellList::of(l.cells, frame.cell_colour, wireframe);
                // Without cells the colour mode changes nothing of the set.
                let colour = match list {
                    CellList::None => CellColour::Depth,
                    _ => frame.cell_colour,
                };
                (list, colour)
            },
        }
    });
    let v = &mut app.visible;
    let still = key.is_some() && v.last_frame == key;
    v.last_frame = key;
    // A set of the same view made for another list of cells draws these frames (its
    // lines rasterised) while the set for this list is made.
    let mut stale = None;
    if let (Some(k), Some((vg, ck, set))) = (key, &v.current) {
        if k == *ck {
            return Some((*vg, set.clone()));
        }
        if k.same_view(ck) {
            stale = Some((*vg, set.clone()));
        }
    }
    // A set being made for other frames is of no use now.
    if v.requested.is_some() && v.requested != key {
        v.requested = None;
        app.worker.cancel(JobKind::Visible);
    }
    let (key, (_, b)) = (key?, built?);
    if !still {
        ctx.request_repaint_after(std::time::Duration::from_millis(100));
    } else if v.requested != Some(key) {
        v.requested = Some(key);
        v.generation += 1;
        let wires = app
            .structure
            .wires
            .as_ref()
            .filter(|w| Some(w.0) == key.wires);
        app.worker
            .visible(v.generation, key, b, wires.map(|w| w.1.clone()));
    }
    stale
}

/// The legend of what the view shows now (`caption` above its keys).
pub(super) fn legend_spec(
    app: &AccelApp,
    heat_on: bool,
    heat_max: f32,
    caption: Vec<String>,
) -> LegendSpec {
    let v = &app.settings.view;
    let draw = app.built().map(|b| &b.draw);
    LegendSpec {
        caption,
        heat: heat_on.then(|| HeatLegend {
            metric: v.heat_metric.name().to_string(),
            map: v.colour_map,
            max: heat_max,
        }),
        ray: app.selected.draw.is_some(),
        pinned: app.structure.pinned.is_some(),
        layers: v.layers,
        cell_colour: v.cell_colour,
        max_depth: draw.map_or(0, |d| d.max_depth),
        max_occupancy: draw.map_or(0, |d| d.max_occupancy),
    }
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

/// Compare mode's caption at the top left of view `slot`: its scheme, the batch means
/// and the selected ray's counters in that scheme.
fn compare_caption_ui(app: &AccelApp, ui: &egui::Ui, rect: egui::Rect, slot: usize) {
    let (name, batch, record) = if slot == 1 {
        let Some(c) = &app.compare.result else {
            let text = "second scheme: building…";
            ui.painter().text(
                rect.left_top() + egui::vec2(8.0, 8.0),
                egui::Align2::LEFT_TOP,
                text,
                egui::FontId::proportional(13.0),
                Color32::WHITE,
            );
            return;
        };
        (
            c.built.accel.name(),
            Some(&c.batch),
            app.compare.record.as_ref(),
        )
    } else {
        let Some(b) = app.built() else { return };
        (
            b.accel.name(),
            app.batch.results.as_ref(),
            app.selected.record.as_ref(),
        )
    };
    let mut lines = vec![name.to_string()];
    if let Some(b) = batch {
        let s = &b.summary;
        lines.push(format!("E[N_I] {:.2} ± {:.2}", s.n_i.mean, s.n_i.ci95));
        lines.push(format!("E[N_S] {:.2} ± {:.2}", s.n_s.mean, s.n_s.ci95));
    }
    if let Some(r) = record {
        let c = r.outcome.counters;
        lines.push(format!("this ray: N_I {}, N_S {}", c.n_i, c.n_s));
    }
    let pos = rect.left_top() + egui::vec2(8.0, 8.0);
    let galley = ui.painter().layout_no_wrap(
        lines.join("\n"),
        egui::FontId::proportional(13.0),
        Color32::WHITE,
    );
    let bg = egui::Rect::from_min_size(pos, galley.size()).expand(4.0);
    ui.painter()
        .rect_filled(bg, 3.0, Color32::from_rgba_unmultiplied(20, 22, 28, 200));
    ui.painter().galley(pos, galley, Color32::WHITE);
}
