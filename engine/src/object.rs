//! Scene objects and their exact tests: ray intersection, bounding box, and box overlap.

use crate::geom::{Aabb, Ray};
use glam::{Mat4, Vec2, Vec3, Vec4};
use serde::{Deserialize, Serialize};

/// One object of a scene. An NFF polygon is one object, however many vertices it has.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub enum Object {
    /// A sphere.
    Sphere {
        /// Centre.
        center: Vec3,
        /// Radius (≥ 0).
        radius: f32,
    },
    /// A triangle, tested watertight.
    Triangle([Vec3; 3]),
    /// A planar polygon with any number of vertices, convex or not.
    Polygon(Polygon),
}

/// A planar polygon, convex or concave, with its plane precomputed.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Polygon {
    /// Vertices in order.
    pub verts: Vec<Vec3>,
    /// Unit normal (Newell's method).
    pub normal: Vec3,
    /// Plane offset: `normal · x = d` on the plane.
    pub d: f32,
    /// The axis dropped when projecting to 2D (largest |normal| component).
    pub drop_axis: usize,
}

/// Why an object is unusable.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum ObjectError {
    /// A polygon needs three vertices.
    #[error("a polygon needs at least 3 vertices, got {0}")]
    TooFewVertices(usize),
    /// A polygon whose vertices are collinear or coincident has no plane.
    #[error("the polygon is degenerate (its vertices are collinear or coincident, so they span no plane)")]
    Degenerate,
    /// The vertices span a plane, but the polygon's loops cancel: a self-intersecting
    /// outline like a bow-tie, whose signed area is zero, has no normal to fit.
    #[error("the polygon's signed area is zero (it crosses itself, like a bow-tie, and its loops cancel); split it into simple polygons")]
    ZeroArea,
}

impl Polygon {
    /// A polygon from its vertices; the plane is fitted with Newell's method.
    pub fn new(verts: Vec<Vec3>) -> Result<Self, ObjectError> {
        if verts.len() < 3 {
            return Err(ObjectError::TooFewVertices(verts.len()));
        }
        let mut n = Vec3::ZERO;
        let c = verts.iter().copied().sum::<Vec3>() / verts.len() as f32;
        for (i, a) in verts.iter().enumerate() {
            let b = verts[(i + 1) % verts.len()];
            let (a, b) = (*a - c, b - c);
            n += Vec3::new(
                (a.y - b.y) * (a.z + b.z),
                (a.z - b.z) * (a.x + b.x),
                (a.x - b.x) * (a.y + b.y),
            );
        }
        // Divided by its largest component first, so that the length of a large
        // polygon's n (components up to 1e25 within the accepted coordinates) does
        // not overflow in its squares.
        let m = n.abs().max_element();
        if !(m > 0.0 && m.is_finite()) {
            let spans_plane = verts.iter().any(|&a| {
                verts.iter().any(|&b| {
                    let (a, b) = (a - verts[0], b - verts[0]);
                    let m = a.abs().max_element().max(b.abs().max_element());
                    m > 0.0 && (a / m).cross(b / m) != Vec3::ZERO
                })
            });
            return Err(if m == 0.0 && spans_plane {
                ObjectError::ZeroArea
            } else {
                ObjectError::Degenerate
            });
        }
        let normal = (n / m).normalize();
        Ok(Self {
            d: normal.dot(c),
            drop_axis: normal.abs().max_position(),
            normal,
            verts,
        })
    }

    fn project(&self, p: Vec3) -> Vec2 {
        match self.drop_axis {
            0 => Vec2::new(p.y, p.z),
            1 => Vec2::new(p.z, p.x),
            _ => Vec2::new(p.x, p.y),
        }
    }

    /// Crossing-number point-in-polygon test in the projection plane: exact for
    /// concave polygons too.
    fn contains_projected(&self, q: Vec2) -> bool {
        let mut inside = false;
        let n = self.verts.len();
        let mut j = n - 1;
        for i in 0..n {
            let a = self.project(self.verts[i]);
            let b = self.project(self.verts[j]);
            if (a.y > q.y) != (b.y > q.y) {
                let x = a.x + (q.y - a.y) * (b.x - a.x) / (b.y - a.y);
                if q.x < x {
                    inside = !inside;
                }
            }
            j = i;
        }
        inside
    }

