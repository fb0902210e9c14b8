//! The interactive view: a wgpu 3D view of the scene, the structure's cells and one
//! ray's traversal record, with egui panels for parameters, results and plots.

pub mod camera;
pub mod headless;
pub mod heatmap;
pub mod render;

use std::path::PathBuf;

/// How the app is started.
#[derive(Clone, Debug, Default)]
pub struct AppOptions {
    /// Preset to open.
    pub preset: Option<String>,
    /// Save a window screenshot after the first complete frame, then exit.
    pub screenshot: Option<PathBuf>,
}

/// Opens the window.
pub fn run(_opts: AppOptions) -> anyhow::Result<()> {
    anyhow::bail!("the interactive view is being built")
}
