//! The interactive view: a wgpu 3D view of the scene, the structure's cells and one
//! ray's traversal record, with egui panels for parameters, results and plots.
//!
//! The UI fills a list of [`Command`]s during the frame; they run after it. What the
//! user set lives in the serde-persisted [`state::Settings`]; the engine and GPU caches
//! live beside it in [`AccelApp`].

pub mod camera;
pub mod export;
pub mod file_dialog;
pub mod headless;
pub mod heatmap;
pub mod legend;
mod panels;
pub mod plots;
pub mod render;
pub mod state;
pub mod theory;
pub mod view3d;
pub mod visible;
pub mod worker;

use camera::OrbitCamera;
use eframe::egui;
use glam::{Vec2, Vec3};
use render::draw_data::{step_stops, RayDraw};
use state::{RaySpec, SceneSettings, SchemeSettings, Settings};
use std::path::{Path, PathBuf};
use std::sync::mpsc::{channel, Receiver, Sender};
use std::sync::{Arc, Mutex};
use worker::{BatchResults, Built, Compared, JobKind, JobResult, SweepResults, Worker};

use crate::engine::batch::MeanCi;
use crate::engine::trace::{TraceEvent, TraceRecord};

/// Seed of the background batch's rays and of the sweeps' scenes and rays.
const BATCH_SEED: u64 = 1;
/// Rays per point of the Figure 7 and 8 sweeps.
const SWEEP_RAYS: usize = 3000;

/// How the app is started.
#[derive(Clone, Debug, Default)]
pub struct AppOptions {
    /// Preset to open.
    pub preset: Option<String>,
    /// Save a window screenshot after the first complete frame, then exit.
    pub screenshot: Option<PathBuf>,
}

/// The one-line message for a machine without a usable GPU adapter.
pub const NO_ADAPTER: &str =
    "no GPU adapter found: install a Vulkan driver, or mesa-vulkan-drivers for CPU rendering";

/// Opens the window. Without an adapter, returns an error with the remedy.
pub fn run(opts: AppOptions) -> anyhow::Result<()> {
    // A preset that does not resolve is the user's to fix, whatever the machine.
    let settings = match &opts.preset {
        Some(p) => Some(state::preset(p).map_err(|e| anyhow::anyhow!(e))?),
        None => None,
    };
    // Probe first, so that a machine without a driver gets the remedy, not a panic.
    let instance = eframe::egui_wgpu::wgpu::Instance::new(
        eframe::egui_wgpu::wgpu::InstanceDescriptor::new_without_display_handle_from_env(),
    );
    let probe = pollster::block_on(instance.request_adapter(&Default::default()));
    if let Err(e) = probe {
        anyhow::bail!("{NO_ADAPTER} ({e})");
    }
    let outcome: Arc<Mutex<Option<Result<PathBuf, String>>>> = Arc::new(Mutex::new(None));
    let outcome_app = outcome.clone();
    let native = eframe::NativeOptions {
        viewport: egui::ViewportBuilder::default()
            .with_inner_size([1280.0, 800.0])
            .with_title("accelscope"),
        renderer: eframe::Renderer::Wgpu,
        // A fresh screenshot run ignores the saved window and session state.
        persist_window: opts.screenshot.is_none(),
        ..Default::default()
    };
    let screenshot = opts.screenshot.clone();
    eframe::run_native(
        "accelscope",
        native,
        Box::new(move |cc| {
            let mut app = AccelApp::new(cc, settings, screenshot.is_none());
            if let Some(p) = screenshot {
                app.exit_after_screenshot(p, outcome_app);
            }
            Ok(Box::new(app))
        }),
    )
    .map_err(|e| {
        let msg = e.to_string();
        if msg.to_lowercase().contains("adapter") {
            anyhow::anyhow!("{NO_ADAPTER} ({msg})")
        } else {
            anyhow::anyhow!("could not open the window: {msg}")
        }
    })?;
    if opts.screenshot.is_some() {
        let got = outcome.lock().ok().and_then(|mut g| g.take());
        match got {
            Some(Ok(p)) => eprintln!("wrote {}", p.display()),
            Some(Err(e)) => anyhow::bail!("screenshot: {e}"),
            None => anyhow::bail!("screenshot: the window closed before a frame was complete"),
        }
    }
    Ok(())
}

/// What the UI asks for; run after the frame's UI.
#[derive(Clone, Debug, PartialEq)]
pub enum Command {
    /// Replace all settings (a preset or a loaded session).
    Apply(Box<Settings>),
    /// Load a preset by name.
    Preset(String),
    /// Shoot a ray from the eye through a pixel of the view.
    ShootPixel(Vec2),
    /// A random ray from the batch generator.
    RandomRay,
    /// Select this ray.
    SetRay(RaySpec),
    /// Advance (+1) or go back (−1) by one cell.
    Step(i32),
    /// Put the step cursor at an event count.
    SetCursor(usize),
    /// Play or pause the step-through.
    Play(bool),
    /// Pin a leaf in the cell inspector (`None` unpins).
    Pin(Option<u32>),
    /// Open the file dialog for a purpose.
    Browse(file_dialog::Purpose),
    /// Frame the scene.
    Fit,
    /// Look along a direction.
    ViewAlong(Vec3),
    /// Look along the selected ray from behind its origin.
    ViewAlongRay,
    /// Write the whole window to a PNG.
    SaveScreenshot,
    /// Render the 3D view offscreen at this size.
    ExportView([u32; 2]),
    /// Write the results and per-ray records as CSV.
    ExportStats,
    /// Save the session.
    SaveSession(PathBuf),
    /// Load a session.
    LoadSession(PathBuf),
    /// Open a scene file.
    OpenFile(PathBuf),
    /// Measure Figures 7 and 8.
    RunSweep,
    /// Cancel the batch.
    CancelBatch,
}

