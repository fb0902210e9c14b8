//! `accelscope bench --format json` on a small Poisson scene: every scheme and peer is
//! there, our rows' per-ray counters are what the library measures on the same rays,
//! the ratios and live-update times are real numbers, the interleaved ratios carry
//! their median and range over three scene seeds, the machine is described, and the
//! grid's cost model is carried across its settings and the mailbox's effect measured.
//! With the `embree` feature, Embree's row and ratios are there; without it, asking
//! for Embree says how to build it.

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
    // The live update covers the four schemes.
    let live = j["live_update_ms"].as_object().expect("live_update_ms");
    for name in ["grid", "octree", "kdtree", "bvh"] {
        let v = live[name].as_f64().unwrap_or_else(|| panic!("live {name}"));
        assert!(v.is_finite() && v > 0.0, "live {name} = {v}");
    }
    // Three scene seeds by default, from the spec's own: the interleaved ratios of each
    // of the four schemes are a median within its range over them.
    assert_eq!(j["scene_seeds"], serde_json::json!([2, 3, 4]));
    let by_seed = j["interleaved_by_seed"].as_array().expect("by seed");
    assert_eq!(by_seed.len(), 3);
    let m = j["ratio_vs_obvhs_cwbvh_interleaved"]
        .as_object()
        .expect("interleaved");
    for name in ["grid", "octree", "kdtree", "bvh"] {
        let (median, min, max) = spread(&m[name]);
        assert!(
            min > 0.0 && min <= median && median <= max && max.is_finite(),
            "{name}: {median} ({min}–{max})"
        );
        let each: Vec<f64> = by_seed
            .iter()
            .map(|s| {
                s["ratio_vs_obvhs_cwbvh"][name]
                    .as_f64()
                    .expect("seed ratio")
            })
            .collect();
        let lo = each.iter().copied().fold(f64::INFINITY, f64::min);
        assert_eq!(lo, min, "{name}: {each:?}");
    }
    // The machine: the CPU's SIMD flags include what the build was compiled for.
    let machine = &j["machine"];
    let flags = machine["cpu_simd_flags"].as_array().expect("cpu flags");
    for f in machine["engine_simd"].as_array().expect("engine simd") {
        assert!(flags.contains(f) || f == "neon", "{f} not in {flags:?}");
    }
    // The sphere screen's instruction set is one the CPU has, at its width.
    let screen = machine["engine_screen_simd"].as_str().expect("screen simd");
    let width = machine["engine_screen_width"]
        .as_u64()
        .expect("screen width");
    assert!(
        flags.iter().any(|f| f == screen) || screen == "scalar",
        "{screen} not in {flags:?}"
    );
    assert_eq!(width, if screen == "avx512f" { 16 } else { 4 }, "{screen}");
}

/// A ratio with several scene seeds: median, min and max.
fn spread(v: &Value) -> (f64, f64, f64) {
    let get = |k: &str| v[k].as_f64().unwrap_or_else(|| panic!("{k} of {v}"));
    (get("median"), get("min"), get("max"))
}

/// Embree's row and its ratios, on one scene seed: timings but no counters, the same
/// hits as the engine on every ray, and ratios that are numbers.
#[cfg(feature = "embree")]
#[test]
fn bench_json_has_embree_beside_obvhs() {
    let stdout = common::stdout_of(
        Command::new(env!("CARGO_BIN_EXE_accelscope"))
            .args(["bench", "--scene", SCENE, "--rays", &RAYS.to_string()])
            .args(["--schemes", "grid,bvh,embree", "--grid-d", "4"])
            .args(["--scene-seeds", "5", "--format", "json"]),
        "accelscope bench --schemes grid,bvh,embree",
    );
    let j: Value = serde_json::from_slice(&stdout).expect("json");
    assert_eq!(j["scene"], "poisson:n=3000,rho=0.05,r=1,seed=5");
    let rows = j["results"].as_array().expect("results");
    let row = |name: &str| {
        rows.iter()
            .find(|r| r["scheme"] == name)
            .unwrap_or_else(|| panic!("no {name} row"))
    };
    let em = row("embree");
    // Its packets of eight: the same fields, over the same build.
    let packets = row("embree-packet8");
    for r in [em, packets] {
        assert!(r["n_i"].is_null() && r["n_s"].is_null(), "{r}");
        for key in [
            "build_secs",
            "rays_per_sec_1t",
            "rays_per_sec_mt",
            "bytes_per_object",
        ] {
            let v = r[key]
                .as_f64()
                .unwrap_or_else(|| panic!("{} {key}", r["scheme"]));
            assert!(v.is_finite() && v > 0.0, "{} {key} = {v}", r["scheme"]);
        }
    }
    assert_eq!(packets["build_secs"], em["build_secs"]);
    // Embree's structure holds at least its 16-byte spheres.
    assert!(em["bytes_per_object"].as_f64() >= Some(16.0));
    assert_eq!(em["ratio_vs_embree"].as_f64(), Some(1.0));
    let grid = row("grid");
    let want = grid["rays_per_sec_1t"].as_f64().expect("grid")
        / em["rays_per_sec_1t"].as_f64().expect("embree");
    let got = grid["ratio_vs_embree"].as_f64().expect("grid ratio");
    assert!((got - want).abs() < 1e-9 * want, "{got} vs {want}");
    for (key, names) in [
        (
            "ratio_vs_embree_interleaved",
            ["grid", "bvh", "obvhs-cwbvh", "embree-packet8"],
        ),
        (
            "ratio_vs_obvhs_cwbvh_interleaved",
            ["grid", "bvh", "embree", "embree-packet8"],
        ),
    ] {
        let m = j[key].as_object().unwrap_or_else(|| panic!("no {key}"));
        for name in names {
            let v = m[name].as_f64().unwrap_or_else(|| panic!("{key} {name}"));
            assert!(v.is_finite() && v > 0.0, "{key} {name} = {v}");
        }
    }
    let hits = &j["interleaved_by_seed"][0]["embree_hits"];
    assert_eq!(hits["rays"], RAYS, "{hits}");
    assert!(hits["hits"].as_u64() > Some(0), "{hits}");
    let e = &j["machine"]["embree"];
    assert_eq!(e["config"], "threads=1");
    assert!(e["inferred_isa"].is_string(), "{e}");
    assert_eq!(e["ftz_daz"], cfg!(target_arch = "x86_64"), "{e}");
}

