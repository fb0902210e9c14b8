//! `accelscope bench`: every scheme against obvhs's own traversals, in one process,
//! on the same scene and rays.

use super::args::SchemeArg;
use super::Format;
#[cfg(feature = "app")]
use accelscope::app::worker::live_update_secs;
use accelscope::engine::perf::{
    bench_scheme, interleaved_ratios, mailbox_cost, optimal_grid_d, BenchRow, MailboxCost,
    PeerTracer,
};
use accelscope::engine::rays::{check_ray_count, random_rays, BYTES_PER_RAY};
use accelscope::engine::scene::Scene;
use accelscope::engine::schemes::{
    Accel, BuildOptions, BvhConfig, BvhKind, GridConfig, GridResolution, KdConfig, OctreeConfig,
    SchemeConfig,
};
use anyhow::Result;
use serde::Serialize;

#[derive(Serialize)]
struct BenchJson<'a> {
    scene: &'a str,
    rays: usize,
    threads: usize,
    results: &'a [BenchRow],
    #[serde(skip_serializing_if = "Option::is_none")]
    optimal_grid_d: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    live_update_ms: LiveUpdateMs,
    /// Each reported scheme's ratio to obvhs CWBVH, timed in alternating rounds.
    #[serde(skip_serializing_if = "Option::is_none")]
    ratio_vs_obvhs_cwbvh_interleaved: Option<std::collections::BTreeMap<&'static str, f64>>,
    /// Every grid row's time per ray as the reported grid's cost model predicts it.
    #[serde(skip_serializing_if = "Vec::is_empty")]
    grid_model_across_d: Vec<AcrossD>,
    /// Each reported scheme with and without a mailbox.
    #[serde(skip_serializing_if = "std::collections::BTreeMap::is_empty")]
    mailbox: std::collections::BTreeMap<&'static str, MailboxCost>,
}

/// [`mailbox_cost`] of each of the reported structures, by scheme name.
fn mailbox(
    scene: &Scene,
    rays: &[accelscope::engine::geom::Ray],
    accels: &[Accel],
) -> Result<std::collections::BTreeMap<&'static str, MailboxCost>> {
    accels
        .iter()
        .map(|a| Ok((a.name(), mailbox_cost(scene, a, rays)?)))
        .collect()
}

/// One grid setting's time per ray, predicted by another setting's cost model.
#[derive(Serialize)]
struct AcrossD {
    setting: String,
    predicted_ns: f64,
    measured_ns: f64,
}

/// Each grid row's time per ray as the fastest grid's cost model predicts it from the
/// N_I and N_S of the rays the row's own fit timed, against that fit's measured mean
/// time per ray (the same rays): a check of the paper's assumption, behind the optimal
/// a/r, that T_o, T_I and T_S do not depend on d.
fn grid_across_d(rows: &[BenchRow]) -> Vec<AcrossD> {
    // The grid rows, fastest first (`fastest_first`).
    let grids = rows.iter().filter_map(|r| Some((r.grid_d()?, r)));
    let Some(fit) = grids.clone().next().and_then(|(_, r)| r.cost_model) else {
        return Vec::new();
    };
    let mut out: Vec<(f64, AcrossD)> = grids
        .filter_map(|(d, r)| {
            let own = r.cost_model?;
            Some((
                d,
                AcrossD {
                    setting: r.setting.clone(),
                    predicted_ns: fit.t_o_ns + own.n_i * fit.t_i_ns + own.n_s * fit.t_s_ns,
                    measured_ns: own.measured_ns,
                },
            ))
        })
        .collect();
    out.sort_by(|a, b| a.0.total_cmp(&b.0));
    out.into_iter().map(|(_, a)| a).collect()
}

/// Benchmarks one scheme at each of `cfgs` (config and setting label) and appends
/// the rows fastest first; the slower ones are named `<scheme> (other)`. Returns the
/// fastest config.
fn fastest_first(
    scene: &Scene,
    rays: &[accelscope::engine::geom::Ray],
    cost_rays: usize,
    cfgs: impl Iterator<Item = (SchemeConfig, String)>,
    rows: &mut Vec<BenchRow>,
) -> Result<Option<SchemeConfig>> {
    let mut found = Vec::new();
    for (cfg, setting) in cfgs {
        let (mut r, _) = bench_scheme(scene, &cfg, rays, cost_rays)?;
        r.setting = setting;
        found.push((r, cfg));
    }
    found.sort_by(|a, b| b.0.rays_per_sec_1t.total_cmp(&a.0.rays_per_sec_1t));
    let best = found.first().map(|f| f.1.clone());
    for (k, (r, _)) in found.into_iter().enumerate() {
        let scheme = if k == 0 {
            r.scheme.clone()
        } else {
            format!("{} (other)", r.scheme)
        };
        rows.push(BenchRow { scheme, ..r });
    }
    Ok(best)
}

/// Rounds of the interleaved ratio measurement.
const ROUNDS: usize = 5;