/// A message for the status line.
#[derive(Clone, Debug, PartialEq)]
pub struct Message {
    /// Text.
    pub text: String,
    /// An error (shown in red).
    pub error: bool,
}

impl Message {
    /// Whether a file written off the UI thread was written: `wrote PATH`, or the error
    /// after `what`.
    fn written<E: std::fmt::Display>(path: &Path, what: &str, result: Result<(), E>) -> Self {
        match result {
            Ok(()) => Message {
                text: format!("wrote {}", path.display()),
                error: false,
            },
            Err(e) => Message {
                text: format!("{what}: {e}"),
                error: true,
            },
        }
    }
}

struct ScreenshotExit {
    path: PathBuf,
    /// `ACCELSCOPE_FPS_FRAMES=N`: draw N more frames and report their rate first.
    fps_frames: u32,
    /// `ACCELSCOPE_FPS_STILL=1`: those frames keep the camera and step the selected
    /// ray instead of turning the camera.
    fps_still: bool,
    /// Frames timed so far.
    fps_done: u32,
    fps_start: Option<std::time::Instant>,
    outcome: Arc<Mutex<Option<Result<PathBuf, String>>>>,
    requested: bool,
    ready_frames: u32,
}

/// The app: settings plus engine and GPU caches.
pub struct AccelApp {
    /// What the user set (persisted).
    pub settings: Settings,
    ui: panels::UiState,
    worker: Worker,
    structure: StructureState,
    batch: BatchState,
    selected: SelectedRay,
    heat: HeatState,
    sweep: SweepState,
    compare: CompareState,
    camera: OrbitCamera,
    /// The camera came with applied settings (a preset's or a session's): the next new
    /// scene keeps it. Every other new scene refits the camera to itself.
    keep_camera: bool,
    view_size_px: [u32; 2],
    hovered_leaf: Option<u32>,
    /// The open file dialog.
    file_dialog: Option<file_dialog::FileDialog>,
    /// A new scene arrived: frame it (or its selected ray) after this frame's layout.
    reframe: bool,
    /// Samples per pixel of the 3D view (1 on a CPU adapter); none without a GPU.
    view_samples: Option<u32>,
    /// The view's visible set ([`visible`]).
    visible: VisibleState,
    messages: Vec<Message>,
    msg_tx: Sender<Message>,
    msg_rx: Receiver<Message>,
    screenshot_exit: Option<ScreenshotExit>,
    screenshot_count: u32,
    frame_secs: f32,
    persist: bool,
    ctx: egui::Context,
}

/// The structure on screen, the one asked for, and its wireframe. `generation` counts
/// the builds asked for: results of older ones are dropped when they arrive.
#[derive(Default)]
struct StructureState {
    generation: u64,
    requested: Option<(SceneSettings, SchemeSettings, usize)>,
    scene_of_built: Option<SceneSettings>,
    built: Option<(u64, Built)>,
    /// The wireframe of the structure in `built`, with its generation: accepted only
    /// for that structure and cleared when it is replaced.
    wires: Option<(u64, Arc<render::draw_data::WireDraw>)>,
    /// The generation whose wireframe was asked for.
    wires_requested: Option<u64>,
    /// The leaf pinned in the cell inspector, an index into `built`'s leaves: dropped
    /// with the structure.
    pinned: Option<u32>,
}

impl StructureState {
    /// Forgets the structure and what was asked for, so the next request builds a
    /// fresh scene; the generation goes on counting.
    fn forget(&mut self) {
        *self = Self {
            generation: self.generation,
            ..Self::default()
        };
    }
}

/// The view's visible set: the one asked for last and the one that arrived, each with
/// the frames it is for. A frame uses the set only when its key is the frame's.
#[derive(Default)]
struct VisibleState {
    generation: u64,
    /// The key of the last frame that could use a set.
    last_frame: Option<visible::VisibleKey>,
    requested: Option<visible::VisibleKey>,
    current: Option<(u64, visible::VisibleKey, Arc<visible::VisibleDraw>)>,
    /// The generation of the set the main view's last frame drew from.
    drawn: Option<u64>,
}

/// What the current batch measured, and what is derived from it.
#[derive(Default)]
struct BatchState {
    results: Option<BatchResults>,
    /// The prediction and its effects for the current batch, once computed.
    analysis: Option<Arc<crate::engine::predict::Analysis>>,
    /// The last batch's results and prediction while a new batch runs: shown marked
    /// stale, never as current.
    previous: Option<(BatchResults, Option<Arc<crate::engine::predict::Analysis>>)>,
    /// The cost model for the current structure, once measured.
    cost: Option<worker::CostResults>,
    /// The cost model of the structure on screen while a rebuild runs, given back with
    /// the previous batch if the rebuild fails.
    previous_cost: Option<worker::CostResults>,
}

impl BatchState {
    /// A rebuild failed and the structure on screen stays: its batch, prediction and
    /// cost model are current again.
    fn restore_previous(&mut self) {
        if let Some((r, a)) = self.previous.take() {
            self.results = Some(r);
            self.analysis = a;
            self.cost = self.previous_cost.take();
        }
    }
}

/// The selected ray: its record, its draw data (with the generation it was made for)
/// and the step-through cursor.
#[derive(Default)]
struct SelectedRay {
    record: Option<TraceRecord>,
    draw: Option<(u64, Arc<RayDraw>)>,
    generation: u64,
    cursor: usize,
    playing: bool,
    play_accum: f32,
}

impl SelectedRay {
    /// Drops the ray's record and draw data (the ray itself is a setting).
    fn clear(&mut self) {
        self.record = None;
        self.draw = None;
    }
}

/// Compare mode's second structure: what was asked for (the main structure's
/// generation and the second scheme), what arrived, and the selected ray traced in it.
#[derive(Default)]
struct CompareState {
    generation: u64,
    requested: Option<(u64, SchemeSettings)>,
    result: Option<Box<Compared>>,
    record: Option<TraceRecord>,
    draw: Option<(u64, Arc<RayDraw>)>,
    draw_generation: u64,
}