/// Without the feature, asking for Embree fails and says how to get it.
#[cfg(not(feature = "embree"))]
#[test]
fn bench_without_the_feature_says_how_to_get_embree() {
    let out = Command::new(env!("CARGO_BIN_EXE_accelscope"))
        .args([
            "bench",
            "--scene",
            SCENE,
            "--rays",
            "100",
            "--schemes",
            "embree",
        ])
        .output()
        .expect("run accelscope");
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("--features embree"), "{err}");
}

/// `ACCELSCOPE_SCREEN=baseline` keeps the sphere screen four wide on any CPU, bench says
/// so, the counters are the library's (the screen decides no count), and `trace` exports
/// the same hits, distances and counters, byte for byte, with either width.
#[test]
fn the_baseline_screen_is_reported_and_counts_the_same() {
    let stdout = common::stdout_of(
        Command::new(env!("CARGO_BIN_EXE_accelscope"))
            .env(accelscope::engine::simd::SCREEN_ENV, "baseline")
            .args(["bench", "--scene", SCENE, "--rays", &RAYS.to_string()])
            .args([
                "--schemes",
                "grid,kdtree",
                "--grid-d",
                "4",
                "--kd-ci",
                "0.3",
            ])
            .args(["--scene-seeds", "2", "--format", "json"]),
        "ACCELSCOPE_SCREEN=baseline accelscope bench",
    );
    let j: Value = serde_json::from_slice(&stdout).expect("json");
    let machine = &j["machine"];
    assert_eq!(machine["engine_screen_width"], 4, "{machine}");
    assert_ne!(machine["engine_screen_simd"], "avx512f", "{machine}");
    let rows = j["results"].as_array().expect("results");
    for (name, cfg) in [
        (
            "grid",
            SchemeConfig::Grid(GridConfig {
                resolution: GridResolution::Refinement(4.0),
            }),
        ),
        (
            "kdtree",
            SchemeConfig::KdTree(KdConfig {
                intersection_cost: 0.3,
                ..KdConfig::default()
            }),
        ),
    ] {
        let row = rows.iter().find(|r| r["scheme"] == name).expect(name);
        let n_i = row["n_i"].as_f64().expect("n_i");
        assert!((n_i - mean_n_i(&cfg)).abs() < 1e-9, "{name}: {n_i}");
    }
    let dir = std::env::temp_dir().join(format!("accelscope-screen-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("temp dir");
    for scheme in ["grid", "kdtree", "bvh"] {
        let export = |screen: Option<&str>| {
            let out = dir.join(format!("{scheme}-{}.csv", screen.unwrap_or("default")));
            let mut cmd = Command::new(env!("CARGO_BIN_EXE_accelscope"));
            if let Some(v) = screen {
                cmd.env(accelscope::engine::simd::SCREEN_ENV, v);
            } else {
                cmd.env_remove(accelscope::engine::simd::SCREEN_ENV);
            }
            cmd.args(["trace", "--scene", SCENE, "--scheme", scheme])
                .args(["--rays", &RAYS.to_string(), "--out"])
                .arg(&out);
            common::stdout_of(&mut cmd, "accelscope trace");
            std::fs::read_to_string(&out).expect("per-ray csv")
        };
        let (wide, four) = (export(None), export(Some("baseline")));
        assert_eq!(
            wide.lines().count(),
            RAYS + 1,
            "{scheme}: header and one row a ray"
        );
        let hits = wide
            .lines()
            .skip(1)
            .filter(|l| l.split(',').nth(7) == Some("1"));
        assert!(hits.count() > RAYS / 2, "{scheme}: too few hits to compare");
        assert!(
            wide == four,
            "{scheme}: the two screen widths trace differently"
        );
    }
    std::fs::remove_dir_all(&dir).ok();
}
