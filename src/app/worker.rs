//! Background jobs: loading a scene, building the structure, tracing the batch of
//! random rays, the heatmap and the sweeps. Each job runs on its own thread, reports
//! progress through an [`Progress`], and a newer job of the same kind cancels the
//! older one. Results come back as plain data over a channel, tagged with the
//! generation they were asked for, so stale ones are dropped.

use super::camera::OrbitCamera;
use super::heatmap::{self, HeatValues};
use super::render::draw_data::{SceneDraw, WireDraw};
use super::visible::{EyeView, VisibleDraw, VisibleKey};
use crate::engine::batch::{trace_all, trace_all_leaf_counts, LeafCounts, Progress, RaySummary};
use crate::engine::figures;
use crate::engine::geom::Ray;
use crate::engine::perf::{measure_cost, optimal_grid_d, CostFit};
use crate::engine::predict::{self, Analysis, PredictError, RayContext};
use crate::engine::rays::random_rays;
use crate::engine::regime;
#[cfg(test)]
use crate::engine::scene::poisson::{generate, PoissonParams};
use crate::engine::scene::{load_scene, Scene, SceneError, SceneSpec};
use crate::engine::schemes::{
    Accel, BuildError, BuildOptions, GridConfig, GridResolution, LeafCell, SchemeConfig,
};
use crate::engine::trace::{TraceError, TraceOutcome};
use std::sync::atomic::Ordering;
use std::sync::mpsc::{channel, Receiver, Sender};
use std::sync::Arc;

/// A scene with its structure, ready to draw and trace.
#[derive(Clone)]
pub struct Built {
    /// The scene.
    pub scene: Arc<Scene>,
    /// The structure.
    pub accel: Arc<Accel>,
    /// Its leaves.
    pub leaves: Arc<Vec<LeafCell>>,
    /// Static draw data.
    pub draw: Arc<SceneDraw>,
    /// The configuration the structure was built from (the paper's regime applied).
    pub config: SchemeConfig,
}

/// The batch of random rays and what they did.
#[derive(Clone, Debug, Default)]
pub struct BatchResults {
    /// The rays.
    pub rays: Arc<Vec<Ray>>,
    /// One outcome per ray.
    pub outcomes: Arc<Vec<TraceOutcome>>,
    /// Means with 95% intervals.
    pub summary: RaySummary,
    /// Per leaf: how many batch rays visit it.
    pub leaf_rays: Arc<Vec<u32>>,
    /// In the paper's regime: the axis-parallel rays traced for N_S, with their means.
    pub n_s_set: Option<(Arc<Vec<Ray>>, RaySummary)>,
}

/// Measured points for Figures 7 and 8 ([`figures`]): the grid (Figure 7), the grid
/// and the kd-tree (Figure 8), at the current settings and, for Poisson scenes, in the
/// paper's regime.
#[derive(Clone, Debug, Default)]
pub struct SweepResults {
    /// Figure 7: E\[N_I\] against a/r.
    pub figure7: figures::Figure7,
    /// Figure 8: E\[N_S\] against ρa³ at a/r = 2.
    pub figure8: figures::Figure8,
}

/// The paper's cost model T = T_o + N_I·T_I + N_S·T_S measured on this machine for
/// the current structure, and the grid refinement it recommends.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CostResults {
    /// The fit for the current structure, over the batch's rays on one thread.
    pub fit: CostFit,
    /// The fit for a grid over the same scene (the current structure when it is
    /// one, else a grid at a/r = 2), for Poisson scenes.
    pub grid: Option<CostFit>,
    /// The a/r that minimises the grid's predicted time per ray at the scene's ρ and r.
    pub optimal_d: Option<f64>,
}

