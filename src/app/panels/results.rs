//! Results (measured, predicted and the paper's values, with the effects between
//! them), the cost model, and the Plots. They get what they show ([`Shown`]) and the
//! settings they edit, not the whole app.

use super::*;
use crate::app::theory::Theory;
use crate::app::worker::SweepResults;
use crate::app::BatchState;

/// What the Results, cost and Plots panels show.
pub(super) struct Shown<'a> {
    /// The closed forms for the structure on screen.
    pub(super) theory: Theory,
    /// The structure on screen.
    pub(super) built: Option<&'a Built>,
    /// The batch's measurements and what is derived from them.
    pub(super) batch: &'a BatchState,
    /// The sweeps' points, once run.
    pub(super) sweep: Option<&'a SweepResults>,
    /// A build and batch are running.
    pub(super) building: bool,
    /// The sweeps are running.
    pub(super) sweeping: bool,
}

pub(super) fn fmt_bounds(b: Option<(f64, f64)>) -> String {
    match b {
        None => "—".into(),
        Some((l, u)) if (l - u).abs() <= 1e-12 * l.abs().max(1.0) => format!("{l:.3}"),
        // Two decimals, as the bounds are approximations anyway: the column stays narrow
        // enough for the panel at 1280 × 800.
        Some((l, u)) => format!("{l:.2}–{u:.2}"),
    }
}

