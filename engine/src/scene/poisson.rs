//! The paper's scene model: `n` spheres of radius `r` whose centres are uniform in a cube
//! of volume `n/ρ`, i.e. a Poisson process of intensity ρ conditioned on holding `n`
//! points. Also the validation and memory guard shared with the random triangles.

use super::{PoissonModel, Scene, SceneError};
use crate::geom::Aabb;
use crate::object::Object;
use crate::rng::Pcg32;
use glam::Vec3;
use serde::{Deserialize, Serialize};
use std::fmt;

/// The PCG stream of the sphere centres. Fixed, so that a seed names one scene forever.
const CENTRE_STREAM: u64 = 0x0070_6f69_7373_6f6e; // "poisson"

/// Bytes a scheme needs per object beyond the object itself: every scheme keeps at
/// least a bounding box and one index per object, so a scene that leaves no room for
/// them is useless and is refused up front.
const SCHEME_BYTES_PER_OBJECT: u64 = (std::mem::size_of::<Aabb>() + 8) as u64;

/// A fixed allowance for everything that does not scale with `n`.
const FIXED_MARGIN_BYTES: u64 = 16 << 20;

/// Parameters of the Poisson sphere scene.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct PoissonParams {
    /// Number of spheres (≥ 1).
    pub n: usize,
    /// Intensity ρ: sphere centres per unit volume (finite, > 0).
    pub rho: f64,
    /// Sphere radius r (finite, ≥ 0; 0 gives points).
    pub radius: f64,
    /// Seed of the [`Pcg32`] generator.
    pub seed: u64,
}

impl Default for PoissonParams {
    /// The defaults of the `poisson:` scene spec: n = 10000, ρ = 0.05, r = 1, seed 1.
    fn default() -> Self {
        Self {
            n: 10_000,
            rho: 0.05,
            radius: 1.0,
            seed: 1,
        }
    }
}

impl fmt::Display for PoissonParams {
    /// The scene spec that makes this scene, e.g. `poisson:n=1000,rho=0.05,r=1,seed=7`.
    /// Floats print in Rust's shortest round-trip form, so parsing gives back `self`.
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "poisson:n={},rho={},r={},seed={}",
            self.n, self.rho, self.radius, self.seed
        )
    }
}

impl PoissonParams {
    /// Checks every parameter; the error names the parameter and the expected range.
    pub fn validate(&self) -> Result<(), SceneError> {
        check_count("n", self.n)?;
        check_positive("rho", self.rho)?;
        check_non_negative("r", self.radius)?;
        check_f32("r", self.radius)?;
        let h = cube_half_side(self.n, self.rho)?;
        check_reach(
            &format!("n = {}, rho = {}, r = {}", self.n, self.rho, self.radius),
            "spheres",
            f64::from(h) + self.radius,
        )
    }

    /// The cube holding the centres: volume `n/ρ`, centred at the origin.
    pub fn centre_box(&self) -> Result<Aabb, SceneError> {
        let h = cube_half_side(self.n, self.rho)?;
        Ok(Aabb::new(Vec3::splat(-h), Vec3::splat(h)))
    }
}

/// Makes the Poisson sphere scene: centres uniform in [`PoissonParams::centre_box`],
/// all radii `r`. The same parameters always give the same scene.
///
/// Refuses with [`SceneError::TooLarge`], before allocating, a scene that would take
/// more than half of the available memory.
pub fn generate(p: &PoissonParams) -> Result<Scene, SceneError> {
    p.validate()?;
    check_memory(&p.to_string(), p.n, available_memory_bytes())?;
    let centre_box = p.centre_box()?;
    let radius = p.radius as f32;
    let mut rng = Pcg32::new(p.seed, CENTRE_STREAM);
    let mut objects = Vec::new();
    objects
        .try_reserve_exact(p.n)
        .map_err(|e| SceneError::TooLarge(format!("{p}: cannot allocate {} spheres: {e}", p.n)))?;
    objects.extend((0..p.n).map(|_| Object::Sphere {
        center: rng.in_box(centre_box.min, centre_box.max),
        radius,
    }));
    let mut scene = Scene {
        name: p.to_string(),
        objects,
        model: Some(PoissonModel {
            rho: p.rho,
            radius: p.radius,
            n: p.n,
            centre_box,
        }),
        ..Default::default()
    };
    scene.recompute_bounds();
    Ok(scene)
}

