//! STUB (being written by a helper).
use super::{BuildError, BuildOptions, LeafCell, Scheme, StructureStats};
use crate::engine::geom::Aabb;
use crate::engine::scene::Scene;
use crate::engine::trace::{TraceError, TraceSink, Tracer};
use serde::{Deserialize, Serialize};
/// Kind.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub enum BvhKind {
    Bvh2,
    #[default]
    CwBvh,
}
/// Config.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct BvhConfig {
    pub kind: BvhKind,
}
/// Bvh.
#[derive(Clone, Debug)]
pub struct Bvh {
    pub build_secs: f64,
}
impl Bvh {
    /// Build.
    pub fn build(_s: &Scene, _c: &BvhConfig, _o: &BuildOptions) -> Result<Self, BuildError> {
        Err(BuildError::InvalidParameter("stub".into()))
    }
    /// Root.
    pub fn root_box(&self) -> Aabb {
        Aabb::EMPTY
    }
}
impl Scheme for Bvh {
    fn trace<S: TraceSink>(&self, _tr: &mut Tracer<'_, S>) -> Result<(), TraceError> {
        Ok(())
    }
    fn leaves(&self) -> Vec<LeafCell> {
        vec![]
    }
    fn stats(&self) -> StructureStats {
        StructureStats::default()
    }
    fn validate(&self, _s: &Scene) -> Result<(), String> {
        Ok(())
    }
}
