//! The egui panels: Scene, Scheme, Ray, View on the left; Results, Step-through and
//! Cell inspector on the right; Plots at the bottom; the 3D view in the middle.
//!
//! Here: the panel state, the layout and the shared widgets. The left panels are in
//! `settings.rs`, Results, the cost model and Plots in `results.rs`, Step-through and
//! the cell inspector in `inspect.rs`, the 3D view and its legend in `view.rs`.

use super::legend::{self, HeatLegend, LegendSpec};
use super::render::{CellColour, CellFilter, ColourMap, FrameParams, HeatParams, Layers};
use super::state::{
    RaySpec, SceneKind, SceneSettings, SchemeKind, SchemeSettings, Settings, ViewSettings, PRESETS,
};
use super::theory::Theory;
use super::worker::Worker;
use super::worker::{BatchResults, Built, JobKind};
use super::{AccelApp, Command};
use super::{BatchState, SelectedRay, StructureState, SweepState};
use crate::engine::batch::MeanCi;
use crate::engine::schemes::{Inclusion, KdSplit, StructureStats};
use crate::engine::trace::TraceEvent;
use eframe::egui::{self, Color32, RichText};
use glam::{Vec2, Vec3};

mod inspect;
mod results;
mod settings;
mod view;

use inspect::{inspector_ui, step_ui, Subject};
use results::{cost_ui, plots_ui, results_ui, structure_ui, Shown};
use settings::{compare_ui, ray_ui, scene_ui, scheme_ui, view_settings_ui};
use view::view_ui;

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
    /// The scene kind and file of the settings last applied (a preset or a session):
    /// the preset's name and note describe that scene, and are dropped once another
    /// is loaded.
    pub applied_scene: (super::state::SceneKind, String),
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
            applied_scene: (s.scene.kind, s.scene.path.clone()),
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

/// [`shown`] of the app's fields, borrowed apart from the settings.
macro_rules! shown {
    ($app:expr) => {
        shown(
            $app.theory(),
            &$app.structure,
            &$app.batch,
            &$app.sweep,
            &$app.worker,
        )
    };
}

/// What the Results, cost and Plots panels show, borrowed from the app's derived
/// state only (not the settings, which they edit beside it).
fn shown<'a>(
    theory: Theory,
    structure: &'a StructureState,
    batch: &'a BatchState,
    sweep: &'a SweepState,
    worker: &Worker,
) -> Shown<'a> {
    Shown {
        theory,
        built: structure.built.as_ref().map(|(_, b)| b),
        batch,
        sweep: sweep.results.as_ref(),
        building: worker.running(JobKind::Build).is_some(),
        sweeping: worker.running(JobKind::Sweep).is_some(),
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
                section_ui(ui, "Scene", |ui| {
                    let built = app.structure.built.as_ref().map(|(_, b)| b);
                    scene_ui(&mut app.settings.scene, &mut app.ui, built, ui, commands)
                });
                section_ui(ui, "Scheme", |ui| {
                    let s = &mut app.settings;
                    scheme_ui(&mut s.scheme, Some(&mut s.batch_rays), ui)
                });
                section_ui(ui, "Compare", |ui| {
                    let s = &mut app.settings;
                    compare_ui(&s.scheme, &mut s.compare, ui)
                });
                section_ui(ui, "Ray", |ui| ray_ui(&mut app.ui, ui, commands));
                section_ui(ui, "View", |ui| {
                    if view_settings_ui(&mut app.settings.view, ui, commands) {
                        app.update_heat_upload();
                    }
                });
            });
        });
    egui::Panel::right("right")
        .resizable(true)
        // Wide enough for Results' three columns and the effects at 1280 × 800.
        .default_size(390.0)
        .show(ui, |ui| {
            // Both ways: Results wider than the panel scrolls instead of widening it,
            // so the 3D view keeps its size whatever the scheme shows.
            egui::ScrollArea::both()
                .auto_shrink([false, true])
                .show(ui, |ui| {
                    if !app.settings.note.is_empty() {
                        section_ui(ui, "About this preset", |ui| ui.label(&app.settings.note));
                    }
                    section_ui(ui, "Results", |ui| {
                        let shown = shown!(app);
                        results_ui(&mut app.settings.scheme, &shown, ui, commands)
                    });
                    // The step-through comes right after the numbers, so that at
                    // 1280×800 the view, Results and the steps show together.
                    section_ui(ui, "Step-through", |ui| {
                        step_ui(
                            &app.selected,
                            &mut app.settings.view.play_speed,
                            ui,
                            commands,
                        )
                    });
                    section_ui(ui, "Cell inspector", |ui| {
                        let current = app.current_leaf();
                        let built = app.structure.built.as_ref().map(|(_, b)| b);
                        inspector_ui(
                            built,
                            Subject {
                                pinned: app.structure.pinned,
                                hovered: app.hovered_leaf,
                                current,
                            },
                            app.batch.results.as_ref(),
                            ui,
                            commands,
                        )
                    });
                    section_ui(ui, "Cost model", |ui| {
                        let shown = shown!(app);
                        cost_ui(&mut app.settings.scheme, &shown, ui)
                    });
                    egui::CollapsingHeader::new("Structure")
                        .default_open(false)
                        .show(ui, |ui| structure_ui(&shown!(app), ui));
                });
        });
    if app.ui.plots_open {
        egui::Panel::bottom("plots")
            .resizable(true)
            .default_size(230.0)
            .show(ui, |ui| {
                let shown = shown!(app);
                plots_ui(&mut app.ui.plot, &app.settings.scheme, &shown, ui, commands)
            });
    }
    let mut dragging = false;
    egui::CentralPanel::default()
        .frame(egui::Frame::NONE)
        .show(ui, |ui| {
            let rect = ui.max_rect();
            if app.settings.compare.is_some() {
                // Two views side by side, one camera.
                let (a, b) = rect.split_left_right_at_fraction(0.5);
                let d0 = view_ui(app, ui, a.shrink2(egui::vec2(1.0, 0.0)), 0, commands);
                let d1 = view_ui(app, ui, b.shrink2(egui::vec2(1.0, 0.0)), 1, commands);
                dragging = d0 || d1;
            } else {
                dragging = view_ui(app, ui, rect, 0, commands);
            }
        });
    file_dialog_ui(app, ui.ctx(), commands);
    dragging
}

