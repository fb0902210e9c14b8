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

/// How a figure maps values to plot coordinates: linear, or log10 on both axes (with
/// ticks labelled in the values themselves).
#[derive(Clone, Copy, PartialEq)]
enum Axes {
    Linear,
    LogLog,
}

impl Axes {
    /// The plot point of the value pair (x, y); `None` where a log axis cannot show it.
    fn at(self, x: f64, y: f64) -> Option<[f64; 2]> {
        match self {
            Axes::Linear => Some([x, y]),
            Axes::LogLog => (x > 0.0 && y > 0.0).then(|| [x.log10(), y.log10()]),
        }
    }
}

/// Grid marks at every whole number in view, the even ones (every 2) labelled: a/r 0,
/// 2, 4, … egui_plot's own spacer labelled only 0 in a plot of a/r up to 8, as it labels
/// a step only when it is over 60 points wide.
fn whole_marks(input: egui_plot::GridInput) -> Vec<egui_plot::GridMark> {
    let (lo, hi) = input.bounds;
    let (lo, hi) = (lo.ceil() as i64, hi.floor() as i64);
    (lo..=hi.min(lo + 1000))
        .map(|v| egui_plot::GridMark {
            value: v as f64,
            step_size: if v % 2 == 0 { 2.0 } else { 1.0 },
        })
        .collect()
}

/// Grid marks for a log10 axis: each decade (labelled), and 2…9 times it (thinner).
fn decade_marks(input: egui_plot::GridInput) -> Vec<egui_plot::GridMark> {
    let (lo, hi) = input.bounds;
    let (lo, hi) = (lo.floor() as i64, hi.ceil() as i64);
    let mut marks = Vec::new();
    for e in lo..=hi.min(lo + 60) {
        for k in 1..10 {
            let value = e as f64 + (k as f64).log10();
            if (input.bounds.0..=input.bounds.1).contains(&value) {
                let step_size = if k == 1 { 1.0 } else { 0.1 };
                marks.push(egui_plot::GridMark { value, step_size });
            }
        }
    }
    marks
}

/// `f` over [lo, hi], sampled evenly on the x axis as `axes` draws it.
fn curve(name: &str, f: impl Fn(f64) -> f64, lo: f64, hi: f64, axes: Axes) -> Line<'static> {
    let pts: Vec<[f64; 2]> = (0..=100)
        .map(|i| i as f64 / 100.0)
        .map(|u| match axes {
            Axes::Linear => lo + (hi - lo) * u,
            Axes::LogLog => lo * (hi / lo).powf(u),
        })
        .filter_map(|x| axes.at(x, f(x)))
        .collect();
    Line::new(name.to_string(), PlotPoints::from(pts))
}

fn error_bars<'a>(
    plot_ui: &mut egui_plot::PlotUi<'a>,
    name: &str,
    pts: &[(f64, MeanCi)],
    colour: Color32,
    axes: Axes,
) {
    for (x, m) in pts {
        // A bar reaching 0 or below is cut at a thousandth of the mean on a log axis.
        let low = if axes == Axes::LogLog {
            (m.mean - m.ci95).max(m.mean * 1e-3)
        } else {
            m.mean - m.ci95
        };
        let ends: Vec<[f64; 2]> = [axes.at(*x, low), axes.at(*x, m.mean + m.ci95)]
            .into_iter()
            .flatten()
            .collect();
        plot_ui.line(Line::new(name.to_string(), PlotPoints::from(ends)).color(colour));
    }
    let xy: Vec<[f64; 2]> = pts
        .iter()
        .filter_map(|(x, m)| axes.at(*x, m.mean))
        .collect();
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
fn current_point(
    plot_ui: &mut egui_plot::PlotUi<'_>,
    current: Option<(&str, Measured)>,
    axes: Axes,
) {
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
            axes,
        );
    }
}

/// A plot with a legend and axis labels that fills the height left (at least 120 points).
/// The legend, in small type, sits in `corner`: the one the figure's curves leave empty.
fn figure_plot<'a>(
    id: &str,
    x_label: &str,
    y_label: &str,
    corner: egui_plot::Corner,
    ui: &egui::Ui,
) -> Plot<'a> {
    Plot::new(id)
        .legend(
            Legend::default()
                .position(corner)
                .text_style(egui::TextStyle::Name(LEGEND_STYLE.into()))
                .follow_insertion_order(true),
        )
        .x_axis_label(x_label)
        .y_axis_label(y_label)
        .height(ui.available_height().max(120.0))
}

/// The text style of plot legends: small, in egui's monospace font, whose π reads as π
/// (the proportional font draws it like "n"). [`install_text_styles`] registers it.
pub const LEGEND_STYLE: &str = "plot legend";

/// Registers [`LEGEND_STYLE`] in `ctx`'s style.
pub fn install_text_styles(ctx: &egui::Context) {
    ctx.all_styles_mut(|s| {
        s.text_styles.insert(
            egui::TextStyle::Name(LEGEND_STYLE.into()),
            egui::FontId::monospace(10.0),
        );
    });
}