    /// Splits the polygon into triangles by ear clipping in the projection plane;
    /// works for simple concave polygons. Used by the exact box test.
    pub fn triangulate(&self) -> Vec<[Vec3; 3]> {
        let pts: Vec<Vec2> = self.verts.iter().map(|v| self.project(*v)).collect();
        let area: f32 = (0..pts.len())
            .map(|i| pts[i].perp_dot(pts[(i + 1) % pts.len()]))
            .sum();
        let sign = if area >= 0.0 { 1.0 } else { -1.0 };
        let mut idx: Vec<usize> = (0..pts.len()).collect();
        let mut tris = Vec::with_capacity(pts.len().saturating_sub(2));
        // Each pass removes one ear; the bound stops a degenerate input from looping.
        let mut guard = pts.len() * pts.len() + 3;
        while idx.len() > 3 && guard > 0 {
            guard -= 1;
            let m = idx.len();
            let mut clipped = false;
            for k in 0..m {
                let (ia, ib, ic) = (idx[(k + m - 1) % m], idx[k], idx[(k + 1) % m]);
                let (a, b, c) = (pts[ia], pts[ib], pts[ic]);
                if sign * (b - a).perp_dot(c - b) <= 0.0 {
                    continue; // reflex or flat corner: not an ear
                }
                let blocked = idx.iter().any(|&o| {
                    o != ia && o != ib && o != ic && point_in_triangle_2d(pts[o], a, b, c)
                });
                if !blocked {
                    tris.push([self.verts[ia], self.verts[ib], self.verts[ic]]);
                    idx.remove(k);
                    clipped = true;
                    break;
                }
            }
            if !clipped {
                break;
            }
        }
        // Whatever is left (a triangle, or a degenerate remainder) becomes a fan.
        for k in 1..idx.len().saturating_sub(1) {
            tris.push([
                self.verts[idx[0]],
                self.verts[idx[k]],
                self.verts[idx[k + 1]],
            ]);
        }
        tris
    }
}

fn point_in_triangle_2d(p: Vec2, a: Vec2, b: Vec2, c: Vec2) -> bool {
    let d1 = (b - a).perp_dot(p - a);
    let d2 = (c - b).perp_dot(p - b);
    let d3 = (a - c).perp_dot(p - c);
    let neg = d1 < 0.0 || d2 < 0.0 || d3 < 0.0;
    let pos = d1 > 0.0 || d2 > 0.0 || d3 > 0.0;
    !(neg && pos)
}

impl Object {
    /// The kind's name as used in `objects.csv`.
    pub fn kind_name(&self) -> &'static str {
        match self {
            Object::Sphere { .. } => "sphere",
            Object::Triangle(_) => "triangle",
            Object::Polygon(_) => "polygon",
        }
    }

    /// The numbers of `objects.csv`: `cx cy cz r`, or `x y z` per vertex.
    pub fn data(&self) -> Vec<f32> {
        match self {
            Object::Sphere { center, radius } => vec![center.x, center.y, center.z, *radius],
            Object::Triangle(v) => v.iter().flat_map(|p| p.to_array()).collect(),
            Object::Polygon(p) => p.verts.iter().flat_map(|p| p.to_array()).collect(),
        }
    }

    /// The tight axis-aligned bounding box.
    pub fn bounds(&self) -> Aabb {
        match self {
            Object::Sphere { center, radius } => Aabb::new(
                *center - Vec3::splat(*radius),
                *center + Vec3::splat(*radius),
            ),
            Object::Triangle(v) => Aabb::from_points(v.iter()),
            Object::Polygon(p) => Aabb::from_points(p.verts.iter()),
        }
    }

    /// [`Self::bounds`], but a polygon of more than three vertices is boxed as the
    /// slab it sweeps when thickened by `slab` on each side of its plane: each axis
    /// grows by `slab · |n_axis|` at both ends, so a polygon in an axis plane grows
    /// across that plane only. Spheres, triangles and three-vertex polygons keep their
    /// tight box. With `slab` = [`crate::spd::POLYGON_SLAB`] this is the rule fitted to
    /// Havran's SPD statistics (docs/REPRODUCTION.md); 0 gives [`Self::bounds`].
    pub fn slab_bounds(&self, slab: f32) -> Aabb {
        let b = self.bounds();
        match self {
            Object::Polygon(p) if p.verts.len() > 3 && slab > 0.0 => {
                let g = p.normal.abs() * slab;
                Aabb::new(b.min - g, b.max + g)
            }
            _ => b,
        }
    }

    /// The nearest hit distance in `[ray.t_min, t_max]`, if any.
    #[inline]
    pub fn intersect(&self, ray: &Ray, t_max: f32) -> Option<f32> {
        match self {
            Object::Sphere { center, radius } => intersect_sphere(*center, *radius, ray, t_max),
            Object::Triangle(v) => intersect_triangle(v, ray, t_max),
            Object::Polygon(p) => {
                let denom = p.normal.dot(ray.dir);
                if denom == 0.0 {
                    return None;
                }
                let t = (p.d - p.normal.dot(ray.origin)) / denom;
                if !(t >= ray.t_min && t <= t_max) {
                    return None;
                }
                p.contains_projected(p.project(ray.at(t))).then_some(t)
            }
        }
    }

    /// The exact overlap test with a closed box: sphere–box distance,
    /// triangle–box separating axes, or the polygon's triangles.
    pub fn overlaps_box_exact(&self, b: &Aabb) -> bool {
        match self {
            Object::Sphere { center, radius } => b.distance_squared(*center) <= radius * radius,
            Object::Triangle(v) => triangle_overlaps_box(v, b),
            Object::Polygon(p) => {
                b.overlaps(&self.bounds())
                    && p.triangulate().iter().any(|t| triangle_overlaps_box(t, b))
            }
        }
    }

    /// The outward unit normal at a surface point `p` (for secondary rays).
    pub fn normal_at(&self, p: Vec3) -> Vec3 {
        match self {
            Object::Sphere { center, .. } => (p - *center).normalize_or(Vec3::Z),
            Object::Triangle(v) => (v[1] - v[0]).cross(v[2] - v[0]).normalize_or(Vec3::Z),
            Object::Polygon(p) => p.normal,
        }
    }
}