/// The heatmap: its values and upload, the key they were computed for, and the
/// generation of the request.
#[derive(Default)]
struct HeatState {
    values: Option<(u64, heatmap::HeatValues)>,
    upload: Option<(u64, view3d::HeatUpload)>,
    key: Option<(u64, [u32; 2], [u32; 8], heatmap::HeatMetric)>,
    generation: u64,
}

/// The Figure 7 and 8 sweeps and the generation of the last request.
#[derive(Default)]
struct SweepState {
    results: Option<SweepResults>,
    generation: u64,
}

const SETTINGS_KEY: &str = "accelscope-settings";

impl AccelApp {
    /// The app for an eframe creation context; `settings` overrides the stored ones;
    /// `persist` restores and saves settings with eframe's storage.
    pub fn new(
        cc: &eframe::CreationContext<'_>,
        settings: Option<Settings>,
        persist: bool,
    ) -> Self {
        let view_samples = cc.wgpu_render_state.as_ref().map(view3d::install);
        let stored = if persist {
            cc.storage
                .and_then(|s| eframe::get_value::<Settings>(s, SETTINGS_KEY))
        } else {
            None
        };
        let settings = settings.or(stored).unwrap_or_default();
        plots::install_text_styles(&cc.egui_ctx);
        let ctx = cc.egui_ctx.clone();
        let wake_ctx = ctx.clone();
        let (msg_tx, msg_rx) = channel();
        let mut app = Self {
            ui: panels::UiState::from_settings(&settings),
            camera: settings.camera.unwrap_or_default(),
            keep_camera: settings.camera.is_some(),
            settings,
            worker: Worker::new(Arc::new(move || wake_ctx.request_repaint())),
            structure: StructureState::default(),
            batch: BatchState::default(),
            selected: SelectedRay::default(),
            heat: HeatState::default(),
            sweep: SweepState::default(),
            compare: CompareState::default(),
            view_size_px: [1, 1],
            file_dialog: None,
            reframe: false,
            hovered_leaf: None,
            view_samples,
            visible: VisibleState::default(),
            messages: Vec::new(),
            msg_tx,
            msg_rx,
            screenshot_exit: None,
            screenshot_count: 0,
            frame_secs: 0.0,
            persist,
            ctx,
        };
        if app.view_samples.is_none() {
            app.error(NO_ADAPTER.to_string());
        }
        app.request_rebuild_if_changed();
        app
    }

    /// Saves a screenshot once the first complete frame (with stats) is drawn, then closes.
    fn exit_after_screenshot(
        &mut self,
        path: PathBuf,
        outcome: Arc<Mutex<Option<Result<PathBuf, String>>>>,
    ) {
        let fps_frames = std::env::var("ACCELSCOPE_FPS_FRAMES")
            .ok()
            .and_then(|v| v.parse().ok())
            .unwrap_or(0);
        self.screenshot_exit = Some(ScreenshotExit {
            path,
            fps_frames,
            fps_still: std::env::var("ACCELSCOPE_FPS_STILL").as_deref() == Ok("1"),
            fps_done: 0,
            fps_start: None,
            outcome,
            requested: false,
            ready_frames: 0,
        });
    }

    /// True when no background job runs.
    pub fn idle(&self) -> bool {
        self.worker.idle()
    }

    /// The current results, if the batch is done.
    pub fn results(&self) -> Option<&BatchResults> {
        self.batch.results.as_ref()
    }

    /// The sweeps' points for Figures 7 and 8, once run.
    pub fn sweep(&self) -> Option<&SweepResults> {
        self.sweep.results.as_ref()
    }

    /// The prediction and effects for the current batch, once computed.
    pub fn analysis(&self) -> Option<&crate::engine::predict::Analysis> {
        self.batch.analysis.as_deref()
    }

    /// The last batch's prediction while a new batch runs (stale).
    pub fn previous_analysis(&self) -> Option<&crate::engine::predict::Analysis> {
        self.batch.previous.as_ref().and_then(|p| p.1.as_deref())
    }

    /// The last batch's results while a new batch runs (stale).
    pub fn previous_results(&self) -> Option<&BatchResults> {
        self.batch.previous.as_ref().map(|p| &p.0)
    }

    /// The cost model measured for the current structure, once it is in.
    pub fn cost(&self) -> Option<worker::CostResults> {
        self.batch.cost
    }

    /// The 3D view's camera.
    pub fn camera(&self) -> OrbitCamera {
        self.camera
    }

    /// Samples per pixel of the 3D view: 1 on a CPU adapter, none without a GPU.
    pub fn view_samples(&self) -> Option<u32> {
        self.view_samples
    }

    /// How many visible sets the view has asked for so far ([`visible`]).
    pub fn visible_requests(&self) -> u64 {
        self.visible.generation
    }

    /// The visible set the main view drew its last frame from, if any
    /// ([`visible`]).
    pub fn visible_in_use(&self) -> Option<&visible::VisibleDraw> {
        let v = &self.visible;
        v.current
            .as_ref()
            .filter(|c| v.drawn == Some(c.0))
            .map(|c| &*c.2)
    }

    /// The 3D view's size in pixels, as last laid out.
    pub fn view_size_px(&self) -> [u32; 2] {
        self.view_size_px
    }

    /// The built scene and structure.
    pub fn built(&self) -> Option<&Built> {
        self.structure.built.as_ref().map(|b| &b.1)
    }

    /// The current structure's wireframe, once asked for and computed.
    pub fn wireframe(&self) -> Option<&render::draw_data::WireDraw> {
        self.structure.wires.as_ref().map(|w| &*w.1)
    }

