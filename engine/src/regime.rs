//! The paper's regime: the settings and ray sets under which a measurement realises
//! the model of §3–5, and the `lines` ray kind of the surface-area argument.
//!
//! In the regime (see `docs/THEORY.md`):
//! - inclusion is exact and every object is tested at most once per ray (mailbox on);
//! - the octree refines every non-empty leaf to the minimum cell (§4.2) and the kd-tree
//!   is built by §4.3's construction (planes at the objects' extrema);
//! - rays start deep inside the Poisson field, never inside a sphere: in the centres'
//!   box shrunk by [`DEPTH_IN_FREE_PATHS`] mean free paths, or in its central fifth when
//!   the field is smaller than that, so that few rays leave before a hit (how many do
//!   is reported);
//! - N_I is traced with isotropic directions (the §4 success probabilities and §4.3's
//!   6/π are means over directions) and N_S with axis-parallel ones (§5 counts the
//!   cells crossed along an axis).

use crate::geom::{Aabb, Ray};
use crate::rng::Pcg32;
use crate::scene::{PoissonModel, Scene};
use crate::schemes::{Inclusion, KdSplit, SchemeConfig};
use glam::Vec3;
use serde::{Deserialize, Serialize};

/// How deep regime origins lie in the field, in mean free paths `1/(ρπr²)`.
pub const DEPTH_IN_FREE_PATHS: f64 = 6.0;

/// The largest share of the centres' half-side that the margin may take.
const MAX_MARGIN_FRACTION: f64 = 0.8;

/// Which directions a ray set has.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Directions {
    /// Uniform on the sphere.
    Isotropic,
    /// Uniform among ±x, ±y, ±z.
    AxisParallel,
}

impl Directions {
    /// The name used in JSON and tables.
    pub fn name(self) -> &'static str {
        match self {
            Directions::Isotropic => "isotropic",
            Directions::AxisParallel => "axis-parallel",
        }
    }
}

/// The regime's directions for N_I (§4: a mean over directions).
pub const N_I_DIRECTIONS: Directions = Directions::Isotropic;
/// The regime's directions for N_S (§5: cells counted along an axis).
pub const N_S_DIRECTIONS: Directions = Directions::AxisParallel;

/// The settings the regime fixes.
#[derive(Clone, Debug, PartialEq)]
pub struct RegimeSettings {
    /// The scheme as the regime builds it.
    pub config: SchemeConfig,
    /// Always [`Inclusion::Exact`].
    pub inclusion: Inclusion,
    /// Always on.
    pub mailbox: bool,
}

/// The scheme configuration of the regime: `cfg` with the octree refined to the
/// minimum cell and the kd-tree built by §4.3's extrema planes. The grid and the BVH
/// are unchanged.
pub fn paper_config(cfg: &SchemeConfig) -> SchemeConfig {
    match cfg {
        SchemeConfig::Octree(c) => SchemeConfig::Octree(crate::schemes::OctreeConfig {
            refine_to_min: true,
            ..*c
        }),
        SchemeConfig::KdTree(c) => SchemeConfig::KdTree(crate::schemes::KdConfig {
            split: KdSplit::Extrema,
            ..*c
        }),
        other => other.clone(),
    }
}

/// The regime's settings for `cfg`.
pub fn paper_settings(cfg: &SchemeConfig) -> RegimeSettings {
    RegimeSettings {
        config: paper_config(cfg),
        inclusion: Inclusion::Exact,
        mailbox: true,
    }
}

/// The box regime origins are drawn from: the centres' box shrunk by
/// [`DEPTH_IN_FREE_PATHS`] mean free paths, or to its central fifth when the field is
/// smaller than that.
pub fn origin_box(m: &PoissonModel) -> Aabb {
    let c = m.centre_box;
    let half = (c.extent().min_element() as f64) * 0.5;
    let free_path = crate::theory::mean_free_path(m.rho, m.radius.max(1e-30));
    let margin = (DEPTH_IN_FREE_PATHS * free_path).min(MAX_MARGIN_FRACTION * half) as f32;
    Aabb::new(c.min + Vec3::splat(margin), c.max - Vec3::splat(margin))
}

