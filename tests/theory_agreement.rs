//! Measured N_I and N_S against the prediction for the settings in use, the paper's
//! regime against the paper's closed forms, and the JSON that `stats` reports them in.
//! Every case runs `accelscope stats --format json` and compares real numbers: the
//! tolerances are the (10% for predictions, 3% and the CI for lines, the
//! paper's bounds widened by 10% in its regime), never fitted to the results.
//!
//! Heavy: run with `cargo test --release`.

mod common;

use serde_json::Value;
use std::process::Command;

/// `accelscope stats --format json` with `args`.
fn stats(args: &[&str]) -> Value {
    let out = common::stdout_of(
        Command::new(env!("CARGO_BIN_EXE_accelscope"))
            .arg("stats")
            .args(args)
            .args(["--format", "json"]),
        &format!("stats {}", args.join(" ")),
    );
    serde_json::from_slice(&out).expect("stats JSON")
}

fn f(v: &Value, path: &[&str]) -> f64 {
    let mut x = v;
    for p in path {
        x = &x[*p];
    }
    x.as_f64()
        .unwrap_or_else(|| panic!("{path:?} is not a number in {v}"))
}

/// (measured N_I, its CI, measured N_S, its CI, predicted N_I, predicted N_S).
fn measured_and_predicted(j: &Value) -> [f64; 6] {
    let n_s_set = if j["rays_n_s"].is_object() {
        "rays_n_s"
    } else {
        "rays"
    };
    [
        f(j, &["rays", "n_i", "mean"]),
        f(j, &["rays", "n_i", "ci95"]),
        f(j, &[n_s_set, "n_s", "mean"]),
        f(j, &[n_s_set, "n_s", "ci95"]),
        f(j, &["predicted", "n_i"]),
        f(j, &["predicted", "n_s"]),
    ]
}

/// Runs every case and reports every failure at once. With `also_ci`, each difference
/// must also lie within the 95% interval widened for the number of comparisons
/// (Bonferroni: z = 3.29 instead of 1.96 keeps the chance that an unbiased prediction
/// fails any of 30 comparisons at 5%).
fn check_all(cases: &[(&str, &[&str])], rel_tol: f64, also_ci: bool) {
    let mut failures = Vec::new();
    for (scene, args) in cases {
        let mut a = vec!["--scene", scene];
        a.extend_from_slice(args);
        let j = stats(&a);
        let [mi, ci_i, ms, ci_s, pi, ps] = measured_and_predicted(&j);
        for (what, m, ci, p) in [("N_I", mi, ci_i, pi), ("N_S", ms, ci_s, ps)] {
            let off = (p - m).abs();
            if off > rel_tol * m || (also_ci && off > ci * 3.29 / 1.96) {
                failures.push(format!(
                    "{scene} {}: {what} measured {m:.4} ± {ci:.4}, predicted {p:.4} ({:+.1}%)",
                    args.join(" "),
                    100.0 * (p - m) / m
                ));
            }
        }
    }
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}

/// Lines through the box, traced without stopping: Crofton's surface-area sums are
/// exact, so measured and predicted agree within 3% and within the 95% CI for every
/// scheme, on spheres and on triangles.
#[test]
fn lines_agree_with_the_surface_area_sums_on_every_scheme() {
    let schemes: [&str; 7] = [
        "--scheme grid --d 2",
        "--scheme grid --d 0.7 --inclusion exact",
        "--scheme octree",
        "--scheme octree --refine-to-min --max-depth 5",
        "--scheme kdtree",
        "--scheme kdtree --split extrema",
        "--scheme bvh",
    ];
    let mut cases = Vec::new();
    for scene in [
        "poisson:n=20000,rho=0.02,r=1,seed=4",
        "triangles:n=5000,rho=0.0002,size=15..30,seed=2",
    ] {
        for s in schemes {
            let mut a: Vec<&str> = s.split_whitespace().collect();
            a.extend_from_slice(&["--ray-kind", "lines", "--rays", "20000", "--seed", "3"]);
            cases.push((scene, a));
        }
    }
    let cases: Vec<(&str, &[&str])> = cases.iter().map(|(s, a)| (*s, a.as_slice())).collect();
    check_all(&cases, 0.03, true);
}