/// Bytes of memory this process may still allocate ([`crate::mem::available_bytes`]).
pub fn available_memory_bytes() -> u64 {
    crate::mem::available_bytes()
}

/// Estimated bytes of a scene of `n` objects, with the room a scheme will need.
pub fn estimated_bytes(n: usize) -> u64 {
    let per_object = std::mem::size_of::<Object>() as u64 + SCHEME_BYTES_PER_OBJECT;
    (n as u64)
        .saturating_mul(per_object)
        .saturating_add(FIXED_MARGIN_BYTES)
}

/// Refuses a scene of `n` objects whose estimate exceeds half of `available` bytes.
pub(crate) fn check_memory(what: &str, n: usize, available: u64) -> Result<(), SceneError> {
    let need = estimated_bytes(n);
    let limit = available / 2;
    if need > limit {
        return Err(SceneError::TooLarge(format!(
            "{what}: {n} objects need about {:.2} GiB, more than half of the {:.2} GiB of \
             available memory; use a smaller n",
            gib(need),
            gib(available)
        )));
    }
    Ok(())
}

fn gib(bytes: u64) -> f64 {
    bytes as f64 / (1u64 << 30) as f64
}

/// `n ≥ 1`.
pub(crate) fn check_count(name: &str, n: usize) -> Result<(), SceneError> {
    if n == 0 {
        return Err(SceneError::Spec(format!(
            "{name} = 0: expected an integer ≥ 1"
        )));
    }
    Ok(())
}

/// Finite and > 0.
pub(crate) fn check_positive(name: &str, x: f64) -> Result<(), SceneError> {
    if !(x.is_finite() && x > 0.0) {
        return Err(SceneError::Spec(format!(
            "{name} = {x}: expected a finite number > 0"
        )));
    }
    Ok(())
}

/// Finite and ≥ 0.
pub(crate) fn check_non_negative(name: &str, x: f64) -> Result<(), SceneError> {
    if !(x.is_finite() && x >= 0.0) {
        return Err(SceneError::Spec(format!(
            "{name} = {x}: expected a finite number ≥ 0"
        )));
    }
    Ok(())
}

/// Representable as a finite f32, the precision objects are stored in.
pub(crate) fn check_f32(name: &str, x: f64) -> Result<(), SceneError> {
    if !(x as f32).is_finite() {
        return Err(SceneError::Spec(format!(
            "{name} = {x}: expected a number below {:e} (objects are stored in f32)",
            f32::MAX
        )));
    }
    Ok(())
}

/// Refuses parameters `what` whose `objects` would reach beyond
/// [`crate::geom::MAX_COORDINATE`] from the origin.
pub(crate) fn check_reach(what: &str, objects: &str, reach: f64) -> Result<(), SceneError> {
    let limit = crate::geom::MAX_COORDINATE;
    if reach > f64::from(limit) {
        return Err(SceneError::Spec(format!(
            "{what}: the {objects} would reach {reach:.3e}; expected coordinates within \
             ±{limit:e}, where the f32 intersection tests stay finite"
        )));
    }
    Ok(())
}