/// The file dialog, while one is open; a confirmed file becomes the command of its
/// purpose, and its path goes into the field it was browsed for.
fn file_dialog_ui(app: &mut AccelApp, ctx: &egui::Context, commands: &mut Vec<Command>) {
    use super::file_dialog::Purpose;
    let Some(d) = &mut app.file_dialog else {
        return;
    };
    let mut open = true;
    if let Some(p) = d.show(ctx, &mut open) {
        let text = p.display().to_string();
        match d.purpose {
            Purpose::OpenScene => {
                app.ui.path = text;
                commands.push(Command::OpenFile(p));
            }
            Purpose::LoadSession => {
                app.ui.session_path = text;
                commands.push(Command::LoadSession(p));
            }
            Purpose::SaveSession => {
                app.ui.session_path = text;
                commands.push(Command::SaveSession(p));
            }
        }
    }
    if !open {
        app.file_dialog = None;
    }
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
        if ui.button("Load…").on_hover_text("Choose a session file to load, in a dialog").clicked() {
            commands.push(Command::Browse(super::file_dialog::Purpose::LoadSession));
        }
        if ui.button("Save as…").on_hover_text("Choose where to save the session, in a dialog").clicked() {
            commands.push(Command::Browse(super::file_dialog::Purpose::SaveSession));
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
        ui.checkbox(&mut app.settings.view.export_legend, "with legend")
            .on_hover_text("Draw the legend and colour bar into exported views, scaled to the image");
        if ui.button("Export stats").on_hover_text("accelscope-results.csv (means, CIs, theory) and accelscope-rays.csv (per-ray records)").clicked() {
            commands.push(Command::ExportStats);
        }
        ui.checkbox(&mut app.ui.plots_open, "Plots");
    });
}

fn status_ui(app: &mut AccelApp, ui: &mut egui::Ui) {
    ui.horizontal(|ui| {
        // The build's progress, else the heatmap's.
        let running = app
            .worker
            .running(JobKind::Build)
            .or_else(|| app.worker.running(JobKind::Heat));
        if let Some(r) = running {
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

#[cfg(test)]
mod tests {
    use super::view::frame_layers;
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
