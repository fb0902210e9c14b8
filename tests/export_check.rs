//! The counters are reproducible from the exported files alone: `accelscope trace`
//! writes rays.csv, cells.csv and objects.csv; this test re-reads them, finds the
//! first hits by brute force over the exported objects, and recomputes n_s and n_i
//! from the exported cells with the leaf rule.

use accelscope::engine::geom::{Aabb, Ray};
use accelscope::engine::object::{Object, Polygon};
use accelscope::engine::schemes::brute;
use glam::Vec3;
use std::collections::HashSet;
use std::path::Path;
use std::process::Command;

mod common;

struct RayRow {
    ray: Ray,
    hit: Option<(u32, f32)>,
    n_i: u32,
    n_s: u32,
    n_empty: u32,
}

fn read_csv(p: &Path) -> Vec<Vec<String>> {
    let text = std::fs::read_to_string(p).expect("exported file");
    text.lines()
        .skip(1)
        .map(|l| l.split(',').map(str::to_string).collect())
        .collect()
}

fn nums(s: &str) -> Vec<f32> {
    s.split_whitespace()
        .map(|x| x.parse().expect("number"))
        .collect()
}

fn read_objects(p: &Path) -> Vec<Object> {
    read_csv(p)
        .iter()
        .map(|r| {
            let d = nums(&r[2]);
            let v: Vec<Vec3> = d.chunks_exact(3).map(Vec3::from_slice).collect();
            match r[1].as_str() {
                "sphere" => Object::Sphere {
                    center: Vec3::new(d[0], d[1], d[2]),
                    radius: d[3],
                },
                "triangle" => Object::Triangle([v[0], v[1], v[2]]),
                "polygon" => Object::Polygon(Polygon::new(v).expect("polygon")),
                k => panic!("unknown kind {k}"),
            }
        })
        .collect()
}

fn read_cells(p: &Path) -> Vec<(Aabb, Vec<u32>)> {
    read_csv(p)
        .iter()
        .map(|r| {
            let f: Vec<f32> = r[1..7].iter().map(|x| x.parse().expect("number")).collect();
            let objs = r[7]
                .split_whitespace()
                .map(|x| x.parse().expect("id"))
                .collect();
            (
                Aabb::new(Vec3::new(f[0], f[1], f[2]), Vec3::new(f[3], f[4], f[5])),
                objs,
            )
        })
        .collect()
}

fn read_rays(p: &Path) -> Vec<RayRow> {
    read_csv(p)
        .iter()
        .map(|r| {
            let f: Vec<f32> = r[1..7].iter().map(|x| x.parse().expect("number")).collect();
            let ray =
                Ray::new(Vec3::new(f[0], f[1], f[2]), Vec3::new(f[3], f[4], f[5])).expect("ray");
            assert_eq!(
                ray.dir,
                Vec3::new(f[3], f[4], f[5]),
                "exported directions are unit vectors"
            );
            let hit = (r[7] == "1").then(|| (r[8].parse().expect("id"), r[9].parse().expect("t")));
            if r[7] == "0" {
                assert_eq!((r[8].as_str(), r[9].as_str()), ("-1", ""));
            }
            RayRow {
                ray,
                hit,
                n_i: r[10].parse().expect("n_i"),
                n_s: r[11].parse().expect("n_s"),
                n_empty: r[12].parse().expect("n_empty"),
            }
        })
        .collect()
}

/// Leaves the segment passes through (interior, shrunk by eps) and those it may touch.
fn leaf_sets(cells: &[(Aabb, Vec<u32>)], seg: &Ray, eps: f32) -> (Vec<usize>, Vec<usize>) {
    let (mut must, mut may) = (Vec::new(), Vec::new());
    for (i, (b, _)) in cells.iter().enumerate() {
        let shrunk = Aabb::new(b.min + Vec3::splat(eps), b.max - Vec3::splat(eps));
        if !shrunk.is_empty() && shrunk.clip(seg).is_some_and(|(a, c)| c - a > eps) {
            must.push(i);
        }
        let grown = Aabb::new(b.min - Vec3::splat(eps), b.max + Vec3::splat(eps));
        let mut s = *seg;
        s.t_max += eps;
        if grown.clip(&s).is_some() {
            may.push(i);
        }
    }
    (must, may)
}