    /// The selected ray's record.
    pub fn record(&self) -> Option<&TraceRecord> {
        self.selected.record.as_ref()
    }

    /// Compare mode's second structure and its batch, once built and traced.
    pub fn compared(&self) -> Option<&Compared> {
        self.compare.result.as_deref()
    }

    /// The selected ray traced in compare mode's second structure.
    pub fn compare_record(&self) -> Option<&TraceRecord> {
        self.compare.record.as_ref()
    }

    /// The leaf pinned in the cell inspector.
    pub fn pinned(&self) -> Option<u32> {
        self.structure.pinned
    }

    /// The step cursor (events shown).
    pub fn cursor(&self) -> usize {
        self.selected.cursor
    }

    /// Status messages so far.
    pub fn messages(&self) -> &[Message] {
        &self.messages
    }

    /// Sets the folder exports go to.
    pub fn set_export_dir(&mut self, dir: impl Into<String>) {
        self.ui.export_dir = dir.into();
    }

    fn info(&mut self, text: String) {
        self.messages.push(Message { text, error: false });
    }

    fn error(&mut self, text: String) {
        self.messages.push(Message { text, error: true });
    }

    /// Starts a build when the scene, scheme or batch size changed since the last request.
    fn request_rebuild_if_changed(&mut self) {
        let key = (
            self.settings.scene.clone(),
            self.settings.scheme.clone(),
            self.settings.batch_rays,
        );
        if self.structure.requested.as_ref() == Some(&key) {
            return;
        }
        // A preset's name and note describe its scene; another scene kind or file is
        // no longer the preset.
        let scene = &self.settings.scene;
        if self.settings.preset.is_some()
            && (scene.kind, &scene.path) != (self.ui.applied_scene.0, &self.ui.applied_scene.1)
        {
            self.settings.preset = None;
            self.settings.note.clear();
        }
        // The sweeps belong to a scene and to an inclusion and mailbox setting: drop
        // them when those change, rather than show them as current.
        if let Some((scene, scheme, _)) = &self.structure.requested {
            let s = &self.settings.scheme;
            if *scene != key.0
                || (scheme.effective().inclusion, scheme.mailbox_on())
                    != (s.effective().inclusion, s.mailbox_on())
            {
                self.sweep.results = None;
            }
        }
        let spec = match self.settings.scene.spec() {
            Ok(s) => s,
            Err(e) => {
                self.ui.scene_error = Some(e);
                return;
            }
        };
        self.ui.scene_error = None;
        let reuse = match (&self.structure.built, &self.structure.scene_of_built) {
            (Some((_, b)), Some(s)) if *s == self.settings.scene => Some(b.scene.clone()),
            _ => None,
        };
        self.structure.generation += 1;
        if let Some(r) = self.batch.results.take() {
            self.batch.previous = Some((r, self.batch.analysis.take()));
        }
        self.batch.analysis = None;
        if let Some(c) = self.batch.cost.take() {
            self.batch.previous_cost = Some(c);
        }
        let sch = &self.settings.scheme;
        self.worker.build(
            self.structure.generation,
            spec,
            reuse,
            sch.config(),
            sch.build_options(),
            self.settings.batch_rays.max(1),
            BATCH_SEED,
            sch.mailbox_on(),
            sch.paper_regime,
        );
        self.structure.requested = Some(key);
    }

    fn handle_results(&mut self) {
        while let Ok(m) = self.msg_rx.try_recv() {
            self.messages.push(m);
        }
        for r in self.worker.poll() {
            match r {
                JobResult::Built(g, res) if g == self.structure.generation => match res {
                    Ok(b) => {
                        let new_scene = self
                            .structure
                            .built
                            .as_ref()
                            .is_none_or(|(_, old)| !Arc::ptr_eq(&old.scene, &b.scene));
                        if let Some((s, _, _)) = &self.structure.requested {
                            self.structure.scene_of_built = Some(s.clone());
                        }
                        for w in &b.scene.warnings {
                            self.messages.push(Message {
                                text: format!("warning: {w}"),
                                error: false,
                            });
                        }
                        self.structure.built = Some((g, b));
                        self.structure.pinned = None;
                        // The last structure's wireframe; this one's is asked for when shown.
                        self.structure.wires = None;
                        // And its visible set, made or being made.
                        self.worker.cancel(JobKind::Visible);
                        self.visible = VisibleState {
                            generation: self.visible.generation,
                            ..Default::default()
                        };
                        // A new scene keeps the ray only if it still meets the
                        // scene's box; a ray of the old scene is replaced by the
                        // default one.
                        let meets = |r: &RaySpec, b: &Built| {
                            crate::engine::geom::Ray::new(r.origin.into(), r.dir.into())
                                .ok()
                                .and_then(|ray| b.scene.bounds.clip(&ray))
                                .is_some()
                        };
                        if new_scene {
                            let keeps = match (&self.settings.ray, &self.structure.built) {
                                (Some(r), Some((_, b))) => meets(r, b),
                                _ => false,
                            };
                            if !keeps {
                                self.settings.ray = self.default_ray();
                            }
                        }
                        self.retrace();
                        // Frame what the scene is shown for: the selected ray, from the
                        // side, else the whole scene; a camera that came with the
                        // settings (a preset's or a session's) is kept once.
                        // The framing waits for the frame's layout, which gives the
                        // view's aspect (a build can arrive before the first frame).
                        if new_scene && !std::mem::take(&mut self.keep_camera) {
                            self.reframe = true;
                        }
                    }
                    Err(e) => {
                        // Keep the last good scene and structure, and what was measured
                        // on them.
                        self.batch.restore_previous();
                        self.error(format!("build failed: {e}"));
                    }
                },
                JobResult::Batch(g, b) if g == self.structure.generation => match b {
                    Ok(b) => {
                        self.batch.results = Some(b);
                        self.batch.previous = None;
                        self.batch.previous_cost = None;
                    }
                    // The previous batch stays, marked stale.
                    Err(e) => self.error(format!("tracing the batch failed: {e}")),
                },
                JobResult::Analysis(g, a) if g == self.structure.generation => match a {
                    Ok(a) => self.batch.analysis = Some(a),
                    Err(e) => self.error(format!("prediction failed: {e}")),
                },
                // For the structure on screen, which a failed rebuild keeps.
                JobResult::Wires(g, w)
                    if self
                        .structure
                        .built
                        .as_ref()
                        .is_some_and(|(bg, _)| *bg == g) =>
                {
                    self.structure.wires = Some((g, w));
                }
                JobResult::Visible(g, key, set) if Some(key) == self.visible.requested => {
                    self.visible.current = set.map(|s| (g, key, s));
                }
                JobResult::Cost(g, c) if g == self.structure.generation => self.batch.cost = c,
                JobResult::Heat(g, h) if g == self.heat.generation => {
                    self.heat.values = Some((g, h));
                    self.update_heat_upload();
                }
                JobResult::Compared(g, c) if g == self.compare.generation => match c {
                    Ok(c) => {
                        self.compare.result = Some(c);
                        self.retrace_compare();
                    }
                    Err(e) => self.error(format!("compare: {e}")),
                },
                JobResult::Sweep(g, s) if g == self.sweep.generation => match s {
                    Ok(s) => {
                        self.sweep.results = Some(s);
                        self.info("sweeps done: measured points added to Figures 7 and 8".into());
                    }
                    Err(e) => self.error(format!("sweep failed: {e}")),
                },
                _ => {} // stale
            }
        }
    }