/// `text` as a layout in which each π is set in the monospace font, whose π is
/// unmistakable, and the rest in the body font: for formulas in labels and tooltips.
pub fn with_pi(ui: &egui::Ui, text: &str) -> egui::text::LayoutJob {
    let body = egui::TextStyle::Body.resolve(ui.style());
    let pi = egui::FontId::monospace(body.size);
    let colour = ui.visuals().text_color();
    let mut job = egui::text::LayoutJob::default();
    for (k, part) in text.split('π').enumerate() {
        if k > 0 {
            job.append("π", 0.0, egui::TextFormat::simple(pi.clone(), colour));
        }
        job.append(part, 0.0, egui::TextFormat::simple(body.clone(), colour));
    }
    job
}

/// Figure 7: E\[N_I\] against the refinement level a/r.
pub fn figure7_ui(
    ui: &mut egui::Ui,
    current: Option<(&str, Measured)>,
    sweep: Option<&SweepResults>,
) {
    let tip = with_pi(
        ui,
        "Grid and octree: (1/π)d² + (4/π)d + 1 ≤ E[N_I] ≤ (√3/π)d² + (6/π)d + 1 with d = a/r (§4.1, §4.2).\nkd-tree: E[N_I] = 6/π (§4.3).",
    );
    ui.label("Figure 7 — E[N_I] against a/r (§4)")
        .on_hover_text(tip);
    // The bounds rise to the right: the top left is empty.
    figure_plot("figure7", "a/r", "E[N_I]", egui_plot::Corner::LeftTop, ui)
        .x_grid_spacer(whole_marks)
        .x_axis_formatter(|m, _| format!("{}", m.value))
        .show(ui, |plot_ui| {
            plot_ui.line(
                curve(
                    "grid/octree lower bound",
                    theory::grid_n_i_lower,
                    0.0,
                    8.0,
                    Axes::Linear,
                )
                .color(Color32::from_rgb(90, 160, 255)),
            );
            plot_ui.line(
                curve(
                    "grid/octree upper bound",
                    theory::grid_n_i_upper,
                    0.0,
                    8.0,
                    Axes::Linear,
                )
                .color(Color32::from_rgb(90, 160, 255))
                .style(LineStyle::dashed_loose()),
            );
            plot_ui.line(
                curve(
                    "kd-tree 6/π",
                    |_| theory::kdtree_n_i(),
                    0.0,
                    8.0,
                    Axes::Linear,
                )
                .color(Color32::from_rgb(80, 220, 120)),
            );
            if let Some(s) = sweep {
                let f = &s.figure7;
                error_bars(
                    plot_ui,
                    "grid, current settings (measured)",
                    &series(&f.grid_setup, |p| p.n_i),
                    Color32::from_rgb(255, 170, 60),
                    Axes::Linear,
                );
                if !f.grid_regime.is_empty() {
                    error_bars(
                        plot_ui,
                        "grid, paper's regime (measured)",
                        &series(&f.grid_regime, |p| p.n_i),
                        Color32::from_rgb(230, 230, 230),
                        Axes::Linear,
                    );
                }
            }
            current_point(plot_ui, current, Axes::Linear);
        });
}

