//! The traversal engine: scenes, schemes, counters and the paper's theory.
//! It knows nothing of pixels: no GPU or UI crate is used here.

pub mod batch;
pub mod export;
pub mod geom;
pub mod mem;
pub mod object;
pub mod perf;
pub mod predict;
pub mod rays;
pub mod regime;
pub mod rng;
pub mod scene;
pub mod schemes;
pub mod spd;
pub mod tables;
pub mod theory;
pub mod trace;
pub mod verify;