    fn update_heat_upload(&mut self) {
        self.heat.upload = self.heat.values.as_ref().map(|(g, h)| {
            let m = self.settings.view.heat_metric;
            (
                *g * 4 + m as u64,
                view3d::HeatUpload {
                    values: Arc::new(h.values(m).to_vec()),
                    size_px: h.size_px,
                },
            )
        });
    }

    /// Width / height of the 3D view (of each half in compare mode), 1.6 before the
    /// first frame.
    fn view_aspect(&self) -> f32 {
        let [w, h] = self.view_size_px;
        if w <= 1 || h <= 1 {
            return 1.6;
        }
        w as f32 / h as f32
    }

    /// Frames the selected ray from the side, or the whole scene without one.
    fn frame_scene(&mut self) {
        self.fit_camera();
        let aspect = self.view_aspect();
        if let (Some(rec), Some((_, b))) = (&self.selected.record, &self.structure.built) {
            headless::frame_ray(&mut self.camera, &b.scene, rec, aspect);
        }
    }

    fn fit_camera(&mut self) {
        if let Some((_, b)) = &self.structure.built {
            self.camera = OrbitCamera::for_scene(&b.scene);
        }
    }

    /// A ray from near the scene's −x face towards +x, slightly tilted.
    fn default_ray(&self) -> Option<RaySpec> {
        let (_, b) = self.structure.built.as_ref()?;
        RaySpec::default_for(&b.scene.bounds)
    }

    /// Asks for compare mode's second structure when the scene on screen or the second
    /// scheme changed; drops it when compare mode is off.
    fn request_compare_if_changed(&mut self) {
        let Some(c) = self.settings.compare.clone() else {
            if self.compare.requested.is_some() {
                self.worker.cancel(JobKind::Compare);
                self.compare = CompareState {
                    generation: self.compare.generation,
                    draw_generation: self.compare.draw_generation,
                    ..Default::default()
                };
            }
            return;
        };
        let Some((g, b)) = &self.structure.built else {
            return;
        };
        let key = (*g, c.clone());
        if self.compare.requested.as_ref() == Some(&key) {
            return;
        }
        self.compare.generation += 1;
        self.compare.requested = Some(key);
        self.compare.result = None;
        self.compare.record = None;
        self.compare.draw = None;
        self.worker.compare(
            self.compare.generation,
            b.scene.clone(),
            c.config(),
            c.build_options(),
            self.settings.batch_rays.max(1),
            BATCH_SEED,
            c.mailbox_on(),
            c.paper_regime,
        );
    }

    /// Traces the selected ray in compare mode's second structure.
    fn retrace_compare(&mut self) {
        let (Some(c), Some(r)) = (&self.compare.result, self.settings.ray) else {
            self.compare.record = None;
            self.compare.draw = None;
            return;
        };
        let b = &c.built;
        let mailbox = self
            .settings
            .compare
            .as_ref()
            .is_some_and(|s| s.mailbox_on());
        match headless::trace_record(&b.scene, &b.accel, r.origin.into(), r.dir.into(), mailbox) {
            Ok(rec) => {
                let radius = b.scene.characteristic_radius() as f32;
                let d = RayDraw::new(
                    &rec,
                    &b.leaves,
                    b.scene.objects.len(),
                    &b.scene.bounds,
                    radius,
                );
                self.compare.draw_generation += 1;
                self.compare.draw = Some((self.compare.draw_generation, Arc::new(d)));
                self.compare.record = Some(rec);
            }
            Err(e) => {
                self.compare.record = None;
                self.compare.draw = None;
                self.error(format!("compare: {e}"));
            }
        }
    }

    /// Traces the selected ray again (after a rebuild or a new ray) and rebuilds its
    /// draw data from the record.
    fn retrace(&mut self) {
        self.retrace_compare();
        let (Some((_, b)), Some(r)) = (&self.structure.built, self.settings.ray) else {
            self.selected.record = None;
            self.selected.draw = None;
            return;
        };
        match headless::trace_record(
            &b.scene,
            &b.accel,
            Vec3::from(r.origin),
            Vec3::from(r.dir),
            self.settings.scheme.mailbox_on(),
        ) {
            Ok(rec) => {
                let radius = b.scene.characteristic_radius() as f32;
                let d = RayDraw::new(
                    &rec,
                    &b.leaves,
                    b.scene.objects.len(),
                    &b.scene.bounds,
                    radius,
                );
                self.selected.generation += 1;
                self.selected.draw = Some((self.selected.generation, Arc::new(d)));
                self.selected.cursor = rec.events.len();
                self.selected.playing = false;
                self.selected.record = Some(rec);
                self.ui.sync_ray_fields(&r);
            }
            Err(e) => {
                self.error(e.to_string());
            }
        }
    }