/// What a job sends back.
pub enum JobResult {
    /// Scene loaded (or reused) and structure built.
    Built(u64, Result<Built, JobError>),
    /// The batch is done, or a ray of it could not be traced (which ends the job).
    Batch(u64, Result<BatchResults, TraceError>),
    /// The structure's wireframe (empty for a BVH), for the generation of the
    /// structure it was asked for.
    Wires(u64, Arc<WireDraw>),
    /// The cost model, measured after the batch (`None` when it could not be fitted).
    Cost(u64, Option<CostResults>),
    /// The prediction for the settings in use and its effects, after the batch.
    Analysis(u64, Result<Arc<Analysis>, PredictError>),
    /// The heatmap is done.
    Heat(u64, HeatValues),
    /// The sweeps are done.
    Sweep(u64, Result<SweepResults, JobError>),
    /// Compare mode's second structure and its batch, for the generation of the
    /// request (`None` when cancelled).
    Compared(u64, Result<Box<Compared>, JobError>),
    /// The view's visible set for the frames of its key: `None` when there is none for
    /// them (a sphere at the near plane, or a ray that could not be traced).
    Visible(u64, VisibleKey, Option<Arc<VisibleDraw>>),
}

/// Compare mode's second structure over the scene on screen, with the batch of the
/// same rays as the main one.
pub struct Compared {
    /// The structure and its draw data.
    pub built: Built,
    /// What the batch's rays did in it.
    pub batch: BatchResults,
}

