//! `accelscope bench`: every scheme against obvhs's own traversals, in one process,
//! on the same scene and rays.

use super::Format;
use accelscope::engine::perf::{bench_scheme, live_update_secs, optimal_grid_d, BenchRow};
use accelscope::engine::rays::random_rays;
use accelscope::engine::schemes::{
    BvhConfig, BvhKind, GridConfig, GridResolution, KdConfig, OctreeConfig, SchemeConfig,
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
    live_update_ms: Option<f64>,
}

/// Runs the benchmark table.
pub fn bench(
    scene_spec: &str,
    n_rays: usize,
    seed: u64,
    grid_ds: &[f64],
    schemes: &[String],
    format: Format,
) -> Result<()> {
    let want = |s: &str| schemes.is_empty() || schemes.iter().any(|x| x == s);
    let scene = super::scene_from(scene_spec)?;
    let rays = random_rays(&scene, n_rays, seed);
    let cost_rays = n_rays.min(50_000);
    let mut rows: Vec<BenchRow> = Vec::new();
    // The grid at each refinement level asked for; the fastest is reported as `grid`.
    let mut grid_rows = Vec::new();
    for &d in grid_ds.iter().filter(|_| want("grid")) {
        let cfg = SchemeConfig::Grid(GridConfig {
            resolution: GridResolution::Refinement(d),
        });
        let (mut r, _) = bench_scheme(&scene, &cfg, &rays, cost_rays)?;
        r.setting = format!("d = {d}");
        grid_rows.push(r);
    }
    grid_rows.sort_by(|a, b| b.rays_per_sec_1t.total_cmp(&a.rays_per_sec_1t));
    let mut grid_rows = grid_rows.into_iter();
    if let Some(best) = grid_rows.next() {
        rows.push(best);
    }
    for r in grid_rows {
        rows.push(BenchRow {
            scheme: "grid (other d)".into(),
            ..r
        });
    }
    for cfg in [
        SchemeConfig::Octree(OctreeConfig::default()),
        SchemeConfig::KdTree(KdConfig::default()),
        SchemeConfig::Bvh(BvhConfig {
            kind: BvhKind::CwBvh,
        }),
        SchemeConfig::Bvh(BvhConfig {
            kind: BvhKind::Bvh2,
        }),
    ]
    .into_iter()
    .filter(|c| want(c.name()))
    {
        let (r, peer) = bench_scheme(&scene, &cfg, &rays, cost_rays)?;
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
    let optimal = scene.model.and_then(|m| {
        rows.iter()
            .find(|r| r.scheme == "grid")
            .and_then(|r| r.cost_model)
            .map(|fit| optimal_grid_d(&fit, m.rho, m.radius))
    });
    let live = if scene.objects.len() <= 100_000 {
        Some(
            live_update_secs(
                &scene,
                &SchemeConfig::KdTree(KdConfig::default()),
                10_000,
                seed,
            )? * 1e3,
        )
    } else {
        None
    };
    match format {
        Format::Json => {
            let j = BenchJson {
                scene: scene_spec,
                rays: n_rays,
                threads: rayon::current_num_threads(),
                results: &rows,
                optimal_grid_d: optimal,
                live_update_ms: live,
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
                "{:<16} {:<14} {:>9} {:>11} {:>11} {:>7} {:>7} {:>8} {:>7}  {:>22}",
                "scheme",
                "setting",
                "build ms",
                "rays/s 1t",
                "rays/s mt",
                "n_i",
                "n_s",
                "B/object",
                "vs cw",
                "T_o/T_I/T_S ns (pred/meas)"
            );
            for r in &rows {
                let cm = r
                    .cost_model
                    .map(|c| {
                        format!(
                            "{:.0}/{:.1}/{:.1} ({:.0}/{:.0})",
                            c.t_o_ns, c.t_i_ns, c.t_s_ns, c.predicted_ns, c.measured_ns
                        )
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
            if let Some(d) = optimal {
                println!("optimal grid a/r ≈ {d:.2} (the cost model with the grid's measured T_o, T_I, T_S and the §4.1/§5.1 theory)");
            }
            if let Some(ms) = live {
                println!("live update (kd-tree rebuild + 10k rays, all threads): {ms:.1} ms");
            }
        }
    }
    Ok(())
}
