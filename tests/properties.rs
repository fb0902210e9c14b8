//! Property tests, seeded: on generated scenes and rays, every scheme's first hit is
//! brute force's (`schemes::brute::closest_hit`), with and without mailboxing, for
//! both inclusion rules.
//!
//! The generators aim at the cases that break traversals: axis-parallel directions,
//! direction components of ±0, 1e-30 and subnormals, origins exactly on leaf faces,
//! edges and corners, rays through mesh vertices and edge midpoints and along shared
//! edges, zero-radius and coincident spheres, flat (zero-thickness) bounding boxes, all
//! objects at one point, a single object, an empty scene, objects near the accepted
//! ±1e12, and origins far away (4e6, or 10⁵ scene diagonals) in any direction. A ray
//! whose origin is far from the scene's scale is checked against brute force on the
//! same line started beside the scene, accepting any answer that a start one or two
//! ulps away gives. Every failure is collected and reported at once, each with the ray
//! written out exactly.

mod common;

use accelscope::engine::geom::{Aabb, Ray, MAX_COORDINATE};
use accelscope::engine::object::{Object, Polygon};
use accelscope::engine::rng::Pcg32;
use accelscope::engine::scene::Scene;
use accelscope::engine::schemes::{
    brute, Accel, BuildOptions, BvhConfig, BvhKind, GridConfig, GridResolution, Inclusion,
    KdConfig, KdSplit, OctreeConfig, SchemeConfig,
};
use accelscope::engine::trace::{Hit, Mailbox};
use glam::Vec3;

/// The fixed seed of every generator in this file.
const SEED: u64 = 0x6_2026;

/// Rays per scene and structure.
const RAYS_PER_STRUCTURE: usize = 1000;