/// Point queries against a scene's spheres: is a point inside any of them?
struct SphereHash {
    cell: f32,
    origin: Vec3,
    buckets: std::collections::HashMap<[i32; 3], Vec<(Vec3, f32)>>,
}

impl SphereHash {
    /// Buckets of about a sphere's diameter (at least 1/256 of the scene's extent).
    fn of(scene: &Scene, m: &PoissonModel) -> Self {
        let cell = (2.0 * m.radius as f32).max(scene.bounds.extent().max_element() / 256.0);
        Self::new(scene, cell.max(1e-6))
    }

    fn new(scene: &Scene, cell: f32) -> Self {
        let origin = scene.bounds.min;
        let mut buckets: std::collections::HashMap<[i32; 3], Vec<(Vec3, f32)>> = Default::default();
        for o in &scene.objects {
            if let crate::object::Object::Sphere { center, radius } = o {
                let lo = Self::key(origin, cell, *center - Vec3::splat(*radius));
                let hi = Self::key(origin, cell, *center + Vec3::splat(*radius));
                for x in lo[0]..=hi[0] {
                    for y in lo[1]..=hi[1] {
                        for z in lo[2]..=hi[2] {
                            buckets
                                .entry([x, y, z])
                                .or_default()
                                .push((*center, *radius));
                        }
                    }
                }
            }
        }
        Self {
            cell,
            origin,
            buckets,
        }
    }

    fn key(origin: Vec3, cell: f32, p: Vec3) -> [i32; 3] {
        let k = ((p - origin) / cell).floor();
        [k.x as i32, k.y as i32, k.z as i32]
    }

    fn inside_any(&self, p: Vec3) -> bool {
        self.buckets
            .get(&Self::key(self.origin, self.cell, p))
            .is_some_and(|v| v.iter().any(|(c, r)| (p - *c).length_squared() <= r * r))
    }
}

/// `n` regime rays for a Poisson scene: origins uniform in [`origin_box`] and outside
/// every sphere, directions as `dirs` says. `None` for a scene without the model.
pub fn regime_rays(scene: &Scene, n: usize, seed: u64, dirs: Directions) -> Option<Vec<Ray>> {
    let m = scene.model?;
    Some(draw_regime_rays(
        &m,
        &SphereHash::of(scene, &m),
        n,
        seed,
        dirs,
    ))
}

/// The regime's two ray sets of `n` rays each: isotropic for N_I and axis-parallel for
/// N_S. `None` for a scene without the model, or a field too dense to place `n` origins
/// outside its spheres.
pub fn regime_sets(scene: &Scene, n: usize, seed: u64) -> Option<(Vec<Ray>, Vec<Ray>)> {
    let m = scene.model?;
    let hash = SphereHash::of(scene, &m);
    let full = |dirs| Some(draw_regime_rays(&m, &hash, n, seed, dirs)).filter(|v| v.len() == n);
    Some((full(N_I_DIRECTIONS)?, full(N_S_DIRECTIONS)?))
}

/// [`regime_rays`] against a built point query.
fn draw_regime_rays(
    m: &PoissonModel,
    hash: &SphereHash,
    n: usize,
    seed: u64,
    dirs: Directions,
) -> Vec<Ray> {
    let b = origin_box(m);
    let stream = match dirs {
        Directions::Isotropic => 0x7265_6769_6d65_6973,
        Directions::AxisParallel => 0x7265_6769_6d65_6178,
    };
    let mut rng = Pcg32::new(seed, stream);
    let mut out = Vec::with_capacity(n);
    // Origins inside a sphere are redrawn; a field can be so dense that nearly every
    // point is covered, so the number of draws is bounded (an acceptance below 2%
    // returns fewer rays than asked, which callers refuse).
    let mut draws = 0usize;
    let max_draws = n.saturating_mul(50).max(1000);
    while out.len() < n && draws < max_draws {
        draws += 1;
        let o = rng.in_box(b.min, b.max);
        if hash.inside_any(o) {
            continue;
        }
        let d = match dirs {
            Directions::Isotropic => rng.on_sphere(),
            Directions::AxisParallel => {
                let k = rng.below(6);
                let mut d = Vec3::ZERO;
                d[(k % 3) as usize] = if k < 3 { 1.0 } else { -1.0 };
                d
            }
        };
        if let Ok(r) = Ray::new(o, d) {
            out.push(r);
        }
    }
    out
}

