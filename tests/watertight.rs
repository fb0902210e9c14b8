//! Watertightness: rays shot from inside closed triangle meshes must all hit.
//!
//! The triangle test is Woop, Benthin & Wald (2013), so a ray through a shared edge or
//! vertex hits at least one of the triangles that meet there; the schemes must not lose
//! such hits either. 10^6 rays go through the kd-tree in all: from inside an icosphere,
//! a tessellated axis-aligned cube (whose faces lie on split planes) and, when the shared
//! folder has it and it is closed, the Stanford bunny. A subset is checked against
//! brute force and through every other scheme.

mod common;

use accelscope::engine::geom::{Aabb, Ray};
use accelscope::engine::object::Object;
use accelscope::engine::rng::Pcg32;
use accelscope::engine::scene::{obj::load_obj, spec::shared_dir, Scene};
use accelscope::engine::schemes::{
    brute, Accel, BuildOptions, BvhConfig, BvhKind, GridConfig, GridResolution, KdConfig, KdSplit,
    OctreeConfig, SchemeConfig,
};
use glam::Vec3;
use std::collections::HashMap;

/// Rays through the kd-tree over all meshes together.
const TOTAL_RAYS: usize = 1_000_000;

/// Rays per mesh checked against brute force and through the other schemes.
const SUBSET: usize = 4_000;

/// A closed mesh as shared vertices and faces.
struct Mesh {
    name: String,
    verts: Vec<Vec3>,
    faces: Vec<[usize; 3]>,
}

impl Mesh {
    fn objects(&self) -> Vec<Object> {
        self.faces
            .iter()
            .map(|f| Object::Triangle([self.verts[f[0]], self.verts[f[1]], self.verts[f[2]]]))
            .collect()
    }

    /// Edges (by exact vertex position) used by other than exactly two faces: empty
    /// for a closed (watertight) manifold mesh.
    fn open_edges(&self) -> usize {
        let key = |v: Vec3| v.to_array().map(f32::to_bits);
        let mut count: HashMap<([u32; 3], [u32; 3]), u32> = HashMap::new();
        for f in &self.faces {
            for k in 0..3 {
                let (a, b) = (key(self.verts[f[k]]), key(self.verts[f[(k + 1) % 3]]));
                *count.entry((a.min(b), a.max(b))).or_default() += 1;
            }
        }
        count.values().filter(|&&c| c != 2).count()
    }
}

/// The icosahedron subdivided `levels` times onto a sphere; vertices are shared.
fn icosphere(center: Vec3, radius: f32, levels: u32) -> Mesh {
    let (verts, faces) = common::icosphere_mesh(levels);
    Mesh {
        name: format!("icosphere (level {levels}, {} triangles)", faces.len()),
        verts: verts.iter().map(|v| center + *v * radius).collect(),
        faces,
    }
}

/// An axis-aligned cube with each face split into k×k quads of two triangles. Its
/// faces lie exactly on the planes a kd-tree or octree splits at.
fn tessellated_cube(lo: Vec3, hi: Vec3, k: usize) -> Mesh {
    let mut verts: Vec<Vec3> = Vec::new();
    let mut index: HashMap<[u32; 3], usize> = HashMap::new();
    let mut id = |p: Vec3, verts: &mut Vec<Vec3>| -> usize {
        *index
            .entry(p.to_array().map(f32::to_bits))
            .or_insert_with(|| {
                verts.push(p);
                verts.len() - 1
            })
    };
    let lerp = |a: f32, b: f32, i: usize| {
        if i == k {
            b
        } else {
            a + (b - a) * i as f32 / k as f32
        }
    };
    let mut faces = Vec::new();
    for axis in 0..3 {
        let (u, v) = ((axis + 1) % 3, (axis + 2) % 3);
        for side in [0, 1] {
            for i in 0..k {
                for j in 0..k {
                    let p = |di: usize, dj: usize| {
                        let mut q = Vec3::ZERO;
                        q[axis] = if side == 0 { lo[axis] } else { hi[axis] };
                        q[u] = lerp(lo[u], hi[u], i + di);
                        q[v] = lerp(lo[v], hi[v], j + dj);
                        q
                    };
                    let a = id(p(0, 0), &mut verts);
                    let b = id(p(1, 0), &mut verts);
                    let c = id(p(1, 1), &mut verts);
                    let d = id(p(0, 1), &mut verts);
                    faces.push([a, b, c]);
                    faces.push([a, c, d]);
                }
            }
        }
    }
    Mesh {
        name: format!("tessellated cube ({} triangles)", faces.len()),
        verts,
        faces,
    }
}

