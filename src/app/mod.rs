//! The interactive view (placeholder until the visualizer lands).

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
    let native = eframe::NativeOptions::default();
    eframe::run_native(
        "accelscope",
        native,
        Box::new(|_cc| Ok(Box::new(Placeholder))),
    )
    .map_err(|e| anyhow::anyhow!("could not open the window: {e}"))
}

struct Placeholder;

impl eframe::App for Placeholder {
    fn ui(&mut self, ui: &mut eframe::egui::Ui, _frame: &mut eframe::Frame) {
        ui.heading("accelscope");
        ui.label("The interactive view is being built; use the CLI (accelscope --help).");
    }
}
