//! An orbit camera: yaw and pitch about a target, a distance, and a vertical field of view.

use crate::engine::geom::Aabb;
use crate::engine::scene::View;
use glam::{Mat4, Vec2, Vec3};
use serde::{Deserialize, Serialize};

/// Orbit camera state (persisted with the session).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct OrbitCamera {
    /// The point orbited.
    pub target: Vec3,
    /// Rotation about +y, radians.
    pub yaw: f32,
    /// Elevation, radians, within ±89°.
    pub pitch: f32,
    /// Distance from the target.
    pub distance: f32,
    /// Vertical field of view in degrees.
    pub fovy_deg: f32,
}

impl Default for OrbitCamera {
    fn default() -> Self {
        Self {
            target: Vec3::ZERO,
            yaw: 0.6,
            pitch: 0.45,
            distance: 10.0,
            fovy_deg: 45.0,
        }
    }
}

impl OrbitCamera {
    /// The eye position.
    pub fn eye_in_world(&self) -> Vec3 {
        let (sy, cy) = self.yaw.sin_cos();
        let (sp, cp) = self.pitch.sin_cos();
        self.target + Vec3::new(cp * sy, sp, cp * cy) * self.distance
    }

    /// Unit forward direction.
    pub fn forward(&self) -> Vec3 {
        (self.target - self.eye_in_world()).normalize_or(-Vec3::Z)
    }

    /// View from world (right-handed, looking down −z).
    pub fn view_from_world(&self) -> Mat4 {
        glam::camera::rh::view::look_at_mat4(self.eye_in_world(), self.target, Vec3::Y)
    }

    /// Clip from view for an aspect ratio, with near and far fitted to `bounds`.
    pub fn clip_from_view(&self, aspect: f32, bounds: &Aabb) -> Mat4 {
        let (near, far) = self.near_far(bounds);
        glam::camera::rh::proj::directx::perspective(
            self.fovy_deg.to_radians(),
            aspect.max(1e-3),
            near,
            far,
        )
    }

    /// Clip from world.
    pub fn clip_from_world(&self, aspect: f32, bounds: &Aabb) -> Mat4 {
        self.clip_from_view(aspect, bounds) * self.view_from_world()
    }

    fn near_far(&self, bounds: &Aabb) -> (f32, f32) {
        let radius = if bounds.is_empty() {
            1.0
        } else {
            (bounds.extent().length() * 0.5).max(1e-3)
        };
        let centre = if bounds.is_empty() {
            Vec3::ZERO
        } else {
            bounds.center()
        };
        let d = (self.eye_in_world() - centre).length();
        let far = (d + radius * 2.0).max(1e-2);
        let near = (d - radius * 1.5).max(far * 1e-4);
        (near, far)
    }

    /// The camera a scene opens with: its own view (an NFF file's), else the default
    /// orbit fitted to its bounds.
    pub fn for_scene(scene: &crate::engine::scene::Scene) -> Self {
        match scene.view {
            Some(v) => Self::from_view(&v),
            None => {
                let mut c = Self::default();
                c.fit(&scene.bounds);
                c
            }
        }
    }

    /// Frames `bounds` so that it fills the view.
    pub fn fit(&mut self, bounds: &Aabb) {
        if bounds.is_empty() {
            return;
        }
        self.target = bounds.center();
        let radius = (bounds.extent().length() * 0.5).max(1e-3);
        self.distance = radius / (self.fovy_deg.to_radians() * 0.5).sin() * 1.05;
    }

    /// Orbits by a drag of `delta` points.
    pub fn orbit(&mut self, delta: Vec2) {
        self.yaw -= delta.x * 0.008;
        self.pitch = (self.pitch + delta.y * 0.008).clamp(-1.55, 1.55);
    }

    /// Pans by a drag of `delta` points in a view `height_pt` points tall.
    pub fn pan(&mut self, delta: Vec2, height_pt: f32) {
        let f = self.forward();
        let right = f.cross(Vec3::Y).normalize_or(Vec3::X);
        let up = right.cross(f);
        let per_pt =
            2.0 * self.distance * (self.fovy_deg.to_radians() * 0.5).tan() / height_pt.max(1.0);
        self.target += (-right * delta.x + up * delta.y) * per_pt;
    }

    /// Zooms by `factor` (> 1 moves closer).
    pub fn zoom(&mut self, factor: f32) {
        if factor.is_finite() && factor > 0.0 {
            self.distance = (self.distance / factor).clamp(1e-4, 1e7);
        }
    }

    /// Zooms by `factor` (> 1 moves closer) towards the point under the cursor, whose
    /// eye ray has direction `dir`: the eye and the target both move towards that ray's
    /// point at the target's depth, so the point stays under the cursor. A `dir` that
    /// does not look ahead zooms towards the target.
    pub fn zoom_towards(&mut self, factor: f32, dir: Vec3) {
        if !(factor.is_finite() && factor > 0.0) {
            return;
        }
        let before = self.distance;
        let ahead = dir.dot(self.forward());
        let q = self.eye_in_world() + dir * (before / ahead.max(1e-3));
        self.zoom(factor);
        if ahead > 1e-3 {
            // Eye and target scale towards q by the same ratio; the eye has moved along
            // the forward axis already, so only the target moves, carrying the eye.
            self.target += (q - self.target) * (1.0 - self.distance / before);
        }
    }