pub(super) fn results_ui(
    scheme: &mut SchemeSettings,
    shown: &Shown<'_>,
    ui: &mut egui::Ui,
    commands: &mut Vec<Command>,
) {
    let th = shown.theory;
    let regime_tip = "The paper's assumptions (docs/THEORY.md §1): exact inclusion, each object tested at most once per ray (mailbox), the octree refined to the minimum cell, the kd-tree built by §4.3's extrema planes, and rays that start deep inside the Poisson field outside every sphere: isotropic directions for N_I (§4 averages over directions), axis-parallel ones for N_S (§5 counts cells along an axis). Overrides those settings while on.";
    let poisson = shown.built.is_some_and(|b| b.scene.model.is_some());
    ui.add_enabled_ui(poisson || scheme.paper_regime, |ui| {
        ui.checkbox(&mut scheme.paper_regime, "paper's assumptions")
            .on_hover_text(regime_tip)
            .on_disabled_hover_text("The paper's regime needs Poisson spheres");
    });
    if let Some((rho, r)) = th.rho_r {
        ui.label(format!(
            "ρ = {rho}, r = {r}, a/r = {}",
            th.d.map(|d| format!("{d:.3}")).unwrap_or("—".into())
        ))
        .on_hover_text("The model's parameters and the refinement level d = a/r the theory uses");
    }
    let running = shown.building;
    let (batch, stale) = match (
        &shown.batch.results,
        shown.batch.previous.as_ref().map(|p| &p.0),
    ) {
        (Some(b), _) => (Some(b.clone()), false),
        (None, Some(p)) if running => (Some(p.clone()), true),
        _ => (None, false),
    };
    if running && shown.batch.results.is_none() {
        ui.horizontal(|ui| {
            ui.spinner();
            ui.label("tracing the batch…");
            if ui.button("Cancel").clicked() {
                commands.push(Command::CancelBatch);
            }
        });
    }
    let Some(b) = batch else {
        if !running {
            ui.label("no batch results (cancelled, or a trace failed); change a parameter to run it again");
        }
        return;
    };
    let analysis = if stale {
        shown.batch.previous.as_ref().and_then(|p| p.1.as_deref())
    } else {
        shown.batch.analysis.as_deref()
    };
    let s = b.summary;
    let n_s_measured = b.n_s_set.as_ref().map_or(s.n_s, |(_, m)| m.n_s);
    let weak = ui.visuals().weak_text_color();
    let measured_text = |m: MeanCi| {
        let t = egui::RichText::new(format!("{:.3} ± {:.3}", m.mean, m.ci95));
        if stale {
            t.color(weak).italics()
        } else {
            t
        }
    };
    let predicted = analysis.and_then(|a| a.predicted.clone());
    let bound = predicted.as_ref().is_some_and(|p| p.upper_bound);
    egui::Grid::new("results").num_columns(4).striped(true).show(ui, |ui| {
        ui.strong("");
        ui.strong("measured (95% CI)")
            .on_hover_text("Traced by the engine: every test and every leaf counted");
        ui.strong("predicted").on_hover_text(
            "Derived for these settings and rays, not measured: each ray walks the structure's leaves and each leaf is weighted by the probability that a ray of the Poisson model reaches it (docs/THEORY.md §2, eq. P1–P5); lines use Crofton's surface-area sums (eq. C1–C2)",
        );
        ui.strong("paper").on_hover_text("The paper's closed forms (§4–5); — where none applies");
        ui.end_row();
        let mut row = |name: &str, tip: &str, m: MeanCi, p: Option<f64>, paper: String| {
            ui.label(name)
                .on_hover_text(crate::app::plots::with_pi(ui, tip));
            ui.label(measured_text(m));
            let pt = egui::RichText::new(p.map_or("—".to_string(), |v| {
                format!("{}{v:.3}", if bound { "≤ " } else { "" })
            }));
            ui.label(if stale { pt.color(weak).italics() } else { pt });
            ui.label(paper);
            ui.end_row();
        };
        row(
            "E[N_I]",
            "Ray–object tests per ray.\nGrid/octree §4.1–4.2: (1/π)d² + (4/π)d + 1 ≤ E[N_I] ≤ (√3/π)d² + (6/π)d + 1.\nkd-tree §4.3: 6/π.",
            s.n_i,
            predicted.as_ref().map(|p| p.n_i),
            fmt_bounds(th.n_i),
        );
        row(
            "E[N_S]",
            "Leaves visited per ray (in the paper's regime: the axis-parallel set).\nGrid §5.1: 1/(aρπr²).\nOctree §5.2: (1 − e^{−ρV₁})/(aρπr²) … (1 − e^{−ρV₁}/2)/(aρπr²).\nkd-tree §5.3: (6ρ)^{1/3}/(ρπr²).\n§5 counts boundaries crossed: a measured N_S holds one more leaf, the one the ray starts in.",
            n_s_measured,
            predicted.as_ref().map(|p| p.n_s),
            fmt_bounds(th.n_s),
        );
        row(
            "empty leaves",
            "Empty leaves visited per ray (Havran's N_EETS)",
            s.n_empty,
            None,
            String::new(),
        );
        row(
            "inner nodes",
            "Interior nodes visited per ray; n_inner + N_S is Havran's N_TS",
            s.n_inner,
            None,
            String::new(),
        );
    });
    if stale {
        ui.colored_label(
            weak,
            "measured and predicted values are stale: they belong to the previous settings",
        );
    }
    if scheme.paper_regime && b.n_s_set.is_none() && !stale {
        ui.colored_label(
            ui.visuals().warn_fg_color,
            "the paper's regime needs Poisson spheres with room outside them for its origins: these rays are random",
        );
    }
    let left = if b.n_s_set.is_some() {
        format!(
            "; paper's regime: {:.1}% of the rays left the field before a hit",
            100.0 * s.left_fraction()
        )
    } else {
        String::new()
    };
    ui.label(format!("{} rays, {} hit{left}", s.count, s.hits));
    match analysis {
        Some(a) => effects_ui(ui, a),
        None if running && !stale => {
            ui.horizontal(|ui| {
                ui.spinner();
                ui.label("deriving the prediction…");
            });
        }
        None => {}
    }
}

/// The built structure's statistics (Havran's N_IN, N_V, N_EV, N_OIV), memory and
/// build time.
pub(super) fn structure_ui(shown: &Shown<'_>, ui: &mut egui::Ui) {
    if let Some(b) = shown.built {
        let st: StructureStats = b.accel.stats();
        egui::Grid::new("structure").num_columns(2).show(ui, |ui| {
            let mut row = |k: &str, tip: &str, v: String| {
                ui.label(k).on_hover_text(tip);
                ui.label(v);
                ui.end_row();
            };
            row("scheme", "", b.accel.name().to_string());
            row("interior nodes", "N_IN", st.interior.to_string());
            row("leaves", "N_V", st.leaves.to_string());
            row("empty leaves", "N_EV", st.empty_leaves.to_string());
            row(
                "references",
                "N_OIV: object references in leaves",
                st.references.to_string(),
            );
            row("max depth", "", st.max_depth.to_string());
            if let Some(r) = st.resolution {
                row("resolution", "", format!("{}×{}×{}", r[0], r[1], r[2]));
            }
            row(
                "memory",
                "",
                format!("{:.2} MiB", st.bytes as f64 / (1 << 20) as f64),
            );
            row("build time", "", format!("{:.1} ms", st.build_secs * 1e3));
        });
    }
}

