//! The accelscope traversal engine: scenes, schemes, counters and the paper's theory.
//!
//! It knows nothing of pixels: its dependencies include no GPU or UI crate
//! (`cargo tree -p accelscope-engine -e normal` shows none), so a headless tool, the
//! fuzz targets or a user's own experiment can use it without the app. The `accelscope`
//! crate re-exports it as `accelscope::engine`.
#![warn(missing_docs)]
#![deny(unsafe_code)]

pub mod batch;
// The binding to Embree's C API is unsafe code by nature; its every unsafe block says
// why it holds.
#[cfg(feature = "embree")]
#[allow(unsafe_code)]
pub mod embree;
pub mod export;
pub mod figures;
pub mod geom;
pub mod input;
pub mod machine;
pub mod mem;
pub mod object;
pub mod output;
pub mod perf;
pub mod predict;
pub mod rays;
pub mod regime;
pub mod rng;
pub mod scene;
pub mod schemes;
pub mod setups;
// Vector kernels picked when the program runs: calling one needs the CPU feature it
// was compiled for, which the dispatch checks first.
#[allow(unsafe_code)]
pub mod simd;
pub mod spd;
pub mod tables;
pub mod theory;
pub mod trace;
pub mod verify;
