//! The headless commands: `theory`, `trace`, `stats`.

pub mod args;
pub mod bench;
pub mod figure;
pub mod repro;

use accelscope::engine::batch::{trace_all_mode, RaySummary};
use accelscope::engine::export::{write_cells_csv, write_objects_csv, write_rays_csv};
use accelscope::engine::geom::Ray;
use accelscope::engine::output::Outputs;
use accelscope::engine::predict::{self, PaperValues, RayContext};
use accelscope::engine::rays::{random_rays, read_rays_csv, scene_camera_rays};
use accelscope::engine::regime::{self, line_rays};
use accelscope::engine::scene::{load_scene, Scene, SceneSpec};
use accelscope::engine::schemes::{Accel, BuildOptions, Inclusion, SchemeConfig, StructureStats};
use accelscope::engine::spd::{path_rays, spd_rays, Invariants};
use accelscope::engine::trace::{TraceMode, TraceOutcome};
use anyhow::{bail, Context, Result};
use args::{RayArgs, RayKindArg, RegimeArg, SchemeArgs, DEFAULT_RAYS};
use clap::ValueEnum;
use serde::Serialize;
use std::path::PathBuf;

/// Output formats.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum Format {
    /// A human-readable table.
    Table,
    /// JSON.
    Json,
}

/// Loads the scene named by a spec string.
pub fn scene_from(spec: &str) -> Result<Scene> {
    let spec: SceneSpec = spec.parse()?;
    let scene = load_scene(&spec)?;
    for w in &scene.warnings {
        eprintln!("warning: {w}");
    }
    Ok(scene)
}

/// Builds the scheme the arguments describe (for `render`).
#[cfg(feature = "app")]
pub fn build(scene: &Scene, sa: &SchemeArgs) -> Result<Accel> {
    let cfg = sa.config()?;
    Ok(Accel::build(scene, &cfg, &sa.build_options())?)
}

/// Rays with their outcomes, and the SPD invariants when the SPD procedure made them.
pub struct Shot {
    /// The rays, in a fixed order.
    pub rays: Vec<Ray>,
    /// One outcome per ray.
    pub outcomes: Vec<TraceOutcome>,
    /// The SPD invariants, for `--ray-kind spd`.
    pub invariants: Option<Invariants>,
}

/// Makes the rays the arguments describe and traces them with `accel`.
pub fn shoot(scene: &Scene, accel: &Accel, ra: &RayArgs, mailbox: bool) -> Result<Shot> {
    let rays = if let Some(f) = &ra.rays_file {
        read_rays_csv(f)?
    } else {
        match ra.ray_kind {
            RayKindArg::Random => random_rays(scene, ra.rays, ra.seed),
            RayKindArg::Camera => {
                if scene.view.is_some() && ra.rays != DEFAULT_RAYS {
                    bail!(
                        "--rays does not apply to --ray-kind camera on {}: its NFF view sets the resolution",
                        scene.name
                    );
                }
                scene_camera_rays(scene, ra.rays)?
            }
            RayKindArg::Lines => line_rays(scene.bounds, ra.rays, ra.seed),
            RayKindArg::Spd => {
                let r = spd_rays(scene, accel, mailbox)?;
                let (rays, outcomes) = r.rays.into_iter().map(|(ray, _, o)| (ray, o)).unzip();
                return Ok(Shot {
                    rays,
                    outcomes,
                    invariants: Some(r.invariants),
                });
            }
            RayKindArg::Path => path_rays(scene, accel, ra.rays, 8, ra.seed)?,
        }
    };
    trace_set(scene, accel, rays, mailbox, ray_mode(ra))
}

/// How rays of these arguments are traced: lines pass through, others stop at a hit.
fn ray_mode(ra: &RayArgs) -> TraceMode {
    if ra.rays_file.is_none() && ra.ray_kind == RayKindArg::Lines {
        TraceMode::Through
    } else {
        TraceMode::FirstHit
    }
}

/// Traces `rays` and keeps them with their outcomes.
fn trace_set(
    scene: &Scene,
    accel: &Accel,
    rays: Vec<Ray>,
    mailbox: bool,
    mode: TraceMode,
) -> Result<Shot> {
    let outcomes = trace_all_mode(scene, accel, &rays, mailbox, mode, None)?
        .context("the batch was cancelled")?;
    Ok(Shot {
        rays,
        outcomes,
        invariants: None,
    })
}

/// The `regime` object of `stats --format json`.
#[derive(Clone, Debug, Serialize)]
pub struct RegimeJson {
    /// `paper` or `as set`.
    pub name: &'static str,
    /// Directions of the N_I ray set (paper regime only).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub n_i_directions: Option<&'static str>,
    /// Directions of the N_S ray set (paper regime only).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub n_s_directions: Option<&'static str>,
    /// Fraction of the N_I set's rays that left the field before a hit.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub left_box: Option<f64>,
    /// The same for the N_S set.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub left_box_n_s: Option<f64>,
}