    /// Frames the segment `a`–`b` from the side: the target at its middle, the eye on
    /// its normal plane towards the camera's right and a little up, far enough that
    /// the whole segment shows and the eye keeps more than `keep_out` from it. A ray
    /// shot from the eye is seen along its length otherwise, from inside its
    /// intersection-space capsule. `aspect` (width / height of the view) narrows the
    /// fit for views taller than wide, such as compare mode's halves.
    pub fn frame_segment_from_side(&mut self, a: Vec3, b: Vec3, keep_out: f32, aspect: f32) {
        let d = (b - a).normalize_or(Vec3::X);
        let f = self.forward();
        let right = f.cross(Vec3::Y).normalize_or(Vec3::X);
        let up = right.cross(f);
        // The side offset, with its component along the segment removed.
        let side = right + up * 0.35;
        let u = (side - d * side.dot(d)).normalize_or(d.any_orthonormal_vector());
        // At least four times `keep_out` either side, so that a short segment still
        // shows the cells and objects around it.
        let half = (0.5 * (b - a).length()).max(4.0 * keep_out);
        let tan_y = (self.fovy_deg.to_radians() * 0.5).tan();
        let tan = (tan_y * aspect.clamp(0.05, 1.0)).max(1e-3);
        self.target = 0.5 * (a + b);
        self.distance = ((half * 1.15 + keep_out) / tan)
            .max(4.0 * keep_out)
            .max(1e-3);
        self.look_along(-u);
    }

    /// Looks along `dir` (a unit vector) at the current target.
    pub fn look_along(&mut self, dir: Vec3) {
        let d = -dir.normalize_or(Vec3::Z);
        self.pitch = d.y.clamp(-1.0, 1.0).asin().clamp(-1.55, 1.55);
        self.yaw = d.x.atan2(d.z);
    }

    /// The eye ray through pixel `px` (from the top left) of a `size_px` view.
    pub fn ray_through_pixel(&self, px: Vec2, size_px: [u32; 2]) -> (Vec3, Vec3) {
        let [w, h] = [size_px[0].max(1) as f32, size_px[1].max(1) as f32];
        let half = (self.fovy_deg.to_radians() * 0.5).tan();
        let x = (2.0 * px.x / w - 1.0) * half * (w / h);
        let y = (1.0 - 2.0 * px.y / h) * half;
        let f = self.forward();
        let right = f.cross(Vec3::Y).normalize_or(Vec3::X);
        let up = right.cross(f);
        (self.eye_in_world(), (f + right * x + up * y).normalize())
    }

    /// The camera as an engine [`View`].
    pub fn to_view(&self, size_px: [u32; 2]) -> View {
        View {
            from: self.eye_in_world(),
            at: self.target,
            up: Vec3::Y,
            angle_deg: self.fovy_deg,
            hither: 0.0,
            resolution: size_px,
        }
    }

    /// A camera at an engine [`View`].
    pub fn from_view(v: &View) -> Self {
        let mut c = Self {
            target: v.at,
            distance: (v.from - v.at).length().max(1e-3),
            fovy_deg: v.angle_deg.clamp(1.0, 170.0),
            ..Default::default()
        };
        c.look_along((v.at - v.from).normalize_or(-Vec3::Z));
        c
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Zooming at the cursor keeps the point under it where it is on screen, and
    /// brings the eye closer by the factor.
    #[test]
    fn zoom_towards_keeps_the_point_under_the_cursor() {
        let mut c = OrbitCamera::default();
        let size = [800, 600];
        let px = Vec2::new(620.0, 140.0);
        let (o, d) = c.ray_through_pixel(px, size);
        let depth = c.distance / d.dot(c.forward());
        let p = o + d * depth;
        let before = c.distance;
        c.zoom_towards(1.5, d);
        assert!((c.distance - before / 1.5).abs() < 1e-4);
        let (o2, d2) = c.ray_through_pixel(px, size);
        // p is still on the ray through the same pixel.
        let off = (p - o2) - d2 * (p - o2).dot(d2);
        assert!(off.length() < 1e-4, "{off}");
    }

    #[test]
    fn centre_pixel_ray_is_forward_and_projects_to_centre() {
        let c = OrbitCamera::default();
        let (o, d) = c.ray_through_pixel(Vec2::new(400.0, 300.0), [800, 600]);
        assert!((d - c.forward()).length() < 1e-5);
        let b = Aabb::new(Vec3::splat(-5.0), Vec3::splat(5.0));
        let p = c.clip_from_world(800.0 / 600.0, &b) * (o + d * 3.0).extend(1.0);
        assert!((p.x / p.w).abs() < 1e-4 && (p.y / p.w).abs() < 1e-4);
    }

    #[test]
    fn corner_pixel_ray_projects_to_corner() {
        let c = OrbitCamera::default();
        let (o, d) = c.ray_through_pixel(Vec2::new(0.0, 0.0), [800, 600]);
        let b = Aabb::new(Vec3::splat(-5.0), Vec3::splat(5.0));
        let p = c.clip_from_world(800.0 / 600.0, &b) * (o + d * 5.0).extend(1.0);
        assert!((p.x / p.w + 1.0).abs() < 1e-3 && (p.y / p.w - 1.0).abs() < 1e-3);
    }

    #[test]
    fn look_along_points_forward() {
        let mut c = OrbitCamera::default();
        let dir = Vec3::new(1.0, -0.5, 0.3).normalize();
        c.look_along(dir);
        assert!((c.forward() - dir).length() < 1e-4);
    }
}