/// The Stanford bunny from the shared folder, with vertices shared by position.
fn bunny() -> Option<Mesh> {
    let Some(shared) = shared_dir() else {
        println!("skipping the bunny: ../shared not found (set ACCELSCOPE_SHARED)");
        return None;
    };
    let path = shared.join("scenes/obj/stanford-bunny.obj");
    if !path.is_file() {
        println!("skipping the bunny: {} not found", path.display());
        return None;
    }
    let scene = load_obj(&path).expect("stanford-bunny.obj loads");
    let mut verts: Vec<Vec3> = Vec::new();
    let mut index: HashMap<[u32; 3], usize> = HashMap::new();
    let mut faces = Vec::new();
    for o in &scene.objects {
        let Object::Triangle(t) = o else { continue };
        let f = t.map(|p| {
            *index
                .entry(p.to_array().map(f32::to_bits))
                .or_insert_with(|| {
                    verts.push(p);
                    verts.len() - 1
                })
        });
        faces.push(f);
    }
    Some(Mesh {
        name: format!("Stanford bunny ({} triangles)", faces.len()),
        verts,
        faces,
    })
}

/// Crossings of the ray with the mesh, by brute force: a triangle is met at most once,
/// so the distinct hit distances count them (a crossing through a shared edge that two
/// triangles both report counts once).
fn crossings(objects: &[Object], ray: &Ray) -> usize {
    let mut ts: Vec<f32> = objects
        .iter()
        .filter_map(|o| o.intersect(ray, f32::INFINITY))
        .collect();
    ts.sort_by(f32::total_cmp);
    ts.dedup();
    ts.len()
}

/// Points inside the mesh: the centroid of its vertices and random points of its box,
/// each kept only when the parity of crossings is odd along seven directions (a point
/// inside a closed mesh crosses it an odd number of times along every ray).
fn inside_points(mesh: &Mesh, objects: &[Object], want: usize, rng: &mut Pcg32) -> Vec<Vec3> {
    let b = Aabb::from_points(mesh.verts.iter());
    let centroid = mesh.verts.iter().copied().sum::<Vec3>() / mesh.verts.len() as f32;
    let dirs: Vec<Vec3> = (0..7).map(|_| rng.on_sphere()).collect();
    let inside = |p: Vec3| {
        dirs.iter()
            .all(|&d| crossings(objects, &Ray::new(p, d).expect("unit direction")) % 2 == 1)
    };
    let mut out = Vec::new();
    if inside(centroid) {
        out.push(centroid);
    }
    let mut tries = 0;
    while out.len() < want && tries < 50 * want {
        tries += 1;
        let p = rng.in_box(b.min, b.max);
        if inside(p) {
            out.push(p);
        }
    }
    out
}

/// Rays from the inside points: random directions, the six axes, and directions aimed
/// exactly at vertices and edge midpoints (through shared edges and vertices).
fn inside_rays(mesh: &Mesh, origins: &[Vec3], n: usize, rng: &mut Pcg32) -> Vec<Ray> {
    let axes = [
        Vec3::X,
        Vec3::NEG_X,
        Vec3::Y,
        Vec3::NEG_Y,
        Vec3::Z,
        Vec3::NEG_Z,
    ];
    let mut out = Vec::with_capacity(n);
    while out.len() < n {
        let o = origins[rng.below(origins.len() as u32) as usize];
        let f = mesh.faces[rng.below(mesh.faces.len() as u32) as usize];
        let d = match out.len() % 4 {
            0 => rng.on_sphere(),
            1 => axes[rng.below(6) as usize],
            2 => mesh.verts[f[rng.below(3) as usize]] - o,
            _ => {
                let k = rng.below(3) as usize;
                (mesh.verts[f[k]] + mesh.verts[f[(k + 1) % 3]]) * 0.5 - o
            }
        };
        if let Ok(r) = Ray::new(o, d) {
            out.push(r);
        }
    }
    out
}