/// The same on a real mesh, when the shared scenes are there.
#[test]
fn lines_agree_with_the_surface_area_sums_on_the_bunny() {
    let bunny = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../shared/scenes/obj/stanford-bunny.obj"
    );
    if !std::path::Path::new(bunny).exists() {
        eprintln!("skipped: {bunny} is not there (../shared is not checked out)");
        return;
    }
    let base = ["--ray-kind", "lines", "--rays", "20000", "--seed", "5"];
    let cases: Vec<Vec<&str>> = [
        ["--scheme", "kdtree"],
        ["--scheme", "octree"],
        ["--scheme", "bvh"],
    ]
    .iter()
    .map(|s| s.iter().chain(base.iter()).copied().collect())
    .collect();
    let cases: Vec<(&str, &[&str])> = cases.iter().map(|a| (bunny, a.as_slice())).collect();
    check_all(&cases, 0.03, true);
}

/// Rays that stop at their first hit, on Poisson spheres of 10³ to 10⁵, with every
/// combination of inclusion and mailbox that the model covers within 10%, for the
/// grid, both octree leaf rules and the §4.3 kd-tree, random and camera rays.
#[test]
fn predictions_agree_with_measurements_within_ten_percent() {
    let scenes = [
        "poisson:n=1000,rho=0.02,r=1,seed=2",
        "poisson:n=10000,rho=0.002,r=1,seed=2",
        "poisson:n=10000,rho=0.12,r=1,seed=2",
        "poisson:n=100000,rho=0.01,r=1,seed=1",
    ];
    let settings: [&str; 12] = [
        "--scheme grid --d 2",
        "--scheme grid --d 1 --mailbox on",
        "--scheme grid --d 4 --inclusion exact",
        "--scheme grid --d 3 --ray-kind camera",
        "--scheme grid --d 0.5 --inclusion exact --mailbox on",
        "--scheme octree --max-depth 5",
        "--scheme octree --mailbox on --inclusion exact",
        "--scheme octree --refine-to-min",
        "--scheme octree --ray-kind camera --inclusion exact",
        "--scheme kdtree --split extrema --mailbox on",
        "--scheme kdtree --split extrema --inclusion exact --mailbox on --ray-kind camera",
        "--scheme kdtree --split extrema --rays 8000 --ray-kind lines",
    ];
    let mut cases = Vec::new();
    for scene in scenes {
        for s in settings {
            let mut a: Vec<&str> = s.split_whitespace().collect();
            if !a.contains(&"--rays") {
                a.extend_from_slice(&["--rays", "6000"]);
            }
            cases.push((scene, a));
        }
    }
    let cases: Vec<(&str, &[&str])> = cases.iter().map(|(s, a)| (*s, a.as_slice())).collect();
    check_all(&cases, 0.10, false);
}

/// The same at 10⁶ spheres, where the field is deep: every setting within 10%.
#[test]
fn predictions_hold_at_a_million_spheres() {
    let scene = "poisson:n=1000000,rho=0.01,r=1,seed=5";
    let settings: [&str; 4] = [
        "--scheme grid --d 2 --rays 4000",
        "--scheme octree --rays 4000",
        "--scheme kdtree --split extrema --mailbox on --rays 4000",
        "--scheme grid --d 2 --ray-kind lines --rays 4000",
    ];
    let args: Vec<Vec<&str>> = settings
        .iter()
        .map(|a| a.split_whitespace().collect())
        .collect();
    let cases: Vec<(&str, &[&str])> = args.iter().map(|a| (scene, a.as_slice())).collect();
    check_all(&cases, 0.10, false);
}

/// Where the model is known to miss, it misses by a known amount and direction: the
/// §4.3 kd-tree without a mailbox, whose leaves hug the spheres so that an object met
/// in the last leaf was more likely hit there than the Poisson field says; the
/// prediction of its repeated tests runs 5–20% high.
#[test]
fn the_kd_tree_without_a_mailbox_is_overpredicted() {
    for scene in [
        "poisson:n=1000,rho=0.05,r=1,seed=2",
        "poisson:n=100000,rho=0.01,r=1,seed=1",
    ] {
        let j = stats(&[
            "--scene", scene, "--scheme", "kdtree", "--split", "extrema", "--rays", "6000",
        ]);
        let [mi, ..] = measured_and_predicted(&j);
        let pi = f(&j, &["predicted", "n_i"]);
        let over = pi / mi - 1.0;
        assert!((0.03..0.20).contains(&over), "{scene}: {over:+.3}");
    }
}