/// Why a job gave no result, for the message line.
#[derive(Debug, thiserror::Error)]
pub enum JobError {
    /// The scene could not be loaded or generated.
    #[error(transparent)]
    Scene(#[from] SceneError),
    /// The structure could not be built.
    #[error(transparent)]
    Build(#[from] BuildError),
    /// A ray could not be traced.
    #[error(transparent)]
    Trace(#[from] TraceError),
    /// A figure's sweep failed.
    #[error(transparent)]
    Figure(#[from] figures::FigureError),
}

/// Kinds of job; one of each runs at a time.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum JobKind {
    /// Scene, structure and batch.
    Build,
    /// Heatmap.
    Heat,
    /// Sweeps.
    Sweep,
    /// The structure's wireframe.
    Wires,
    /// Compare mode's second structure.
    Compare,
    /// The view's visible set.
    Visible,
}

/// A running job's progress.
pub struct Running {
    /// The generation it computes.
    pub generation: u64,
    /// Progress and cancellation.
    pub progress: Arc<Progress>,
    /// Total units of work (rays), for the progress bar.
    pub total: usize,
    /// What it is doing, for the status line.
    pub what: String,
}

/// Spawns jobs and collects their results.
pub struct Worker {
    tx: Sender<JobResult>,
    rx: Receiver<JobResult>,
    running: Vec<(JobKind, Running)>,
    /// Called when a result is sent (egui's repaint request).
    wake: Arc<dyn Fn() + Send + Sync>,
}

impl Worker {
    /// A worker; `wake` is called from the job thread when a result is ready.
    pub fn new(wake: Arc<dyn Fn() + Send + Sync>) -> Self {
        let (tx, rx) = channel();
        Self {
            tx,
            rx,
            running: Vec::new(),
            wake,
        }
    }

    /// Cancels the running job of `kind`, if any.
    pub fn cancel(&mut self, kind: JobKind) {
        self.running.retain(|(k, r)| {
            if *k == kind {
                r.progress.cancel.store(true, Ordering::Relaxed);
                false
            } else {
                true
            }
        });
    }

    /// The running job of `kind`.
    pub fn running(&self, kind: JobKind) -> Option<&Running> {
        self.running
            .iter()
            .find(|(k, _)| *k == kind)
            .map(|(_, r)| r)
    }

    /// True when no job runs.
    pub fn idle(&self) -> bool {
        self.running.is_empty()
    }

    fn spawn(
        &mut self,
        kind: JobKind,
        generation: u64,
        total: usize,
        what: String,
        job: impl FnOnce(&Progress, &dyn Fn(JobResult)) + Send + 'static,
    ) {
        self.cancel(kind);
        let progress = Arc::new(Progress::default());
        self.running.push((
            kind,
            Running {
                generation,
                progress: progress.clone(),
                total,
                what,
            },
        ));
        let tx = self.tx.clone();
        let wake = self.wake.clone();
        std::thread::spawn(move || {
            let send = |r: JobResult| {
                let _ = tx.send(r);
                wake();
            };
            job(&progress, &send);
        });
    }

    /// Results that arrived since the last call. A job is done when its final result
    /// (`Cost`, `Heat`, `Sweep`, `Wires`, `Compared`, `Visible`, or a failed `Built`
    /// or `Batch`) arrives.
    pub fn poll(&mut self) -> Vec<JobResult> {
        let out: Vec<JobResult> = self.rx.try_iter().collect();
        for r in &out {
            let (kind, generation) = match r {
                JobResult::Built(g, Err(_)) | JobResult::Batch(g, Err(_)) => (JobKind::Build, *g),
                JobResult::Built(_, Ok(_)) | JobResult::Batch(_, Ok(_)) => continue,
                JobResult::Analysis(..) => continue,
                JobResult::Wires(g, _) => (JobKind::Wires, *g),
                JobResult::Cost(g, _) => (JobKind::Build, *g),
                JobResult::Heat(g, _) => (JobKind::Heat, *g),
                JobResult::Sweep(g, _) => (JobKind::Sweep, *g),
                JobResult::Compared(g, _) => (JobKind::Compare, *g),
                JobResult::Visible(g, ..) => (JobKind::Visible, *g),
            };
            self.running
                .retain(|(k, run)| !(*k == kind && run.generation == generation));
        }
        out
    }

    /// Loads the scene (unless `reuse` is given), builds the structure, then traces
    /// `n_rays` random rays.
    #[allow(clippy::too_many_arguments)]
    pub fn build(
        &mut self,
        generation: u64,
        spec: SceneSpec,
        reuse: Option<Arc<Scene>>,
        config: SchemeConfig,
        opts: BuildOptions,
        n_rays: usize,
        seed: u64,
        mailbox: bool,
        regime: bool,
    ) {
        let what = format!("building the {} and tracing {n_rays} rays", config.name());
        // The regime traces a second, axis-parallel set for N_S.
        let total = if regime { 2 * n_rays } else { n_rays };
        self.spawn(
            JobKind::Build,
            generation,
            total,
            what,
            move |progress, send| {
                let scene = match reuse {
                    Some(s) => s,
                    None => match load_scene(&spec) {
                        Ok(s) => Arc::new(s),
                        Err(e) => return send(JobResult::Built(generation, Err(e.into()))),
                    },
                };
                if progress.cancel.load(Ordering::Relaxed) {
                    return;
                }
                let (accel, batch) = match build_and_trace(
                    scene.clone(),
                    &config,
                    &opts,
                    BatchRays {
                        n: n_rays,
                        seed,
                        regime,
                    },
                    mailbox,
                    Some(progress),
                    |built| send(JobResult::Built(generation, Ok(built))),
                ) {
                    Ok(b) => b,
                    Err(e) => return send(JobResult::Built(generation, Err(e.into()))),
                };
                let b = match batch {
                    Ok(Some(b)) => b,
                    // Cancelled: end the job unless a newer one has replaced it.
                    Ok(None) => return send(JobResult::Cost(generation, None)),
                    Err(e) => return send(JobResult::Batch(generation, Err(e))),
                };
                let rays = b.rays.clone();
                let axis = b.n_s_set.as_ref().map(|(r, _)| r.clone());
                send(JobResult::Batch(generation, Ok(b)));
                let setup = predict::Setup {
                    scene: &scene,
                    config: &config,
                    options: &opts,
                    accel: &accel,
                    mailbox,
                    rays: &rays,
                    rays_n_s: axis.as_deref().map(|v| v.as_slice()),
                    // The batch fell back to random rays where the regime's could not
                    // be drawn.
                    ctx: if axis.is_some() {
                        RayContext::REGIME
                    } else {
                        RayContext::SHOOTING
                    },
                };
                let analysis = predict::analyse(&setup, rays.len(), seed).map(Arc::new);
                if progress.cancel.load(Ordering::Relaxed) {
                    return;
                }
                send(JobResult::Analysis(generation, analysis));
                // The cost model comes after the results are on screen: it times (at
                // most 20k of) the batch's rays again on one thread, which the live
                // update need not wait for.
                let rays = &rays[..rays.len().min(20_000)];
                let c = measure_costs(&scene, &accel, &config, &opts, rays, &progress.cancel);
                send(JobResult::Cost(generation, c));
            },
        );
    }

    /// Builds compare mode's second structure over `scene` and traces the batch the
    /// main build traces (the same `n_rays`, `seed` and regime, so the same rays).
    #[allow(clippy::too_many_arguments)]
    pub fn compare(
        &mut self,
        generation: u64,
        scene: Arc<Scene>,
        config: SchemeConfig,
        opts: BuildOptions,
        n_rays: usize,
        seed: u64,
        mailbox: bool,
        regime: bool,
    ) {
        let what = format!(
            "comparing: building the {} and tracing {n_rays} rays",
            config.name()
        );
        let total = if regime { 2 * n_rays } else { n_rays };
        self.spawn(
            JobKind::Compare,
            generation,
            total,
            what,
            move |progress, send| {
                let mut built = None;
                let rays = BatchRays {
                    n: n_rays,
                    seed,
                    regime,
                };
                let out =
                    build_and_trace(scene, &config, &opts, rays, mailbox, Some(progress), |b| {
                        built = Some(b)
                    });
                let result = match out {
                    Err(e) => Err(e.into()),
                    Ok((_, Err(e))) => Err(e.into()),
                    // Cancelled.
                    Ok((_, Ok(None))) => return,
                    Ok((_, Ok(Some(batch)))) => match built {
                        Some(built) => Ok(Box::new(Compared { built, batch })),
                        None => return,
                    },
                };
                send(JobResult::Compared(generation, result));
            },
        );
    }

    /// Computes the wireframe of `accel`, the structure of `generation`: asked for only
    /// when the view shows every leaf by depth, since it takes 15–45 ms and as much
    /// memory as the leaf boxes at 10⁵ objects.
    pub fn wires(&mut self, generation: u64, accel: Arc<Accel>) {
        self.spawn(
            JobKind::Wires,
            generation,
            0,
            "drawing the subdivision".into(),
            move |progress, send| {
                let w = accel.wireframe().map(|w| WireDraw::new(&w));
                if !progress.cancel.load(Ordering::Relaxed) {
                    send(JobResult::Wires(
                        generation,
                        Arc::new(w.unwrap_or_default()),
                    ));
                }
            },
        );
    }

    /// Finds what the eye sees of `built` in the frames of `key`
    /// ([`crate::app::visible`]): one ray per pixel, then the objects and cells not
    /// hidden. Ends with [`JobResult::Visible`], without a set when there is none for
    /// those frames (the view then draws everything, as it does until a set arrives).
    pub fn visible(
        &mut self,
        generation: u64,
        key: VisibleKey,
        built: &Built,
        wires: Option<Arc<WireDraw>>,
    ) {
        let (scene, accel, draw) = (built.scene.clone(), built.accel.clone(), built.draw.clone());
        self.spawn(
            JobKind::Visible,
            generation,
            0,
            "finding what the eye sees".into(),
            move |progress, send| {
                let cancel = &progress.cancel;
                let eye = EyeView::trace(&scene, &accel, key.clip_from_world, key.size_px, cancel);
                let set = match eye {
                    Ok(Some(eye)) => Some(Arc::new(VisibleDraw::new(
                        &eye,
                        &draw,
                        wires.as_deref(),
                        key.cells,
                    ))),
                    Ok(None) | Err(_) => None,
                };
                // A cancelled job is off the running list already and sends nothing.
                if !cancel.load(Ordering::Relaxed) {
                    send(JobResult::Visible(generation, key, set));
                }
            },
        );
    }

    /// Computes the heatmap for `camera` at `size_px`.
    pub fn heat(
        &mut self,
        generation: u64,
        built: &Built,
        camera: OrbitCamera,
        size_px: [u32; 2],
        mailbox: bool,
    ) {
        let (scene, accel) = (built.scene.clone(), built.accel.clone());
        let total = (size_px[0] * size_px[1]) as usize;
        self.spawn(
            JobKind::Heat,
            generation,
            total,
            "computing the heatmap".into(),
            move |progress, send| {
                if let Some(h) =
                    heatmap::compute(&scene, &accel, &camera, size_px, mailbox, Some(progress))
                {
                    send(JobResult::Heat(generation, h));
                }
            },
        );
    }

    /// Runs the Figure 7 sweep over `scene` (spheres of radius `radius`) and the
    /// Figure 8 sweep over Poisson scenes of that radius ([`figures`]), with `n_rays`
    /// rays per point and `seed` for the scenes and rays; both in the paper's regime
    /// too when `scene` is a Poisson scene.
    #[allow(clippy::too_many_arguments)]
    pub fn sweep(
        &mut self,
        generation: u64,
        scene: Arc<Scene>,
        radius: f64,
        n_rays: usize,
        seed: u64,
        options: BuildOptions,
        mailbox: bool,
    ) {
        let plan = figures::Plan {
            setup: figures::Setup { options, mailbox },
            rays: n_rays,
            seed,
            regime: scene.model.is_some(),
            octree: false,
        };
        let total = figures::figure7_rays(&plan, false) + figures::figure8_rays(&plan);
        self.spawn(
            JobKind::Sweep,
            generation,
            total,
            "running the sweeps".into(),
            move |progress, send| {
                let run = || -> Result<Option<SweepResults>, figures::FigureError> {
                    let Some(figure7) =
                        figures::figure7(&scene, radius, &plan, false, Some(progress), |_| {})?
                    else {
                        return Ok(None);
                    };
                    let figure8 = figures::figure8(
                        figures::QUICK_SPHERES,
                        radius,
                        &plan,
                        Some(progress),
                        |_| {},
                    )?;
                    Ok(figure8.map(|figure8| SweepResults { figure7, figure8 }))
                };
                match run() {
                    Ok(Some(s)) => send(JobResult::Sweep(generation, Ok(s))),
                    Ok(None) => {} // cancelled
                    Err(e) => send(JobResult::Sweep(generation, Err(e.into()))),
                }
            },
        );
    }
}

/// A batch's results, `None` when cancelled, or the error of a ray that could not be
/// traced.
pub type BatchOutcome = Result<Option<BatchResults>, TraceError>;

/// The app's live update after a parameter change: builds the structure, then makes
/// what the view draws of it while a batch of `n_rays` rays is traced (the two at
/// once, on rayon's threads; the batch keeps outcomes and leaf counts). `on_built` gets the structure as soon as the view can draw it,
/// before the batch ends. Returns the structure and the batch, which is `None` when
/// cancelled.
#[allow(clippy::too_many_arguments)]
pub fn build_and_trace(
    scene: Arc<Scene>,
    config: &SchemeConfig,
    opts: &BuildOptions,
    rays: BatchRays,
    mailbox: bool,
    progress: Option<&Progress>,
    on_built: impl FnOnce(Built),
) -> Result<(Arc<Accel>, BatchOutcome), BuildError> {
    let accel = Arc::new(Accel::build(&scene, config, opts)?);
    let n_leaves = accel.stats().leaves as usize;
    let mut batch = Ok(None);
    // In place: `on_built` runs on this thread, while the batch runs on the pool.
    rayon::in_place_scope(|s| {
        let (scene, accel, batch) = (&scene, &accel, &mut batch);
        s.spawn(move |_| {
            *batch = trace_batch(scene, accel, n_leaves, rays, mailbox, progress);
        });
        let leaves = Arc::new(accel.leaves());
        let draw = Arc::new(SceneDraw::new(scene, &leaves));
        on_built(Built {
            scene: scene.clone(),
            accel: accel.clone(),
            leaves,
            draw,
            config: config.clone(),
        });
    });
    Ok((accel, batch))
}

/// The app's live update, timed: [`build_and_trace`] with a batch of `n_rays` rays,
/// exactly as a parameter change runs it. Seconds.
pub fn live_update_secs(
    scene: Arc<Scene>,
    config: &SchemeConfig,
    n_rays: usize,
    seed: u64,
) -> Result<f64, JobError> {
    let t = std::time::Instant::now();
    let mut leaves = 0;
    let (_, batch) = build_and_trace(
        scene,
        config,
        &BuildOptions::default(),
        BatchRays {
            n: n_rays,
            seed,
            regime: false,
        },
        false,
        None,
        |b| leaves = b.leaves.len(),
    )?;
    // Nothing cancels it, so the batch is there.
    std::hint::black_box((leaves, batch?.map(|b| b.summary)));
    Ok(t.elapsed().as_secs_f64())
}

/// The cost model for `accel` over `rays` and, for Poisson scenes, the grid's model
/// and its optimal a/r. `None` when there are too few rays to fit, a trace fails, or
/// `cancel` is set (checked between the fits).
pub fn measure_costs(
    scene: &Scene,
    accel: &Accel,
    config: &SchemeConfig,
    opts: &BuildOptions,
    rays: &[Ray],
    cancel: &std::sync::atomic::AtomicBool,
) -> Option<CostResults> {
    let cancelled = || cancel.load(Ordering::Relaxed);
    if cancelled() {
        return None;
    }
    let fit = measure_cost(scene, accel, rays).ok()??;
    if cancelled() {
        return None;
    }
    let (grid, optimal_d) = match scene.model {
        Some(m) => {
            let grid = if matches!(config, SchemeConfig::Grid(_)) {
                Some(fit)
            } else {
                let cfg = SchemeConfig::Grid(GridConfig {
                    resolution: GridResolution::Refinement(2.0),
                });
                Accel::build(scene, &cfg, opts)
                    .ok()
                    .and_then(|g| measure_cost(scene, &g, rays).ok().flatten())
            };
            (grid, grid.and_then(|g| optimal_grid_d(&g, m.rho, m.radius)))
        }
        None => (None, None),
    };
    Some(CostResults {
        fit,
        grid,
        optimal_d,
    })
}

/// Which rays a batch traces.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct BatchRays {
    /// How many.
    pub n: usize,
    /// Their seed.
    pub seed: u64,
    /// The paper regime's rays (isotropic for the batch, axis-parallel for N_S) on a
    /// Poisson scene; random rays otherwise.
    pub regime: bool,
}

/// Traces the batch's rays, keeping their outcomes and counting per leaf how many
/// rays visit it; in the regime, traces its axis-parallel set for N_S too. `None`
/// when cancelled.
pub fn trace_batch(
    scene: &Scene,
    accel: &Accel,
    n_leaves: usize,
    which: BatchRays,
    mailbox: bool,
    progress: Option<&Progress>,
) -> Result<Option<BatchResults>, TraceError> {
    let (n_rays, seed) = (which.n, which.seed);
    // A scene without the model, or a field too dense to place the regime's origins
    // outside the spheres, is traced with random rays.
    let (iso, axis) = match which
        .regime
        .then(|| regime::regime_sets(scene, n_rays, seed))
        .flatten()
    {
        Some((i, a)) => (Some(i), Some(a)),
        None => (None, None),
    };
    let rays = iso.unwrap_or_else(|| random_rays(scene, n_rays, seed));
    let n_s_set = match axis {
        Some(axis) => match trace_all(scene, accel, &axis, mailbox, progress)? {
            Some(out) => Some((Arc::new(axis), RaySummary::of(&out))),
            None => return Ok(None),
        },
        None => None,
    };
    let Some(LeafCounts {
        outcomes,
        leaf_rays,
    }) = trace_all_leaf_counts(scene, accel, &rays, mailbox, n_leaves, progress)?
    else {
        return Ok(None);
    };
    let summary = RaySummary::of(&outcomes);
    Ok(Some(BatchResults {
        rays: Arc::new(rays),
        outcomes: Arc::new(outcomes),
        summary,
        leaf_rays: Arc::new(leaf_rays),
        n_s_set,
    }))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::engine::schemes::KdConfig;
    use crate::engine::trace::TraceEvent;

    /// The batch's per-leaf ray counts are those of the recorded traces of the same
    /// rays, and its outcomes are theirs too.
    #[test]
    fn batch_leaf_counts_match_the_recorded_traces() {
        let scene = generate(&PoissonParams {
            n: 400,
            rho: 0.05,
            radius: 1.0,
            seed: 3,
        })
        .expect("scene");
        for cfg in [
            SchemeConfig::Grid(GridConfig::default()),
            SchemeConfig::KdTree(KdConfig::default()),
        ] {
            let accel = Accel::build(&scene, &cfg, &BuildOptions::default()).expect("build");
            let n_leaves = accel.stats().leaves as usize;
            let b = trace_batch(
                &scene,
                &accel,
                n_leaves,
                BatchRays {
                    n: 3000,
                    seed: 5,
                    regime: false,
                },
                false,
                None,
            )
            .expect("trace")
            .expect("batch");
            let mut want = vec![0u32; n_leaves];
            for (r, out) in b.rays.iter().zip(b.outcomes.iter()) {
                let rec = accel
                    .trace_recorded(&scene.objects, r, None)
                    .expect("trace");
                assert_eq!(rec.outcome, *out);
                for e in &rec.events {
                    if let TraceEvent::Leaf { leaf, .. } = e {
                        want[*leaf as usize] += 1;
                    }
                }
            }
            assert_eq!(*b.leaf_rays, want, "{}", cfg.name());
            assert!(want.iter().sum::<u32>() > 3000, "{}", cfg.name());
        }
    }

    /// A build job sends its structure, its batch and its cost model; a wireframe job
    /// then sends the structure's own wireframe, empty for a BVH.
    #[test]
    fn the_wireframe_job_sends_the_structures_wireframe() {
        let spec: SceneSpec = "poisson:n=300,rho=0.05,r=1,seed=3".parse().expect("spec");
        for (generation, cfg) in [
            (1, SchemeConfig::KdTree(KdConfig::default())),
            (
                2,
                SchemeConfig::Bvh(crate::engine::schemes::BvhConfig::default()),
            ),
        ] {
            let mut w = Worker::new(Arc::new(|| {}));
            let opts = BuildOptions::default();
            w.build(
                generation,
                spec.clone(),
                None,
                cfg.clone(),
                opts,
                500,
                1,
                false,
                false,
            );
            let mut seen = Vec::new();
            let (mut built, mut wires) = (None, None);
            let start = std::time::Instant::now();
            // The wireframe job runs beside the batch and the cost model: any order.
            while !(w.idle() && seen.contains(&"wires")) {
                assert!(start.elapsed().as_secs() < 60, "{}: {seen:?}", cfg.name());
                for r in w.poll() {
                    seen.push(match r {
                        JobResult::Built(g, b) => {
                            assert_eq!(g, generation);
                            let b = b.expect("built");
                            w.wires(g, b.accel.clone());
                            built = Some(b);
                            "built"
                        }
                        JobResult::Batch(..) => "batch",
                        JobResult::Wires(g, d) => {
                            assert_eq!(g, generation);
                            wires = Some(d);
                            "wires"
                        }
                        JobResult::Cost(..) => "cost",
                        JobResult::Analysis(_, a) => {
                            assert!(a.is_ok(), "{a:?}");
                            "analysis"
                        }
                        _ => "other",
                    });
                }
                std::thread::sleep(std::time::Duration::from_millis(5));
            }
            let mut order = seen.clone();
            order.retain(|s| *s != "wires");
            assert_eq!(
                order,
                ["built", "batch", "analysis", "cost"],
                "{}",
                cfg.name()
            );
            assert_eq!(seen.iter().filter(|s| **s == "wires").count(), 1);
            let (accel, d) = (built.expect("a structure").accel, wires.expect("wires"));
            match accel.wireframe() {
                Some(pieces) => {
                    assert_eq!(d.rects.len() + d.lines.len(), pieces.len());
                    assert_eq!(d.rects.len() as u64, accel.stats().interior);
                }
                None => assert!(d.rects.is_empty() && d.lines.is_empty()),
            }
        }
    }
}