fn other_schemes() -> Vec<SchemeConfig> {
    vec![
        SchemeConfig::Grid(GridConfig {
            resolution: GridResolution::Woo(2.0),
        }),
        SchemeConfig::Grid(GridConfig {
            resolution: GridResolution::Explicit([8, 8, 8]),
        }),
        SchemeConfig::Octree(OctreeConfig {
            max_depth: 8,
            leaf_size: 4,
            ..Default::default()
        }),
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

/// Mesh and scheme pairs that miss today: their misses are printed, and fail only
/// `known_misses_are_fixed` (ignored).
// The far-from-origin icosphere's BVH misses are fixed: the BVH's box padding now
// scales with the coordinates' magnitude. The list stays for the next one.
const KNOWN_MISSES: &[(&str, &str, &str)] = &[];

#[test]
fn rays_from_inside_closed_meshes_all_hit() {
    watertight(false);
}

#[test]
fn known_misses_are_fixed() {
    watertight(true);
}

fn watertight(strict: bool) {
    let start = std::time::Instant::now();
    let mut rng = Pcg32::new(0x77a7_e271, 3);
    let mut meshes = vec![
        icosphere(Vec3::new(0.25, -0.5, 0.125), 2.0, 4),
        tessellated_cube(Vec3::new(-1.0, -2.0, -0.5), Vec3::new(3.0, 1.0, 2.5), 6),
        // Small and far from the origin, where f32 spacing is coarse next to its size.
        icosphere(Vec3::new(1000.0, -500.0, 250.0), 0.5, 3),
    ];
    if let Some(b) = bunny() {
        let open = b.open_edges();
        if open == 0 {
            meshes.push(b);
        } else {
            println!(
                "skipping the bunny: {} is not closed ({open} edges are not shared by \
                 exactly two triangles), so rays from inside may leave through a hole",
                b.name
            );
        }
    }
    let mut failures = Vec::new();
    let mut total = 0;
    let per_mesh = TOTAL_RAYS.div_ceil(meshes.len());
    for mesh in &meshes {
        assert_eq!(mesh.open_edges(), 0, "{} must be closed", mesh.name);
        let objects = mesh.objects();
        let scene = Scene::from_objects(mesh.name.clone(), objects.clone());
        let origins = inside_points(mesh, &objects, 64, &mut rng);
        assert!(origins.len() >= 16, "{}: too few inside points", mesh.name);
        let rays = inside_rays(mesh, &origins, per_mesh, &mut rng);
        let kd = Accel::build(
            &scene,
            &SchemeConfig::KdTree(KdConfig::default()),
            &BuildOptions::default(),
        )
        .expect("kd-tree");
        let mut misses = 0;
        for ray in &rays {
            match kd.trace(&objects, ray, None) {
                Ok(o) if o.hit.is_some() => {}
                other => {
                    misses += 1;
                    if misses <= 3 {
                        failures.push(format!("{}: kd-tree ray {ray:?}: {other:?}", mesh.name));
                    }
                }
            }
        }
        total += rays.len();
        // Brute force agrees, and so does every other scheme, on a subset.
        let mut brute_misses = 0;
        let subset = &rays[..SUBSET.min(rays.len())];
        for ray in subset {
            let want = brute::closest_hit(&objects, ray);
            if want.is_none() {
                brute_misses += 1;
                failures.push(format!("{}: brute force misses {ray:?}", mesh.name));
            }
            let got = kd.trace(&objects, ray, None).expect("trace").hit;
            if got.map(|h| h.t) != want.map(|h| h.t) {
                failures.push(format!(
                    "{}: kd-tree {got:?}, brute force {want:?} for {ray:?}",
                    mesh.name
                ));
            }
        }
        for cfg in other_schemes() {
            let known = KNOWN_MISSES
                .iter()
                .any(|(m, scheme, _)| mesh.name.starts_with(m) && cfg.name() == *scheme);
            let mut msgs = Vec::new();
            let accel = Accel::build(&scene, &cfg, &BuildOptions::default()).expect("build");
            let mut scheme_misses = 0;
            for ray in subset {
                if accel
                    .trace(&objects, ray, None)
                    .map_or(true, |o| o.hit.is_none())
                {
                    scheme_misses += 1;
                    if scheme_misses <= 2 {
                        msgs.push(format!("{}: {cfg:?} misses {ray:?}", mesh.name));
                    }
                }
            }
            if scheme_misses > 2 {
                msgs.push(format!(
                    "{}: {cfg:?} misses {scheme_misses} of {} rays",
                    mesh.name,
                    subset.len()
                ));
            }
            if known && !strict {
                for m in msgs {
                    println!("known miss: {m}");
                }
            } else {
                failures.extend(msgs);
            }
        }
        println!(
            "{}: {} inside points, {} rays through the kd-tree, {misses} misses; \
             {} rays against brute force ({brute_misses} misses) and {} other schemes",
            mesh.name,
            origins.len(),
            rays.len(),
            subset.len(),
            other_schemes().len()
        );
        if misses > 3 {
            failures.push(format!("{}: {misses} kd-tree misses in all", mesh.name));
        }
    }
    println!(
        "watertight: {total} rays from inside {} closed meshes in {:.1} s",
        meshes.len(),
        start.elapsed().as_secs_f64()
    );
    assert!(total >= TOTAL_RAYS);
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}