fn check(scheme: &[&str], scene: &str, mailbox: bool) {
    let dir = tempdir();
    let (rays, cells, objects) = (
        dir.join("rays.csv"),
        dir.join("cells.csv"),
        dir.join("objects.csv"),
    );
    common::stdout_of(
        Command::new(env!("CARGO_BIN_EXE_accelscope"))
            .args(["trace", "--scene", scene, "--rays", "3000", "--seed", "5"])
            .args(scheme)
            .args(["--mailbox", if mailbox { "on" } else { "off" }])
            .arg("--out")
            .arg(&rays)
            .arg("--cells")
            .arg(&cells)
            .arg("--objects")
            .arg(&objects),
        "accelscope trace",
    );
    let objs = read_objects(&objects);
    let cells = read_cells(&cells);
    let rows = read_rays(&rays);
    assert_eq!(rows.len(), 3000);
    let root = cells.iter().fold(Aabb::EMPTY, |b, c| b.union(c.0));
    let eps = root.extent().max_element() * 2e-6;
    let mut ambiguous = 0;
    for (k, r) in rows.iter().enumerate() {
        let want = brute::closest_hit(&objs, &r.ray).map(|h| (h.object, h.t));
        assert_eq!(r.hit, want, "{scheme:?} ray {k}");
        let t_stop = match r.hit {
            Some((_, t)) => t,
            None => root.clip(&r.ray).map_or(0.0, |(_, t1)| t1),
        };
        let mut seg = r.ray;
        seg.t_max = t_stop;
        let (must, may) = leaf_sets(&cells, &seg, eps);
        assert!(
            must.len() as u32 <= r.n_s && r.n_s <= may.len() as u32,
            "{scheme:?} ray {k}: n_s {} outside [{}, {}]",
            r.n_s,
            must.len(),
            may.len()
        );
        if must.len() != may.len() {
            ambiguous += 1;
            continue;
        }
        let n_i: usize = if mailbox {
            must.iter()
                .flat_map(|&c| cells[c].1.iter())
                .collect::<HashSet<_>>()
                .len()
        } else {
            must.iter().map(|&c| cells[c].1.len()).sum()
        };
        assert_eq!(r.n_i as usize, n_i, "{scheme:?} ray {k}: n_i");
        let empty = must.iter().filter(|&&c| cells[c].1.is_empty()).count();
        assert_eq!(r.n_empty as usize, empty, "{scheme:?} ray {k}: n_empty");
    }
    // Random rays graze a cell boundary only by accident.
    assert!(ambiguous < 60, "{scheme:?}: {ambiguous} ambiguous rays");
}

fn tempdir() -> std::path::PathBuf {
    static N: std::sync::atomic::AtomicUsize = std::sync::atomic::AtomicUsize::new(0);
    let d = std::env::temp_dir().join(format!(
        "accelscope-export-{}-{}",
        std::process::id(),
        N.fetch_add(1, std::sync::atomic::Ordering::Relaxed)
    ));
    std::fs::create_dir_all(&d).expect("temp dir");
    d
}

const SCENE: &str = "poisson:n=2000,rho=0.05,r=1,seed=3";
const TRIS: &str = "triangles:n=1500,rho=0.002,size=4..8,seed=4";

#[test]
fn grid_counters_follow_from_exported_cells() {
    for s in [SCENE, TRIS] {
        check(&["--scheme", "grid", "--d", "2"], s, false);
        check(&["--scheme", "grid", "--woo", "1"], s, true);
    }
}

#[test]
fn octree_counters_follow_from_exported_cells() {
    for s in [SCENE, TRIS] {
        check(&["--scheme", "octree", "--max-depth", "6"], s, false);
        check(
            &["--scheme", "octree", "--max-depth", "4", "--refine-to-min"],
            s,
            true,
        );
    }
}

#[test]
fn kdtree_counters_follow_from_exported_cells() {
    for s in [SCENE, TRIS] {
        check(&["--scheme", "kdtree"], s, false);
        check(&["--scheme", "kdtree", "--split", "extrema"], s, true);
    }
}
