//! The paper's figures, drawn with egui_plot: Figure 7 (E\[N_I\] against a/r),
//! Figure 8 (E\[N_S\] against ρa³ at a/r = 2) and the histogram of n_i per ray against
//! the geometric law of §4.

use super::worker::SweepResults;
use crate::engine::batch::MeanCi;
use crate::engine::figures::Point;
use crate::engine::theory;
use crate::engine::trace::TraceOutcome;
use eframe::egui::{self, Color32};
use egui_plot::{Bar, BarChart, Legend, Line, LineStyle, Plot, PlotPoints, Points};

/// A measured point with its interval, for the plots.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Measured {
    /// The x value.
    pub x: f64,
    /// Mean.
    pub mean: f64,
    /// 95% half-width.
    pub ci95: f64,
}

fn curve(name: &str, f: impl Fn(f64) -> f64, lo: f64, hi: f64) -> Line<'static> {
    let pts: Vec<[f64; 2]> = (0..=100)
        .map(|i| lo + (hi - lo) * i as f64 / 100.0)
        .map(|x| [x, f(x)])
        .collect();
    Line::new(name.to_string(), PlotPoints::from(pts))
}

fn error_bars<'a>(
    plot_ui: &mut egui_plot::PlotUi<'a>,
    name: &str,
    pts: &[(f64, MeanCi)],
    colour: Color32,
) {
    for (x, m) in pts {
        plot_ui.line(
            Line::new(
                name.to_string(),
                PlotPoints::from(vec![[*x, m.mean - m.ci95], [*x, m.mean + m.ci95]]),
            )
            .color(colour),
        );
    }
    let xy: Vec<[f64; 2]> = pts.iter().map(|(x, m)| [*x, m.mean]).collect();
    plot_ui.points(
        Points::new(name.to_string(), PlotPoints::from(xy))
            .radius(3.5)
            .color(colour),
    );
}

/// A measured series as (x, mean with CI) pairs of the chosen per-ray mean.
fn series(points: &[Point], value: fn(&Point) -> MeanCi) -> Vec<(f64, MeanCi)> {
    points.iter().map(|p| (p.x, value(p))).collect()
}

/// The measured point of the scheme shown now, drawn the same way on both figures.
fn current_point(plot_ui: &mut egui_plot::PlotUi<'_>, current: Option<(&str, Measured)>) {
    if let Some((name, m)) = current {
        error_bars(
            plot_ui,
            &format!("{name} now (measured)"),
            &[(
                m.x,
                MeanCi {
                    mean: m.mean,
                    ci95: m.ci95,
                },
            )],
            Color32::from_rgb(255, 80, 200),
        );
    }
}

/// A plot with a legend and axis labels that fills the height left (at least 120 points).
fn figure_plot<'a>(id: &str, x_label: &str, y_label: &str, ui: &egui::Ui) -> Plot<'a> {
    Plot::new(id)
        .legend(Legend::default())
        .x_axis_label(x_label)
        .y_axis_label(y_label)
        .height(ui.available_height().max(120.0))
}

/// Figure 7: E\[N_I\] against the refinement level a/r.
pub fn figure7_ui(
    ui: &mut egui::Ui,
    current: Option<(&str, Measured)>,
    sweep: Option<&SweepResults>,
) {
    ui.label("Figure 7 — E[N_I] against a/r (§4)").on_hover_text(
        "Grid and octree: (1/π)d² + (4/π)d + 1 ≤ E[N_I] ≤ (√3/π)d² + (6/π)d + 1 with d = a/r (§4.1, §4.2).\nkd-tree: E[N_I] = 6/π (§4.3).",
    );
    figure_plot("figure7", "a/r", "E[N_I]", ui).show(ui, |plot_ui| {
        plot_ui.line(
            curve("grid/octree lower bound", theory::grid_n_i_lower, 0.0, 8.0)
                .color(Color32::from_rgb(90, 160, 255)),
        );
        plot_ui.line(
            curve("grid/octree upper bound", theory::grid_n_i_upper, 0.0, 8.0)
                .color(Color32::from_rgb(90, 160, 255))
                .style(LineStyle::dashed_loose()),
        );
        plot_ui.line(
            curve("kd-tree 6/π", |_| theory::kdtree_n_i(), 0.0, 8.0)
                .color(Color32::from_rgb(80, 220, 120)),
        );
        if let Some(s) = sweep {
            let f = &s.figure7;
            error_bars(
                plot_ui,
                "grid, current settings (measured)",
                &series(&f.grid_setup, |p| p.n_i),
                Color32::from_rgb(255, 170, 60),
            );
            if !f.grid_regime.is_empty() {
                error_bars(
                    plot_ui,
                    "grid, paper's regime (measured)",
                    &series(&f.grid_regime, |p| p.n_i),
                    Color32::from_rgb(230, 230, 230),
                );
            }
        }
        current_point(plot_ui, current);
    });
}