/// A scene, its structure and the traced rays, in the regime the arguments ask for.
pub struct Measured {
    /// The scene.
    pub scene: Scene,
    /// The scheme as built (the regime may have changed it).
    pub config: SchemeConfig,
    /// The build options as used.
    pub options: BuildOptions,
    /// Whether the mailbox was on.
    pub mailbox: bool,
    /// The structure.
    pub accel: Accel,
    /// The rays for N_I (all the rays outside the paper's regime).
    pub shot: Shot,
    /// The paper regime's axis-parallel rays for N_S.
    pub shot_n_s: Option<Shot>,
    /// How the rays relate to the model.
    pub ctx: RayContext,
    /// The regime, for the JSON.
    pub regime: RegimeJson,
}

/// Loads the scene, applies the regime, builds and traces. Notes on overridden
/// options go to stderr.
pub fn measure(sa: &SchemeArgs, ra: &RayArgs) -> Result<Measured> {
    ra.check()?;
    let mut config = sa.config()?;
    let scene = scene_from(&sa.scene)?;
    let mut options = sa.build_options();
    let mut mailbox = sa.mailbox();
    let lines = ray_mode(ra) == TraceMode::Through;
    if lines && mailbox && ra.regime == RegimeArg::AsSet {
        eprintln!("note: lines are traced without a mailbox (Crofton's sums count every test); --mailbox on is ignored");
        mailbox = false;
    }
    let (accel, shot, shot_n_s, ctx, regime) = if ra.regime == RegimeArg::AsSet {
        let accel = Accel::build(&scene, &config, &options)?;
        let shot = shoot(&scene, &accel, ra, mailbox)?;
        let ctx = if lines {
            RayContext::LINES
        } else {
            RayContext::SHOOTING
        };
        let regime = RegimeJson {
            name: "as set",
            n_i_directions: None,
            n_s_directions: None,
            left_box: None,
            left_box_n_s: None,
        };
        (accel, shot, None, ctx, regime)
    } else {
        if scene.model.is_none() {
            bail!(
                "--regime paper needs a Poisson scene (poisson:n=…,rho=…,r=…), got {}",
                scene.name
            );
        }
        let paper = regime::paper_settings(&config);
        for note in regime_notes(&config, &paper, options.inclusion, sa.mailbox(), ra) {
            eprintln!("note: the paper's regime {note}");
        }
        config = paper.config;
        options.inclusion = paper.inclusion;
        mailbox = paper.mailbox;
        let accel = Accel::build(&scene, &config, &options)?;
        let Some((iso, axis)) = regime::regime_sets(&scene, ra.rays, ra.seed) else {
            bail!(
                "the field is too dense to place {} origins outside every sphere",
                ra.rays
            );
        };
        let shot = trace_set(&scene, &accel, iso, mailbox, TraceMode::FirstHit)?;
        let shot_n_s = trace_set(&scene, &accel, axis, mailbox, TraceMode::FirstHit)?;
        let left = |s: &Shot| RaySummary::of(&s.outcomes).left_fraction();
        let regime = RegimeJson {
            name: "paper",
            n_i_directions: Some(regime::N_I_DIRECTIONS.name()),
            n_s_directions: Some(regime::N_S_DIRECTIONS.name()),
            left_box: Some(left(&shot)),
            left_box_n_s: Some(left(&shot_n_s)),
        };
        (accel, shot, Some(shot_n_s), RayContext::REGIME, regime)
    };
    Ok(Measured {
        scene,
        config,
        options,
        mailbox,
        accel,
        shot,
        shot_n_s,
        ctx,
        regime,
    })
}

/// What the paper's regime overrides, one note each.
fn regime_notes(
    cfg: &SchemeConfig,
    paper: &regime::RegimeSettings,
    inclusion: Inclusion,
    mailbox: bool,
    ra: &RayArgs,
) -> Vec<String> {
    let mut notes = Vec::new();
    if inclusion != paper.inclusion {
        notes.push("uses exact inclusion (overrides --inclusion bbox)".to_string());
    }
    if !mailbox {
        notes.push("turns the mailbox on (overrides --mailbox off)".to_string());
    }
    if *cfg != paper.config {
        notes.push(match cfg {
            SchemeConfig::Octree(_) => {
                "refines every non-empty octree leaf to the minimum cell (--refine-to-min)"
                    .to_string()
            }
            _ => "builds the kd-tree by §4.3's extrema planes (overrides --split sah)".to_string(),
        });
    }
    if ra.rays_file.is_some() || ra.ray_kind != RayKindArg::Random {
        notes.push("draws its own rays (overrides --ray-kind and --rays-file)".to_string());
    }
    notes
}

