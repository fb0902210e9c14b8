//! Shared helpers for the integration tests: deterministic scenes and hard rays, and
//! the reproduction document whose prose they hold to its data.
#![allow(dead_code)]

use accelscope::engine::geom::{Aabb, Ray};
use accelscope::engine::object::Object;
use accelscope::engine::rng::Pcg32;
use accelscope::engine::scene::Scene;
use accelscope::engine::schemes::{
    BvhConfig, BvhKind, GridConfig, GridResolution, KdConfig, KdSplit, OctreeConfig, SchemeConfig,
};
use glam::Vec3;

/// Poisson-like spheres: n centres uniform in a cube of volume n/rho.
pub fn spheres(n: usize, rho: f32, r: f32, seed: u64) -> Scene {
    let mut rng = Pcg32::new(seed, 11);
    let h = Vec3::splat((n as f32 / rho).cbrt() * 0.5);
    let objects = (0..n)
        .map(|_| Object::Sphere {
            center: rng.in_box(-h, h),
            radius: r,
        })
        .collect();
    Scene::from_objects("test-spheres", objects)
}

/// Random triangles of diameter about `size` with centroids in a cube of volume n/rho.
pub fn triangles(n: usize, rho: f32, size: f32, seed: u64) -> Scene {
    let mut rng = Pcg32::new(seed, 12);
    let h = Vec3::splat((n as f32 / rho).cbrt() * 0.5);
    let objects = (0..n)
        .map(|_| {
            let c = rng.in_box(-h, h);
            Object::Triangle([
                c + rng.on_sphere() * size * 0.5,
                c + rng.on_sphere() * size * 0.5,
                c + rng.on_sphere() * size * 0.5,
            ])
        })
        .collect();
    Scene::from_objects("test-triangles", objects)
}

/// The hard rays: random ones from a box 20% larger than the scene, axis-parallel
/// ones, ones starting on grid planes and at object centres, and ones from outside.
pub fn hard_rays(scene: &Scene, n: usize, seed: u64, planes: &[Aabb]) -> Vec<Ray> {
    let mut rng = Pcg32::new(seed, 13);
    let b = scene.bounds;
    let c = b.center();
    let e = b.extent() * 0.6;
    let mut rays = Vec::with_capacity(n);
    let axes = [Vec3::X, -Vec3::X, Vec3::Y, -Vec3::Y, Vec3::Z, -Vec3::Z];
    while rays.len() < n {
        let kind = rays.len() % 6;
        let mut o = rng.in_box(c - e, c + e);
        let mut d = rng.on_sphere();
        match kind {
            0 => {}
            1 => d = axes[rng.below(6) as usize],
            2 if !planes.is_empty() => {
                // Start exactly on a face, edge or corner of some leaf.
                let cell = planes[rng.below(planes.len() as u32) as usize];
                for a in 0..3 {
                    match rng.below(3) {
                        0 => o[a] = cell.min[a],
                        1 => o[a] = cell.max[a],
                        _ => {}
                    }
                }
                if rng.below(2) == 0 {
                    d = axes[rng.below(6) as usize];
                }
            }
            3 if !scene.objects.is_empty() => {
                // Start inside (at the centre of) an object.
                let ob = scene.objects[rng.below(scene.objects.len() as u32) as usize].bounds();
                o = ob.center();
            }
            4 => {
                // From outside the scene box, aimed at a point inside.
                let target = rng.in_box(b.min, b.max);
                o = c + rng.on_sphere() * b.extent().length() * 1.5;
                d = target - o;
            }
            _ => {
                // Direction components of ±0 and tiny magnitudes.
                d[rng.below(3) as usize] = if rng.below(2) == 0 { 0.0 } else { -0.0 };
                if rng.below(2) == 0 {
                    d[rng.below(3) as usize] = 1e-30;
                }
            }
        }
        if let Ok(r) = Ray::new(o, d) {
            rays.push(r);
        }
    }
    rays
}