/// Ray–sphere test in the numerically careful form of Haines et al.,
/// "Precision Improvements for Ray/Sphere Intersection" (Ray Tracing Gems, ch. 7).
/// The nearest hit of `ray` with a sphere in `[ray.t_min, t_max]`, if any: the test
/// [`Object::intersect`] runs for spheres, shared with the schemes' packed leaves.
#[inline]
pub fn intersect_sphere(center: Vec3, radius: f32, ray: &Ray, t_max: f32) -> Option<f32> {
    let f = ray.origin - center;
    let b = -f.dot(ray.dir);
    let l = f + ray.dir * b;
    let r2 = radius * radius;
    let disc = r2 - l.length_squared();
    if disc < 0.0 {
        return None;
    }
    let c = f.length_squared() - r2;
    let q = b + b.signum() * disc.sqrt();
    let (t0, t1) = if q == 0.0 {
        (0.0, 0.0)
    } else {
        let (a, b) = (c / q, q);
        (a.min(b), a.max(b))
    };
    if t0 >= ray.t_min && t0 <= t_max {
        Some(t0)
    } else if t1 >= ray.t_min && t1 <= t_max {
        Some(t1)
    } else {
        None
    }
}

/// The first step of [`intersect_sphere`] for four spheres at once: the bit `k` of
/// [`SphereScreen::mask`] is set when sphere `k`'s discriminant is not negative, i.e.
/// exactly when [`intersect_sphere`] could return a hit for it. Each lane performs the
/// scalar test's operations in the scalar test's order (Rust contracts no multiply-adds),
/// so the two agree bit for bit and a screened-out sphere is one the full test misses.
#[derive(Clone, Copy, Debug)]
pub struct SphereScreen {
    o: [Vec4; 3],
    d: [Vec4; 3],
}

impl SphereScreen {
    /// The screen for `ray`.
    #[inline]
    pub fn new(ray: &Ray) -> Self {
        Self::from_parts(ray.origin, ray.dir)
    }

    /// The screen for the ray from `o` along `d`.
    #[inline]
    pub fn from_parts(o: Vec3, d: Vec3) -> Self {
        Self {
            o: [Vec4::splat(o.x), Vec4::splat(o.y), Vec4::splat(o.z)],
            d: [Vec4::splat(d.x), Vec4::splat(d.y), Vec4::splat(d.z)],
        }
    }

