//! STUB (being written by a helper).
use super::{Scene, SceneError};
/// Poisson parameters.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PoissonParams {
    pub n: usize,
    pub rho: f64,
    pub radius: f64,
    pub seed: u64,
}
/// Generates.
pub fn generate(p: &PoissonParams) -> Result<Scene, SceneError> {
    let side = (p.n as f64 / p.rho).cbrt() as f32;
    let mut rng = crate::engine::rng::Pcg32::new(p.seed, 0);
    let h = glam::Vec3::splat(side * 0.5);
    let objects = (0..p.n)
        .map(|_| crate::engine::object::Object::Sphere {
            center: rng.in_box(-h, h),
            radius: p.radius as f32,
        })
        .collect();
    Ok(Scene::from_objects("poisson", objects))
}