/// The reported structures against the obvhs CWBVH peer, timed in alternation
/// ([`interleaved_ratios`]), by scheme name; `None` when there is nothing to compare.
fn interleaved(
    scene: &Scene,
    rays: &[accelscope::engine::geom::Ray],
    accels: &[Accel],
) -> Result<LiveUpdateMs> {
    if accels.is_empty() {
        return Ok(None);
    }
    let cw = Accel::build(
        scene,
        &SchemeConfig::Bvh(BvhConfig::default()),
        &BuildOptions::default(),
    )?;
    let Accel::Bvh(b) = &cw else {
        return Ok(None);
    };
    let peer = PeerTracer::new(scene, b);
    let refs: Vec<&Accel> = accels.iter().collect();
    let ratios = interleaved_ratios(scene, rays, &refs, &peer, ROUNDS)?;
    Ok(Some(accels.iter().map(Accel::name).zip(ratios).collect()))
}

/// Runs the benchmark table.
pub fn bench(
    scene_spec: &str,
    n_rays: usize,
    seed: u64,
    grid_ds: &[f64],
    kd_cis: &[f32],
    schemes: &[SchemeArg],
    format: Format,
) -> Result<()> {
    let want = |s: &str| schemes.is_empty() || schemes.iter().any(|x| x.name() == s);
    let scene = super::scene_from(scene_spec)?;
    check_ray_count(&format!("--rays {n_rays}"), n_rays as u64, BYTES_PER_RAY)?;
    let rays = random_rays(&scene, n_rays, seed);
    let cost_rays = n_rays.min(50_000);
    let mut rows: Vec<BenchRow> = Vec::new();
    // The config reported under each scheme's name, for the interleaved ratios.
    let mut best: Vec<SchemeConfig> = Vec::new();
    // The grid at each refinement level and the kd-tree at each intersection cost
    // asked for; the fastest of each is reported under the scheme's name.
    if want("grid") {
        let cfgs = grid_ds.iter().map(|&d| {
            let cfg = SchemeConfig::Grid(GridConfig {
                resolution: GridResolution::Refinement(d),
            });
            (cfg, format!("d = {d}"))
        });
        best.extend(fastest_first(&scene, &rays, cost_rays, cfgs, &mut rows)?);
    }
    if want("octree") {
        best.push(SchemeConfig::Octree(OctreeConfig::default()));
        rows.push(
            bench_scheme(
                &scene,
                &SchemeConfig::Octree(OctreeConfig::default()),
                &rays,
                cost_rays,
            )?
            .0,
        );
    }
    if want("kdtree") {
        let cfgs = kd_cis.iter().map(|&ci| {
            let cfg = SchemeConfig::KdTree(KdConfig {
                intersection_cost: ci,
                ..KdConfig::default()
            });
            (cfg, format!("ci = {ci}"))
        });
        best.extend(fastest_first(&scene, &rays, cost_rays, cfgs, &mut rows)?);
    }
    for kind in [BvhKind::CwBvh, BvhKind::Bvh2]
        .into_iter()
        .filter(|_| want("bvh"))
    {
        let (r, peer) = bench_scheme(
            &scene,
            &SchemeConfig::Bvh(BvhConfig { kind }),
            &rays,
            cost_rays,
        )?;
        rows.push(r);
        rows.extend(peer);
    }
    let cw = rows
        .iter()
        .find(|r| r.scheme == "obvhs-cwbvh")
        .map(|r| r.rays_per_sec_1t)
        .unwrap_or(f64::NAN);
    for r in &mut rows {
        r.ratio_vs_obvhs_cwbvh = r.rays_per_sec_1t / cw;
    }
    if want("bvh") {
        best.push(SchemeConfig::Bvh(BvhConfig::default()));
    }
    // The reported settings are built once more for the interleaved ratios and the
    // mailbox, rather than kept from the rows above, so that the bench holds these few
    // structures, not every one it measured (at 10⁶, several GiB).
    let reported = best
        .iter()
        .map(|c| Accel::build(&scene, c, &BuildOptions::default()))
        .collect::<Result<Vec<_>, _>>()?;
    let interleaved = interleaved(&scene, &rays, &reported)?;
    let mailboxed = mailbox(&scene, &rays, &reported)?;
    drop(reported);
    let across_d = grid_across_d(&rows);
    let optimal = scene.model.and_then(|m| {
        rows.iter()
            .find(|r| r.scheme == "grid")
            .and_then(|r| r.cost_model)
            .and_then(|fit| optimal_grid_d(&fit, m.rho, m.radius))
    });
    // The app's live update (rebuild, then leaves and draw data while 10k batch rays
    // are traced, on all threads) for each scheme at its default settings.
    let live = live_update(&scene, seed)?;
    match format {
        Format::Json => {
            let j = BenchJson {
                scene: scene_spec,
                rays: n_rays,
                threads: rayon::current_num_threads(),
                results: &rows,
                optimal_grid_d: optimal,
                live_update_ms: live,
                ratio_vs_obvhs_cwbvh_interleaved: interleaved,
                grid_model_across_d: across_d,
                mailbox: mailboxed,
            };
            // NaN ratios (no CWBVH row) serialise as null.
            println!("{}", serde_json::to_string_pretty(&j)?);
        }
        Format::Table => {
            println!(
                "scene {scene_spec} ({} objects), {n_rays} random rays, {} threads",
                scene.objects.len(),
                rayon::current_num_threads()
            );
            println!(
                "{:<16} {:<14} {:>9} {:>11} {:>11} {:>7} {:>7} {:>8} {:>7}  T_o/T_I/T_S ns (held-out pred/meas, fit rms)",
                "scheme",
                "setting",
                "build 1t",
                "rays/s 1t",
                "rays/s mt",
                "n_i",
                "n_s",
                "B/object",
                "vs cw",
            );
            for r in &rows {
                let cm = r
                    .cost_model
                    .map(|c| {
                        format!(
                            "{:.0}/{:.1}/{:.1} ({:.0}/{:.0}, {:.1}%)",
                            c.t_o_ns,
                            c.t_i_ns,
                            c.t_s_ns,
                            c.predicted_ns,
                            c.heldout_measured_ns,
                            c.rms_error * 100.0
                        ) + &c
                            .distrust()
                            .map(|why| format!(" untrusted: {why}"))
                            .unwrap_or_default()
                    })
                    .unwrap_or_default();
                println!(
                    "{:<16} {:<14} {:>9.2} {:>11.0} {:>11.0} {:>7.2} {:>7} {:>8.1} {:>7.2}  {cm}",
                    r.scheme,
                    r.setting,
                    r.build_secs * 1e3,
                    r.rays_per_sec_1t,
                    r.rays_per_sec_mt,
                    r.n_i,
                    r.n_s
                        .map(|v| format!("{v:.2}"))
                        .unwrap_or_else(|| "-".into()),
                    r.bytes_per_object,
                    r.ratio_vs_obvhs_cwbvh
                );
            }
            if let Some(m) = &interleaved {
                let each: Vec<String> = m.iter().map(|(k, v)| format!("{k} {v:.2}")).collect();
                println!(
                    "vs cw, interleaved (median of {ROUNDS} rounds timing obvhs-cwbvh then each scheme, one thread): {}",
                    each.join(", ")
                );
            }
            if let (Some(g), false) = (
                rows.iter().find(|r| r.scheme == "grid"),
                across_d.is_empty(),
            ) {
                let each: Vec<String> = across_d
                    .iter()
                    .map(|a| format!("{} {:.0}/{:.0}", a.setting, a.predicted_ns, a.measured_ns))
                    .collect();
                println!(
                    "grid model across d (T_o, T_I, T_S of {}; pred/meas ns per ray): {}",
                    g.setting,
                    each.join(", ")
                );
            }
            if !mailboxed.is_empty() {
                let each: Vec<String> = mailboxed
                    .iter()
                    .map(|(k, m)| {
                        format!(
                            "{k} {:.2} -> {:.2} M rays/s, n_i {:.2} -> {:.2}",
                            m.rays_per_sec_1t * 1e-6,
                            m.rays_per_sec_1t_mailbox * 1e-6,
                            m.n_i,
                            m.n_i_mailbox
                        )
                    })
                    .collect();
                println!(
                    "mailbox (one thread, the reported settings, without -> with): {}",
                    each.join("; ")
                );
            }
            match optimal {
                Some(d) => println!("optimal grid a/r ≈ {d:.2} (the cost model with the grid's measured T_o, T_I, T_S and the §4.1/§5.1 theory)"),
                None if scene.model.is_some() => println!("optimal grid a/r: none recommended (the grid's cost fit is missing or untrusted)"),
                None => {}
            }
            if let Some(m) = &live {
                let each: Vec<String> = m.iter().map(|(k, v)| format!("{k} {v:.1}")).collect();
                println!(
                    "live update (the app's rebuild + 10k batch rays, all threads, best of 3), ms: {}",
                    each.join(", ")
                );
            }
        }
    }
    Ok(())
}