/// Half the side of the cube of volume `n/ρ`, which must be finite in f32.
pub(crate) fn cube_half_side(n: usize, rho: f64) -> Result<f32, SceneError> {
    let half = 0.5 * (n as f64 / rho).cbrt();
    let h = half as f32;
    if !(h.is_finite() && h > 0.0) {
        return Err(SceneError::Spec(format!(
            "n = {n}, rho = {rho}: the cube of volume n/rho has side {}, expected a \
             finite side > 0 in f32",
            2.0 * half
        )));
    }
    Ok(h)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn params(n: usize, seed: u64) -> PoissonParams {
        PoissonParams {
            n,
            rho: 0.05,
            radius: 1.0,
            seed,
        }
    }

    fn centres(s: &Scene) -> Vec<Vec3> {
        s.objects
            .iter()
            .map(|o| match o {
                Object::Sphere { center, .. } => *center,
                other => panic!("expected a sphere, got {other:?}"),
            })
            .collect()
    }

    #[test]
    fn same_seed_same_scene_other_seed_other_scene() {
        let a = generate(&params(1000, 7)).expect("valid");
        let b = generate(&params(1000, 7)).expect("valid");
        let c = generate(&params(1000, 8)).expect("valid");
        assert_eq!(a.objects, b.objects);
        assert_ne!(a.objects, c.objects);
        // Not just a permutation or a shift: almost no centre is shared.
        let ca = centres(&a);
        let shared = centres(&c).iter().filter(|p| ca.contains(p)).count();
        assert_eq!(shared, 0);
    }

    #[test]
    fn scene_carries_model_name_and_bounds() {
        let p = PoissonParams {
            n: 1000,
            rho: 0.05,
            radius: 1.0,
            seed: 7,
        };
        let s = generate(&p).expect("valid");
        assert_eq!(s.name, "poisson:n=1000,rho=0.05,r=1,seed=7");
        let m = s.model.expect("model is set");
        assert_eq!((m.n, m.rho, m.radius), (1000, 0.05, 1.0));
        // Volume n/ρ = 20000, side 27.144...
        let side = 20_000f64.cbrt() as f32;
        assert!(
            (m.centre_box.extent() - Vec3::splat(side))
                .abs()
                .max_element()
                < 1e-4
        );
        assert!(m.centre_box.center().abs().max_element() < 1e-6);
        assert!((m.centre_box.volume() - 20_000.0).abs() < 0.1);
        let inside = centres(&s)
            .iter()
            .filter(|c| m.centre_box.contains(**c))
            .count();
        assert_eq!(inside, 1000);
        assert!(s
            .objects
            .iter()
            .all(|o| matches!(o, Object::Sphere { radius, .. } if *radius == 1.0)));
        // The bounds are the centres' box grown by r, and within the cube grown by r.
        let grown = Aabb::new(m.centre_box.min - 1.0, m.centre_box.max + 1.0);
        assert!(grown.contains(s.bounds.min) && grown.contains(s.bounds.max));
        assert!(s.bounds.extent().min_element() > side - 0.5);
        assert!(s.materials.is_empty() && s.warnings.is_empty());
    }

    #[test]
    fn zero_radius_is_allowed() {
        let mut p = params(10, 1);
        p.radius = 0.0;
        let s = generate(&p).expect("r = 0 is a valid scene of points");
        assert_eq!(s.objects.len(), 10);
    }

    #[test]
    fn sub_box_counts_match_rho_times_volume() {
        // A cube of a third of the side holds 1/27 of the volume: E = n/27 = 370.37,
        // σ = sqrt(n p (1-p)) = 18.9 per scene; over 20 seeds the mean has σ = 4.2.
        let n = 10_000;
        let mut total = 0usize;
        let seeds = 20;
        for seed in 1..=seeds {
            let s = generate(&params(n, seed)).expect("valid");
            let b = s.model.expect("model").centre_box;
            let sub = Aabb::new(b.min, b.min + b.extent() / 3.0);
            total += centres(&s).iter().filter(|c| sub.contains(**c)).count();
        }
        let mean = total as f64 / seeds as f64;
        let expected = 0.05 * (n as f64 / 0.05) / 27.0;
        let p = 1.0 / 27.0;
        let sigma_mean = (n as f64 * p * (1.0 - p) / seeds as f64).sqrt();
        assert!(
            (mean - expected).abs() < 4.0 * sigma_mean,
            "mean {mean} vs ρV = {expected} (σ of the mean {sigma_mean})"
        );
    }

    #[test]
    fn cell_counts_have_poisson_dispersion() {
        // 4 x 4 x 4 cells: each count is Binomial(n, 1/64), whose variance is
        // n p (1-p) ≈ its mean. Clustering or a lattice would push the ratio off 1.
        let n = 12_800;
        let s = generate(&params(n, 3)).expect("valid");
        let b = s.model.expect("model").centre_box;
        let mut counts = [0usize; 64];
        for c in centres(&s) {
            let u = ((c - b.min) / b.extent() * 4.0).floor();
            let i = u.clamp(Vec3::ZERO, Vec3::splat(3.0)).as_uvec3();
            counts[(i.x + 4 * i.y + 16 * i.z) as usize] += 1;
        }
        let mean = n as f64 / 64.0;
        assert_eq!(counts.iter().sum::<usize>(), n);
        let var = counts
            .iter()
            .map(|&k| (k as f64 - mean).powi(2))
            .sum::<f64>()
            / 63.0;
        let ratio = var / (mean * (1.0 - 1.0 / 64.0));
        // The ratio has a standard deviation of about sqrt(2/63) = 0.18.
        assert!((0.45..1.55).contains(&ratio), "dispersion ratio {ratio}");
    }

    #[test]
    fn invalid_parameters_name_the_parameter_and_range() {
        let msg = |p: PoissonParams| match generate(&p) {
            Err(SceneError::Spec(m)) => m,
            other => panic!("expected a spec error, got {other:?}"),
        };
        let ok = params(10, 1);
        assert_eq!(
            msg(PoissonParams { n: 0, ..ok }),
            "n = 0: expected an integer ≥ 1"
        );
        assert_eq!(
            msg(PoissonParams { rho: -1.0, ..ok }),
            "rho = -1: expected a finite number > 0"
        );
        assert_eq!(
            msg(PoissonParams { rho: 0.0, ..ok }),
            "rho = 0: expected a finite number > 0"
        );
        assert_eq!(
            msg(PoissonParams {
                rho: f64::NAN,
                ..ok
            }),
            "rho = NaN: expected a finite number > 0"
        );
        assert_eq!(
            msg(PoissonParams {
                rho: f64::INFINITY,
                ..ok
            }),
            "rho = inf: expected a finite number > 0"
        );
        assert_eq!(
            msg(PoissonParams { radius: -0.5, ..ok }),
            "r = -0.5: expected a finite number ≥ 0"
        );
        assert!(msg(PoissonParams {
            radius: 1e300,
            ..ok
        })
        .starts_with("r = 1000"));
        assert!(msg(PoissonParams { rho: 1e-300, ..ok }).contains("expected a finite side"));
    }

    #[test]
    fn huge_scenes_are_refused_before_allocating() {
        // 10^12 spheres need terabytes: refused on any machine, without allocating.
        let p = params(1_000_000_000_000, 1);
        match generate(&p) {
            Err(SceneError::TooLarge(m)) => {
                assert!(m.contains("poisson:n=1000000000000"), "{m}");
                assert!(m.contains("use a smaller n"), "{m}");
            }
            other => panic!(
                "expected TooLarge, got {:?}",
                other.map(|s| s.objects.len())
            ),
        }
        // 10^9 spheres against 16 GiB: refused.
        assert!(matches!(
            check_memory("x", 1_000_000_000, 16 << 30),
            Err(SceneError::TooLarge(_))
        ));
        assert!(check_memory("x", 1_000_000, 16 << 30).is_ok());
        // And on this machine, whenever its memory is below the estimate.
        if estimated_bytes(1_000_000_000) > available_memory_bytes() / 2 {
            assert!(matches!(
                generate(&params(1_000_000_000, 1)),
                Err(SceneError::TooLarge(_))
            ));
        } else {
            eprintln!("skipping the n = 10^9 refusal: this machine has the memory for it");
        }
    }
}