    fn set_ray(&mut self, r: RaySpec) {
        let d = Vec3::from(r.dir);
        if !(d.is_finite() && d.length_squared() > 0.0 && Vec3::from(r.origin).is_finite()) {
            self.error("the ray needs a finite origin and a non-zero finite direction".into());
            return;
        }
        self.settings.ray = Some(r);
        self.retrace();
    }

    fn run_command(&mut self, c: Command) {
        match c {
            Command::Apply(s) => {
                self.settings = *s;
                self.ui = panels::UiState::from_settings(&self.settings);
                self.keep_camera = self.settings.camera.is_some();
                if let Some(c) = self.settings.camera {
                    self.camera = c;
                }
                // Force a fresh scene.
                self.structure.forget();
                self.selected.clear();
                self.heat.key = None;
                self.request_rebuild_if_changed();
            }
            Command::Preset(name) => match state::preset(&name) {
                Ok(s) => {
                    self.info(format!("preset: {name}"));
                    self.run_command(Command::Apply(Box::new(s)));
                }
                Err(e) => self.error(e),
            },
            Command::ShootPixel(px) => {
                let (o, d) = self.camera.ray_through_pixel(px, self.view_size_px);
                self.set_ray(RaySpec {
                    origin: o.to_array(),
                    dir: d.to_array(),
                });
                // The ray starts at the eye: step aside to see it, its cells and its
                // capsule at once, instead of from inside the capsule.
                let aspect = self.view_aspect();
                if let (Some(rec), Some((_, b))) = (&self.selected.record, &self.structure.built) {
                    headless::frame_ray(&mut self.camera, &b.scene, rec, aspect);
                }
            }
            Command::RandomRay => {
                if let Some((_, b)) = &self.structure.built {
                    self.ui.random_seed = self.ui.random_seed.wrapping_add(1);
                    let rays =
                        crate::engine::rays::random_rays(&b.scene, 1, 1000 + self.ui.random_seed);
                    if let Some(r) = rays.first() {
                        self.set_ray(RaySpec {
                            origin: r.origin.to_array(),
                            dir: r.dir.to_array(),
                        });
                    }
                }
            }
            Command::SetRay(r) => self.set_ray(r),
            Command::Step(dir) => {
                if let Some(rec) = &self.selected.record {
                    let stops = step_stops(&rec.events);
                    self.selected.cursor = if dir > 0 {
                        stops
                            .iter()
                            .copied()
                            .find(|&s| s > self.selected.cursor)
                            .unwrap_or(rec.events.len())
                    } else {
                        stops
                            .iter()
                            .copied()
                            .rev()
                            .find(|&s| s < self.selected.cursor)
                            .unwrap_or(0)
                    };
                }
            }
            Command::Pin(leaf) => self.structure.pinned = leaf,
            Command::Browse(purpose) => {
                use file_dialog::Purpose;
                let start = match purpose {
                    Purpose::OpenScene => self.ui.path.clone(),
                    Purpose::LoadSession | Purpose::SaveSession => self.ui.session_path.clone(),
                };
                let start = if start.trim().is_empty() {
                    std::env::current_dir().unwrap_or_default()
                } else {
                    PathBuf::from(start)
                };
                self.file_dialog = Some(file_dialog::FileDialog::new(purpose, &start));
            }
            Command::SetCursor(c) => {
                self.selected.cursor = c.min(
                    self.selected
                        .record
                        .as_ref()
                        .map(|r| r.events.len())
                        .unwrap_or(0),
                );
            }
            Command::Play(p) => {
                if p {
                    if let Some(rec) = &self.selected.record {
                        if self.selected.cursor >= rec.events.len() {
                            self.selected.cursor = 0;
                        }
                    }
                }
                self.selected.playing = p;
                self.selected.play_accum = 0.0;
            }
            Command::Fit => self.fit_camera(),
            Command::ViewAlong(d) => self.camera.look_along(d),
            Command::ViewAlongRay => {
                if let Some(rec) = &self.selected.record {
                    let d = rec.dir.normalize_or(Vec3::Z);
                    self.camera.target = rec.origin + d * self.camera.distance * 0.5;
                    self.camera.look_along(d);
                }
            }
            Command::SaveScreenshot => {
                self.screenshot_count += 1;
                let path = PathBuf::from(&self.ui.export_dir).join(format!(
                    "accelscope-screenshot-{}.png",
                    self.screenshot_count
                ));
                let tx = self.msg_tx.clone();
                let ctx = self.ctx.clone();
                self.ctx.request_screenshot(move |img| {
                    let written = export::write_color_image(&path, &img);
                    let _ = tx.send(Message::written(&path, "screenshot", written));
                    ctx.request_repaint();
                });
            }
            Command::ExportView(size) => self.export_view(size),
            Command::ExportStats => self.export_stats(),
            Command::SaveSession(p) => {
                let mut s = self.settings.clone();
                s.camera = Some(self.camera);
                match state::save_session(&p, &s) {
                    Ok(()) => self.info(format!("saved session to {}", p.display())),
                    Err(e) => self.error(format!("save session: {e}")),
                }
            }
            Command::LoadSession(p) => {
                let (s, msg) = state::load_session(&p);
                match msg {
                    Some(m) => self.error(format!("load session: {m}")),
                    None => self.info(format!("loaded session {}", p.display())),
                }
                self.run_command(Command::Apply(Box::new(s)));
            }
            Command::OpenFile(p) => {
                self.settings.scene.kind = state::SceneKind::File;
                self.settings.scene.path = p.display().to_string();
                self.ui.path = self.settings.scene.path.clone();
                self.keep_camera = false;
                self.settings.ray = None;
                self.info(format!("opening {}", p.display()));
            }
            Command::RunSweep => {
                if let Some((_, b)) = &self.structure.built {
                    self.sweep.generation += 1;
                    let r = b.scene.model.map(|m| m.radius).unwrap_or(1.0);
                    let sch = &self.settings.scheme;
                    self.worker.sweep(
                        self.sweep.generation,
                        b.scene.clone(),
                        r,
                        SWEEP_RAYS,
                        BATCH_SEED,
                        sch.build_options(),
                        sch.mailbox_on(),
                    );
                }
            }
            Command::CancelBatch => self.worker.cancel(JobKind::Build),
        }
    }