/// `n` isotropic uniform lines through box `b` (Crofton's measure on the lines that
/// meet it): a point uniform on the box's surface and a cosine-weighted direction into
/// the box, each ray ending where its line leaves the box. A flat box's two faces
/// count once each, like any convex body's surface.
pub fn line_rays(b: Aabb, n: usize, seed: u64) -> Vec<Ray> {
    let e = b.extent();
    let areas = [e.y * e.z, e.z * e.x, e.x * e.y];
    let total: f32 = areas.iter().sum();
    let mut rng = Pcg32::new(seed, 0x006c_696e_6573);
    let mut out = Vec::with_capacity(n);
    if total.is_nan() || total <= 0.0 || !total.is_finite() {
        return out;
    }
    let mut attempts = 0usize;
    while out.len() < n && attempts < n.saturating_mul(4).max(16) {
        attempts += 1;
        let pick = rng.next_f32() * total;
        let axis = if pick < areas[0] {
            0
        } else if pick < areas[0] + areas[1] {
            1
        } else {
            2
        };
        let high = rng.next_u32() & 1 == 1;
        let mut o = rng.in_box(b.min, b.max);
        o[axis] = if high { b.max[axis] } else { b.min[axis] };
        let mut inward = Vec3::ZERO;
        inward[axis] = if high { -1.0 } else { 1.0 };
        let d = rng.cosine_hemisphere(inward);
        let Ok(ray) = Ray::new(o, d) else { continue };
        let (_, t1) = b.slab(&ray);
        if let Ok(r) = Ray::with_range(o, d, 0.0, t1.max(0.0)) {
            out.push(r);
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scene::poisson::{generate, PoissonParams};

    #[test]
    fn regime_origins_are_deep_and_outside_every_sphere() {
        let p = PoissonParams {
            n: 20_000,
            rho: 0.05,
            radius: 1.0,
            seed: 3,
        };
        let scene = generate(&p).expect("scene");
        let b = origin_box(&scene.model.expect("model"));
        // Half-side of the centres' cube: (20000/0.05)^(1/3)/2 = 36.84; 6 free paths
        // = 6·6.366 = 38.2 > 0.8·36.84 = 29.47, so the margin is the 80% cap and the
        // origins fill the central fifth of each edge.
        assert!((b.extent().x as f64 - 0.2 * 400_000f64.cbrt()).abs() < 1e-3);
        let rays = regime_rays(&scene, 500, 1, Directions::AxisParallel).expect("poisson");
        assert_eq!(rays.len(), 500);
        for r in &rays {
            assert!(b.contains(r.origin));
            assert_eq!(r.dir.abs().max_element(), 1.0);
            assert!(scene.objects.iter().all(|o| match o {
                crate::object::Object::Sphere { center, radius } =>
                    (r.origin - *center).length() > *radius,
                _ => true,
            }));
        }
    }

    #[test]
    fn lines_start_on_the_box_and_end_where_they_leave_it() {
        let b = Aabb::new(Vec3::new(-1.0, 0.0, 2.0), Vec3::new(3.0, 1.0, 2.5));
        let rays = line_rays(b, 2000, 4);
        assert_eq!(rays.len(), 2000);
        for r in &rays {
            let on_face = (0..3).any(|a| r.origin[a] == b.min[a] || r.origin[a] == b.max[a]);
            assert!(on_face && b.contains(r.origin));
            let end = r.at(r.t_max);
            assert!(
                b.grow(end).extent().abs_diff_eq(b.extent(), 1e-4),
                "{end:?}"
            );
        }
        // Faces are drawn by area: the two 4 × 1 faces (normal z) hold 4/(0.5+2+4) of them.
        let z = rays
            .iter()
            .filter(|r| r.origin.z == b.min.z || r.origin.z == b.max.z)
            .count() as f64;
        assert!((z / 2000.0 - 4.0 / 6.5).abs() < 0.03, "{}", z / 2000.0);
    }
}
