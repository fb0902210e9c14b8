//! `accelscope bench --format json` on a small Poisson scene: every scheme and peer is
//! there, our rows' per-ray counters are what the library measures on the same rays,
//! the ratios, live-update times and interleaved ratios are real numbers, and the
//! grid's cost model is carried across its settings and the mailbox's effect measured.

use accelscope::engine::rays::random_rays;
use accelscope::engine::scene::spec::{load_scene, SceneSpec};
use accelscope::engine::schemes::{
    Accel, BuildOptions, BvhConfig, GridConfig, GridResolution, KdConfig, OctreeConfig,
    SchemeConfig,
};
use serde_json::Value;
use std::process::Command;

mod common;

const SCENE: &str = "poisson:n=3000,rho=0.05,r=1,seed=2";
const RAYS: usize = 4000;

fn mean_n_i(cfg: &SchemeConfig) -> f64 {
    let spec: SceneSpec = SCENE.parse().expect("spec");
    let scene = load_scene(&spec).expect("scene");
    let accel = Accel::build(&scene, cfg, &BuildOptions::default()).expect("build");
    let rays = random_rays(&scene, RAYS, 1);
    let total: u64 = rays
        .iter()
        .map(|r| {
            u64::from(
                accel
                    .trace(&scene.objects, r, None)
                    .expect("trace")
                    .counters
                    .n_i,
            )
        })
        .sum();
    total as f64 / RAYS as f64
}

/// The number after `= ` in a setting such as `d = 4` or `ci = 0.3`.
fn setting(row: &Value) -> f64 {
    let s = row["setting"].as_str().expect("setting");
    s.split("= ")
        .nth(1)
        .expect("= value")
        .parse()
        .expect("number")
}

#[test]
fn bench_json_rows_match_the_library_and_compare_with_the_peer() {
    let stdout = common::stdout_of(
        Command::new(env!("CARGO_BIN_EXE_accelscope"))
            .args(["bench", "--scene", SCENE, "--rays", &RAYS.to_string()])
            .args(["--grid-d", "2,4", "--kd-ci", "1.5,0.3", "--format", "json"]),
        "accelscope bench",
    );
    let j: Value = serde_json::from_slice(&stdout).expect("json");
    assert_eq!(j["rays"], RAYS);
    let rows = j["results"].as_array().expect("results");
    let row = |name: &str| {
        rows.iter()
            .find(|r| r["scheme"] == name)
            .unwrap_or_else(|| panic!("no {name} row"))
    };
    for name in [
        "grid",
        "octree",
        "kdtree",
        "bvh",
        "bvh-bvh2",
        "obvhs-cwbvh",
        "obvhs-bvh2",
    ] {
        let r = row(name);
        for key in [
            "build_secs",
            "rays_per_sec_1t",
            "rays_per_sec_mt",
            "bytes_per_object",
        ] {
            let v = r[key].as_f64().unwrap_or_else(|| panic!("{name} {key}"));
            assert!(v.is_finite() && v > 0.0, "{name} {key} = {v}");
        }
    }
    assert_eq!(
        row("obvhs-cwbvh")["ratio_vs_obvhs_cwbvh"].as_f64(),
        Some(1.0)
    );
    let cw = row("obvhs-cwbvh")["rays_per_sec_1t"].as_f64().expect("cw");
    let grid = row("grid");
    let ratio = grid["ratio_vs_obvhs_cwbvh"].as_f64().expect("ratio");
    let rate = grid["rays_per_sec_1t"].as_f64().expect("rate");
    assert!(
        (ratio - rate / cw).abs() < 1e-9 * ratio,
        "{ratio} vs {}",
        rate / cw
    );
    // Our rows' n_i are the library's on the same rays (seed 1), at the reported setting.
    let cases = [
        (
            "grid",
            SchemeConfig::Grid(GridConfig {
                resolution: GridResolution::Refinement(setting(grid)),
            }),
        ),
        ("octree", SchemeConfig::Octree(OctreeConfig::default())),
        (
            "kdtree",
            SchemeConfig::KdTree(KdConfig {
                intersection_cost: setting(row("kdtree")) as f32,
                ..KdConfig::default()
            }),
        ),
        ("bvh", SchemeConfig::Bvh(BvhConfig::default())),
    ];
    for (name, cfg) in &cases {
        let got = row(name)["n_i"].as_f64().expect("n_i");
        let want = mean_n_i(cfg);
        assert!(
            (got - want).abs() < 1e-9,
            "{name}: bench n_i {got}, library {want}"
        );
    }
    // The grid's cost model across d: one entry per grid setting, in order of d; at the
    // reported grid's own setting the prediction is its fit at its mean N_I and N_S,
    // which the intercept makes equal to its measured mean.
    let across = j["grid_model_across_d"]
        .as_array()
        .expect("grid_model_across_d");
    let settings: Vec<&str> = across
        .iter()
        .map(|a| a["setting"].as_str().expect("setting"))
        .collect();
    assert_eq!(settings, ["d = 2", "d = 4"]);
    let own = across
        .iter()
        .find(|a| a["setting"] == grid["setting"])
        .expect("the reported grid's entry");
    let (p, m) = (
        own["predicted_ns"].as_f64().expect("p"),
        own["measured_ns"].as_f64().expect("m"),
    );
    assert!(m > 0.0 && (p - m).abs() < 1e-6 * m, "{p} vs {m}");
    let fit = &grid["cost_model"];
    assert!((fit["measured_ns"].as_f64().expect("measured") - m).abs() < 1e-9 * m);
    for key in ["predicted_ns", "heldout_measured_ns", "rms_error"] {
        let v = fit[key]
            .as_f64()
            .unwrap_or_else(|| panic!("grid cost_model {key}"));
        assert!(v.is_finite() && v >= 0.0, "{key} = {v}");
    }
    // The mailbox measurement: on the reported settings, without it the tests per ray
    // are the row's, and with it no more (it only skips repeated tests); spheres that
    // straddle grid cells make some of the grid's tests repeats.
    let mb = j["mailbox"].as_object().expect("mailbox");
    for name in ["grid", "octree", "kdtree", "bvh"] {
        let m = &mb[name];
        let (plain, boxed) = (
            m["n_i"].as_f64().expect("n_i"),
            m["n_i_mailbox"].as_f64().expect("n_i_mailbox"),
        );
        let row_n_i = row(name)["n_i"].as_f64().expect("row n_i");
        assert!(
            (plain - row_n_i).abs() < 1e-9,
            "{name}: {plain} vs {row_n_i}"
        );
        assert!(boxed <= plain && boxed > 0.0, "{name}: {boxed} vs {plain}");
        for key in ["rays_per_sec_1t", "rays_per_sec_1t_mailbox"] {
            let v = m[key].as_f64().unwrap_or_else(|| panic!("{name} {key}"));
            assert!(v.is_finite() && v > 0.0, "{name} {key} = {v}");
        }
    }
    assert!(mb["grid"]["n_i_mailbox"].as_f64() < mb["grid"]["n_i"].as_f64());
    // The interleaved ratios and the live update cover the four schemes.
    for key in ["ratio_vs_obvhs_cwbvh_interleaved", "live_update_ms"] {
        let m = j[key].as_object().unwrap_or_else(|| panic!("no {key}"));
        for name in ["grid", "octree", "kdtree", "bvh"] {
            let v = m[name].as_f64().unwrap_or_else(|| panic!("{key} {name}"));
            assert!(v.is_finite() && v > 0.0, "{key} {name} = {v}");
        }
    }
}