/// The steps from the paper's regime to the current settings, each with its sign and
/// size; hovering gives the equation and its section in `docs/THEORY.md`.
pub(super) fn effects_ui(ui: &mut egui::Ui, a: &crate::engine::predict::Analysis) {
    let Some(r) = &a.regime else {
        if let Some(p) = &a.predicted {
            ui.label(format!("model: {}", p.model));
        }
        return;
    };
    // A step that changes nothing here (the grid has no leaf rule) is left out.
    let steps: Vec<_> = a
        .effects
        .iter()
        .filter(|e| e.n_i.abs() >= 0.005 || e.n_s.abs() >= 0.005)
        .collect();
    if steps.is_empty() {
        ui.label(format!(
            "No assumption differs from the paper's regime here: the model gives N_I {:.2}, N_S {:.2}; where that is not the paper's value, the closed form is an approximation (docs/THEORY.md §1).",
            r.n_i, r.n_s
        ));
        return;
    }
    ui.label(format!(
        "Why measured differs from the paper: the model in the paper's regime gives N_I {:.2}, N_S {:.2}; then, one assumption at a time:",
        r.n_i, r.n_s
    ))
    .on_hover_text("Each step switches one assumption from the paper's regime to the current settings, in a fixed order; the regime's value plus every step is the prediction. Effects interact, so another order would split the total differently.");
    egui::Grid::new("effects").num_columns(3).show(ui, |ui| {
        // A step that changes nothing here (the grid has no leaf rule) is left out.
        for e in a
            .effects
            .iter()
            .filter(|e| e.n_i.abs() >= 0.005 || e.n_s.abs() >= 0.005)
        {
            let tip = crate::engine::predict::STEPS
                .iter()
                .find(|(k, _)| *k == e.name)
                .map_or("", |(_, t)| t);
            ui.label(&e.label).on_hover_text(tip);
            ui.label(format!("{:+.2} tests", e.n_i)).on_hover_text(tip);
            ui.label(format!("{:+.2} steps", e.n_s)).on_hover_text(tip);
            ui.end_row();
        }
    });
}

/// The paper's cost model T = T_o + N_I·T_I + N_S·T_S as measured for the current
/// structure, its prediction against the measured time per ray, and the grid a/r it
/// recommends.
pub(super) fn cost_ui(scheme: &mut SchemeSettings, shown: &Shown<'_>, ui: &mut egui::Ui) {
    if shown.batch.results.is_none() {
        return;
    }
    ui.separator();
    let Some(c) = shown.batch.cost else {
        if !shown.building {
            ui.label("cost model: could not be fitted (too few rays)");
        } else {
            ui.horizontal(|ui| {
                ui.spinner();
                ui.label("measuring the cost model…");
            });
        }
        return;
    };
    let f = c.fit;
    ui.label(format!(
        "cost model (ns): T_o {:.0}, T_I {:.1}, T_S {:.1}",
        f.t_o_ns, f.t_i_ns, f.t_s_ns
    ))
    .on_hover_text(
        "The paper's §1 model T = T_o + N_I·T_I + N_S·T_S, measured on this machine on one \
         thread: T_I by timing object tests, T_o and T_S by least squares over the batch's \
         rays grouped by N_S (interior steps of the trees are folded into T_S)",
    );
    ui.label(format!(
        "time per ray: predicted {:.0} ns, measured {:.0} ns (fit error {:.1}%)",
        f.predicted_ns,
        f.heldout_measured_ns,
        f.rms_error * 100.0
    ))
    .on_hover_text(format!(
        "Held out: the model fitted to every other group of rays (sorted by N_S) predicts \
         the mean time of the groups it did not see, from their N_I and N_S. The fit error \
         is the RMS relative error of the full fit over all the groups. Measured over all \
         the rays: {:.0} ns.",
        f.measured_ns
    ));
    if let Some(why) = f.distrust() {
        ui.colored_label(
            ui.visuals().warn_fg_color,
            format!("this fit is not trustworthy: {why}; it recommends nothing"),
        )
        .on_hover_text(
            "A time cannot be negative, and a model that misses the rays it did not see by \
             more than 20% describes the noise of this machine rather than the structure. \
             Rerun with more rays or on a quieter machine.",
        );
    } else if let Some(why) = c.grid.and_then(|g| g.distrust()) {
        ui.colored_label(
            ui.visuals().warn_fg_color,
            format!("no a/r recommended: the grid's fit is not trustworthy ({why})"),
        );
    }
    if let Some(d) = c.optimal_d {
        ui.horizontal(|ui| {
            ui.strong(format!("optimal a/r ≈ {d:.2}")).on_hover_text(
                "The grid refinement d = a/r that minimises T_o + E[N_I](d)·T_I + \
                     E[N_S](d)·T_S, with the grid's measured costs and the theory's E[N_I] \
                     (§4.1, midpoint of the bounds) and E[N_S] (§5.1) at this ρ and r",
            );
            if ui
                .button("use it")
                .on_hover_text("Switch to the grid at this a/r")
                .clicked()
            {
                scheme.kind = SchemeKind::Grid;
                scheme.grid_d = ((d * 100.0).round() / 100.0).clamp(0.25, 8.0);
            }
        });
    }
}