    fn export_view(&mut self, size: [u32; 2]) {
        let Some((_, b)) = &self.structure.built else {
            self.error("export view: no scene yet".into());
            return;
        };
        let (scene, accel) = (b.scene.clone(), b.accel.clone());
        let req = headless::RenderRequest {
            pinned_leaf: self.structure.pinned,
            ..headless::RenderRequest::of_settings(&self.settings, Some(self.camera), size)
        };
        let path = PathBuf::from(&self.ui.export_dir)
            .join(format!("accelscope-view-{}x{}.png", size[0], size[1]));
        let tx = self.msg_tx.clone();
        let ctx = self.ctx.clone();
        self.info(format!("rendering {}×{} offscreen…", size[0], size[1]));
        std::thread::spawn(move || {
            let written = headless::render_png(&scene, &accel, &req, &path);
            let _ = tx.send(Message::written(&path, "export view", written));
            ctx.request_repaint();
        });
    }

    fn export_stats(&mut self) {
        let Some(b) = &self.batch.results else {
            self.error("export stats: the batch is not done yet".into());
            return;
        };
        let rows = self.result_rows();
        let provenance = self.provenance(b);
        match export::write_stats(
            Path::new(&self.ui.export_dir),
            "accelscope",
            &provenance,
            &rows,
            b,
        ) {
            Ok((a, r)) => self.info(format!("wrote {} and {}", a.display(), r.display())),
            Err(e) => self.error(format!("export stats: {e}")),
        }
    }

    /// What the exported numbers came from: the scene, the structure as built, the
    /// inclusion and mailbox rules, and the batch's rays.
    fn provenance(&self, b: &worker::BatchResults) -> Vec<String> {
        let s = self.settings.scheme.effective();
        let mut lines = vec![format!("accelscope {}", env!("CARGO_PKG_VERSION"))];
        if let Some(built) = self.built() {
            lines.push(format!(
                "scene: {} ({} objects)",
                built.scene.name,
                built.scene.objects.len()
            ));
            lines.push(format!(
                "scheme: {}",
                serde_json::to_string(&built.config).unwrap_or_else(|e| e.to_string())
            ));
        }
        lines.push(format!(
            "inclusion: {:?}, mailbox: {}, regime: {}",
            s.inclusion,
            if s.mailbox { "on" } else { "off" },
            if self.settings.scheme.paper_regime {
                "paper (isotropic rays for N_I, axis-parallel for N_S)"
            } else {
                "as set (random rays)"
            }
        ));
        lines.push(format!("rays: {} (seed {BATCH_SEED})", b.rays.len()));
        lines
    }

    fn result_rows(&self) -> Vec<export::ResultRow> {
        let Some(b) = &self.batch.results else {
            return Vec::new();
        };
        let th = self.theory();
        let s = &b.summary;
        let row = |quantity: &str, m: MeanCi, theory: Option<(f64, f64)>| export::ResultRow {
            quantity: quantity.into(),
            mean: m.mean,
            ci95: m.ci95,
            theory_lower: theory.map(|t| t.0),
            theory_upper: theory.map(|t| t.1),
        };
        vec![
            row("N_I", s.n_i, th.n_i),
            row("N_S", s.n_s, th.n_s),
            row("N_empty", s.n_empty, None),
            row("N_inner", s.n_inner, None),
        ]
    }

    /// The theory for the current settings: (lower, upper) of E[N_I] and E[N_S],
    /// equal bounds for a value; with the refinement level d = a/r used.
    fn theory(&self) -> theory::Theory {
        theory::Theory::of(self.structure.built.as_ref().map(|b| &b.1))
    }

    fn current_leaf(&self) -> Option<u32> {
        let rec = self.selected.record.as_ref()?;
        rec.events[..self.selected.cursor.min(rec.events.len())]
            .iter()
            .rev()
            .find_map(|e| match e {
                TraceEvent::Leaf { leaf, .. } => Some(*leaf),
                _ => None,
            })
    }

    fn advance_playback(&mut self, dt: f32) {
        if !self.selected.playing {
            return;
        }
        let Some(n) = self.selected.record.as_ref().map(|r| r.events.len()) else {
            self.selected.playing = false;
            return;
        };
        self.selected.play_accum += dt * self.settings.view.play_speed.max(0.01);
        while self.selected.play_accum >= 1.0 {
            self.selected.play_accum -= 1.0;
            self.run_command(Command::Step(1));
        }
        if self.selected.cursor >= n {
            self.selected.playing = false;
        }
        self.ctx.request_repaint();
    }

