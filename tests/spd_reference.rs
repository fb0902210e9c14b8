//! `accelscope spd` against Havran's published per-ray figures for tetra and balls
//! (`../shared/reference/havran-spd-statistics.md`): N_IT in each table's normalisation
//! (grid: over all rays of the ray tree; octree: over the rays that hit something),
//! with shadow rays traced for occlusion, and the leaves visited; and the structural
//! counts (N_IN, N_V, N_EV, N_OIV), with polygons boxed as slabs (`spd::POLYGON_SLAB`).
//! Skipped with a message when `../shared` is absent.

mod common;

use serde_json::Value;
use std::path::Path;
use std::process::Command;

/// Havran's figures for a scene, in `spd`'s row order (Woo D=1, Woo D=10, customary,
/// then octree depths 4–7): the structural counts (N_IN, N_V, N_EV, N_OIV; N_IN is 0
/// for grids), N_IT and N_ETS.
fn havran(scene: &str) -> [([u64; 4], f64, f64); 7] {
    match scene {
        "tetra" => [
            ([0, 4096, 3104, 12556], 20.64, 7.43),
            ([0, 42875, 37311, 35936], 10.01, 15.97),
            ([0, 64000, 56696, 44696], 9.17, 18.24),
            ([305, 2136, 1072, 13312], 120.00, 4.72),
            ([1369, 9584, 4764, 32768], 63.58, 6.20),
            ([6189, 43324, 21100, 110592], 46.77, 7.67),
            ([28413, 198892, 80444, 512000], 47.07, 9.21),
        ],
        "balls" => [
            ([0, 6348, 4208, 10240], 358.66, 5.69),
            ([0, 74263, 63393, 19966], 72.54, 12.40),
            ([0, 207936, 184204, 33909], 41.48, 17.32),
            ([57, 400, 300, 9171], 1787.00, 9.93),
            ([117, 820, 570, 10946], 577.70, 15.39),
            ([304, 2129, 1038, 15611], 209.60, 19.88),
            ([1108, 7757, 2905, 27288], 94.75, 24.71),
        ],
        _ => unreachable!(),
    }
}

/// The largest |relative deviation| of the structural counts of `rows` from
/// Havran's, over the rows `which` selects.
fn structure_deviation(scene: &str, rows: &[Value], which: impl Fn(usize) -> bool) -> f64 {
    let mut worst = 0.0f64;
    for (i, (row, (want, _, _))) in rows.iter().zip(havran(scene)).enumerate() {
        if !which(i) {
            continue;
        }
        for (key, want) in ["n_in", "n_v", "n_ev", "n_oiv"].into_iter().zip(want) {
            let got = row[key].as_u64().expect(key);
            let dev = if want == 0 {
                f64::from(u8::from(got != 0))
            } else {
                (got as f64 / want as f64 - 1.0).abs()
            };
            eprintln!(
                "{scene} {} {}: {key} {got} (Havran {want}, {:.2}%)",
                row["scheme"],
                row["setting"],
                100.0 * dev
            );
            worst = worst.max(dev);
        }
    }
    worst
}

