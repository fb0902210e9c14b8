//! Exports: window screenshots, the current results and per-ray records as CSV.

use super::render::offscreen::{write_png, RenderError};
use super::worker::BatchResults;
use crate::engine::output::Outputs;
use eframe::egui;
use std::path::{Path, PathBuf};

/// Writes an egui screenshot as PNG.
pub fn write_color_image(path: &Path, image: &egui::ColorImage) -> Result<(), RenderError> {
    let rgba: Vec<u8> = image.pixels.iter().flat_map(|c| c.to_array()).collect();
    write_png(path, [image.size[0] as u32, image.size[1] as u32], &rgba)
}

/// One row of the results table.
#[derive(Clone, Debug, PartialEq)]
pub struct ResultRow {
    /// Quantity.
    pub quantity: String,
    /// Measured mean.
    pub mean: f64,
    /// 95% half-width.
    pub ci95: f64,
    /// Theory lower bound or value.
    pub theory_lower: Option<f64>,
    /// Theory upper bound (same as lower for a value).
    pub theory_upper: Option<f64>,
}

/// Writes `<stem>-results.csv` and `<stem>-rays.csv` in `dir`; returns both paths.
pub fn write_stats(
    dir: &Path,
    stem: &str,
    provenance: &[String],
    rows: &[ResultRow],
    batch: &BatchResults,
) -> Result<(PathBuf, PathBuf), String> {
    let results = dir.join(format!("{stem}-results.csv"));
    let rays = dir.join(format!("{stem}-rays.csv"));
    let opt = |x: Option<f64>| x.map(|v| v.to_string()).unwrap_or_default();
    // What the numbers came from, as `#` lines before the header (the rays file keeps
    // the `trace --out` format, which `--rays-file` reads back).
    let mut text: String = provenance.iter().map(|l| format!("# {l}\n")).collect();
    text.push_str("quantity,mean,ci95,theory_lower,theory_upper\n");
    for r in rows {
        text.push_str(&format!(
            "{},{},{},{},{}\n",
            r.quantity,
            r.mean,
            r.ci95,
            opt(r.theory_lower),
            opt(r.theory_upper)
        ));
    }
    // Both files appear whole, or neither does.
    let mut out = Outputs::open([results.as_path(), rays.as_path()]).map_err(|e| e.to_string())?;
    out.write(0, |w| w.write_all(text.as_bytes()))
        .map_err(|e| e.to_string())?;
    // The same format as `accelscope trace --out`.
    out.write(1, |w| {
        crate::engine::export::write_rays_csv(w, &batch.rays, &batch.outcomes)
    })
    .map_err(|e| e.to_string())?;
    out.commit().map_err(|e| e.to_string())?;
    Ok((results, rays))
}
