//! Axis-aligned boxes and rays: the geometric vocabulary shared by every scheme.

use glam::Vec3;
use serde::{Deserialize, Serialize};

/// The far slab distance is scaled by 1 + 2γ₃ (pbrt-v4's `Bounds3::IntersectP`), so
/// that rounding in the slab products never loses a box the ray meets, even a
/// degenerate one (a point, a flat polygon's box) or one far from the ray's origin.
pub const ROBUST_FAR: f32 =
    1.0 + 2.0 * (3.0 * f32::EPSILON * 0.5) / (1.0 - 3.0 * f32::EPSILON * 0.5);

/// An axis-aligned bounding box. An empty box has `min > max` on some axis.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Aabb {
    /// Lower corner.
    pub min: Vec3,
    /// Upper corner.
    pub max: Vec3,
}

impl Default for Aabb {
    fn default() -> Self {
        Self::EMPTY
    }
}

impl Aabb {
    /// The empty box: the identity of [`Aabb::union`].
    pub const EMPTY: Aabb = Aabb {
        min: Vec3::splat(f32::INFINITY),
        max: Vec3::splat(f32::NEG_INFINITY),
    };

    /// A box from its two corners.
    pub fn new(min: Vec3, max: Vec3) -> Self {
        Self { min, max }
    }

