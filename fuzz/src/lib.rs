//! The accelscope engine, compiled from `../src/engine` for fuzzing.
//!
//! The engine imports no GPU or UI crate (STYLE.md), so it builds on its own. Taking
//! it by path rather than depending on the `accelscope` crate keeps eframe and wgpu,
//! which the parsers never touch, out of the instrumented build.
#![allow(dead_code, missing_docs)]

#[path = "../../src/engine/mod.rs"]
pub mod engine;