pub(super) fn plots_ui(
    tab: &mut PlotTab,
    scheme: &SchemeSettings,
    shown: &Shown<'_>,
    ui: &mut egui::Ui,
    commands: &mut Vec<Command>,
) {
    ui.horizontal(|ui| {
        ui.selectable_value(tab, PlotTab::Figure7, "Figure 7: E[N_I] vs a/r");
        ui.selectable_value(tab, PlotTab::Figure8, "Figure 8: E[N_S] vs ρa³");
        ui.selectable_value(tab, PlotTab::Histogram, "n_i histogram");
        let running = shown.sweeping;
        if ui.add_enabled(!running, egui::Button::new("Run sweep")).on_hover_text("Measure the grid's points of Figure 7 (a/r = 0.25…6) and the grid's and the kd-tree's of Figure 8 (ρa³ = 0.01…2), at the current settings and, for Poisson spheres, in the paper's regime").clicked() {
            commands.push(Command::RunSweep);
        }
        if running {
            ui.spinner();
        }
    });
    let th = shown.theory;
    let name = scheme.kind.label();
    let current_ni = match (&shown.batch.results, th.d) {
        (Some(b), Some(d)) => Some((
            name,
            crate::app::plots::Measured {
                x: d,
                mean: b.summary.n_i.mean,
                ci95: b.summary.n_i.ci95,
            },
        )),
        _ => None,
    };
    match *tab {
        PlotTab::Figure7 => crate::app::plots::figure7_ui(ui, current_ni, shown.sweep),
        PlotTab::Figure8 => {
            let r = th.rho_r.map(|x| x.1).unwrap_or(1.0);
            // The current point belongs on Figure 8 only at a/r = 2.
            let current = match (&shown.batch.results, th.d, th.rho_r) {
                (Some(b), Some(d), Some((rho, r))) if (d - 2.0).abs() < 1e-6 => {
                    let a = d * r;
                    Some((
                        name,
                        crate::app::plots::Measured {
                            x: rho * a * a * a,
                            mean: b.summary.n_s.mean,
                            ci95: b.summary.n_s.ci95,
                        },
                    ))
                }
                _ => None,
            };
            crate::app::plots::figure8_ui(ui, r, current, shown.sweep);
        }
        PlotTab::Histogram => {
            // §4's geometric law assumes each test succeeds with one probability s,
            // independently: the paper's regime. Elsewhere no law fits, and none is drawn.
            let mut s_values = Vec::new();
            if scheme.paper_regime {
                if let Some((lo, hi)) = th.n_i {
                    if (lo - hi).abs() > 1e-9 {
                        s_values.push(("s upper (ray along an axis)".to_string(), 1.0 / lo));
                        s_values.push(("s lower (ray along a diagonal)".to_string(), 1.0 / hi));
                    } else {
                        s_values.push(("s (theory)".to_string(), 1.0 / lo));
                    }
                }
                if let Some(p) = shown
                    .batch
                    .analysis
                    .as_deref()
                    .and_then(|a| a.predicted.as_ref())
                {
                    if p.n_i >= 1.0 {
                        s_values.push(("s = 1/predicted N_I".to_string(), 1.0 / p.n_i));
                    }
                }
            } else {
                ui.label("No law drawn: with these settings the tests are not one geometric sequence (cells hold several objects, bbox inclusion and repeated tests change s from cell to cell, and rays leave the box). Tick \"paper's assumptions\" in Results for §4's geometric law.");
            }
            let outcomes = shown
                .batch
                .results
                .as_ref()
                .map_or(&[][..], |b| &b.outcomes[..]);
            crate::app::plots::histogram_ui(ui, outcomes, &s_values);
        }
    }
}