/// Figure 8: E\[N_S\] against ρa³ at a/r = 2 (r = `radius`).
pub fn figure8_ui(
    ui: &mut egui::Ui,
    radius: f64,
    current: Option<(&str, Measured)>,
    sweep: Option<&SweepResults>,
) {
    let tip = with_pi(
        ui,
        "Grid: E[N_S] = 1/(aρπr²) (§5.1).\nOctree: (1 − e^{−ρV₁})/(aρπr²) ≤ E[N_S] ≤ (1 − e^{−ρV₁}/2)/(aρπr²) (§5.2; the paper's ρ² is a typo for ρr²).\nkd-tree: E[N_S] ≈ (6ρ)^{1/3}/(ρπr²) (§5.3).",
    );
    ui.label("Figure 8 — E[N_S] against ρa³ at a/r = 2 (§5)")
        .on_hover_text(tip);
    let r = radius.max(1e-6);
    let a = 2.0 * r;
    let rho_of = move |x: f64| x / (a * a * a);
    // Log-log, as the curves span two decades in both: a linear axis crowded the
    // points of ρa³ ≤ 0.1 into its first tenth and showed only the ticks 0 and 1.
    let log_ticks = |m: egui_plot::GridMark, _: &std::ops::RangeInclusive<f64>| {
        let v = 10f64.powf(m.value);
        if m.step_size >= 1.0 {
            format!("{v}")
        } else {
            String::new()
        }
    };
    // The curves fall to the right: the bottom left is empty.
    figure_plot(
        "figure8",
        "ρa³ (log scale)",
        "E[N_S] (log scale)",
        egui_plot::Corner::LeftBottom,
        ui,
    )
    .x_grid_spacer(decade_marks)
    .y_grid_spacer(decade_marks)
    .x_axis_formatter(log_ticks)
    .y_axis_formatter(log_ticks)
    .label_formatter(|pos| {
        let (name, p) = match pos {
            egui_plot::HoverPosition::NearDataPoint {
                plot_name,
                position,
                ..
            } => (*plot_name, position),
            egui_plot::HoverPosition::Elsewhere { position } => ("", position),
        };
        Some(format!(
            "{name}\nρa³ = {:.3}\nE[N_S] = {:.3}",
            10f64.powf(p.x),
            10f64.powf(p.y)
        ))
    })
    .show(ui, |plot_ui| {
        let (lo, hi) = (0.01, 2.0);
        plot_ui.line(
            curve(
                "grid",
                |x| theory::grid_n_s(rho_of(x), a, r),
                lo,
                hi,
                Axes::LogLog,
            )
            .color(Color32::from_rgb(90, 160, 255)),
        );
        plot_ui.line(
            curve(
                "octree lower",
                |x| theory::octree_n_s_lower(rho_of(x), a, r),
                lo,
                hi,
                Axes::LogLog,
            )
            .color(Color32::from_rgb(255, 170, 60)),
        );
        plot_ui.line(
            curve(
                "octree upper",
                |x| theory::octree_n_s_upper(rho_of(x), a, r),
                lo,
                hi,
                Axes::LogLog,
            )
            .color(Color32::from_rgb(255, 170, 60))
            .style(LineStyle::dashed_loose()),
        );
        plot_ui.line(
            curve(
                "kd-tree",
                |x| theory::kdtree_n_s(rho_of(x), r),
                lo,
                hi,
                Axes::LogLog,
            )
            .color(Color32::from_rgb(80, 220, 120)),
        );
        if let Some(s) = sweep {
            let f = &s.figure8;
            error_bars(
                plot_ui,
                "grid, current settings (measured)",
                &series(&f.grid, |p| p.n_s),
                Color32::from_rgb(120, 190, 255),
                Axes::LogLog,
            );
            error_bars(
                plot_ui,
                "kd-tree, current settings (measured)",
                &series(&f.kdtree, |p| p.n_s),
                Color32::from_rgb(140, 255, 160),
                Axes::LogLog,
            );
            // §5 counts boundaries: the regime's points hold N_S less the start cell.
            if !f.grid_regime.is_empty() {
                error_bars(
                    plot_ui,
                    "grid, paper's regime, N_S − 1 (measured)",
                    &series(&f.grid_regime, |p| p.n_s),
                    Color32::from_rgb(230, 230, 230),
                    Axes::LogLog,
                );
                error_bars(
                    plot_ui,
                    "kd-tree, paper's regime, N_S − 1 (measured)",
                    &series(&f.kd_regime, |p| p.n_s),
                    Color32::from_rgb(255, 230, 120),
                    Axes::LogLog,
                );
            }
        }
        current_point(plot_ui, current, Axes::LogLog);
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
    figure_plot(
        "histogram",
        "n_i",
        "fraction of hitting rays",
        egui_plot::Corner::RightTop,
        ui,
    )
    .show(ui, |plot_ui| {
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

#[cfg(test)]
mod tests {
    use super::*;

    fn input(lo: f64, hi: f64) -> egui_plot::GridInput {
        egui_plot::GridInput {
            bounds: (lo, hi),
            base_step_size: 0.01,
        }
    }

    /// Figure 7's a/r axis: a line at every whole number, the even ones labelled (a
    /// step of 2 is wide enough for egui_plot to label).
    #[test]
    fn whole_marks_label_every_other_number() {
        let m = whole_marks(input(-0.3, 8.2));
        let v: Vec<(f64, f64)> = m.iter().map(|g| (g.value, g.step_size)).collect();
        assert_eq!(v.len(), 9);
        assert_eq!(v[0], (0.0, 2.0));
        assert_eq!(v[1], (1.0, 1.0));
        assert_eq!(v[8], (8.0, 2.0));
    }

    /// Figure 8's log axes: each decade labelled, 2…9 times it as thinner lines, and
    /// nothing outside the view.
    #[test]
    fn decade_marks_cover_the_view() {
        let m = decade_marks(input(-2.1, 0.4));
        let decades: Vec<f64> = m
            .iter()
            .filter(|g| g.step_size == 1.0)
            .map(|g| g.value)
            .collect();
        assert_eq!(decades, [-2.0, -1.0, 0.0]);
        assert!(m.iter().all(|g| (-2.1..=0.4).contains(&g.value)));
        // 0.008, 0.009; 0.02…0.09; 0.2…0.9; 2 (log10 2 = 0.301).
        assert_eq!(
            m.iter().filter(|g| g.step_size == 0.1).count(),
            2 + 8 + 8 + 1
        );
    }
}
