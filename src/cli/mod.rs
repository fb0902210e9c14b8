//! The headless commands: `theory`, `trace`, `stats`.

pub mod args;
pub mod bench;
pub mod figure;
pub mod repro;

use accelscope::engine::batch::{trace_all, RaySummary};
use accelscope::engine::export::{write_cells_csv, write_objects_csv, write_rays_csv};
use accelscope::engine::geom::Ray;
use accelscope::engine::rays::{random_rays, read_rays_csv, scene_camera_rays};
use accelscope::engine::scene::{load_scene, Scene, SceneSpec};
use accelscope::engine::schemes::{Accel, StructureStats};
use accelscope::engine::spd::{path_rays, spd_rays, Invariants};
use accelscope::engine::trace::TraceOutcome;
use anyhow::{Context, Result};
use args::{RayArgs, RayKindArg, SchemeArgs};
use clap::ValueEnum;
use serde::Serialize;
use std::io::Write;
use std::path::{Path, PathBuf};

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

/// Builds the scheme the arguments describe.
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
            RayKindArg::Camera => scene_camera_rays(scene, ra.rays),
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
    let outcomes =
        trace_all(scene, accel, &rays, mailbox, None)?.context("the batch was cancelled")?;
    Ok(Shot {
        rays,
        outcomes,
        invariants: None,
    })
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
    let scene = scene_from(&sa.scene)?;
    let accel = build(&scene, sa)?;
    let Shot {
        rays,
        outcomes: res,
        ..
    } = shoot(&scene, &accel, ra, sa.mailbox())?;
    if let Some(p) = &out {
        write_file(p, |w| write_rays_csv(w, &rays, &res))?;
    }
    if let Some(p) = &cells {
        write_file(p, |w| write_cells_csv(w, &accel.leaves()))?;
    }
    if let Some(p) = &objects {
        write_file(p, |w| write_objects_csv(w, &scene))?;
    }
    let s = RaySummary::of(&res);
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

/// Writes a file through a buffered writer, naming the path in any error.
pub fn write_file(
    path: &Path,
    f: impl FnOnce(&mut dyn Write) -> std::io::Result<()>,
) -> Result<()> {
    let file = std::fs::File::create(path)
        .with_context(|| format!("{}: cannot create", path.display()))?;
    let mut w = std::io::BufWriter::new(file);
    f(&mut w)
        .and_then(|_| w.flush())
        .with_context(|| format!("{}: write failed", path.display()))
}

#[derive(Serialize)]
struct StatsJson {
    structure: StructureJson,
    rays: RaySummary,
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

/// `accelscope stats`: structure counters and per-ray means with 95% intervals.
pub fn stats(sa: &SchemeArgs, ra: &RayArgs, format: Format) -> Result<()> {
    let scene = scene_from(&sa.scene)?;
    let accel = build(&scene, sa)?;
    let shot = shoot(&scene, &accel, ra, sa.mailbox())?;
    let st = accel.stats();
    let summary = RaySummary::of(&shot.outcomes);
    match format {
        Format::Json => {
            let j = StatsJson {
                structure: st.into(),
                rays: summary,
                invariants: shot.invariants,
            };
            println!("{}", serde_json::to_string_pretty(&j)?);
        }
        Format::Table => {
            println!(
                "scene      {} ({} objects)",
                scene.name,
                scene.objects.len()
            );
            println!("scheme     {}", accel.name());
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
            for (name, m) in [
                ("n_i", summary.n_i),
                ("n_s", summary.n_s),
                ("n_empty", summary.n_empty),
                ("n_inner", summary.n_inner),
            ] {
                println!("{name:<10} {:>10.4} ± {:.4}", m.mean, m.ci95);
            }
            if let Some(i) = shot.invariants {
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