    /// Which of four spheres (centre in xyz, radius in w) pass.
    #[inline]
    pub fn mask(&self, s: &[Vec4; 4]) -> u32 {
        let m = Mat4::from_cols(s[0], s[1], s[2], s[3]).transpose();
        let (fx, fy, fz) = (
            self.o[0] - m.x_axis,
            self.o[1] - m.y_axis,
            self.o[2] - m.z_axis,
        );
        let b = -((fx * self.d[0] + fy * self.d[1]) + fz * self.d[2]);
        let (lx, ly, lz) = (fx + self.d[0] * b, fy + self.d[1] * b, fz + self.d[2] * b);
        let disc = m.w_axis * m.w_axis - ((lx * lx + ly * ly) + lz * lz);
        disc.cmpge(Vec4::ZERO).bitmask()
    }
}

/// Tests packed spheres (centre in xyz, radius in w) against `ray` in order, screening
/// them with [`crate::simd::screen_run`] (sixteen at a time with AVX-512, else four with
/// [`SphereScreen`]): `on_hit(k, t)` is called for each sphere `k` that
/// [`intersect_sphere`] hits within the current `t_max`, and returns the new `t_max`.
/// The same tests and the same hits as calling [`intersect_sphere`] on each sphere in
/// turn; the packed leaves of every scheme, and the cost model's T_I, use it.
///
/// The screen does not depend on `t_max`, so each run of up to 64 spheres is
/// screened whole into one bit set, and only then are the spheres that pass tested in
/// full, in order: one unpredictable branch per run rather than one per chunk.
#[inline]
pub fn test_packed_spheres(
    ray: &Ray,
    spheres: &[Vec4],
    mut t_max: f32,
    mut on_hit: impl FnMut(usize, f32) -> f32,
) {
    for (run, s) in spheres.chunks(SCREEN_RUN).enumerate() {
        let mut pass = crate::simd::screen_run(ray.origin, ray.dir, s);
        let base = run * SCREEN_RUN;
        while pass != 0 {
            let k = pass.trailing_zeros() as usize;
            pass &= pass - 1;
            if let Some(t) = intersect_sphere(s[k].truncate(), s[k].w, ray, t_max) {
                t_max = on_hit(base + k, t);
            }
        }
    }
}

use crate::simd::SCREEN_RUN;

/// Watertight ray–triangle test (Woop, Benthin & Wald, JCGT 2013): rays through a
/// shared edge or vertex hit at least one of the triangles that meet there.
#[inline]
fn intersect_triangle(v: &[Vec3; 3], ray: &Ray, t_max: f32) -> Option<f32> {
    let (kx, ky, kz) = (ray.kx, ray.ky, ray.kz);
    let s = ray.shear;
    let a = v[0] - ray.origin;
    let b = v[1] - ray.origin;
    let c = v[2] - ray.origin;
    // Shear and scale the vertices into ray space.
    let ax = a[kx] - s.x * a[kz];
    let ay = a[ky] - s.y * a[kz];
    let bx = b[kx] - s.x * b[kz];
    let by = b[ky] - s.y * b[kz];
    let cx = c[kx] - s.x * c[kz];
    let cy = c[ky] - s.y * c[kz];
    // Scaled barycentrics; recomputed in f64 when one is exactly zero (on an edge).
    let mut u = cx * by - cy * bx;
    let mut vv = ax * cy - ay * cx;
    let mut w = bx * ay - by * ax;
    if u == 0.0 || vv == 0.0 || w == 0.0 {
        u = ((cx as f64) * (by as f64) - (cy as f64) * (bx as f64)) as f32;
        vv = ((ax as f64) * (cy as f64) - (ay as f64) * (cx as f64)) as f32;
        w = ((bx as f64) * (ay as f64) - (by as f64) * (ax as f64)) as f32;
    }
    if (u < 0.0 || vv < 0.0 || w < 0.0) && (u > 0.0 || vv > 0.0 || w > 0.0) {
        return None;
    }
    let det = u + vv + w;
    if det == 0.0 {
        return None;
    }
    let az = s.z * a[kz];
    let bz = s.z * b[kz];
    let cz = s.z * c[kz];
    let t_scaled = u * az + vv * bz + w * cz;
    let t = t_scaled / det;
    // A triangle whose edges' cross product is zero (collinear or coincident vertices)
    // has no area to hit; the shear's rounding can still leave it a sliver of one in
    // ray space, hit at t ≈ 0 by rays that start on its line. Checked only for hits.
    (t >= ray.t_min
        && t <= t_max
        && t.is_finite()
        && (v[1] - v[0]).cross(v[2] - v[0]) != Vec3::ZERO)
        .then_some(t)
}