/// Every scheme configuration the tests cover.
pub fn all_configs() -> Vec<SchemeConfig> {
    vec![
        SchemeConfig::Grid(GridConfig {
            resolution: GridResolution::Refinement(2.0),
        }),
        SchemeConfig::Grid(GridConfig {
            resolution: GridResolution::Explicit([7, 5, 3]),
        }),
        SchemeConfig::Grid(GridConfig {
            resolution: GridResolution::Woo(1.0),
        }),
        SchemeConfig::Octree(OctreeConfig::default()),
        SchemeConfig::Octree(OctreeConfig {
            refine_to_min: true,
            max_depth: 4,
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

/// The icosahedron subdivided `levels` times and projected onto the unit sphere:
/// vertices (shared exactly between neighbouring triangles) and faces.
pub fn icosphere_mesh(levels: u32) -> (Vec<Vec3>, Vec<[usize; 3]>) {
    let t = (1.0 + 5f32.sqrt()) / 2.0;
    let mut verts: Vec<Vec3> = [
        (-1.0, t, 0.0),
        (1.0, t, 0.0),
        (-1.0, -t, 0.0),
        (1.0, -t, 0.0),
        (0.0, -1.0, t),
        (0.0, 1.0, t),
        (0.0, -1.0, -t),
        (0.0, 1.0, -t),
        (t, 0.0, -1.0),
        (t, 0.0, 1.0),
        (-t, 0.0, -1.0),
        (-t, 0.0, 1.0),
    ]
    .iter()
    .map(|&(x, y, z)| Vec3::new(x, y, z).normalize())
    .collect();
    let mut faces: Vec<[usize; 3]> = vec![
        [0, 11, 5],
        [0, 5, 1],
        [0, 1, 7],
        [0, 7, 10],
        [0, 10, 11],
        [1, 5, 9],
        [5, 11, 4],
        [11, 10, 2],
        [10, 7, 6],
        [7, 1, 8],
        [3, 9, 4],
        [3, 4, 2],
        [3, 2, 6],
        [3, 6, 8],
        [3, 8, 9],
        [4, 9, 5],
        [2, 4, 11],
        [6, 2, 10],
        [8, 6, 7],
        [9, 8, 1],
    ];
    for _ in 0..levels {
        let mut mid = std::collections::HashMap::new();
        let mut midpoint = |a: usize, b: usize, verts: &mut Vec<Vec3>| -> usize {
            *mid.entry((a.min(b), a.max(b))).or_insert_with(|| {
                verts.push(((verts[a] + verts[b]) * 0.5).normalize());
                verts.len() - 1
            })
        };
        let mut next = Vec::with_capacity(faces.len() * 4);
        for [a, b, c] in faces {
            let ab = midpoint(a, b, &mut verts);
            let bc = midpoint(b, c, &mut verts);
            let ca = midpoint(c, a, &mut verts);
            next.extend([[a, ab, ca], [b, bc, ab], [c, ca, bc], [ab, bc, ca]]);
        }
        faces = next;
    }
    (verts, faces)
}

/// Runs `cmd` (the `accelscope` binary with its arguments) and returns its standard
/// output, failing the test with `what` and the command's standard error if it exits
/// with an error.
pub fn stdout_of(cmd: &mut std::process::Command, what: &str) -> Vec<u8> {
    let out = cmd.output().expect("run accelscope");
    assert!(
        out.status.success(),
        "{what}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    out.stdout
}

/// docs/REPRODUCTION.md.
pub fn reproduction_md() -> String {
    std::fs::read_to_string(
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("docs/REPRODUCTION.md"),
    )
    .expect("docs/REPRODUCTION.md")
}

/// Fails unless `doc` says `claim`, line breaks and runs of spaces counting as one space.
pub fn assert_doc_says(doc: &str, claim: &str) {
    let flat = doc.split_whitespace().collect::<Vec<_>>().join(" ");
    assert!(flat.contains(claim), "REPRODUCTION.md should say: {claim}");
}
