//! Resource guards and bounded loops.
//!
//! - Oversize requests (10^12 spheres, a 10^5-cube grid, an octree that explodes) are
//!   refused quickly, in the library and through the binary. A counting allocator shows
//!   that the refusals come before any large allocation is attempted.
//! - NaN or infinite rays are errors at construction; odd ray ranges, long traversals
//!   and the deepest trees finish without hanging or overflowing a stack; the step
//!   bound itself fires.

use accelscope::engine::geom::{Ray, RayError};
use accelscope::engine::object::Object;
use accelscope::engine::rng::Pcg32;
use accelscope::engine::scene::{load_scene, Scene, SceneError, SceneSpec};
use accelscope::engine::schemes::kdtree::MAX_KD_DEPTH;
use accelscope::engine::schemes::octree::MAX_OCTREE_DEPTH;
use accelscope::engine::schemes::{
    grid::MAX_GRID_AXIS, Accel, BuildError, BuildOptions, BvhConfig, BvhKind, GridConfig,
    GridResolution, KdConfig, KdSplit, OctreeConfig, SchemeConfig,
};
use accelscope::engine::trace::{NoSink, TraceError, Tracer};
use glam::Vec3;
use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Mutex;
use std::time::{Duration, Instant};

/// The system allocator, remembering the largest single request since the last reset.
struct Counting;

