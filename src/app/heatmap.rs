//! The traversal-counter heatmap: the engine traces one camera ray per pixel and the
//! view shows its n_i, n_s or n_inner in a colour map.

use super::camera::OrbitCamera;
use crate::engine::batch::{trace_all, Progress};
use crate::engine::geom::Ray;
use crate::engine::scene::Scene;
use crate::engine::schemes::Accel;
use glam::Vec2;
use serde::{Deserialize, Serialize};

/// Which counter the heatmap shows.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub enum HeatMetric {
    /// Ray–object tests (N_I).
    #[default]
    NI,
    /// Leaves visited (N_S).
    NS,
    /// Interior nodes visited.
    NInner,
}

impl HeatMetric {
    /// The counter's name as the CLI spells it.
    pub fn name(self) -> &'static str {
        match self {
            HeatMetric::NI => "n_i",
            HeatMetric::NS => "n_s",
            HeatMetric::NInner => "n_inner",
        }
    }

    /// Parses `n_i`, `n_s` or `n_inner`.
    pub fn parse(s: &str) -> Option<Self> {
        match s {
            "n_i" => Some(HeatMetric::NI),
            "n_s" => Some(HeatMetric::NS),
            "n_inner" => Some(HeatMetric::NInner),
            _ => None,
        }
    }
}

/// Per-pixel counters of the camera rays, row-major from the top-left pixel.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct HeatValues {
    /// Image size.
    pub size_px: [u32; 2],
    /// N_I per pixel.
    pub n_i: Vec<f32>,
    /// N_S per pixel.
    pub n_s: Vec<f32>,
    /// Interior nodes per pixel.
    pub n_inner: Vec<f32>,
}

impl HeatValues {
    /// The values of one metric.
    pub fn values(&self, m: HeatMetric) -> &[f32] {
        match m {
            HeatMetric::NI => &self.n_i,
            HeatMetric::NS => &self.n_s,
            HeatMetric::NInner => &self.n_inner,
        }
    }

    /// The largest value of one metric (at least 1).
    pub fn max(&self, m: HeatMetric) -> f32 {
        self.values(m).iter().copied().fold(1.0, f32::max)
    }
}

/// One ray through the centre of every pixel of a `size_px` view.
pub fn pixel_rays(camera: &OrbitCamera, size_px: [u32; 2]) -> Vec<Ray> {
    let mut rays = Vec::with_capacity((size_px[0] * size_px[1]) as usize);
    for y in 0..size_px[1] {
        for x in 0..size_px[0] {
            let (o, d) =
                camera.ray_through_pixel(Vec2::new(x as f32 + 0.5, y as f32 + 0.5), size_px);
            // A pixel ray always has a unit direction; keep the grid complete regardless.
            rays.push(Ray::new(o, d).unwrap_or_else(|_| {
                Ray::new(o, camera.forward()).unwrap_or_else(|_| unreachable_ray())
            }));
        }
    }
    rays
}

fn unreachable_ray() -> Ray {
    // Ray::new only fails on a zero or non-finite direction, which +z is not.
    match Ray::new(glam::Vec3::ZERO, glam::Vec3::Z) {
        Ok(r) => r,
        Err(_) => unreachable!("+z is a valid direction"),
    }
}

/// Traces the pixel rays; `None` when cancelled or when a trace fails.
pub fn compute(
    scene: &Scene,
    accel: &Accel,
    camera: &OrbitCamera,
    size_px: [u32; 2],
    mailbox: bool,
    progress: Option<&Progress>,
) -> Option<HeatValues> {
    let rays = pixel_rays(camera, size_px);
    let out = trace_all(scene, accel, &rays, mailbox, progress).ok()??;
    Some(HeatValues {
        size_px,
        n_i: out.iter().map(|o| o.counters.n_i as f32).collect(),
        n_s: out.iter().map(|o| o.counters.n_s as f32).collect(),
        n_inner: out.iter().map(|o| o.counters.n_inner as f32).collect(),
    })
}
