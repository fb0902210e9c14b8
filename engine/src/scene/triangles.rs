//! The random triangles of the paper's §6.1: `n` triangles of sizes in
//! `[size_min, size_max]` around centres uniform in a cube of volume `n/ρ`.

use super::poisson::{
    available_memory_bytes, check_count, check_f32, check_memory, check_non_negative,
    check_positive, check_reach, cube_half_side,
};
use super::{Scene, SceneError};
use crate::geom::Aabb;
use crate::object::Object;
use crate::rng::Pcg32;
use glam::Vec3;
use serde::{Deserialize, Serialize};
use std::fmt;

/// The PCG stream of the triangles; fixed, so that a seed names one scene forever.
const TRIANGLE_STREAM: u64 = 0x7472_6961_6e67_6c65; // "triangle"

/// Attempts at drawing a non-degenerate triangle before giving up. Three random
/// directions are collinear with probability 0, so even one retry is rare.
const MAX_ATTEMPTS: usize = 64;

/// A triangle counts as degenerate when twice its area is below this fraction of the
/// squared circumradius; an equilateral triangle has 2.6.
const MIN_AREA_RATIO: f32 = 1e-4;

/// Parameters of the random-triangle scene.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct TriangleParams {
    /// Number of triangles (≥ 1).
    pub n: usize,
    /// Triangle centres per unit volume (finite, > 0).
    pub rho: f64,
    /// Smallest size: the diameter of the sphere the vertices lie on (finite, ≥ 0).
    pub size_min: f64,
    /// Largest size (finite, > 0, ≥ `size_min`).
    pub size_max: f64,
    /// Seed of the [`Pcg32`] generator.
    pub seed: u64,
}

impl Default for TriangleParams {
    /// The §6.1 set-up and the `triangles:` spec defaults: n = 10000, ρ = 2·10⁻⁴,
    /// sizes 15..30, seed 1.
    fn default() -> Self {
        Self {
            n: 10_000,
            rho: 2e-4,
            size_min: 15.0,
            size_max: 30.0,
            seed: 1,
        }
    }
}

impl fmt::Display for TriangleParams {
    /// The scene spec that makes this scene, e.g.
    /// `triangles:n=10000,rho=0.0002,size=15..30,seed=1`; `size=20` when min = max.
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "triangles:n={},rho={},size=", self.n, self.rho)?;
        if self.size_min == self.size_max {
            write!(f, "{}", self.size_min)?;
        } else {
            write!(f, "{}..{}", self.size_min, self.size_max)?;
        }
        write!(f, ",seed={}", self.seed)
    }
}

impl TriangleParams {
    /// Checks every parameter; the error names the parameter and the expected range.
    pub fn validate(&self) -> Result<(), SceneError> {
        check_count("n", self.n)?;
        check_positive("rho", self.rho)?;
        check_non_negative("size_min", self.size_min)?;
        check_positive("size_max", self.size_max)?;
        check_f32("size_max", self.size_max)?;
        if self.size_min > self.size_max {
            return Err(SceneError::Spec(format!(
                "size = {}..{}: expected size_min ≤ size_max",
                self.size_min, self.size_max
            )));
        }
        let h = cube_half_side(self.n, self.rho)?;
        check_reach(
            &format!(
                "n = {}, rho = {}, size = {}",
                self.n, self.rho, self.size_max
            ),
            "triangles",
            f64::from(h) + 0.5 * self.size_max,
        )
    }

    /// The cube holding the triangle centres: volume `n/ρ`, centred at the origin.
    pub fn centre_box(&self) -> Result<Aabb, SceneError> {
        let h = cube_half_side(self.n, self.rho)?;
        Ok(Aabb::new(Vec3::splat(-h), Vec3::splat(h)))
    }
}