static LARGEST: AtomicUsize = AtomicUsize::new(0);

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        LARGEST.fetch_max(layout.size(), Ordering::Relaxed);
        // SAFETY: forwarded unchanged to the system allocator.
        unsafe { System.alloc(layout) }
    }
    unsafe fn alloc_zeroed(&self, layout: Layout) -> *mut u8 {
        LARGEST.fetch_max(layout.size(), Ordering::Relaxed);
        // SAFETY: forwarded unchanged to the system allocator.
        unsafe { System.alloc_zeroed(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        // SAFETY: `ptr` came from `System` with this layout.
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        LARGEST.fetch_max(new_size, Ordering::Relaxed);
        // SAFETY: forwarded unchanged to the system allocator.
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static ALLOCATOR: Counting = Counting;

/// Tests that measure allocations run one at a time, so that they see only their own.
static SERIAL: Mutex<()> = Mutex::new(());

/// Runs `f`, returning its value, its wall time and the largest allocation it made.
fn measured<T>(f: impl FnOnce() -> T) -> (T, Duration, usize) {
    LARGEST.store(0, Ordering::Relaxed);
    let start = Instant::now();
    let v = f();
    (v, start.elapsed(), LARGEST.load(Ordering::Relaxed))
}

const MIB: usize = 1 << 20;

fn spheres(n: usize, half: f32, r: f32, seed: u64) -> Scene {
    let mut rng = Pcg32::new(seed, 9);
    let objects = (0..n)
        .map(|_| Object::Sphere {
            center: rng.in_box(Vec3::splat(-half), Vec3::splat(half)),
            radius: r,
        })
        .collect();
    Scene::from_objects("guard spheres", objects)
}

// ---------------------------------------------------------------------------------
// Resource guards, in the library

#[test]
fn a_trillion_spheres_are_refused_before_allocating() {
    let _serial = SERIAL.lock().unwrap_or_else(|e| e.into_inner());
    for spec in ["poisson:n=1000000000000", "triangles:n=1e15"] {
        let (r, secs, largest) = measured(|| {
            let spec: SceneSpec = spec.parse().expect("a valid spec");
            load_scene(&spec)
        });
        match r {
            Err(SceneError::TooLarge(msg)) => assert!(msg.contains("use a smaller n"), "{msg}"),
            other => panic!("{spec}: expected TooLarge, got {:?}", other.map(|s| s.name)),
        }
        assert!(secs < Duration::from_millis(200), "{spec}: {secs:?}");
        assert!(largest < MIB, "{spec}: allocated {largest} bytes");
    }
}

#[test]
fn a_grid_of_ten_to_the_fifth_per_axis_is_refused_before_allocating() {
    let _serial = SERIAL.lock().unwrap_or_else(|e| e.into_inner());
    let scene = spheres(100, 10.0, 1.0, 1);
    for (res, range) in [
        ([100_000u32; 3], true),
        ([0, 4, 4], true),
        ([MAX_GRID_AXIS; 3], false),
    ] {
        let cfg = SchemeConfig::Grid(GridConfig {
            resolution: GridResolution::Explicit(res),
        });
        let (r, secs, largest) =
            measured(|| Accel::build(&scene, &cfg, &BuildOptions::default()).map(|_| ()));
        match (r, range) {
            // Out of 1..=MAX_GRID_AXIS: a parameter error naming the axis.
            (Err(BuildError::InvalidParameter(msg)), true) => {
                assert!(
                    msg.contains("on axis x") && msg.contains("expected 1..="),
                    "{msg}"
                )
            }
            // In range but 2^42 cells: over any memory limit.
            (Err(BuildError::TooLarge { needed_mib, .. }), false) => assert!(needed_mib > 1 << 20),
            (other, _) => panic!("{res:?}: expected a refusal, got {other:?}"),
        }
        assert!(secs < Duration::from_millis(200), "{res:?}: {secs:?}");
        assert!(largest < MIB, "{res:?}: allocated {largest} bytes");
    }
    // Refinement and Woo rules that ask for absurd resolutions are refused the same way.
    for resolution in [GridResolution::Refinement(1e-9), GridResolution::Woo(1e12)] {
        let cfg = SchemeConfig::Grid(GridConfig { resolution });
        let (r, secs, largest) =
            measured(|| Accel::build(&scene, &cfg, &BuildOptions::default()).map(|_| ()));
        assert!(r.is_err(), "{resolution:?}: built");
        assert!(
            secs < Duration::from_millis(200),
            "{resolution:?}: {secs:?}"
        );
        assert!(largest < MIB, "{resolution:?}: allocated {largest} bytes");
    }
}

#[test]
fn an_exploding_octree_is_refused_at_the_memory_limit() {
    let _serial = SERIAL.lock().unwrap_or_else(|e| e.into_inner());
    let limit = 16 * MIB as u64;
    let opts = BuildOptions {
        memory_limit: limit,
        ..Default::default()
    };
    let cases = [
        // §4.2's refine-to-min on many spheres, to the deepest level allowed.
        (
            "refine_to_min to depth 20 on 5000 spheres",
            spheres(5000, 20.0, 1.0, 2),
            OctreeConfig {
                max_depth: MAX_OCTREE_DEPTH,
                refine_to_min: true,
                ..Default::default()
            },
        ),
        // Objects that share a point are in all 8 children at every depth; refined to
        // the minimum cell, as asked, they fill every cell down to depth 20.
        (
            "20 coincident spheres refined to depth 20",
            Scene::from_objects(
                "coincident",
                vec![
                    Object::Sphere {
                        center: Vec3::ONE,
                        radius: 1.0
                    };
                    20
                ],
            ),
            OctreeConfig {
                max_depth: MAX_OCTREE_DEPTH,
                refine_to_min: true,
                ..Default::default()
            },
        ),
    ];
    for (what, scene, cfg) in cases {
        let (r, secs, largest) =
            measured(|| Accel::build(&scene, &SchemeConfig::Octree(cfg), &opts).map(|_| ()));
        match r {
            Err(e @ BuildError::TooLarge { .. }) => {
                let msg = e.to_string();
                assert!(
                    msg.contains("octree") && msg.contains("--memory-limit-mib"),
                    "{msg}"
                );
            }
            other => panic!("{what}: expected TooLarge, got {other:?}"),
        }
        assert!(secs < Duration::from_secs(2), "{what}: {secs:?}");
        // Growth stops near the limit: no single buffer much beyond it.
        assert!(
            largest < 4 * limit as usize,
            "{what}: allocated {largest} bytes"
        );
        println!("{what}: refused in {:.3} s", secs.as_secs_f64());
    }
}

#[test]
fn out_of_range_tree_depths_are_parameter_errors() {
    let scene = spheres(50, 10.0, 1.0, 3);
    let octree = SchemeConfig::Octree(OctreeConfig {
        max_depth: 100,
        ..Default::default()
    });
    let kd = SchemeConfig::KdTree(KdConfig {
        max_depth: Some(100),
        ..Default::default()
    });
    for cfg in [octree, kd] {
        match Accel::build(&scene, &cfg, &BuildOptions::default()) {
            Err(BuildError::InvalidParameter(msg)) => {
                assert!(
                    msg.contains("max depth 100") && msg.contains("expected 0..="),
                    "{msg}"
                )
            }
            other => panic!("{cfg:?}: expected InvalidParameter, got {other:?}"),
        }
    }
}

#[test]
fn a_bvh_over_the_memory_limit_is_refused() {
    let scene = spheres(2000, 10.0, 1.0, 4);
    let opts = BuildOptions {
        memory_limit: 1,
        ..Default::default()
    };
    for kind in [BvhKind::Bvh2, BvhKind::CwBvh] {
        let cfg = SchemeConfig::Bvh(BvhConfig { kind });
        assert!(matches!(
            Accel::build(&scene, &cfg, &opts),
            Err(BuildError::TooLarge { .. })
        ));
    }
}

// ---------------------------------------------------------------------------------
// Resource guards, through the binary

/// Runs the binary; returns its status, stderr and wall time (killed after 10 s).
fn run_binary(args: &[&str]) -> (Option<i32>, String, Duration) {
    let start = Instant::now();
    let mut child = std::process::Command::new(env!("CARGO_BIN_EXE_accelscope"))
        .args(args)
        .stdin(std::process::Stdio::null())
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .expect("spawn accelscope");
    let mut stderr = child.stderr.take().expect("stderr");
    let reader = std::thread::spawn(move || {
        let mut s = String::new();
        let _ = std::io::Read::read_to_string(&mut stderr, &mut s);
        s
    });
    let status = loop {
        if let Some(s) = child.try_wait().expect("wait") {
            break s;
        }
        if start.elapsed() > Duration::from_secs(10) {
            let _ = child.kill();
            break child.wait().expect("wait after kill");
        }
        std::thread::sleep(Duration::from_millis(2));
    };
    (
        status.code(),
        reader.join().expect("stderr reader"),
        start.elapsed(),
    )
}

#[test]
fn the_binary_refuses_oversize_requests_quickly() {
    for (args, want) in [
        (
            &["stats", "--scene", "poisson:n=1000000000000"][..],
            "use a smaller n",
        ),
        (
            &[
                "stats",
                "--scheme",
                "grid",
                "--resolution",
                "100000,100000,100000",
                "--scene",
                "poisson:n=100",
            ][..],
            "grid resolution 100000 on axis x",
        ),
        (
            &[
                "stats",
                "--scheme",
                "grid",
                "--resolution",
                "16384,16384,16384",
                "--scene",
                "poisson:n=100",
            ][..],
            "the grid would need about",
        ),
        (
            &[
                "stats",
                "--scheme",
                "octree",
                "--max-depth",
                "20",
                "--refine-to-min",
                "--memory-limit-mib",
                "16",
                "--scene",
                "poisson:n=5000",
            ][..],
            "the octree would need about",
        ),
    ] {
        let (status, stderr, secs) = run_binary(args);
        assert_eq!(status, Some(2), "{args:?}: {stderr}");
        assert!(stderr.contains(want), "{args:?}: {stderr}");
        assert_eq!(stderr.lines().count(), 1, "{args:?}: {stderr}");
        assert!(secs < Duration::from_secs(2), "{args:?}: {secs:?}");
    }
}

/// Twenty spheres packed into a box far smaller than one of them overlap every cell at
/// every depth. Under the default leaf rule the octree stops after `USELESS_SPLITS`
/// splits that part nothing, instead of growing to gigabytes towards depth 20.
#[test]
fn an_octree_over_coincident_spheres_stops_splitting_at_once() {
    let (status, stderr, secs) = run_binary(&[
        "stats",
        "--scheme",
        "octree",
        "--max-depth",
        "20",
        "--scene",
        "poisson:n=20,rho=1e30",
        "--rays",
        "10",
    ]);
    assert_eq!(status, Some(0), "{stderr}");
    assert!(secs < Duration::from_secs(2), "{secs:?}");
}

// ---------------------------------------------------------------------------------
// Bounded loops and degenerate rays

#[test]
fn nan_and_infinite_rays_are_errors() {
    let bad = [f32::NAN, f32::INFINITY, f32::NEG_INFINITY];
    for x in bad {
        for axis in 0..3 {
            let mut v = Vec3::ONE;
            v[axis] = x;
            assert!(matches!(
                Ray::new(v, Vec3::X),
                Err(RayError::NonFiniteOrigin(_))
            ));
            assert!(matches!(
                Ray::new(Vec3::ZERO, v),
                Err(RayError::NonFiniteDirection(_))
            ));
        }
    }
    for zero in [Vec3::ZERO, Vec3::new(-0.0, 0.0, -0.0)] {
        assert!(matches!(
            Ray::new(Vec3::ZERO, zero),
            Err(RayError::ZeroDirection(_))
        ));
    }
    // The largest finite components are fine: normalised in f64.
    let r = Ray::new(Vec3::ZERO, Vec3::splat(f32::MAX)).expect("finite");
    assert!((r.dir.length() - 1.0).abs() < 1e-6);
}

fn every_scheme() -> Vec<SchemeConfig> {
    vec![
        SchemeConfig::Grid(GridConfig::default()),
        SchemeConfig::Grid(GridConfig {
            resolution: GridResolution::Woo(2.0),
        }),
        SchemeConfig::Octree(OctreeConfig::default()),
        SchemeConfig::Octree(OctreeConfig {
            max_depth: 5,
            refine_to_min: true,
            ..Default::default()
        }),
        SchemeConfig::KdTree(KdConfig::default()),
        SchemeConfig::KdTree(KdConfig {
            split: KdSplit::Extrema,
            ..Default::default()
        }),
        SchemeConfig::Bvh(BvhConfig {
            kind: BvhKind::Bvh2,
        }),
        SchemeConfig::Bvh(BvhConfig {
            kind: BvhKind::CwBvh,
        }),
    ]
}

/// Many copies of one object (here 20 000 of one triangle, beside 300 spheres) build
/// shallow trees in every scheme, where they once made the BVH a chain 10⁴ deep (PLOC
/// merging equal boxes one pair per pass, O(n²)) and the octree split them down to its
/// maximum depth: the octree stops after `USELESS_SPLITS` splits that part nothing, the
/// BVH gives obvhs each box once. Every ray still finds brute force's hit.
#[test]
fn coincident_objects_build_shallow_trees() {
    use accelscope::engine::schemes::brute;
    // The spheres keep to one corner: a node that holds spheres too is parted by its
    // split, and the copies there go down to the maximum depth as the leaf rule says.
    let mut rng = Pcg32::new(8, 8);
    let mut objects: Vec<Object> = (0..300)
        .map(|_| Object::Sphere {
            center: rng.in_box(Vec3::splat(6.0), Vec3::splat(18.0)),
            radius: 1.0,
        })
        .collect();
    let tri = Object::Triangle([
        Vec3::ZERO,
        Vec3::new(3.0, 0.0, 0.0),
        Vec3::new(0.0, 3.0, 1.0),
    ]);
    objects.extend(std::iter::repeat_n(tri, 20_000));
    let scene = Scene::from_objects("coincident", objects);
    let mut rng = Pcg32::new(9, 9);
    let rays: Vec<Ray> = (0..200)
        .map(|i| {
            let o = rng.in_box(Vec3::splat(-15.0), Vec3::splat(15.0));
            // Every other ray is aimed at the triangle, so the copies are tested.
            let d = if i % 2 == 0 {
                (Vec3::new(1.0, 1.0, 0.3) - o).normalize()
            } else {
                rng.on_sphere()
            };
            Ray::new(o, d).expect("ray")
        })
        .collect();
    for cfg in every_scheme() {
        if matches!(cfg, SchemeConfig::Octree(c) if c.refine_to_min) {
            continue; // The minimum cell everywhere is what it asks for.
        }
        let accel = Accel::build(&scene, &cfg, &BuildOptions::default()).expect("build");
        let stats = accel.stats();
        // A chain would be thousands deep.
        assert!(stats.max_depth <= 48, "{cfg:?}: depth {}", stats.max_depth);
        // Each copy sits in a handful of leaves, not in every leaf of a deep tree (the
        // grid's cells are as many as its resolution rule makes them).
        assert!(
            matches!(cfg, SchemeConfig::Grid(_)) || stats.references < 40 * 20_000,
            "{cfg:?}: {} references",
            stats.references
        );
        for ray in &rays {
            let got = accel.trace(&scene.objects, ray, None).expect("trace").hit;
            let want = brute::closest_hit(&scene.objects, ray);
            assert_eq!(got.map(|h| h.t), want.map(|h| h.t), "{cfg:?}");
        }
    }
}

/// Rays whose range is NaN, infinite, inverted or empty finish at once, with no hit
/// outside the range, in every scheme.
#[test]
fn odd_ray_ranges_finish_without_hanging() {
    let scene = spheres(400, 12.0, 1.0, 5);
    let ranges = [
        (f32::NAN, f32::NAN),
        (0.0, f32::NAN),
        (f32::NAN, f32::INFINITY),
        (f32::INFINITY, f32::INFINITY),
        (f32::NEG_INFINITY, f32::INFINITY),
        (5.0, 1.0),
        (3.0, 3.0),
        (0.0, 0.0),
        (-10.0, -1.0),
    ];
    let mut rng = Pcg32::new(7, 7);
    for cfg in every_scheme() {
        let accel = Accel::build(&scene, &cfg, &BuildOptions::default()).expect("build");
        let start = Instant::now();
        for _ in 0..200 {
            let o = rng.in_box(Vec3::splat(-15.0), Vec3::splat(15.0));
            let d = rng.on_sphere();
            for (t_min, t_max) in ranges {
                let ray = Ray::with_range(o, d, t_min, t_max).expect("finite origin and direction");
                match accel.trace(&scene.objects, &ray, None) {
                    Ok(out) => {
                        if let Some(h) = out.hit {
                            assert!(
                                h.t >= t_min && h.t <= t_max,
                                "{cfg:?}: hit at {} outside [{t_min}, {t_max}]",
                                h.t
                            );
                        }
                    }
                    // A bounded loop that gave up is acceptable; a hang is not.
                    Err(e) => panic!("{cfg:?} range [{t_min}, {t_max}]: {e}"),
                }
            }
        }
        assert!(start.elapsed() < Duration::from_secs(5), "{cfg:?}");
    }
}

/// The step bound fires: a tracer with a bound of 3 refuses the fourth step.
#[test]
fn the_step_bound_stops_a_loop() {
    let objects: Vec<Object> = Vec::new();
    let ray = Ray::new(Vec3::ZERO, Vec3::X).expect("valid");
    let mut tr = Tracer::new(&objects, ray, None, NoSink);
    tr.set_step_bound(3);
    for _ in 0..3 {
        tr.step().expect("within the bound");
    }
    assert_eq!(tr.step(), Err(TraceError::StepBound(3)));
    assert_eq!(
        TraceError::StepBound(3).to_string(),
        "traversal exceeded its step bound of 3 steps"
    );
}

/// The longest honest traversals stay inside each scheme's own bound: a ray along a
/// 16384-cell row of a grid, and rays through the deepest octree and kd-tree allowed.
#[test]
fn long_traversals_stay_within_their_step_bounds() {
    // A grid row of MAX_GRID_AXIS cells, crossed end to end, also diagonally.
    let row: Vec<Object> = (0..64)
        .map(|i| Object::Sphere {
            center: Vec3::new(i as f32 * 4.0, 0.0, 0.0),
            radius: 0.01,
        })
        .collect();
    let scene = Scene::from_objects("row", row);
    let cfg = SchemeConfig::Grid(GridConfig {
        resolution: GridResolution::Explicit([MAX_GRID_AXIS, 1, 1]),
    });
    let grid = Accel::build(&scene, &cfg, &BuildOptions::default()).expect("grid");
    for d in [
        Vec3::X,
        Vec3::new(1.0, 1e-7, -1e-7),
        Vec3::new(1.0, 0.0, 1e-30),
    ] {
        let ray = Ray::new(Vec3::new(-1.0, 0.5, 0.0), d).expect("valid");
        let out = grid
            .trace(&scene.objects, &ray, None)
            .expect("within the bound");
        assert!(out.counters.n_s <= MAX_GRID_AXIS);
    }
    // Two tiny spheres a little apart, far from a third: the octree and the kd-tree
    // split down to about the maximum depth to separate them.
    let (a, b) = (Vec3::ZERO, Vec3::new(2.5e-4, 0.0, 0.0));
    let pair = Scene::from_objects(
        "pair",
        vec![
            Object::Sphere {
                center: a,
                radius: 1e-4,
            },
            Object::Sphere {
                center: b,
                radius: 1e-4,
            },
            Object::Sphere {
                center: Vec3::new(40.0, 40.0, 40.0),
                radius: 0.5,
            },
        ],
    );
    let deep = [
        SchemeConfig::Octree(OctreeConfig {
            max_depth: MAX_OCTREE_DEPTH,
            leaf_size: 1,
            ..Default::default()
        }),
        SchemeConfig::KdTree(KdConfig {
            max_depth: Some(MAX_KD_DEPTH),
            leaf_size: 1,
            split: KdSplit::Extrema,
            ..Default::default()
        }),
        SchemeConfig::KdTree(KdConfig {
            max_depth: Some(MAX_KD_DEPTH),
            ..Default::default()
        }),
    ];
    let mut rng = Pcg32::new(11, 11);
    for cfg in deep {
        let opts = BuildOptions {
            memory_limit: 512 << 20,
            ..Default::default()
        };
        let accel = Accel::build(&pair, &cfg, &opts).expect("deep tree");
        let depth = accel.stats().max_depth;
        for _ in 0..2000 {
            let o = rng.in_box(Vec3::splat(-1e-3), Vec3::splat(1e-3));
            let d = match rng.below(4) {
                0 => rng.on_sphere(),
                1 => (a + b) * 0.5 - o,
                2 => a - o,
                _ => Vec3::X,
            };
            let ray = Ray::new(o, d).expect("valid");
            if let Err(e) = accel.trace(&pair.objects, &ray, None) {
                panic!("{cfg:?} (depth {depth}): {e} for {ray:?}");
            }
        }
        println!("{cfg:?}: depth {depth}, 2000 rays within the bound");
    }
}

/// `trace`'s outputs appear together and whole, or not at all: a failing output
/// leaves no other output behind and replaces nothing, and two outputs naming one
/// file are refused before anything is traced.
#[test]
fn trace_outputs_are_all_or_none() {
    let dir = std::env::temp_dir().join(format!("accelscope-trace-outputs-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).expect("temp dir");
    let path = |name: &str| dir.join(name).display().to_string();
    let listing = || {
        let mut v: Vec<String> = std::fs::read_dir(&dir)
            .expect("read dir")
            .map(|e| e.expect("entry").file_name().to_string_lossy().into_owned())
            .collect();
        v.sort();
        v
    };
    let base = ["trace", "--rays", "200", "--scene", "poisson:n=50,seed=2"];
    std::fs::write(dir.join("rays.csv"), "kept\n").expect("old rays file");
    // The cells go to a folder that does not exist: no rays file is written either,
    // and the old one stays.
    let (rays, missing) = (path("rays.csv"), path("no/such/cells.csv"));
    let args: Vec<&str> = base
        .iter()
        .copied()
        .chain(["--out", &rays, "--cells", &missing])
        .collect();
    let (code, stderr, _) = run_binary(&args);
    assert_eq!(code, Some(2), "{stderr}");
    assert!(stderr.contains("cells.csv: cannot create"), "{stderr}");
    assert_eq!(listing(), ["rays.csv"]);
    assert_eq!(
        std::fs::read_to_string(dir.join("rays.csv")).expect("rays"),
        "kept\n"
    );
    // One file named by three outputs.
    let x = path("x.csv");
    let args: Vec<&str> = base
        .iter()
        .copied()
        .chain(["--out", &x, "--cells", &x, "--objects", &x])
        .collect();
    let (code, stderr, _) = run_binary(&args);
    assert_eq!(code, Some(2), "{stderr}");
    assert!(stderr.contains("named by two outputs"), "{stderr}");
    assert_eq!(listing(), ["rays.csv"]);
    // All three, written whole.
    let (cells, objects) = (path("cells.csv"), path("objects.csv"));
    let args: Vec<&str> = base
        .iter()
        .copied()
        .chain(["--out", &rays, "--cells", &cells, "--objects", &objects])
        .collect();
    let (code, stderr, _) = run_binary(&args);
    assert_eq!(code, Some(0), "{stderr}");
    assert_eq!(listing(), ["cells.csv", "objects.csv", "rays.csv"]);
    let text = std::fs::read_to_string(dir.join("rays.csv")).expect("rays");
    assert_eq!(text.lines().count(), 201, "a header and 200 rays");
    let _ = std::fs::remove_dir_all(&dir);
}

/// A fifo given as the scene, the rays file or an OBJ's material library is refused
/// at once instead of blocking forever.
#[test]
#[cfg(unix)]
fn fifos_are_refused_instead_of_blocking() {
    let dir = std::env::temp_dir().join(format!("accelscope-fifos-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).expect("temp dir");
    for name in ["scene.nff", "rays.csv", "lib.mtl"] {
        let ok = std::process::Command::new("mkfifo")
            .arg(dir.join(name))
            .status()
            .is_ok_and(|s| s.success());
        if !ok {
            eprintln!("skipped: mkfifo is not available");
            return;
        }
    }
    std::fs::write(
        dir.join("mesh.obj"),
        "mtllib lib.mtl\nv 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n",
    )
    .expect("obj");
    let p = |n: &str| dir.join(n).display().to_string();
    let (scene, rays, mesh) = (p("scene.nff"), p("rays.csv"), p("mesh.obj"));
    for (args, code, want) in [
        (
            vec!["stats", "--scene", scene.as_str()],
            2,
            "is not a regular file (a fifo)",
        ),
        (
            vec![
                "stats",
                "--scene",
                "poisson:n=20",
                "--rays-file",
                rays.as_str(),
            ],
            2,
            "is not a regular file (a fifo)",
        ),
        (
            vec!["stats", "--rays", "20", "--scene", mesh.as_str()],
            0,
            "material library 'lib.mtl' not used",
        ),
    ] {
        let (got, stderr, took) = run_binary(&args);
        assert_eq!(got, Some(code), "{args:?}: {stderr}");
        assert!(stderr.contains(want), "{args:?}: {stderr}");
        assert!(took < Duration::from_secs(5), "{args:?} took {took:?}");
    }
    let _ = std::fs::remove_dir_all(&dir);
}