    /// Asks for the structure's wireframe when the view shows every leaf by depth and
    /// does not have it yet (once per structure).
    fn maybe_request_wires(&mut self) {
        let v = &self.settings.view;
        if !render::draws_wireframe(v.layers.cells, v.cell_colour) {
            return;
        }
        let Some((g, b)) = &self.structure.built else {
            return;
        };
        // After the batch, which the live update waits for (or once the build job is
        // over, when it has no batch).
        if self.batch.results.is_none() && self.worker.running(JobKind::Build).is_some() {
            return;
        }
        if self.structure.wires_requested != Some(*g) {
            self.structure.wires_requested = Some(*g);
            self.worker.wires(*g, b.accel.clone());
        }
    }

    fn maybe_request_heat(&mut self, dragging: bool) {
        if !self.settings.view.heatmap || dragging {
            return;
        }
        let Some((g, b)) = &self.structure.built else {
            return;
        };
        let [w, h] = self.view_size_px;
        // The heatmap is traced at up to 480 pixels across, then stretched over the view.
        let scale = (480.0 / w.max(1) as f32).min(1.0);
        let size = [
            ((w as f32 * scale) as u32).max(1),
            ((h as f32 * scale) as u32).max(1),
        ];
        let c = self.camera;
        let cam_key = [
            c.target.x.to_bits(),
            c.target.y.to_bits(),
            c.target.z.to_bits(),
            c.yaw.to_bits(),
            c.pitch.to_bits(),
            c.distance.to_bits(),
            c.fovy_deg.to_bits(),
            self.settings.scheme.mailbox_on() as u32,
        ];
        let key = (*g, size, cam_key, heatmap::HeatMetric::NI);
        if self.heat.key == Some(key) {
            return;
        }
        self.heat.key = Some(key);
        self.heat.generation += 1;
        let b = b.clone();
        self.worker.heat(
            self.heat.generation,
            &b,
            c,
            size,
            self.settings.scheme.mailbox_on(),
        );
    }

    fn handle_screenshot_exit(&mut self, ctx: &egui::Context) {
        let ready =
            self.structure.built.is_some() && self.batch.results.is_some() && self.worker.idle();
        let with_set = self.visible_in_use().is_some();
        let Some(s) = &mut self.screenshot_exit else {
            return;
        };
        if !ready {
            ctx.request_repaint();
            return;
        }
        s.ready_frames += 1;
        if s.ready_frames < 3 {
            ctx.request_repaint();
            return;
        }
        if s.fps_frames > 0 {
            if s.fps_still {
                // The camera stays: wait (up to 40 frames) for the visible set the view
                // makes for a still camera, then step the selected ray every frame, so
                // that every frame redraws the view from that set.
                let waiting = s.fps_start.is_none() && s.ready_frames < 43;
                if waiting && !with_set {
                    ctx.request_repaint_after(std::time::Duration::from_millis(100));
                    return;
                }
                let events = self.selected.draw.as_ref().map_or(0, |d| d.1.n_events);
                self.selected.cursor = (self.selected.cursor + 1) % (events as usize + 1);
            } else {
                // Orbit a little every frame so that every frame really redraws the view.
                self.camera.orbit(Vec2::new(2.0, 0.0));
            }
            let start = *s.fps_start.get_or_insert_with(std::time::Instant::now);
            if s.fps_done < s.fps_frames {
                s.fps_done += 1;
                ctx.request_repaint();
                return;
            }
            let secs = start.elapsed().as_secs_f64();
            let n = s.fps_done;
            let how = match (s.fps_still, with_set) {
                (false, _) => "the camera turning",
                (true, true) => "a still camera, from the visible set",
                (true, false) => "a still camera, drawing everything",
            };
            eprintln!(
                "{n} frames at {}×{} px in {secs:.2} s: {:.1} fps ({how})",
                self.view_size_px[0],
                self.view_size_px[1],
                n as f64 / secs.max(1e-9)
            );
            s.fps_frames = 0;
        }
        if !s.requested {
            s.requested = true;
            let path = s.path.clone();
            let outcome = s.outcome.clone();
            let ctx2 = ctx.clone();
            ctx.request_screenshot(move |img| {
                let res = export::write_color_image(&path, &img)
                    .map(|()| path.clone())
                    .map_err(|e| e.to_string());
                if let Ok(mut g) = outcome.lock() {
                    *g = Some(res);
                }
                ctx2.send_viewport_cmd(egui::ViewportCommand::Close);
                ctx2.request_repaint();
            });
        }
        ctx.request_repaint();
    }
}

impl eframe::App for AccelApp {
    fn ui(&mut self, ui: &mut egui::Ui, _frame: &mut eframe::Frame) {
        let ctx = ui.ctx().clone();
        let dt = ctx.input(|i| i.unstable_dt);
        self.frame_secs = 0.9 * self.frame_secs + 0.1 * dt;
        self.handle_results();
        // Files dropped on the window open as scenes.
        let dropped: Vec<PathBuf> = ctx.input(|i| {
            i.raw
                .dropped_files
                .iter()
                .map(|f| f.path().to_path_buf())
                .filter(|p| !p.as_os_str().is_empty())
                .collect()
        });
        let mut commands: Vec<Command> = dropped.into_iter().map(Command::OpenFile).collect();
        let dragging = panels::app_ui(self, ui, &mut commands);
        for c in commands {
            self.run_command(c);
        }
        self.request_rebuild_if_changed();
        self.request_compare_if_changed();
        if std::mem::take(&mut self.reframe) {
            self.frame_scene();
            ui.ctx().request_repaint();
        }
        self.advance_playback(dt);
        self.maybe_request_heat(dragging);
        self.maybe_request_wires();
        if !self.worker.idle() {
            ctx.request_repaint_after(std::time::Duration::from_millis(50));
        }
        self.handle_screenshot_exit(&ctx);
    }

    fn save(&mut self, storage: &mut dyn eframe::Storage) {
        if self.persist {
            let mut s = self.settings.clone();
            s.camera = Some(self.camera);
            eframe::set_value(storage, SETTINGS_KEY, &s);
        }
    }
}