/// Makes the random-triangle scene. Each triangle gets a centre `c` uniform in
/// [`TriangleParams::centre_box`], a size `s` uniform in `[size_min, size_max]`, and
/// three vertices `c + (s/2)·d` for directions `d` uniform on the sphere: `s` is the
/// diameter of the sphere through the vertices, about the triangle's own diameter.
/// The same parameters always give the same scene.
pub fn generate(p: &TriangleParams) -> Result<Scene, SceneError> {
    p.validate()?;
    check_memory(&p.to_string(), p.n, available_memory_bytes())?;
    let centre_box = p.centre_box()?;
    let mut rng = Pcg32::new(p.seed, TRIANGLE_STREAM);
    let mut objects = Vec::new();
    objects.try_reserve_exact(p.n).map_err(|e| {
        SceneError::TooLarge(format!("{p}: cannot allocate {} triangles: {e}", p.n))
    })?;
    for i in 0..p.n {
        let centre = rng.in_box(centre_box.min, centre_box.max);
        let half = (0.5 * rng.range_f64(p.size_min, p.size_max)) as f32;
        let mut attempt = 0;
        let tri = loop {
            let v = [
                centre + rng.on_sphere() * half,
                centre + rng.on_sphere() * half,
                centre + rng.on_sphere() * half,
            ];
            let twice_area = (v[1] - v[0]).cross(v[2] - v[0]).length();
            // Redraw the directions, keeping the centre and size, so the centres stay
            // uniform and the sizes keep their distribution.
            if twice_area > MIN_AREA_RATIO * half * half {
                break v;
            }
            attempt += 1;
            if attempt == MAX_ATTEMPTS {
                let why = "expected sizes large enough for f32 at this scene's scale";
                return Err(SceneError::Spec(format!(
                    "{p}: triangle {i} of size {} stayed degenerate after {MAX_ATTEMPTS} \
                     draws; {why}",
                    2.0 * half
                )));
            }
        };
        objects.push(Object::Triangle(tri));
    }
    Ok(Scene::from_objects(p.to_string(), objects))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn tris(s: &Scene) -> Vec<[Vec3; 3]> {
        s.objects
            .iter()
            .map(|o| match o {
                Object::Triangle(v) => *v,
                other => panic!("expected a triangle, got {other:?}"),
            })
            .collect()
    }

    /// The largest vertex distance: at most `size`, as all vertices lie on a sphere
    /// of diameter `size`.
    fn diameter(t: &[Vec3; 3]) -> f32 {
        (t[0] - t[1])
            .length()
            .max((t[1] - t[2]).length())
            .max((t[2] - t[0]).length())
    }

    #[test]
    fn same_seed_same_scene_other_seed_other_scene() {
        let p = TriangleParams {
            n: 500,
            ..Default::default()
        };
        let a = generate(&p).expect("valid");
        let b = generate(&p).expect("valid");
        let c = generate(&TriangleParams { seed: 2, ..p }).expect("valid");
        assert_eq!(a.objects, b.objects);
        assert_ne!(a.objects, c.objects);
    }

    #[test]
    fn triangles_have_the_requested_sizes_and_are_not_degenerate() {
        let p = TriangleParams {
            n: 2000,
            seed: 5,
            ..Default::default()
        };
        let s = generate(&p).expect("valid");
        assert_eq!(s.name, "triangles:n=2000,rho=0.0002,size=15..30,seed=5");
        let t = tris(&s);
        assert_eq!(t.len(), 2000);
        let b = p.centre_box().expect("valid box");
        // Volume n/ρ = 10^7: side 215.44.
        assert!((b.volume() / 1e7 - 1.0).abs() < 1e-5);
        let grown = Aabb::new(b.min - 15.0, b.max + 15.0);
        let mut diameters = Vec::new();
        for v in &t {
            assert!(v.iter().all(|x| grown.contains(*x)));
            let d = diameter(v);
            // Chords of a sphere of diameter ≤ 30.
            assert!(d <= 30.0 + 1e-3, "diameter {d}");
            assert!((v[1] - v[0]).cross(v[2] - v[0]).length() > 1e-3);
            diameters.push(d);
        }
        // The vertex sphere's diameter is uniform in [15, 30]; the triangle's own
        // diameter is a bit smaller but of that order.
        let mean = diameters.iter().sum::<f32>() / diameters.len() as f32;
        assert!((12.0..22.5).contains(&mean), "mean diameter {mean}");
        // Centres are uniform: the vertex means spread over the whole cube.
        let centroids: Vec<Vec3> = t.iter().map(|v| (v[0] + v[1] + v[2]) / 3.0).collect();
        let upper = centroids.iter().filter(|c| c.x > 0.0).count();
        // Binomial(2000, 1/2): σ = 22.4.
        assert!((1000usize.abs_diff(upper)) < 90, "{upper} of 2000 in x > 0");
    }

    #[test]
    fn fixed_size_and_zero_min_size() {
        let p = TriangleParams {
            n: 100,
            size_min: 20.0,
            size_max: 20.0,
            ..Default::default()
        };
        let s = generate(&p).expect("valid");
        assert_eq!(s.name, "triangles:n=100,rho=0.0002,size=20,seed=1");
        for v in tris(&s) {
            assert!(diameter(&v) <= 20.0 + 1e-3);
        }
        let p = TriangleParams { size_min: 0.0, ..p };
        assert_eq!(generate(&p).expect("valid").objects.len(), 100);
    }

    #[test]
    fn invalid_parameters_name_the_parameter_and_range() {
        let msg = |p: TriangleParams| match generate(&p) {
            Err(SceneError::Spec(m)) => m,
            other => panic!("expected a spec error, got {other:?}"),
        };
        let ok = TriangleParams::default();
        assert_eq!(
            msg(TriangleParams { n: 0, ..ok }),
            "n = 0: expected an integer ≥ 1"
        );
        assert_eq!(
            msg(TriangleParams { rho: -1.0, ..ok }),
            "rho = -1: expected a finite number > 0"
        );
        assert_eq!(
            msg(TriangleParams {
                size_min: -1.0,
                ..ok
            }),
            "size_min = -1: expected a finite number ≥ 0"
        );
        assert_eq!(
            msg(TriangleParams {
                size_min: 0.0,
                size_max: 0.0,
                ..ok
            }),
            "size_max = 0: expected a finite number > 0"
        );
        assert_eq!(
            msg(TriangleParams {
                size_max: f64::NAN,
                ..ok
            }),
            "size_max = NaN: expected a finite number > 0"
        );
        assert_eq!(
            msg(TriangleParams {
                size_min: 30.0,
                size_max: 15.0,
                ..ok
            }),
            "size = 30..15: expected size_min ≤ size_max"
        );
    }

    #[test]
    fn tiny_triangles_far_out_are_refused_not_looped_on() {
        // At coordinates near 10^7, f32 spacing is 1: triangles of size 10^-3 collapse.
        let p = TriangleParams {
            n: 10,
            rho: 1e-21,
            size_min: 1e-3,
            size_max: 1e-3,
            seed: 1,
        };
        match generate(&p) {
            Err(SceneError::Spec(m)) => assert!(m.contains("stayed degenerate"), "{m}"),
            other => panic!("expected a degenerate-triangle error, got {other:?}"),
        }
    }

    #[test]
    fn huge_scenes_are_refused_before_allocating() {
        let p = TriangleParams {
            n: 1_000_000_000_000,
            ..Default::default()
        };
        assert!(matches!(generate(&p), Err(SceneError::TooLarge(_))));
    }
}