/// The paper's regime: where ρa³ ≤ 0.1 and 1.5 ≤ d ≤ 4 for the grid and the refined
/// octree, and where ρ·4πr³/3 ≤ 0.05 for the §4.3 kd-tree, the measured means lie
/// within the paper's bounds widened by 10% (N_S after the one start cell). Points are
/// taken where the field is deep enough that almost no ray leaves (`left_box` is
/// checked too).
#[test]
fn the_paper_regime_lands_within_the_closed_forms() {
    let cases: [(&str, &[&str]); 5] = [
        (
            "poisson:n=100000,rho=0.01,r=1,seed=1",
            &["--scheme", "grid", "--d", "2"],
        ),
        (
            "poisson:n=600000,rho=0.005,r=1,seed=2",
            &["--scheme", "grid", "--d", "2.5"],
        ),
        (
            "poisson:n=600000,rho=0.005,r=1,seed=2",
            &["--scheme", "grid", "--d", "1.6"],
        ),
        (
            "poisson:n=100000,rho=0.01,r=1,seed=1",
            &["--scheme", "octree", "--max-depth", "7"],
        ),
        (
            "poisson:n=100000,rho=0.01,r=1,seed=3",
            &["--scheme", "kdtree"],
        ),
    ];
    let mut failures = Vec::new();
    for (scene, args) in cases {
        let mut a = vec!["--scene", scene, "--regime", "paper", "--rays", "5000"];
        a.extend_from_slice(args);
        let j = stats(&a);
        assert_eq!(j["regime"]["name"], "paper");
        let left = f(&j, &["regime", "left_box"]).max(f(&j, &["regime", "left_box_n_s"]));
        assert!(left < 0.05, "{scene} {args:?}: {left} of the rays left");
        let t = &j["theory"];
        let (rho, d) = (f(t, &["rho"]), f(t, &["d"]));
        let (i_lo, i_hi, s_lo, s_hi) = if t["n_i_lower"].is_number() {
            let s_lo = t["n_s_lower"].as_f64().unwrap_or_else(|| f(t, &["n_s"]));
            let s_hi = t["n_s_upper"].as_f64().unwrap_or_else(|| f(t, &["n_s"]));
            (f(t, &["n_i_lower"]), f(t, &["n_i_upper"]), s_lo, s_hi)
        } else {
            (
                f(t, &["n_i"]),
                f(t, &["n_i"]),
                f(t, &["n_s"]),
                f(t, &["n_s"]),
            )
        };
        if t["n_i_lower"].is_number() {
            // The region the closed forms are claimed for here.
            assert!(
                rho * d.powi(3) <= 0.1 && (1.5..=4.0).contains(&d),
                "{scene}: d {d}"
            );
        }
        let [mi, _, ms, ..] = measured_and_predicted(&j);
        if !(0.9 * i_lo..=1.1 * i_hi).contains(&mi) {
            failures.push(format!(
                "{scene} {args:?}: N_I {mi:.3} outside [{i_lo:.3}, {i_hi:.3}] ± 10%"
            ));
        }
        let steps = ms - 1.0;
        if !(0.9 * s_lo..=1.1 * s_hi).contains(&steps) {
            failures.push(format!(
                "{scene} {args:?}: N_S − 1 = {steps:.3} outside [{s_lo:.3}, {s_hi:.3}] ± 10%"
            ));
        }
    }
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}

/// Where the closed forms fail inside that region, they fail by a known amount: at
/// d = 1.5 and ρ = 0.02 (ρa³ = 0.068) an isotropic ray crosses a staircase of cells
/// whose candidate space is wider than one cell's projection (§4.1 bounds it by one
/// cell's), and the cell it starts in and the cell of its hit are tested whole, so
/// N_I lies 10–25% above the upper bound although no ray leaves the field.
#[test]
fn the_grid_at_d_one_and_a_half_exceeds_its_upper_bound() {
    let j = stats(&[
        "--scene",
        "poisson:n=50000,rho=0.02,r=1,seed=1",
        "--scheme",
        "grid",
        "--d",
        "1.5",
        "--regime",
        "paper",
        "--rays",
        "5000",
    ]);
    assert!(f(&j, &["regime", "left_box"]) < 0.02);
    let over = f(&j, &["rays", "n_i", "mean"]) / f(&j, &["theory", "n_i_upper"]) - 1.0;
    assert!((0.10..0.25).contains(&over), "{over:+.3}");
    // The model, which walks the staircase and tests whole cells, follows it.
    let pred = f(&j, &["predicted", "n_i"]) / f(&j, &["rays", "n_i", "mean"]) - 1.0;
    assert!(pred.abs() < 0.05, "{pred:+.3}");
}