/// `accelscope theory`.
pub fn theory(rho: f64, radius: f64, d: f64, format: Format) -> Result<()> {
    let report = accelscope::engine::theory::report(rho, radius, d)?;
    match format {
        Format::Json => println!("{}", serde_json::to_string_pretty(&report)?),
        Format::Table => print_value_table(&serde_json::to_value(&report)?, ""),
    }
    Ok(())
}

fn print_value_table(v: &serde_json::Value, prefix: &str) {
    if let serde_json::Value::Object(m) = v {
        for (k, x) in m {
            let key = if prefix.is_empty() {
                k.clone()
            } else {
                format!("{prefix}.{k}")
            };
            match x {
                serde_json::Value::Object(_) => print_value_table(x, &key),
                serde_json::Value::Number(n) => {
                    println!(
                        "{key:<28} {}",
                        n.as_f64().map(|f| format!("{f:.6}")).unwrap_or_default()
                    )
                }
                other => println!("{key:<28} {other}"),
            }
        }
    }
}

/// `accelscope trace`: traces rays and writes the per-ray, cell and object files.
pub fn trace(
    sa: &SchemeArgs,
    ra: &RayArgs,
    out: Option<PathBuf>,
    cells: Option<PathBuf>,
    objects: Option<PathBuf>,
) -> Result<()> {
    // The outputs open first, so a bad or repeated path fails before the trace; they
    // appear together, whole, once all three are written.
    let named = [&out, &cells, &objects];
    let mut outputs = Outputs::open(named.iter().filter_map(|p| p.as_deref()))?;
    let m = measure(sa, ra)?;
    if m.shot_n_s.is_some() {
        eprintln!("note: trace writes the regime's isotropic (N_I) ray set; `stats --regime paper` also traces its axis-parallel N_S set");
    }
    let (scene, accel) = (&m.scene, &m.accel);
    let (rays, res) = (&m.shot.rays, &m.shot.outcomes);
    // Each given output's index among the opened ones.
    let index = |k: usize| named[..k].iter().filter(|p| p.is_some()).count();
    if out.is_some() {
        outputs.write(index(0), |w| write_rays_csv(w, rays, res))?;
    }
    if cells.is_some() {
        outputs.write(index(1), |w| write_cells_csv(w, &accel.leaves()))?;
    }
    if objects.is_some() {
        outputs.write(index(2), |w| write_objects_csv(w, scene))?;
    }
    outputs.commit()?;
    let s = RaySummary::of(res);
    println!(
        "{} rays on {} objects with the {}: {} hits, mean n_i {:.3}, n_s {:.3}, n_empty {:.3}, n_inner {:.3}",
        s.count,
        scene.objects.len(),
        accel.name(),
        s.hits,
        s.n_i.mean,
        s.n_s.mean,
        s.n_empty.mean,
        s.n_inner.mean
    );
    for (what, p) in [("rays", &out), ("cells", &cells), ("objects", &objects)] {
        if let Some(p) = p {
            println!("wrote {what} to {}", p.display());
        }
    }
    Ok(())
}

#[derive(Serialize)]
struct StatsJson<'a> {
    regime: &'a RegimeJson,
    structure: StructureJson,
    rays: RaySummary,
    #[serde(skip_serializing_if = "Option::is_none")]
    rays_n_s: Option<RaySummary>,
    theory: Option<PaperValues>,
    predicted: Option<predict::Predicted>,
    /// The model in the paper's regime, where the effects start.
    regime_predicted: Option<predict::Predicted>,
    effects: &'a [predict::Effect],
    #[serde(skip_serializing_if = "Option::is_none")]
    invariants: Option<Invariants>,
}

#[derive(Serialize)]
struct StructureJson {
    interior: u64,
    leaves: u64,
    empty_leaves: u64,
    references: u64,
    max_depth: u32,
    bytes: u64,
    build_secs: f64,
    #[serde(skip_serializing_if = "Option::is_none")]
    resolution: Option<[u32; 3]>,
}

impl From<StructureStats> for StructureJson {
    fn from(s: StructureStats) -> Self {
        Self {
            interior: s.interior,
            leaves: s.leaves,
            empty_leaves: s.empty_leaves,
            references: s.references,
            max_depth: s.max_depth,
            bytes: s.bytes,
            build_secs: s.build_secs,
            resolution: s.resolution,
        }
    }
}