    /// The smallest box holding all `points`.
    pub fn from_points<'a>(points: impl IntoIterator<Item = &'a Vec3>) -> Self {
        points.into_iter().fold(Self::EMPTY, |b, p| b.grow(*p))
    }

    /// True when the box holds no point.
    pub fn is_empty(&self) -> bool {
        self.min.cmpgt(self.max).any()
    }

    /// This box grown to hold `p`.
    pub fn grow(self, p: Vec3) -> Self {
        Self {
            min: self.min.min(p),
            max: self.max.max(p),
        }
    }

    /// The smallest box holding both boxes.
    pub fn union(self, o: Aabb) -> Self {
        Self {
            min: self.min.min(o.min),
            max: self.max.max(o.max),
        }
    }

    /// The overlap of both boxes (possibly empty).
    pub fn intersection(self, o: Aabb) -> Self {
        Self {
            min: self.min.max(o.min),
            max: self.max.min(o.max),
        }
    }

    /// Edge lengths.
    pub fn extent(&self) -> Vec3 {
        self.max - self.min
    }

    /// Centre point.
    pub fn center(&self) -> Vec3 {
        (self.min + self.max) * 0.5
    }

    /// Surface area (0 for an empty box).
    pub fn surface_area(&self) -> f32 {
        if self.is_empty() {
            return 0.0;
        }
        let e = self.extent();
        2.0 * (e.x * e.y + e.y * e.z + e.z * e.x)
    }

    /// Volume (0 for an empty box).
    pub fn volume(&self) -> f32 {
        if self.is_empty() {
            return 0.0;
        }
        let e = self.extent();
        e.x * e.y * e.z
    }

    /// Closed overlap: boxes that only touch on a face overlap.
    /// This is the bounding-box inclusion rule of Havran's statistics.
    pub fn overlaps(&self, o: &Aabb) -> bool {
        self.min.cmple(o.max).all() && o.min.cmple(self.max).all()
    }

    /// True when `p` lies in the closed box.
    pub fn contains(&self, p: Vec3) -> bool {
        self.min.cmple(p).all() && p.cmple(self.max).all()
    }

    /// Squared distance from `p` to the closed box (0 inside).
    pub fn distance_squared(&self, p: Vec3) -> f32 {
        let d = (self.min - p).max(p - self.max).max(Vec3::ZERO);
        d.length_squared()
    }

    /// The parametric interval `[t0, t1]` in which the ray is inside the closed box,
    /// clipped to the ray's own `[t_min, t_max]`. `None` when they do not meet.
    #[inline]
    pub fn clip(&self, ray: &Ray) -> Option<(f32, f32)> {
        let (t0, t1) = self.slab(ray);
        let t0 = t0.max(ray.t_min);
        let t1 = (t1 * ROBUST_FAR).min(ray.t_max);
        (t0 <= t1).then_some((t0, t1))
    }

    /// For a ray that starts far from the box, the same line started at its entry point
    /// (found in f64), with its range shifted to match, and the entry's t along the
    /// original ray. `None` for a near ray, or one the f64 clip finds missing the box.
    ///
    /// Far means outside the box by more than its diagonal and reaching more than
    /// [`FAR_RAY_SCALES`] times the box's scale (its diagonal, or its largest
    /// coordinate magnitude if that is larger). From 4·10⁶, f32 differences of origin
    /// and object are rounded by 0.25–0.5, more than a small scene's spheres, and f32
    /// steps of t are wider than its cells; from the entry point every object test and
    /// every cell step has the precision of the scene's own coordinates. Nearer, the
    /// origin's f32 spacing is at most 8 times the scene's, and the ray is left as it
    /// is. The range starts at most one diagonal before the entry (nothing in the box
    /// lies further back).
    #[inline]
    pub fn rebase_far(&self, ray: &Ray) -> Option<(Ray, f32)> {
        if self.is_empty() {
            return None;
        }
        // In squares, so that a near ray (nearly every ray) costs no square root.
        let diagonal2 = (self.max - self.min).length_squared();
        let gap2 = (ray.origin - ray.origin.clamp(self.min, self.max)).length_squared();
        if gap2 <= diagonal2 {
            return None;
        }
        let reach = self.min.abs().max(self.max.abs()).max_element();
        let o = ray.origin.abs().max_element();
        if o * o <= FAR_RAY_SCALES * FAR_RAY_SCALES * diagonal2.max(reach * reach) {
            return None;
        }
        let diagonal = diagonal2.sqrt();
        let (a, _) = self.clip_f64(ray)?;
        let origin = (ray.origin.as_dvec3() + ray.dir.as_dvec3() * a).as_vec3();
        let back = f64::from(diagonal);
        let t_min = (f64::from(ray.t_min) - a).max(-back) as f32;
        let t_max = (f64::from(ray.t_max) - a) as f32;
        let near = Ray::with_range(origin, ray.dir, t_min, t_max).ok()?;
        // with_range keeps an already-unit direction bit for bit: the line is the same.
        Some((near, a as f32))
    }

    /// [`Aabb::clip`] in f64, for rays far from the box: at t of 4·10⁶, f32 steps of
    /// t are 0.25–0.5 wide, larger than a small scene's cells.
    pub fn clip_f64(&self, ray: &Ray) -> Option<(f64, f64)> {
        let (mut t0, mut t1) = (f64::NEG_INFINITY, f64::INFINITY);
        for a in 0..3 {
            let (o, d) = (f64::from(ray.origin[a]), f64::from(ray.dir[a]));
            let (lo, hi) = (f64::from(self.min[a]), f64::from(self.max[a]));
            if d == 0.0 {
                // Parallel to the slab: inside for all t, or never.
                if o < lo || o > hi {
                    return None;
                }
                continue;
            }
            let (ta, tb) = ((lo - o) / d, (hi - o) / d);
            t0 = t0.max(ta.min(tb));
            t1 = t1.min(ta.max(tb));
        }
        let t0 = t0.max(f64::from(ray.t_min));
        let t1 = (t1 * f64::from(ROBUST_FAR)).min(f64::from(ray.t_max));
        (t0 <= t1).then_some((t0, t1))
    }

    /// The raw slab interval of the infinite line, not clipped to the ray's range.
    /// Robust for zero direction components (Williams et al. 2005, with the
    /// `0 * inf = NaN` case resolved by the min/max order).
    #[inline]
    pub fn slab(&self, ray: &Ray) -> (f32, f32) {
        let mut t0 = f32::NEG_INFINITY;
        let mut t1 = f32::INFINITY;
        for a in 0..3 {
            let (lo, hi) = if ray.dir[a] == 0.0 {
                // Parallel to the slab: inside for all t, or never.
                if ray.origin[a] < self.min[a] || ray.origin[a] > self.max[a] {
                    return (f32::INFINITY, f32::NEG_INFINITY);
                }
                continue;
            } else {
                let ta = (self.min[a] - ray.origin[a]) * ray.inv_dir[a];
                let tb = (self.max[a] - ray.origin[a]) * ray.inv_dir[a];
                (ta.min(tb), ta.max(tb))
            };
            t0 = t0.max(lo);
            t1 = t1.min(hi);
        }
        (t0, t1)
    }
}

