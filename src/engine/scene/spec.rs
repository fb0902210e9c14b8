//! STUB (being written by a helper).
use super::{Scene, SceneError};
use std::path::PathBuf;
/// A scene spec.
#[derive(Clone, Debug, PartialEq)]
pub enum SceneSpec {
    /// Poisson spheres.
    Poisson(super::poisson::PoissonParams),
    /// Random triangles.
    Triangles(super::triangles::TriangleParams),
    /// OBJ file.
    Obj(PathBuf),
    /// NFF file.
    Nff(PathBuf),
}
impl std::str::FromStr for SceneSpec {
    type Err = SceneError;
    fn from_str(s: &str) -> Result<Self, SceneError> {
        Err(SceneError::Spec(s.to_string()))
    }
}
/// Loads a scene.
pub fn load_scene(spec: &SceneSpec) -> Result<Scene, SceneError> {
    match spec {
        SceneSpec::Poisson(p) => super::poisson::generate(p),
        _ => Err(SceneError::Spec("stub".into())),
    }
}