/// Figure 8: E\[N_S\] against ρa³ at a/r = 2 (r = `radius`).
pub fn figure8_ui(
    ui: &mut egui::Ui,
    radius: f64,
    current: Option<(&str, Measured)>,
    sweep: Option<&SweepResults>,
) {
    ui.label("Figure 8 — E[N_S] against ρa³ at a/r = 2 (§5)").on_hover_text(
        "Grid: E[N_S] = 1/(aρπr²) (§5.1).\nOctree: (1 − e^{−ρV₁})/(aρπr²) ≤ E[N_S] ≤ (1 − e^{−ρV₁}/2)/(aρπr²) (§5.2; the paper's ρ² is a typo for ρr²).\nkd-tree: E[N_S] ≈ (6ρ)^{1/3}/(ρπr²) (§5.3).",
    );
    let r = radius.max(1e-6);
    let a = 2.0 * r;
    let rho_of = move |x: f64| x / (a * a * a);
    figure_plot("figure8", "ρa³", "E[N_S]", ui).show(ui, |plot_ui| {
        let (lo, hi) = (0.01, 2.0);
        plot_ui.line(
            curve("grid", |x| theory::grid_n_s(rho_of(x), a, r), lo, hi)
                .color(Color32::from_rgb(90, 160, 255)),
        );
        plot_ui.line(
            curve(
                "octree lower",
                |x| theory::octree_n_s_lower(rho_of(x), a, r),
                lo,
                hi,
            )
            .color(Color32::from_rgb(255, 170, 60)),
        );
        plot_ui.line(
            curve(
                "octree upper",
                |x| theory::octree_n_s_upper(rho_of(x), a, r),
                lo,
                hi,
            )
            .color(Color32::from_rgb(255, 170, 60))
            .style(LineStyle::dashed_loose()),
        );
        plot_ui.line(
            curve("kd-tree", |x| theory::kdtree_n_s(rho_of(x), r), lo, hi)
                .color(Color32::from_rgb(80, 220, 120)),
        );
        if let Some(s) = sweep {
            let f = &s.figure8;
            error_bars(
                plot_ui,
                "grid, current settings (measured)",
                &series(&f.grid, |p| p.n_s),
                Color32::from_rgb(120, 190, 255),
            );
            error_bars(
                plot_ui,
                "kd-tree, current settings (measured)",
                &series(&f.kdtree, |p| p.n_s),
                Color32::from_rgb(140, 255, 160),
            );
            // §5 counts boundaries: the regime's points hold N_S less the start cell.
            if !f.grid_regime.is_empty() {
                error_bars(
                    plot_ui,
                    "grid, paper's regime, N_S − 1 (measured)",
                    &series(&f.grid_regime, |p| p.n_s),
                    Color32::from_rgb(230, 230, 230),
                );
                error_bars(
                    plot_ui,
                    "kd-tree, paper's regime, N_S − 1 (measured)",
                    &series(&f.kd_regime, |p| p.n_s),
                    Color32::from_rgb(255, 230, 120),
                );
            }
        }
        current_point(plot_ui, current);
    });
}

/// Histogram of n_i over the rays that hit, against the geometric pmf `(1 − s)^{k−1} s`
/// for each success probability in `s_values` (name, s).
pub fn histogram_ui(ui: &mut egui::Ui, outcomes: &[TraceOutcome], s_values: &[(String, f64)]) {
    ui.label("n_i per ray (rays that hit) against the geometric law of §4").on_hover_text(
        "§4: with success probability s per non-empty cell, P(N_I = k) = (1 − s)^{k−1} s, so E[N_I] = 1/s.",
    );
    let hits: Vec<u32> = outcomes
        .iter()
        .filter(|o| o.hit.is_some())
        .map(|o| o.counters.n_i)
        .collect();
    let kmax = hits.iter().copied().max().unwrap_or(1).clamp(1, 60);
    let mut counts = vec![0usize; kmax as usize + 1];
    for k in &hits {
        counts[(*k).min(kmax) as usize] += 1;
    }
    let total = hits.len().max(1) as f64;
    let bars: Vec<Bar> = counts
        .iter()
        .enumerate()
        .skip(1)
        .map(|(k, c)| Bar::new(k as f64, *c as f64 / total).width(0.8))
        .collect();
    figure_plot("histogram", "n_i", "fraction of hitting rays", ui).show(ui, |plot_ui| {
        plot_ui.bar_chart(BarChart::new("measured", bars).color(Color32::from_rgb(120, 150, 220)));
        let colours = [
            Color32::from_rgb(255, 170, 60),
            Color32::from_rgb(80, 220, 120),
            Color32::from_rgb(255, 80, 200),
        ];
        for (i, (name, s)) in s_values.iter().enumerate() {
            let pts: Vec<[f64; 2]> = (1..=kmax)
                .map(|k| [k as f64, theory::n_i_pmf(k, *s)])
                .collect();
            plot_ui.line(
                Line::new(format!("{name}: s = {s:.3}"), PlotPoints::from(pts))
                    .color(colours[i % colours.len()]),
            );
        }
    });
}

/// The shaders' colour map at `x`, for legends.
pub fn colour_map_rgb(map: super::render::ColourMap, x: f32) -> Color32 {
    palette_colour(super::render::palette::colour_map(map, x))
}

/// A palette colour in [0, 1] as an egui colour.
pub fn palette_colour(c: [f32; 3]) -> Color32 {
    let [r, g, b] = super::render::palette::rgb8(c);
    Color32::from_rgb(r, g, b)
}