/// Why a ray could not be made.
#[derive(Clone, Copy, Debug, PartialEq, thiserror::Error)]
pub enum RayError {
    /// The origin has a NaN or infinite component.
    #[error("ray origin {0:?} is not finite")]
    NonFiniteOrigin(Vec3),
    /// The direction has a NaN or infinite component.
    #[error("ray direction {0:?} is not finite")]
    NonFiniteDirection(Vec3),
    /// The direction is the zero vector (or too short to normalise).
    #[error("ray direction {0:?} is zero")]
    ZeroDirection(Vec3),
    /// The origin lies beyond [`MAX_COORDINATE`].
    #[error("ray origin {0:?} is beyond the accepted coordinates ±{MAX_COORDINATE:e}")]
    OriginOutOfRange(Vec3),
}

/// The largest coordinate magnitude the engine accepts, for objects (a vertex; a
/// sphere's centre ± its radius) and ray origins alike. Scenes, structures and rays
/// beyond it are refused with an error that names the value.
///
/// The bound is where the f32 intersection maths stays finite: with every point within
/// ±L, the triangle test's largest intermediate is a product of three coordinate
/// differences, at most (2√3·L)³ ≈ 4.2e37 at L = 1e12, under f32::MAX = 3.4e38; the
/// sphere test squares distances up to 1.2e25. At 1e14 the triangle test's t overflows
/// (a ray aimed at a triangle's interior missed it), and at r = 2e19 the sphere test's
/// t was infinite.
pub const MAX_COORDINATE: f32 = 1e12;

/// How many times a box's scale (its diagonal, or its largest coordinate magnitude if
/// that is larger) a ray's origin may reach before the ray is traced from its entry
/// point ([`Aabb::rebase_far`]): beyond it the origin's f32 spacing is 8 times the
/// scene's or more, three bits of the scene's precision lost in every object test.
pub const FAR_RAY_SCALES: f32 = 8.0;

/// A ray with a unit direction, so `t` is a distance.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Ray {
    /// Origin.
    pub origin: Vec3,
    /// Unit direction.
    pub dir: Vec3,
    /// Component-wise reciprocal of `dir` (±inf for zero components).
    pub inv_dir: Vec3,
    /// Smallest accepted hit distance.
    pub t_min: f32,
    /// Largest accepted hit distance.
    pub t_max: f32,
    /// Watertight triangle test set-up (Woop, Benthin & Wald 2013): the axis of
    /// largest |dir| and the two others, swapped to keep winding.
    pub(crate) kx: usize,
    pub(crate) ky: usize,
    pub(crate) kz: usize,
    /// Shear constants of the same test.
    pub(crate) shear: Vec3,
}

impl Ray {
    /// A ray from `origin` along `dir` (normalised here), for `t` in `[0, inf)`.
    pub fn new(origin: Vec3, dir: Vec3) -> Result<Self, RayError> {
        Self::with_range(origin, dir, 0.0, f32::INFINITY)
    }

