//! Build and traversal benchmarks for every scheme, with obvhs's own BVH traversals
//! as the peer on the same rays and with the same intersection closure, and Intel
//! Embree 3 (`rtcIntersect1` and `rtcIntersect8` on a `threads=1` device) with
//! `--features embree`.
//!
//! `cargo bench --bench schemes` (all), or e.g. `cargo bench --bench schemes -- traverse`;
//! `cargo bench --features embree --bench schemes -- embree` for Embree alone.
//! Scenes are deterministic: Poisson spheres (ρ = 0.05, r = 1, seed 1) and, when
//! `../shared` is present, the Stanford bunny and the kitchen.

use accelscope::engine::geom::Ray;
use accelscope::engine::perf::{build_one_thread, trace_each};
use accelscope::engine::rays::random_rays;
use accelscope::engine::scene::poisson::{generate, PoissonParams};
use accelscope::engine::scene::{load_scene, spec::shared_dir, Scene, SceneSpec};
use accelscope::engine::schemes::{
    Accel, BuildOptions, BvhConfig, BvhKind, GridConfig, GridResolution, KdConfig, OctreeConfig,
    SchemeConfig,
};
use divan::{black_box, Bencher};
use std::sync::OnceLock;

fn main() {
    // As the binary does, so that the live-update path is timed as the app runs it.
    accelscope::engine::mem::retain_freed_memory();
    divan::main();
}

/// Each scheme at its default settings, plus the settings `accelscope bench` finds
/// fastest on this machine (grid d = 5, kd-tree with SAH intersection cost 0.3).
const SCHEMES: [&str; 7] = [
    "grid",
    "grid-d5",
    "octree",
    "kdtree",
    "kdtree-ci0.3",
    "bvh2",
    "cwbvh",
];

fn config(name: &str) -> SchemeConfig {
    match name {
        "grid" => SchemeConfig::Grid(GridConfig {
            resolution: GridResolution::Refinement(2.0),
        }),
        "grid-d5" => SchemeConfig::Grid(GridConfig {
            resolution: GridResolution::Refinement(5.0),
        }),
        "octree" => SchemeConfig::Octree(OctreeConfig::default()),
        "kdtree" => SchemeConfig::KdTree(KdConfig::default()),
        "kdtree-ci0.3" => SchemeConfig::KdTree(KdConfig {
            intersection_cost: 0.3,
            ..KdConfig::default()
        }),
        "bvh2" => SchemeConfig::Bvh(BvhConfig {
            kind: BvhKind::Bvh2,
        }),
        _ => SchemeConfig::Bvh(BvhConfig {
            kind: BvhKind::CwBvh,
        }),
    }
}

fn poisson(n: usize) -> Scene {
    generate(&PoissonParams {
        n,
        rho: 0.05,
        radius: 1.0,
        seed: 1,
    })
    .expect("valid parameters")
}

fn shared_scene(file: &str) -> Option<&'static Scene> {
    static BUNNY: OnceLock<Option<Scene>> = OnceLock::new();
    static KITCHEN: OnceLock<Option<Scene>> = OnceLock::new();
    let cell = if file.contains("bunny") {
        &BUNNY
    } else {
        &KITCHEN
    };
    cell.get_or_init(|| {
        let path = shared_dir()?.join("scenes/obj").join(file);
        if !path.exists() {
            eprintln!("skipping {file}: ../shared not found");
            return None;
        }
        load_scene(&SceneSpec::Obj(path)).ok()
    })
    .as_ref()
}

mod build {
    use super::*;

    #[divan::bench(args = SCHEMES, consts = [1_000, 10_000, 100_000, 1_000_000], sample_count = 5, sample_size = 1)]
    fn poisson_spheres<const N: usize>(bencher: Bencher, scheme: &str) {
        let scene = poisson(N);
        let cfg = config(scheme);
        bencher.bench(|| {
            build_one_thread(black_box(&scene), &cfg, &BuildOptions::default()).expect("build")
        });
    }

    #[divan::bench(args = SCHEMES, sample_count = 5, sample_size = 1)]
    fn bunny(bencher: Bencher, scheme: &str) {
        let Some(scene) = shared_scene("stanford-bunny.obj") else {
            return;
        };
        let cfg = config(scheme);
        bencher.bench(|| {
            build_one_thread(black_box(scene), &cfg, &BuildOptions::default()).expect("build")
        });
    }

    #[divan::bench(args = SCHEMES, sample_count = 5, sample_size = 1)]
    fn kitchen(bencher: Bencher, scheme: &str) {
        let Some(scene) = shared_scene("kitchen.obj") else {
            return;
        };
        let cfg = config(scheme);
        bencher.bench(|| {
            build_one_thread(black_box(scene), &cfg, &BuildOptions::default()).expect("build")
        });
    }
}

/// 100k random rays, one thread; the counter is rays.
fn traverse_ours(bencher: Bencher, scene: &Scene, scheme: &str) {
    let accel = Accel::build(scene, &config(scheme), &BuildOptions::default()).expect("build");
    let rays = random_rays(scene, 100_000, 2);
    bencher
        .counter(divan::counter::ItemsCount::new(rays.len()))
        .bench(|| trace_each(scene, &accel, &rays).expect("trace"));
}