/// Triangle–box overlap by the separating axis theorem (Akenine-Möller 2001), on a
/// closed box: touching counts as overlap.
pub fn triangle_overlaps_box(tri: &[Vec3; 3], b: &Aabb) -> bool {
    let c = b.center();
    let h = b.extent() * 0.5;
    let v = [tri[0] - c, tri[1] - c, tri[2] - c];
    let e = [v[1] - v[0], v[2] - v[1], v[0] - v[2]];
    let scale = 1e-6 * (h.max_element() + c.abs().max_element());
    let separated = |axis: Vec3| -> bool {
        if axis.length_squared() < 1e-30 {
            return false;
        }
        let p = [axis.dot(v[0]), axis.dot(v[1]), axis.dot(v[2])];
        let lo = p[0].min(p[1]).min(p[2]);
        let hi = p[0].max(p[1]).max(p[2]);
        // A margin of a few ulps keeps the test conservative and monotone: a
        // triangle that meets a child box also meets its parent box.
        let r = h.x * axis.x.abs() + h.y * axis.y.abs() + h.z * axis.z.abs();
        let r = r + scale * axis.abs().max_element();
        lo > r || hi < -r
    };
    // The box's face normals, then the triangle's normal, then the nine edge crosses.
    for a in [Vec3::X, Vec3::Y, Vec3::Z] {
        if separated(a) {
            return false;
        }
    }
    if separated(e[0].cross(e[1])) {
        return false;
    }
    for a in [Vec3::X, Vec3::Y, Vec3::Z] {
        for ed in e {
            if separated(a.cross(ed)) {
                return false;
            }
        }
    }
    true
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Triangles with collinear or coincident vertices are never hit, by rays from
    /// anywhere, those starting on their line included: the OBJ loader keeps them and
    /// says no ray hits them.
    #[test]
    fn zero_area_triangles_are_never_hit() {
        let mut rng = crate::rng::Pcg32::new(5, 5);
        let tris = [
            [Vec3::ZERO, Vec3::splat(1.0), Vec3::splat(2.0)],
            [Vec3::new(0.1, 0.2, 0.3); 3],
            [
                Vec3::ZERO,
                Vec3::new(3.0, 1.0, 2.0),
                Vec3::new(6.0, 2.0, 4.0),
            ],
        ];
        let mut hits = 0;
        for v in &tris {
            let o = Object::Triangle(*v);
            for _ in 0..20_000 {
                let s = rng.next_f32();
                let on_line = v[0] + (v[2] - v[0]) * s;
                let origin = if rng.below(2) == 0 {
                    on_line
                } else {
                    on_line + rng.on_sphere() * 1e-6
                };
                let ray = Ray::new(origin, rng.on_sphere()).expect("ray");
                hits += o.intersect(&ray, f32::INFINITY).is_some() as usize;
            }
        }
        assert_eq!(hits, 0);
    }

    fn ray(o: [f32; 3], d: [f32; 3]) -> Ray {
        Ray::new(Vec3::from(o), Vec3::from(d)).expect("valid ray")
    }

    /// The four-wide screen passes every sphere the scalar test can hit (tangent ones
    /// included) and, lane for lane, computes the scalar test's discriminant sign.
    #[test]
    fn the_sphere_screen_passes_exactly_the_non_negative_discriminants() {
        let mut rng = crate::rng::Pcg32::new(11, 3);
        let lo = Vec3::splat(-4.0);
        let hi = Vec3::splat(4.0);
        for _ in 0..20_000 {
            let r = Ray::new(rng.in_box(lo, hi), rng.on_sphere()).expect("ray");
            let four: [Vec4; 4] =
                std::array::from_fn(|_| rng.in_box(lo, hi).extend(rng.next_f64() as f32 * 3.0));
            let mask = SphereScreen::new(&r).mask(&four);
            for (k, s) in four.iter().enumerate() {
                let f = r.origin - s.truncate();
                let b = -f.dot(r.dir);
                let disc = s.w * s.w - (f + r.dir * b).length_squared();
                assert_eq!(mask >> k & 1 == 1, disc >= 0.0, "lane {k}: {s:?} {r:?}");
                if intersect_sphere(s.truncate(), s.w, &r, f32::INFINITY).is_some() {
                    assert!(mask >> k & 1 == 1, "a hit screened out: {s:?} {r:?}");
                }
            }
        }
        // A tangent sphere (discriminant exactly 0) passes and is hit; a NaN one does not.
        let r = ray([0.0, 0.0, 0.0], [1.0, 0.0, 0.0]);
        let tangent = Vec4::new(5.0, 1.0, 0.0, 1.0);
        let mask = SphereScreen::new(&r).mask(&[tangent, Vec4::NAN, tangent, Vec4::NAN]);
        assert_eq!(mask, 0b0101);
        assert_eq!(
            intersect_sphere(tangent.truncate(), 1.0, &r, f32::INFINITY),
            Some(5.0)
        );
    }

    /// Screened runs offer exactly the hits, in the order and with the distances, of
    /// the scalar test applied sphere by sphere with the shrinking `t_max`: leaves of
    /// 0 to 150 spheres cover several runs and every count of left-over spheres.
    #[test]
    fn packed_tests_offer_the_scalar_tests_hits_in_order() {
        let mut rng = crate::rng::Pcg32::new(5, 9);
        let (lo, hi) = (Vec3::splat(-6.0), Vec3::splat(6.0));
        let mut offered = 0;
        for len in 0..150 {
            for _ in 0..20 {
                let r = Ray::new(rng.in_box(lo, hi), rng.on_sphere()).expect("ray");
                let spheres: Vec<Vec4> = (0..len)
                    .map(|_| rng.in_box(lo, hi).extend(rng.next_f64() as f32 * 2.5))
                    .collect();
                // Keep only every other hit as closer, so that t_max moves unevenly.
                let t0 = 12.0;
                let keep =
                    |k: usize, t: f32, t_max: f32| if k.is_multiple_of(2) { t } else { t_max };
                let (mut scalar, mut t_max) = (Vec::new(), t0);
                for (k, s) in spheres.iter().enumerate() {
                    if let Some(t) = intersect_sphere(s.truncate(), s.w, &r, t_max) {
                        scalar.push((k, t));
                        t_max = keep(k, t, t_max);
                    }
                }
                let (mut packed, mut t_max) = (Vec::new(), t0);
                test_packed_spheres(&r, &spheres, t_max, |k, t| {
                    packed.push((k, t));
                    t_max = keep(k, t, t_max);
                    t_max
                });
                assert_eq!(packed, scalar, "{len} spheres, {r:?}");
                offered += scalar.len();
            }
        }
        assert!(offered > 3000, "only {offered} hits offered");
    }

    #[test]
    fn sphere_hits_near_side_and_from_inside() {
        let s = Object::Sphere {
            center: Vec3::new(0.0, 0.0, 5.0),
            radius: 1.0,
        };
        let t = s.intersect(&ray([0.0; 3], [0.0, 0.0, 1.0]), f32::INFINITY);
        assert_eq!(t, Some(4.0));
        let t = s.intersect(&ray([0.0, 0.0, 5.0], [0.0, 0.0, 1.0]), f32::INFINITY);
        assert_eq!(t, Some(1.0));
        assert_eq!(
            s.intersect(&ray([0.0, 2.0, 0.0], [0.0, 0.0, 1.0]), 100.0),
            None
        );
        assert_eq!(s.intersect(&ray([0.0; 3], [0.0, 0.0, 1.0]), 3.0), None);
        let zero = Object::Sphere {
            center: Vec3::new(0.0, 0.0, 5.0),
            radius: 0.0,
        };
        assert_eq!(
            zero.intersect(&ray([0.0; 3], [0.0, 0.0, 1.0]), 10.0),
            Some(5.0)
        );
    }

    #[test]
    fn triangle_is_watertight_on_shared_edge() {
        let a = [
            Vec3::new(0.0, 0.0, 1.0),
            Vec3::new(1.0, 0.0, 1.0),
            Vec3::new(0.0, 1.0, 1.0),
        ];
        let b = [
            Vec3::new(1.0, 0.0, 1.0),
            Vec3::new(1.0, 1.0, 1.0),
            Vec3::new(0.0, 1.0, 1.0),
        ];
        let r = ray([0.5, 0.5, 0.0], [0.0, 0.0, 1.0]);
        let ta = Object::Triangle(a).intersect(&r, 10.0);
        let tb = Object::Triangle(b).intersect(&r, 10.0);
        assert!(ta.is_some() || tb.is_some());
        assert_eq!(ta.or(tb), Some(1.0));
        let r = ray([0.2, 0.2, 0.0], [0.0, 0.0, 1.0]);
        assert_eq!(Object::Triangle(a).intersect(&r, 10.0), Some(1.0));
        assert_eq!(Object::Triangle(b).intersect(&r, 10.0), None);
    }

    #[test]
    fn slab_bounds_thicken_polygons_of_four_or_more_vertices_along_their_normal() {
        // A vertical quad whose normal is (0.6, 0.8, 0): the slab grows x by 0.6·s and
        // y by 0.8·s at each end, z not at all.
        let (u, h) = (Vec3::new(-0.8, 0.6, 0.0), Vec3::Z);
        let quad =
            Object::Polygon(Polygon::new(vec![Vec3::ZERO, u, u + h, h]).expect("valid quad"));
        let b = quad.bounds();
        let s = quad.slab_bounds(0.5);
        let grown = s.max - b.max;
        assert!(
            (grown - Vec3::new(0.3, 0.4, 0.0)).abs().max_element() < 1e-6,
            "{grown}"
        );
        assert!((b.min - s.min - grown).abs().max_element() < 1e-6);
        assert_eq!(quad.slab_bounds(0.0), b);
        // Triangles, three-vertex polygons and spheres keep their box.
        let t = [Vec3::ZERO, Vec3::X, Vec3::Y];
        let tri_poly = Object::Polygon(Polygon::new(t.to_vec()).expect("valid triangle"));
        let sphere = Object::Sphere {
            center: Vec3::ONE,
            radius: 0.25,
        };
        for o in [Object::Triangle(t), tri_poly, sphere] {
            assert_eq!(o.slab_bounds(0.5), o.bounds(), "{o:?}");
        }
    }

    #[test]
    fn concave_polygon_hits_only_inside() {
        // An L shape in the z = 2 plane; (1.5, 1.5) is in its notch.
        let l = Polygon::new(vec![
            Vec3::new(0.0, 0.0, 2.0),
            Vec3::new(2.0, 0.0, 2.0),
            Vec3::new(2.0, 1.0, 2.0),
            Vec3::new(1.0, 1.0, 2.0),
            Vec3::new(1.0, 2.0, 2.0),
            Vec3::new(0.0, 2.0, 2.0),
        ])
        .expect("valid polygon");
        let obj = Object::Polygon(l.clone());
        assert_eq!(
            obj.intersect(&ray([0.5, 1.5, 0.0], [0.0, 0.0, 1.0]), 9.0),
            Some(2.0)
        );
        assert_eq!(
            obj.intersect(&ray([1.5, 0.5, 0.0], [0.0, 0.0, 1.0]), 9.0),
            Some(2.0)
        );
        assert_eq!(
            obj.intersect(&ray([1.5, 1.5, 0.0], [0.0, 0.0, 1.0]), 9.0),
            None
        );
        let tris = l.triangulate();
        assert_eq!(tris.len(), 4);
        let area: f32 = tris
            .iter()
            .map(|t| (t[1] - t[0]).cross(t[2] - t[0]).length() * 0.5)
            .sum();
        assert!((area - 3.0).abs() < 1e-5);
        // The notch's box does not meet the polygon, though the bounding boxes overlap.
        let notch = Aabb::new(Vec3::new(1.2, 1.2, 1.0), Vec3::new(1.8, 1.8, 3.0));
        assert!(!obj.overlaps_box_exact(&notch));
        assert!(obj.bounds().overlaps(&notch));
    }

    #[test]
    fn exact_box_tests() {
        let s = Object::Sphere {
            center: Vec3::ZERO,
            radius: 1.0,
        };
        // The box corner (0.8,0.8,0.8) is 1.386 away: outside, though the bbox overlaps.
        let corner = Aabb::new(Vec3::splat(0.8), Vec3::splat(2.0));
        assert!(!s.overlaps_box_exact(&corner));
        assert!(s.bounds().overlaps(&corner));
        let tri = [
            Vec3::new(0.0, 0.0, 0.0),
            Vec3::new(4.0, 0.0, 0.0),
            Vec3::new(0.0, 4.0, 0.0),
        ];
        assert!(triangle_overlaps_box(
            &tri,
            &Aabb::new(Vec3::splat(-0.5), Vec3::splat(0.5))
        ));
        // Beyond the hypotenuse x + y = 4.
        let b = Aabb::new(Vec3::new(2.5, 2.5, -1.0), Vec3::new(3.0, 3.0, 1.0));
        assert!(!triangle_overlaps_box(&tri, &b));
    }
}