/// `accelscope stats`: structure counters, per-ray means with 95% intervals, the
/// paper's closed forms, the prediction for the settings in use and its effects.
pub fn stats(sa: &SchemeArgs, ra: &RayArgs, format: Format) -> Result<()> {
    let m = measure(sa, ra)?;
    let st = m.accel.stats();
    let summary = RaySummary::of(&m.shot.outcomes);
    let summary_n_s = m.shot_n_s.as_ref().map(|s| RaySummary::of(&s.outcomes));
    let theory = PaperValues::of(&m.scene, &m.config, &m.accel);
    let setup = predict::Setup {
        scene: &m.scene,
        config: &m.config,
        options: &m.options,
        accel: &m.accel,
        mailbox: m.mailbox,
        rays: &m.shot.rays,
        rays_n_s: m.shot_n_s.as_ref().map(|s| s.rays.as_slice()),
        ctx: m.ctx,
    };
    let analysis = predict::analyse(&setup, ra.rays, ra.seed)?;
    match format {
        Format::Json => {
            let j = StatsJson {
                regime: &m.regime,
                structure: st.into(),
                rays: summary,
                rays_n_s: summary_n_s,
                theory,
                predicted: analysis.predicted,
                regime_predicted: analysis.regime,
                effects: &analysis.effects,
                invariants: m.shot.invariants,
            };
            println!("{}", serde_json::to_string_pretty(&j)?);
        }
        Format::Table => {
            let scene = &m.scene;
            println!(
                "scene      {} ({} objects)",
                scene.name,
                scene.objects.len()
            );
            println!("scheme     {}", m.accel.name());
            if let (Some(l), Some(ls)) = (m.regime.left_box, m.regime.left_box_n_s) {
                println!(
                    "regime     paper: exact inclusion, mailbox on, N_I with {} rays, N_S with {} rays; {:.2}% and {:.2}% left the field before a hit",
                    regime::N_I_DIRECTIONS.name(),
                    regime::N_S_DIRECTIONS.name(),
                    100.0 * l,
                    100.0 * ls
                );
            }
            if let Some(r) = st.resolution {
                println!("resolution {} x {} x {}", r[0], r[1], r[2]);
            }
            println!(
                "structure  N_IN {}  N_V {}  N_EV {}  N_OIV {}  depth {}  {:.1} KiB  built in {:.3} s",
                st.interior,
                st.leaves,
                st.empty_leaves,
                st.references,
                st.max_depth,
                st.bytes as f64 / 1024.0,
                st.build_secs
            );
            println!("rays       {} ({} hit)", summary.count, summary.hits);
            let n_s = summary_n_s.map_or(summary.n_s, |s| s.n_s);
            let (p_i, p_s) = analysis
                .predicted
                .as_ref()
                .map_or((None, None), |p| (Some(p.n_i), Some(p.n_s)));
            let bound = if analysis.predicted.as_ref().is_some_and(|p| p.upper_bound) {
                "≤ "
            } else {
                ""
            };
            let fmt = |v: Option<f64>| v.map_or("—".to_string(), |v| format!("{bound}{v:.4}"));
            let bounds = |b: Option<(f64, f64)>| match b {
                None => "—".to_string(),
                Some((l, u)) if l == u => format!("{l:.4}"),
                Some((l, u)) => format!("{l:.4} … {u:.4}"),
            };
            println!(
                "{:<10} {:>20} {:>10} {:>18}",
                "", "measured (95% CI)", "predicted", "paper"
            );
            for (name, mm, p, t) in [
                ("n_i", summary.n_i, p_i, theory.as_ref().map(|t| t.n_i())),
                ("n_s", n_s, p_s, theory.as_ref().map(|t| t.n_s())),
            ] {
                println!(
                    "{name:<10} {:>11.4} ± {:<6.4} {:>10} {:>18}",
                    mm.mean,
                    mm.ci95,
                    fmt(p),
                    bounds(t)
                );
            }
            for (name, mm) in [("n_empty", summary.n_empty), ("n_inner", summary.n_inner)] {
                println!("{name:<10} {:>11.4} ± {:.4}", mm.mean, mm.ci95);
            }
            if let Some(p) = &analysis.predicted {
                println!("model      {}", p.model);
            }
            if let Some(r) = &analysis.regime {
                println!(
                    "effects    from the paper's regime (model: n_i {:.4}, n_s {:.4}), one step at a time:",
                    r.n_i, r.n_s
                );
                for e in &analysis.effects {
                    println!(
                        "           {:<40} n_i {:+.4}  n_s {:+.4}",
                        e.label, e.n_i, e.n_s
                    );
                }
            }
            if let Some(i) = m.shot.invariants {
                println!(
                    "invariants eye {} (hit {}), shadow {} (blocked {}), secondary {} (hit {})",
                    i.eye_rays,
                    i.eye_hits,
                    i.shadow_rays,
                    i.shadow_blocked,
                    i.secondary_rays,
                    i.secondary_hits
                );
            }
        }
    }
    Ok(())
}