/// The scheme configurations: grids in all three resolution modes, octrees (with
/// refine-to-min and a cubic root), kd-trees (SAH and extrema, shallow and default),
/// and both BVH layouts.
fn configs() -> Vec<SchemeConfig> {
    let grid = |resolution| SchemeConfig::Grid(GridConfig { resolution });
    vec![
        grid(GridResolution::Refinement(2.0)),
        grid(GridResolution::Refinement(0.7)),
        grid(GridResolution::Explicit([1, 1, 1])),
        grid(GridResolution::Explicit([7, 5, 3])),
        grid(GridResolution::Explicit([16, 16, 16])),
        grid(GridResolution::Woo(1.0)),
        grid(GridResolution::Woo(3.0)),
        SchemeConfig::Octree(OctreeConfig::default()),
        // Shallow: objects that share a point are in all 8 children at every depth, so
        // all objects at one point make a full tree of 8^depth nodes.
        SchemeConfig::Octree(OctreeConfig {
            max_depth: 4,
            leaf_size: 2,
            ..Default::default()
        }),
        SchemeConfig::Octree(OctreeConfig {
            max_depth: 4,
            refine_to_min: true,
            ..Default::default()
        }),
        SchemeConfig::Octree(OctreeConfig {
            cubic_root: true,
            ..Default::default()
        }),
        SchemeConfig::KdTree(KdConfig::default()),
        SchemeConfig::KdTree(KdConfig {
            max_depth: Some(3),
            ..Default::default()
        }),
        SchemeConfig::KdTree(KdConfig {
            split: KdSplit::Extrema,
            ..Default::default()
        }),
        SchemeConfig::KdTree(KdConfig {
            split: KdSplit::Extrema,
            leaf_size: 3,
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

// ---------------------------------------------------------------------------------
// Scenes

/// Spheres with random radii, a tenth of them of radius 0 and a tenth exact copies of
/// earlier ones (coincident spheres, whose ties must go to the lower index).
fn mixed_spheres(rng: &mut Pcg32, n: usize) -> Vec<Object> {
    let mut out: Vec<Object> = Vec::with_capacity(n);
    for i in 0..n {
        let o = match rng.below(10) {
            0 if i > 0 => out[rng.below(i as u32) as usize].clone(),
            1 => Object::Sphere {
                center: rng.in_box(Vec3::splat(-12.0), Vec3::splat(12.0)),
                radius: 0.0,
            },
            _ => Object::Sphere {
                center: rng.in_box(Vec3::splat(-12.0), Vec3::splat(12.0)),
                radius: 0.3 + 2.0 * rng.next_f32(),
            },
        };
        out.push(o);
    }
    out
}

fn random_triangles(rng: &mut Pcg32, n: usize, half: f32, size: f32) -> Vec<Object> {
    (0..n)
        .map(|_| {
            let c = rng.in_box(Vec3::splat(-half), Vec3::splat(half));
            Object::Triangle([
                c + rng.on_sphere() * size,
                c + rng.on_sphere() * size,
                c + rng.on_sphere() * size,
            ])
        })
        .collect()
}

/// A k×k height field of triangle pairs over [0, k]², with shared vertices and edges;
/// `bump` = 0 makes it flat, so every triangle's box has zero thickness in z.
fn height_field(rng: &mut Pcg32, k: usize, bump: f32) -> Vec<Object> {
    let z: Vec<f32> = (0..(k + 1) * (k + 1))
        .map(|_| bump * (rng.next_f32() - 0.5))
        .collect();
    let p = |i: usize, j: usize| Vec3::new(i as f32, j as f32, z[i + (k + 1) * j]);
    let mut out = Vec::new();
    for j in 0..k {
        for i in 0..k {
            out.push(Object::Triangle([p(i, j), p(i + 1, j), p(i + 1, j + 1)]));
            out.push(Object::Triangle([p(i, j), p(i + 1, j + 1), p(i, j + 1)]));
        }
    }
    out
}

/// An icosphere: the icosahedron subdivided `levels` times, projected onto the sphere.
/// Vertices are shared exactly between neighbouring triangles.
fn icosphere(center: Vec3, radius: f32, levels: u32) -> Vec<Object> {
    let (verts, faces) = common::icosphere_mesh(levels);
    let world: Vec<Vec3> = verts.iter().map(|v| center + *v * radius).collect();
    faces
        .iter()
        .map(|f| Object::Triangle([world[f[0]], world[f[1]], world[f[2]]]))
        .collect()
}

/// The six faces of an axis-aligned box as NFF-style quads (flat boxes on every axis),
/// plus an L-shaped concave polygon.
fn box_polygons(lo: Vec3, hi: Vec3) -> Vec<Object> {
    let c = |x: usize, y: usize, z: usize| {
        Vec3::new(
            if x == 0 { lo.x } else { hi.x },
            if y == 0 { lo.y } else { hi.y },
            if z == 0 { lo.z } else { hi.z },
        )
    };
    let quads = [
        [c(0, 0, 0), c(0, 1, 0), c(1, 1, 0), c(1, 0, 0)],
        [c(0, 0, 1), c(1, 0, 1), c(1, 1, 1), c(0, 1, 1)],
        [c(0, 0, 0), c(1, 0, 0), c(1, 0, 1), c(0, 0, 1)],
        [c(0, 1, 0), c(0, 1, 1), c(1, 1, 1), c(1, 1, 0)],
        [c(0, 0, 0), c(0, 0, 1), c(0, 1, 1), c(0, 1, 0)],
        [c(1, 0, 0), c(1, 1, 0), c(1, 1, 1), c(1, 0, 1)],
    ];
    let mut out: Vec<Object> = quads
        .iter()
        .map(|q| Object::Polygon(Polygon::new(q.to_vec()).expect("a box face")))
        .collect();
    let z = hi.z + 1.0;
    let l = [
        (0.0, 0.0),
        (2.0, 0.0),
        (2.0, 1.0),
        (1.0, 1.0),
        (1.0, 2.0),
        (0.0, 2.0),
    ];
    let l = l
        .iter()
        .map(|&(x, y)| Vec3::new(lo.x + x, lo.y + y, z))
        .collect();
    out.push(Object::Polygon(Polygon::new(l).expect("the L")));
    out
}

/// Every scene the properties run on, by name.
/// `o` with every coordinate multiplied by `s`.
fn scaled(o: &Object, s: f32) -> Object {
    match o {
        Object::Sphere { center, radius } => Object::Sphere {
            center: *center * s,
            radius: radius * s,
        },
        Object::Triangle(v) => Object::Triangle(v.map(|p| p * s)),
        Object::Polygon(p) => Object::Polygon(
            Polygon::new(p.verts.iter().map(|&v| v * s).collect()).expect("a scaled polygon"),
        ),
    }
}

fn scenes() -> Vec<(String, Scene)> {
    let mut rng = Pcg32::new(SEED, 1);
    let mut out: Vec<(String, Scene)> = Vec::new();
    let mut add = |name: &str, objects: Vec<Object>| {
        out.push((name.to_string(), Scene::from_objects(name, objects)));
    };
    add("spheres", mixed_spheres(&mut rng, 160));
    add("triangles", random_triangles(&mut rng, 160, 10.0, 2.5));
    add("height field", height_field(&mut rng, 8, 1.5));
    add("flat height field", height_field(&mut rng, 8, 0.0));
    add("icosphere", icosphere(Vec3::new(0.5, -0.25, 0.125), 3.0, 2));
    let mut mixed = box_polygons(Vec3::new(-2.0, -2.0, -2.0), Vec3::new(2.0, 1.0, 3.0));
    mixed.extend(mixed_spheres(&mut rng, 20));
    mixed.extend(random_triangles(&mut rng, 20, 4.0, 1.0));
    // The same objects scaled by 2^36 to reach 9.8e11, just inside the accepted ±1e12
    // (geom::MAX_COORDINATE): a power of two scales f32 arithmetic exactly, so any
    // disagreement there is an overflow.
    let limit: Vec<Object> = mixed.iter().map(|o| scaled(o, 2f32.powi(36))).collect();
    add("polygons, spheres and triangles", mixed);
    add("polygons, spheres and triangles near ±1e12", limit);
    let p = Vec3::new(1.0, 2.0, 3.0);
    let mut one_point: Vec<Object> = (0..12)
        .map(|_| Object::Sphere {
            center: p,
            radius: 0.0,
        })
        .collect();
    one_point.extend((0..4).map(|_| Object::Triangle([p, p, p])));
    add("all objects at one point (points)", one_point);
    add(
        "all objects at one point (coincident spheres)",
        (0..12)
            .map(|_| Object::Sphere {
                center: p,
                radius: 1.0,
            })
            .collect(),
    );
    add(
        "one sphere",
        vec![Object::Sphere {
            center: Vec3::new(0.25, 0.5, -1.0),
            radius: 2.0,
        }],
    );
    add(
        "one point",
        vec![Object::Sphere {
            center: Vec3::splat(0.5),
            radius: 0.0,
        }],
    );
    add(
        "one axis-aligned triangle",
        vec![Object::Triangle([
            Vec3::new(0.0, 0.0, 1.0),
            Vec3::new(4.0, 0.0, 1.0),
            Vec3::new(0.0, 3.0, 1.0),
        ])],
    );
    add(
        "one polygon",
        box_polygons(Vec3::ZERO, Vec3::ONE)
            .into_iter()
            .take(1)
            .collect(),
    );
    add("empty", Vec::new());
    // Far from the origin and tiny: where f32 spacing matters.
    let far: Vec<Object> = mixed_spheres(&mut rng, 60)
        .into_iter()
        .map(|o| match o {
            Object::Sphere { center, radius } => Object::Sphere {
                center: center + Vec3::new(5.0e4, -3.0e4, 1.0e4),
                radius,
            },
            o => o,
        })
        .collect();
    add("spheres far from the origin", far);
    add(
        "tiny triangles",
        random_triangles(&mut rng, 80, 1.0e-3, 2.0e-4),
    );
    out
}

// ---------------------------------------------------------------------------------
// Rays

/// The points rays are aimed at or start from: every vertex and edge midpoint of the
/// triangles and polygons, and every sphere centre and a point on its surface.
fn feature_points(scene: &Scene) -> (Vec<Vec3>, Vec<(Vec3, Vec3)>) {
    let mut points = Vec::new();
    let mut edges = Vec::new();
    for o in &scene.objects {
        let vs: Vec<Vec3> = match o {
            Object::Triangle(v) => v.to_vec(),
            Object::Polygon(p) => p.verts.clone(),
            Object::Sphere { center, radius } => {
                points.push(*center);
                points.push(*center + Vec3::X * *radius);
                continue;
            }
        };
        for (i, &a) in vs.iter().enumerate() {
            let b = vs[(i + 1) % vs.len()];
            points.push(a);
            points.push((a + b) * 0.5);
            if a != b {
                edges.push((a, b));
            }
        }
    }
    (points, edges)
}

/// A direction whose components are mixed from ±0, ±1e-30 and ordinary values (and
/// subnormals, when `subnormal`): at least one is non-zero.
fn odd_direction(rng: &mut Pcg32, subnormal: bool) -> Vec3 {
    const ODD: [f32; 8] = [0.0, -0.0, 1e-30, -1e-30, 1.0, -1.0, 1e-40, -1e-40];
    let choices = if subnormal { 8 } else { 6 };
    loop {
        let mut d = rng.on_sphere();
        for a in 0..3 {
            if rng.below(2) == 0 {
                d[a] = ODD[rng.below(choices) as usize];
            }
        }
        if d.abs().max_element() >= 1e-30 {
            return d;
        }
    }
}

const AXES: [Vec3; 6] = [
    Vec3::X,
    Vec3::NEG_X,
    Vec3::Y,
    Vec3::NEG_Y,
    Vec3::Z,
    Vec3::NEG_Z,
];

/// Which generator made a ray, for the counts and the failure messages.
const KINDS: [&str; 12] = [
    "random",
    "axis-parallel",
    "±0 / 1e-30 (/ 1e-40) components",
    "origin on a leaf face, edge or corner",
    "leaf corner to leaf corner",
    "aimed at a vertex or edge midpoint",
    "along an edge",
    "from a vertex or edge midpoint",
    "from outside, aimed inside",
    "from a leaf corner, axis-parallel or diagonal",
    "from far away (4e6, or 10^5 scene diagonals), axis-parallel",
    "from far away, any direction (against brute force from near the scene)",
];

/// The index of the far-origin axis-parallel kind, made after the others.
const FAR: usize = KINDS.len() - 2;
/// The far kind in any direction, made last.
const FAR_ANY: usize = KINDS.len() - 1;

/// `n` rays of every kind but the far one in turn, then `n / FAR` far ones;
/// deterministic for a seed.
fn rays(scene: &Scene, leaves: &[Aabb], n: usize, seed: u64, subnormal: bool) -> Vec<(usize, Ray)> {
    let mut rng = Pcg32::new(seed, 2);
    let b = if scene.bounds.is_empty() {
        Aabb::new(Vec3::ZERO, Vec3::ONE)
    } else {
        scene.bounds
    };
    let c = b.center();
    let e = (b.extent() * 0.75).max(Vec3::splat(1e-3));
    let (points, edges) = feature_points(scene);
    let leaf = |rng: &mut Pcg32| -> Option<Aabb> {
        (!leaves.is_empty()).then(|| leaves[rng.below(leaves.len() as u32) as usize])
    };
    let corner = |l: &Aabb, rng: &mut Pcg32| -> Vec3 {
        Vec3::new(
            if rng.below(2) == 0 { l.min.x } else { l.max.x },
            if rng.below(2) == 0 { l.min.y } else { l.max.y },
            if rng.below(2) == 0 { l.min.z } else { l.max.z },
        )
    };
    let mut out = Vec::with_capacity(n);
    let mut attempts = 0;
    while out.len() < n && attempts < 20 * n {
        attempts += 1;
        let kind = out.len() % FAR;
        let mut o = rng.in_box(c - e, c + e);
        let mut d = rng.on_sphere();
        match kind {
            1 => d = AXES[rng.below(6) as usize],
            2 => d = odd_direction(&mut rng, subnormal),
            3 => {
                if let Some(l) = leaf(&mut rng) {
                    // On a face (one axis), an edge (two) or a corner (three).
                    let on = 1 + rng.below(3);
                    let first = rng.below(3) as usize;
                    o = rng.in_box(l.min, l.max);
                    for k in 0..on as usize {
                        let a = (first + k) % 3;
                        o[a] = if rng.below(2) == 0 {
                            l.min[a]
                        } else {
                            l.max[a]
                        };
                    }
                    d = match rng.below(3) {
                        0 => AXES[rng.below(6) as usize],
                        1 => odd_direction(&mut rng, subnormal),
                        _ => d,
                    };
                }
            }
            4 => {
                if let (Some(l1), Some(l2)) = (leaf(&mut rng), leaf(&mut rng)) {
                    o = corner(&l1, &mut rng);
                    d = corner(&l2, &mut rng) - o;
                }
            }
            5 if !points.is_empty() => {
                let target = points[rng.below(points.len() as u32) as usize];
                o = target + rng.on_sphere() * b.extent().length().max(1.0);
                d = target - o;
            }
            6 if !edges.is_empty() => {
                // In the line of an edge shared by neighbouring triangles.
                let (a, bb) = edges[rng.below(edges.len() as u32) as usize];
                let back = [0.0, 0.5, 1.0, 3.0][rng.below(4) as usize];
                o = a - (bb - a) * back;
                d = if rng.below(2) == 0 { bb - a } else { a - bb };
            }
            7 if !points.is_empty() => {
                o = points[rng.below(points.len() as u32) as usize];
                if rng.below(3) == 0 {
                    d = AXES[rng.below(6) as usize];
                }
            }
            8 => {
                let target = rng.in_box(b.min, b.max);
                o = c + rng.on_sphere() * b.extent().length().max(1.0) * 1.5;
                d = target - o;
            }
            9 => {
                if let Some(l) = leaf(&mut rng) {
                    o = corner(&l, &mut rng);
                    d = if rng.below(2) == 0 {
                        AXES[rng.below(6) as usize]
                    } else {
                        let s = |r: &mut Pcg32| if r.below(2) == 0 { 1.0 } else { -1.0 };
                        Vec3::new(s(&mut rng), s(&mut rng), s(&mut rng))
                    };
                }
            }
            _ => {}
        }
        if let Ok(r) = Ray::new(o, d) {
            out.push((kind, r));
        }
    }
    // Far origins, from a stream of their own (the kinds above keep their rays): every
    // f32 step of t there is wider than a small scene's cells, so a traversal must not
    // locate its cells in that t.
    let mut far_rng = Pcg32::new(seed, 3);
    let far = 4e6f32
        .max(b.extent().length() * 1e5)
        .min(0.5 * MAX_COORDINATE);
    for _ in 0..n / FAR {
        let target = far_rng.in_box(b.min, b.max);
        let d = AXES[far_rng.below(6) as usize];
        if let Ok(r) = Ray::new(target - d * far, d) {
            out.push((FAR, r));
        }
    }
    let mut any_rng = Pcg32::new(seed, 4);
    for _ in 0..n / FAR {
        let target = any_rng.in_box(b.min, b.max);
        let d = any_rng.on_sphere();
        if let Ok(r) = Ray::new(target - d * far, d) {
            out.push((FAR_ANY, r));
        }
    }
    out
}

/// The f32 next to finite `x`, up or down (`f32::next_up` needs Rust 1.86).
fn ulp_step(x: f32, up: bool) -> f32 {
    if x == 0.0 {
        let tiny = f32::from_bits(1);
        return if up { tiny } else { -tiny };
    }
    let b = x.to_bits();
    f32::from_bits(if (x > 0.0) == up { b + 1 } else { b - 1 })
}

/// The first hit of a far ray, from brute force on the same line started near the
/// scene: the origin moved in f64 to a box diagonal before the box's centre.
/// From the far origin itself f32 brute force is the imprecise side (its products of
/// 4e6-sized differences lose the scene's detail). With it, the objects hit when that
/// start is moved by one or two ulps on any axis: the schemes start from their own
/// entry points, which round differently, so any of these answers is right for a ray
/// that grazes a sphere or crosses an edge.
fn far_reference(scene: &Scene, ray: &Ray) -> (Option<Hit>, Vec<Option<u32>>) {
    let b = scene.bounds;
    let (o, d) = (ray.origin.as_dvec3(), ray.dir.as_dvec3());
    // Just outside the box, where the start's f32 spacing is the scene's own (a point
    // scene's box has no diagonal: a millionth of its distance from the origin).
    let reach = f64::from(b.min.abs().max(b.max.abs()).max_element());
    let diag = f64::from(b.extent().length()).max(1e-6 * reach).max(1e-30);
    let t0 = ((b.center().as_dvec3() - o).dot(d) - diag).max(0.0);
    let near = (o + d * t0).as_vec3();
    let hit_from = |p: Vec3| {
        Ray::new(p, ray.dir)
            .ok()
            .and_then(|r| brute::closest_hit(&scene.objects, &r))
    };
    let h = hit_from(near);
    let mut objects = vec![h.map(|h| h.object)];
    for a in 0..3 {
        for step in [-2i32, -1, 1, 2] {
            let mut p = near;
            for _ in 0..step.abs() {
                p[a] = ulp_step(p[a], step > 0);
            }
            let o = hit_from(p).map(|h| h.object);
            if !objects.contains(&o) {
                objects.push(o);
            }
        }
    }
    let central = h.map(|h| Hit {
        object: h.object,
        t: (t0 + f64::from(h.t)) as f32,
    });
    (central, objects)
}

/// True when a far ray's hit `got` is one of [`far_reference`]'s answers, and when it
/// is the central one, at its distance within 1e-4 of it or of the scene's size: a
/// triangle met almost edge-on moves its hit by 1e-5 for an ulp's shift of the start.
fn far_agrees(
    scene: &Scene,
    got: Option<Hit>,
    central: Option<Hit>,
    objects: &[Option<u32>],
) -> bool {
    let scale = scene.bounds.extent().max_element().max(1e-3);
    match (got, central) {
        (Some(g), Some(w)) if g.object == w.object => (g.t - w.t).abs() <= 1e-4 * (w.t + scale),
        _ => objects.contains(&got.map(|g| g.object)),
    }
}

// ---------------------------------------------------------------------------------
// The property

/// Counts of what was checked.
#[derive(Default)]
struct Tally {
    structures: usize,
    rays: usize,
    traces: usize,
    hits: usize,
    /// Traces whose hit is another object than brute force's, which the ray also hits
    /// at brute force's distance or within 4 ulps of it (a vertex or edge shared by
    /// several triangles, coincident spheres): the same first hit point, found in
    /// another leaf.
    ties: usize,
    /// Far rays whose hit f32 does not decide: a start one or two ulps away hits
    /// another object, or none ([`far_reference`]); either answer is accepted.
    undecided: usize,
    per_kind: [usize; KINDS.len()],
}

/// True when the scheme's hit `got` is a tie with brute force's `want`: another object
/// that the ray hits at the same point, the distances at most 4 ulps apart.
fn is_tie(scene: &Scene, ray: &Ray, got: Hit, want: Hit) -> bool {
    // -0.0 and 0.0 are the same distance; abs() makes their bits equal too.
    let ulps = (got.t.abs().to_bits() as i64 - want.t.abs().to_bits() as i64).abs();
    got.t >= 0.0
        && want.t >= 0.0
        && ulps <= 4
        && scene.objects[got.object as usize].intersect(ray, f32::INFINITY) == Some(got.t)
}

fn describe(ray: &Ray) -> String {
    format!(
        "Ray::new(Vec3::new({:?}, {:?}, {:?}), Vec3::new({:?}, {:?}, {:?}))",
        ray.origin.x, ray.origin.y, ray.origin.z, ray.dir.x, ray.dir.y, ray.dir.z
    )
}

/// Builds every configuration over every scene, both inclusion rules, and compares
/// each ray's first hit with brute force, with and without a mailbox. Returns the
/// counts and one message per failure (at most three per structure).
fn check_all(scenes: &[(String, Scene)], subnormal: bool) -> (Tally, Vec<String>) {
    let mut tally = Tally::default();
    let mut failures: Vec<String> = Vec::new();
    let mut seed = SEED;
    for (name, scene) in scenes {
        for cfg in configs() {
            for inclusion in [Inclusion::BBox, Inclusion::Exact] {
                seed += 1;
                let opts = BuildOptions {
                    inclusion,
                    ..Default::default()
                };
                let what = format!("[{name}] {cfg:?} {inclusion:?}");
                let accel = match Accel::build(scene, &cfg, &opts) {
                    Ok(a) => a,
                    Err(e) => {
                        failures.push(format!("{what}: build failed: {e}"));
                        continue;
                    }
                };
                tally.structures += 1;
                let leaves: Vec<Aabb> = accel.leaves().iter().map(|l| l.bounds).collect();
                let mut mb = Mailbox::new(scene.objects.len());
                let mut wrong = 0;
                for (kind, ray) in rays(scene, &leaves, RAYS_PER_STRUCTURE, seed, subnormal) {
                    // Every scheme traces a ray from far away (relative to the scene's
                    // scale, `Aabb::rebase_far`) from where it enters.
                    let far = accel.root_box().rebase_far(&ray).is_some();
                    let (want, answers) = if far {
                        let (w, answers) = far_reference(scene, &ray);
                        tally.undecided += (answers.len() > 1) as usize;
                        (w, answers)
                    } else {
                        (brute::closest_hit(&scene.objects, &ray), Vec::new())
                    };
                    tally.rays += 1;
                    tally.per_kind[kind] += 1;
                    tally.hits += want.is_some() as usize;
                    for mailbox in [false, true] {
                        tally.traces += 1;
                        let got = accel.trace(&scene.objects, &ray, mailbox.then_some(&mut mb));
                        let bad = match (got, want) {
                            (Ok(o), _) if o.hit == want => continue,
                            (Ok(o), _) if far && far_agrees(scene, o.hit, want, &answers) => {
                                continue
                            }
                            (Ok(o), Some(w))
                                if o.hit.is_some_and(|h| is_tie(scene, &ray, h, w)) =>
                            {
                                tally.ties += 1;
                                continue;
                            }
                            (Ok(o), _) => format!("hit {:?}, brute force {want:?}", o.hit),
                            (Err(e), _) => format!("trace error: {e}"),
                        };
                        wrong += 1;
                        if wrong <= 3 {
                            failures.push(format!(
                                "{what} mailbox {mailbox}, {} ray {}: {bad}",
                                KINDS[kind],
                                describe(&ray)
                            ));
                        }
                    }
                }
                if wrong > 3 {
                    failures.push(format!("{what}: … {wrong} wrong traces in all"));
                }
            }
        }
    }
    (tally, failures)
}

fn report(what: &str, tally: &Tally, secs: f64) {
    println!(
        "{what}: {} structures, {} rays, {} traces ({} rays hit, {} equal-distance ties \
         on another object; {} far rays undecided at f32 precision) in \
         {secs:.1} s",
        tally.structures, tally.rays, tally.traces, tally.hits, tally.ties, tally.undecided
    );
    for (k, n) in KINDS.iter().zip(tally.per_kind) {
        println!("  {n:>7} rays {k}");
    }
}

#[test]
fn every_scheme_agrees_with_brute_force_on_hard_rays() {
    let mut all = Vec::new();
    for subnormal in [false, true] {
        let start = std::time::Instant::now();
        let (tally, failures) = check_all(&scenes(), subnormal);
        report(
            if subnormal {
                "properties, with subnormal direction components"
            } else {
                "properties"
            },
            &tally,
            start.elapsed().as_secs_f64(),
        );
        all.extend(failures);
    }
    assert!(
        all.is_empty(),
        "{} failures:\n{}",
        all.len(),
        all.join("\n")
    );
}

/// Structure validation (the scheme's invariants and the leaf–object assignment) on
/// every generated scene.
#[test]
fn every_structure_validates() {
    let mut failures = Vec::new();
    for (name, scene) in scenes() {
        for cfg in configs() {
            // Polygons boxed as slabs (the SPD convention) too, a sixth of the
            // scenes' unit-sized cells thick.
            for (inclusion, polygon_slab) in [
                (Inclusion::BBox, 0.0),
                (Inclusion::Exact, 0.0),
                (Inclusion::BBox, 0.17),
                (Inclusion::Exact, 0.17),
            ] {
                let opts = BuildOptions {
                    inclusion,
                    polygon_slab,
                    ..Default::default()
                };
                let accel = Accel::build(&scene, &cfg, &opts).expect("build");
                if let Err(e) = accel.validate(&scene, &opts) {
                    failures.push(format!(
                        "[{name}] {cfg:?} {inclusion:?} slab {polygon_slab}: {e}"
                    ));
                }
            }
        }
    }
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}

/// An empty scene gives no hit and no error for any ray, in every scheme.
#[test]
fn empty_scene_never_hits() {
    let scene = Scene::from_objects("empty", Vec::new());
    for cfg in configs() {
        let accel = Accel::build(&scene, &cfg, &BuildOptions::default())
            .unwrap_or_else(|e| panic!("{cfg:?}: {e}"));
        for (_, ray) in rays(&scene, &[], 200, 5, true) {
            let got = accel.trace(&scene.objects, &ray, None).expect("trace");
            assert_eq!(got.hit, None, "{cfg:?} {}", describe(&ray));
        }
    }
}