#[test]
fn per_ray_figures_match_havrans_tables() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../shared/scenes/spd");
    if !root.is_dir() {
        eprintln!("skipping: {} is absent", root.display());
        return;
    }
    // The largest |deviation| in percent per (scene, scheme): N_IT, N_ETS.
    let mut worst: std::collections::BTreeMap<(String, String), (f64, f64)> = Default::default();
    let mut balls_structure = f64::NAN;
    for scene in ["tetra", "balls"] {
        let out = common::stdout_of(
            Command::new(env!("CARGO_BIN_EXE_accelscope"))
                .arg("spd")
                .arg("--scene")
                .arg(root.join(format!("{scene}.nff")))
                .args(["--format", "json"]),
            &format!("spd {scene}"),
        );
        let rows: Vec<Value> = serde_json::from_slice(&out).expect("spd JSON");
        assert_eq!(rows.len(), 7, "{scene}: three grids and four octrees");
        // The structure first: balls' floor, boxed as a slab (spd::POLYGON_SLAB),
        // brings every count of balls within 0.35% of Havran's (0.345%); tetra's octrees and
        // its Woo D=10 grid are his exactly (its 16³ and 40³ grids are not: see
        // REPRODUCTION.md).
        if scene == "balls" {
            let dev = structure_deviation(scene, &rows, |_| true);
            assert!(
                dev < 0.0035,
                "balls: a structural count {:.2}% off",
                100.0 * dev
            );
            balls_structure = dev;
        } else {
            let dev = structure_deviation(scene, &rows, |i| i == 1 || i >= 3);
            assert_eq!(dev, 0.0, "tetra: octree and Woo D=10 counts are Havran's");
        }
        for (row, (_, n_it, n_ets)) in rows.iter().zip(havran(scene)) {
            let what = format!("{scene} {} {}", row["scheme"], row["setting"]);
            let got_it = row["n_it"].as_f64().expect("n_it");
            let got_ets = row["n_ets"].as_f64().expect("n_ets");
            let per_ray = row["n_it_per_ray"].as_f64().expect("n_it_per_ray");
            let dev_it = got_it / n_it - 1.0;
            let dev_ets = got_ets / n_ets - 1.0;
            eprintln!(
                "{what}: N_IT {got_it:.2} (Havran {n_it}, {:+.1}%), N_ETS {got_ets:.2} (Havran {n_ets}, {:+.1}%)",
                100.0 * dev_it,
                100.0 * dev_ets
            );
            // The structures are his within 0.35% (above); the rays are not quite:
            // balls' ray tree has 2.2% fewer secondary rays than his (REPRODUCTION.md),
            // and its grid N_IT is up to 5.0% below his.
            let tol_it = if row["scheme"] == "grid" { 0.06 } else { 0.03 };
            assert!(
                dev_it.abs() < tol_it,
                "{what}: N_IT {got_it} against {n_it}"
            );
            assert!(
                dev_ets.abs() < 0.02,
                "{what}: N_ETS {got_ets} against {n_ets}"
            );
            let w = worst
                .entry((
                    scene.to_string(),
                    row["scheme"].as_str().unwrap_or("").to_string(),
                ))
                .or_default();
            w.0 = w.0.max(100.0 * dev_it.abs());
            w.1 = w.1.max(100.0 * dev_ets.abs());
            if row["scheme"] == "grid" {
                assert_eq!(got_it, per_ray, "{what}: the grid's N_IT is per ray");
            } else {
                assert!(per_ray < got_it / 1.5, "{what}: per hitting ray is larger");
            }
        }
    }
    // REPRODUCTION.md's summary of these deviations states the measured ones.
    let doc = common::reproduction_md();
    let it = |scene: &str, scheme: &str| format!("{:.1}%", worst[&(scene.into(), scheme.into())].0);
    let ets = |scheme: &str| {
        let w = worst
            .iter()
            .filter(|(k, _)| k.1 == scheme)
            .map(|(_, w)| w.1);
        format!("{:.1}%", w.fold(0.0, f64::max))
    };
    for claim in [
        format!(
            "every structural count of balls within {:.2}% of his",
            (1e4 * balls_structure).ceil() / 100.0
        ),
        format!(
            "grid: N_ETS within {}, N_IT within {} (tetra) and {} (balls)",
            ets("grid"),
            it("tetra", "grid"),
            it("balls", "grid")
        ),
        format!(
            "octree: N_ETS within {}, N_IT (per hitting ray, as his table) within {} (tetra) and {} (balls)",
            ets("octree"),
            it("tetra", "octree"),
            it("balls", "octree")
        ),
        format!(
            "this fits his octree N_IT within {} for tetra and {} for balls",
            it("tetra", "octree"),
            it("balls", "octree")
        ),
    ] {
        common::assert_doc_says(&doc, &claim);
    }
}