    /// A ray for `t` in `[t_min, t_max]`.
    pub fn with_range(origin: Vec3, dir: Vec3, t_min: f32, t_max: f32) -> Result<Self, RayError> {
        if !origin.is_finite() {
            return Err(RayError::NonFiniteOrigin(origin));
        }
        if origin.abs().max_element() > MAX_COORDINATE {
            return Err(RayError::OriginOutOfRange(origin));
        }
        if !dir.is_finite() {
            return Err(RayError::NonFiniteDirection(dir));
        }
        // Normalise in f64 so that tiny components (1e-30) survive.
        let d64 = dir.as_dvec3();
        let len = d64.length();
        if len.is_nan() || len <= 0.0 || !len.is_finite() {
            return Err(RayError::ZeroDirection(dir));
        }
        // An already-unit direction is kept bit for bit, so exported rays re-read
        // to the same traversal.
        let dir = if (len - 1.0).abs() <= f64::from(f32::EPSILON) * 2.0 {
            dir
        } else {
            (d64 / len).as_vec3()
        };
        if dir == Vec3::ZERO || !dir.is_finite() {
            return Err(RayError::ZeroDirection(dir));
        }
        let inv_dir = Vec3::ONE / dir;
        let kz = dir.abs().max_position();
        let mut kx = (kz + 1) % 3;
        let mut ky = (kx + 1) % 3;
        if dir[kz] < 0.0 {
            std::mem::swap(&mut kx, &mut ky);
        }
        let shear = Vec3::new(dir[kx] / dir[kz], dir[ky] / dir[kz], 1.0 / dir[kz]);
        Ok(Self {
            origin,
            dir,
            inv_dir,
            t_min,
            t_max,
            kx,
            ky,
            kz,
            shear,
        })
    }

    /// The point at distance `t`.
    #[inline]
    pub fn at(&self, t: f32) -> Vec3 {
        self.origin + self.dir * t
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ray_rejects_degenerate_input() {
        assert!(matches!(
            Ray::new(Vec3::ZERO, Vec3::ZERO),
            Err(RayError::ZeroDirection(_))
        ));
        assert!(matches!(
            Ray::new(Vec3::ZERO, Vec3::new(f32::NAN, 0.0, 1.0)),
            Err(RayError::NonFiniteDirection(_))
        ));
        assert!(matches!(
            Ray::new(Vec3::splat(f32::INFINITY), Vec3::X),
            Err(RayError::NonFiniteOrigin(_))
        ));
        let r = Ray::new(Vec3::ZERO, Vec3::new(1e-30, 0.0, 0.0)).expect("tiny but valid");
        assert_eq!(r.dir, Vec3::X);
    }

    #[test]
    fn slab_handles_axis_parallel_rays() {
        let b = Aabb::new(Vec3::ZERO, Vec3::ONE);
        // The far distance is widened by 1 + 2γ₃ (conservative against rounding).
        let r = Ray::new(Vec3::new(-1.0, 0.5, 0.5), Vec3::X).expect("valid");
        assert_eq!(b.clip(&r), Some((1.0, 2.0 * ROBUST_FAR)));
        // On the face plane y = 1: closed box, still inside.
        let r = Ray::new(Vec3::new(-1.0, 1.0, 0.5), Vec3::X).expect("valid");
        assert_eq!(b.clip(&r), Some((1.0, 2.0 * ROBUST_FAR)));
        let r = Ray::new(Vec3::new(-1.0, 1.5, 0.5), Vec3::X).expect("valid");
        assert_eq!(b.clip(&r), None);
        let r = Ray::new(Vec3::new(-1.0, 0.5, 0.5), -Vec3::X).expect("valid");
        assert_eq!(b.clip(&r), None);
    }

    #[test]
    fn box_basics() {
        let b = Aabb::new(Vec3::ZERO, Vec3::new(1.0, 2.0, 3.0));
        assert_eq!(b.surface_area(), 22.0);
        assert_eq!(b.volume(), 6.0);
        assert!(Aabb::EMPTY.is_empty());
        assert_eq!(b.distance_squared(Vec3::new(2.0, 1.0, 1.0)), 1.0);
        assert!(b.overlaps(&Aabb::new(Vec3::new(1.0, 0.0, 0.0), Vec3::splat(5.0))));
    }
}