/// obvhs's own `ray_traverse` on the tree our `bvh` scheme built (medium_build preset),
/// with our object test as the closure (`engine::perf::PeerTracer`, as `accelscope
/// bench` uses it).
fn traverse_peer(bencher: Bencher, scene: &Scene, peer: &str) {
    let kind = if peer == "obvhs-bvh2" {
        BvhKind::Bvh2
    } else {
        BvhKind::CwBvh
    };
    let accel = Accel::build(
        scene,
        &SchemeConfig::Bvh(BvhConfig { kind }),
        &BuildOptions::default(),
    )
    .expect("build");
    let Accel::Bvh(bvh) = accel else {
        unreachable!("a BVH config builds a BVH")
    };
    let peer = accelscope::engine::perf::PeerTracer::new(scene, &bvh);
    let rays: Vec<Ray> = random_rays(scene, 100_000, 2);
    bencher
        .counter(divan::counter::ItemsCount::new(rays.len()))
        .bench(|| {
            let mut tests = 0;
            for r in &rays {
                black_box(peer.trace(black_box(r), &mut tests));
            }
            tests
        });
}

mod traverse {
    use super::*;

    #[divan::bench(args = SCHEMES, consts = [1_000, 10_000, 100_000, 1_000_000], sample_count = 5)]
    fn poisson_spheres<const N: usize>(bencher: Bencher, scheme: &str) {
        traverse_ours(bencher, &poisson(N), scheme);
    }

    #[divan::bench(args = ["obvhs-bvh2", "obvhs-cwbvh"], consts = [1_000, 10_000, 100_000, 1_000_000], sample_count = 5)]
    fn poisson_spheres_obvhs<const N: usize>(bencher: Bencher, peer: &str) {
        traverse_peer(bencher, &poisson(N), peer);
    }

    #[divan::bench(args = SCHEMES, sample_count = 5)]
    fn bunny(bencher: Bencher, scheme: &str) {
        if let Some(scene) = shared_scene("stanford-bunny.obj") {
            traverse_ours(bencher, scene, scheme);
        }
    }

    #[divan::bench(args = ["obvhs-bvh2", "obvhs-cwbvh"], sample_count = 5)]
    fn bunny_obvhs(bencher: Bencher, peer: &str) {
        if let Some(scene) = shared_scene("stanford-bunny.obj") {
            traverse_peer(bencher, scene, peer);
        }
    }

    #[divan::bench(args = SCHEMES, sample_count = 5)]
    fn kitchen(bencher: Bencher, scheme: &str) {
        if let Some(scene) = shared_scene("kitchen.obj") {
            traverse_ours(bencher, scene, scheme);
        }
    }

    #[divan::bench(args = ["obvhs-bvh2", "obvhs-cwbvh"], sample_count = 5)]
    fn kitchen_obvhs(bencher: Bencher, peer: &str) {
        if let Some(scene) = shared_scene("kitchen.obj") {
            traverse_peer(bencher, scene, peer);
        }
    }
}

/// Embree over the same Poisson spheres: its build on a `threads=1` device, and 100k
/// random rays through `rtcIntersect1` and `rtcIntersect8` on one thread.
#[cfg(feature = "embree")]
mod embree {
    use super::*;
    use accelscope::engine::embree::{Device, EmbreeScene, ONE_THREAD};

    fn device() -> &'static Device {
        static DEVICE: OnceLock<Device> = OnceLock::new();
        DEVICE.get_or_init(|| Device::new(ONE_THREAD).expect("an Embree device"))
    }

    #[divan::bench(consts = [1_000, 10_000, 100_000, 1_000_000], sample_count = 5, sample_size = 1)]
    fn build_poisson_spheres<const N: usize>(bencher: Bencher) {
        let scene = poisson(N);
        bencher.bench(|| EmbreeScene::new(device(), black_box(&scene.objects)).expect("build"));
    }

    /// One ray at a time (`rtcIntersect1`), then in packets of eight
    /// (`rtcIntersect8`).
    #[divan::bench(
        consts = [1_000, 10_000, 100_000, 1_000_000],
        args = ["single", "packet8"],
        sample_count = 5
    )]
    fn traverse_poisson_spheres<const N: usize>(bencher: Bencher, how: &str) {
        let scene = poisson(N);
        let es = EmbreeScene::new(device(), &scene.objects).expect("build");
        let rays: Vec<Ray> = random_rays(&scene, 100_000, 2);
        let packets = how == "packet8";
        bencher
            .counter(divan::counter::ItemsCount::new(rays.len()))
            .bench(|| {
                if packets {
                    es.trace_each_packet8(&rays)
                } else {
                    es.trace_each(&rays)
                }
            });
    }
}

/// The app's live-update path (`app::worker::build_and_trace`):
/// rebuild the default kd-tree, then its leaves and draw data while 10k batch rays
/// are traced, on all threads.
#[divan::bench(consts = [10_000, 100_000], sample_count = 5, sample_size = 1)]
fn live_update<const N: usize>(bencher: Bencher) {
    let scene = std::sync::Arc::new(poisson(N));
    let cfg = SchemeConfig::KdTree(KdConfig::default());
    bencher.bench(|| {
        accelscope::app::worker::live_update_secs(scene.clone(), &cfg, 10_000, 3)
            .expect("live update")
    });
}