/// The app's live update time in ms by scheme name.
type LiveUpdateMs = Option<std::collections::BTreeMap<&'static str, f64>>;

/// The app's live update in ms for each scheme at its default settings, as the app
/// runs it; `None` above 10⁵ objects.
#[cfg(feature = "app")]
fn live_update(scene: &Scene, seed: u64) -> Result<LiveUpdateMs> {
    Ok(if scene.objects.len() <= 100_000 {
        let shared = std::sync::Arc::new(scene.clone());
        let mut m = std::collections::BTreeMap::new();
        for cfg in [
            SchemeConfig::Grid(GridConfig::default()),
            SchemeConfig::Octree(OctreeConfig::default()),
            SchemeConfig::KdTree(KdConfig::default()),
            SchemeConfig::Bvh(BvhConfig::default()),
        ] {
            // Best of three, as for the traversal timings.
            let mut best = f64::INFINITY;
            for _ in 0..3 {
                let secs = live_update_secs(shared.clone(), &cfg, 10_000, seed)?;
                best = best.min(secs);
            }
            m.insert(cfg.name(), best * 1e3);
        }
        Some(m)
    } else {
        None
    })
}

/// Without the app there is no live update to time.
#[cfg(not(feature = "app"))]
fn live_update(_scene: &Scene, _seed: u64) -> Result<LiveUpdateMs> {
    Ok(None)
}
