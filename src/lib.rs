//! accelscope: a laboratory for ray-shooting acceleration schemes.
//!
//! - [`engine`]: scenes, the four schemes (uniform grid, octree, kd-tree, BVH over
//!   `obvhs`), exact per-ray counters, ray sets and the paper's closed forms. It uses
//!   no GPU or UI crate.
//! - [`app`]: the interactive wgpu + egui view, which draws what the engine records.
#![warn(missing_docs)]
#![deny(unsafe_code)]

#[cfg(feature = "app")]
pub mod app;
pub use accelscope_engine as engine;