/// The JSON: the regime object, the second ray set, the closed forms with the keys of
/// `accelscope theory`, the prediction, and effects that add up to it from the regime.
#[test]
fn stats_json_names_the_regime_the_theory_the_prediction_and_the_effects() {
    let scene = "poisson:n=20000,rho=0.02,r=1,seed=6";
    let j = stats(&[
        "--scene", scene, "--scheme", "grid", "--d", "2", "--rays", "3000",
    ]);
    assert_eq!(j["regime"], serde_json::json!({ "name": "as set" }));
    assert!(j["rays_n_s"].is_null());
    for k in ["rho", "radius", "d", "n_i_lower", "n_i_upper", "n_s"] {
        assert!(j["theory"][k].is_number(), "theory.{k} in {}", j["theory"]);
    }
    assert!((f(&j, &["theory", "d"]) - 2.0).abs() < 0.02);
    assert!(j["predicted"]["model"].is_string());
    let effects = j["effects"].as_array().expect("effects");
    let names: Vec<&str> = effects.iter().filter_map(|e| e["name"].as_str()).collect();
    assert_eq!(
        names,
        ["leaf_rule", "inclusion", "mailbox", "directions", "rays"]
    );
    // The grid has no leaf rule; bbox inclusion and no mailbox add tests; isotropic
    // rays add steps.
    assert_eq!(f(&effects[0], &["n_i"]), 0.0);
    assert!(f(&effects[1], &["n_i"]) > 0.0 && f(&effects[2], &["n_i"]) > 0.0);
    assert!(f(&effects[3], &["n_s"]) > 0.0);

    let p = stats(&[
        "--scene", scene, "--scheme", "kdtree", "--regime", "paper", "--rays", "3000",
    ]);
    assert_eq!(p["regime"]["name"], "paper");
    assert_eq!(p["regime"]["n_i_directions"], "isotropic");
    assert_eq!(p["regime"]["n_s_directions"], "axis-parallel");
    assert!(p["regime"]["left_box"]
        .as_f64()
        .is_some_and(|l| (0.0..0.2).contains(&l)));
    assert!(p["rays_n_s"]["n_s"]["mean"].is_number());
    for k in ["rho", "radius", "d", "n_i", "n_s"] {
        assert!(p["theory"][k].is_number(), "theory.{k} in {}", p["theory"]);
    }
    // In the regime nothing is switched: every step is zero.
    for e in p["effects"].as_array().expect("effects") {
        assert_eq!((f(e, &["n_i"]), f(e, &["n_s"])), (0.0, 0.0), "{e}");
    }

    // No closed form for a SAH kd-tree or a BVH; a prediction all the same.
    for s in ["kdtree", "bvh"] {
        let j = stats(&["--scene", scene, "--scheme", s, "--rays", "2000"]);
        assert!(j["theory"].is_null(), "{s}: {}", j["theory"]);
        assert!(j["predicted"]["n_i"].is_number());
    }
}

/// The regime's prediction plus its effects is the prediction, for every scheme.
#[test]
fn effects_add_up_from_the_regime_to_the_prediction() {
    let scene = "poisson:n=5000,rho=0.05,r=1,seed=8";
    for s in ["grid", "octree", "kdtree", "bvh"] {
        let j = stats(&["--scene", scene, "--scheme", s, "--rays", "3000"]);
        let sum = j["effects"]
            .as_array()
            .expect("effects")
            .iter()
            .fold((0.0, 0.0), |a, e| {
                (a.0 + f(e, &["n_i"]), a.1 + f(e, &["n_s"]))
            });
        for (k, e) in [("n_i", sum.0), ("n_s", sum.1)] {
            let start = f(&j, &["regime_predicted", k]);
            let end = f(&j, &["predicted", k]);
            assert!(
                (start + e - end).abs() < 1e-9 * end.max(1.0),
                "{s} {k}: {start} + {e} != {end}"
            );
            assert!(start > 0.5, "{s} {k}: regime {start}");
        }
    }
}
