//! The left panels: Scene, Scheme, Ray and View settings. Each gets only what it
//! edits (a part of the settings and of the form state) and what it shows.

use super::*;

pub(super) fn scene_ui(
    s: &mut SceneSettings,
    form: &mut UiState,
    built: Option<&Built>,
    ui: &mut egui::Ui,
    commands: &mut Vec<Command>,
) {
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
                    .clamping(egui::SliderClamping::Never)
                    .text("n"),
            )
            .on_hover_text(
                "Number of spheres n; the centres fill a cube of volume n/ρ. Type a value \
                 to go past the slider's 200 000; a scene too large for memory is refused \
                 with a message and the current one stays.",
            );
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
                &mut form.rho,
                &mut form.rho_error,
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
                &mut form.radius,
                &mut form.radius_error,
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
                    .clamping(egui::SliderClamping::Never)
                    .text("n"),
            )
            .on_hover_text("Number of triangles; type a value to go past the slider's 200 000");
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
            ui.add(egui::TextEdit::singleline(&mut form.path).desired_width(240.0))
                .labelled_by(l.id);
            ui.horizontal(|ui| {
                if ui.button("Open").clicked() {
                    commands.push(Command::OpenFile(form.path.clone().into()));
                }
                if ui
                    .button("Browse…")
                    .on_hover_text("Choose an OBJ or NFF file in a dialog")
                    .clicked()
                {
                    commands.push(Command::Browse(crate::app::file_dialog::Purpose::OpenScene));
                }
            });
        }
    }
    if let Some(e) = &form.scene_error {
        ui.colored_label(
            Color32::from_rgb(255, 110, 110),
            format!("{e}; keeping the last good scene"),
        );
    }
    if let Some(b) = built {
        ui.label(format!(
            "{}: {} objects",
            b.scene.name,
            b.scene.objects.len()
        ));
    }
}

/// The scheme's settings; the batch size too where `batch_rays` is given (compare
/// mode's second scheme shares the main batch).
pub(super) fn scheme_ui(s: &mut SchemeSettings, batch_rays: Option<&mut usize>, ui: &mut egui::Ui) {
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
    if let Some(batch_rays) = batch_rays {
        ui.add(
            egui::Slider::new(batch_rays, 100..=100_000)
                .logarithmic(true)
                .text("batch rays"),
        )
        .on_hover_text(
            "Random rays (origin uniform in the scene box, direction uniform) for the Results",
        );
    }
}

/// Compare mode: a second scheme over the same scene, the same ray and the same batch,
/// drawn beside the first.
pub(super) fn compare_ui(
    main: &SchemeSettings,
    compare: &mut Option<SchemeSettings>,
    ui: &mut egui::Ui,
) {
    let mut on = compare.is_some();
    ui.checkbox(&mut on, "compare with a second scheme")
        .on_hover_text("Two views side by side, one camera: the same scene, ray and batch traced through a second scheme, each view with its cells, candidate space and counts");
    match (on, compare.is_some()) {
        (true, false) => {
            // The classroom's first question: the grid against the kd-tree.
            let mut second = main.clone();
            second.kind = if main.kind == SchemeKind::Grid {
                SchemeKind::KdTree
            } else {
                SchemeKind::Grid
            };
            second.grid_d = 3.0;
            *compare = Some(second);
        }
        (false, true) => *compare = None,
        _ => {}
    }
    if let Some(c) = compare {
        ui.push_id("second scheme", |ui| scheme_ui(c, None, ui));
    }
}

pub(super) fn ray_ui(form: &mut UiState, ui: &mut egui::Ui, commands: &mut Vec<Command>) {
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
                    egui::TextEdit::singleline(&mut form.ray_text[row * 3 + c]).desired_width(56.0),
                )
                .labelled_by(l.id);
            }
        });
    }
    if ui.button("Shoot typed ray").clicked() {
        let vals: Result<Vec<f32>, String> = form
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
                form.ray_error = None;
                commands.push(Command::SetRay(RaySpec {
                    origin: [v[0], v[1], v[2]],
                    dir: [v[3], v[4], v[5]],
                }));
            }
            Ok(_) => {
                form.ray_error = Some("the values must be finite and the direction non-zero".into())
            }
            Err(e) => form.ray_error = Some(e),
        }
    }
    if let Some(e) = &form.ray_error {
        ui.colored_label(Color32::from_rgb(255, 110, 110), e);
    }
}

/// Returns whether the heatmap's upload must be redone (it was switched on or off, or
/// its metric changed).
pub(super) fn view_settings_ui(
    v: &mut ViewSettings,
    ui: &mut egui::Ui,
    commands: &mut Vec<Command>,
) -> bool {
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
    ui.checkbox(&mut v.legend, "legend")
        .on_hover_text("The key to the view's colours, at its lower left");
    ui.checkbox(&mut v.cells_while_moving, "cells while moving")
        .on_hover_text("Scenes of more than 20 000 objects hide the leaf wireframes while the camera moves unless this is on: on a CPU renderer they cost most of a frame");
    ui.checkbox(&mut v.visible_set, "draw only what the eye sees")
        .on_hover_text("Scenes of more than 20 000 objects, drawn at one sample per pixel (a CPU renderer): once the camera stops, one ray per pixel finds the objects and cells the eye can see, and the view draws only those. The same picture, several times faster");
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
        ui.selectable_value(
            &mut v.heat_metric,
            crate::app::heatmap::HeatMetric::NI,
            "n_i",
        );
        ui.selectable_value(
            &mut v.heat_metric,
            crate::app::heatmap::HeatMetric::NS,
            "n_s",
        );
        ui.selectable_value(
            &mut v.heat_metric,
            crate::app::heatmap::HeatMetric::NInner,
            "n_inner",
        );
    });
    ui.horizontal(|ui| {
        ui.selectable_value(&mut v.colour_map, ColourMap::Turbo, "turbo");
        ui.selectable_value(&mut v.colour_map, ColourMap::Viridis, "viridis");
    });
    ui.add(egui::Slider::new(&mut v.heat_max, 0.0..=200.0).text("max (0 = auto)"))
        .on_hover_text("Values above the max saturate");
    before != (v.heatmap, v.heat_metric)
}
