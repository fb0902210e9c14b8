//! Step-through of the selected ray and the cell inspector. Each gets what it shows and
//! edits, not the whole app.

use super::*;

/// The step-through of the `selected` ray; `play_speed` is the view setting it edits.
pub(super) fn step_ui(
    selected: &SelectedRay,
    play_speed: &mut f32,
    ui: &mut egui::Ui,
    commands: &mut Vec<Command>,
) {
    let Some(rec) = &selected.record else {
        ui.label("No ray selected.");
        return;
    };
    let n = rec.events.len();
    ui.horizontal(|ui| {
        if ui.button("Back").clicked() {
            commands.push(Command::Step(-1));
        }
        if selected.playing {
            if ui.button("Pause").clicked() {
                commands.push(Command::Play(false));
            }
        } else if ui.button("Play").clicked() {
            commands.push(Command::Play(true));
        }
        if ui.button("Step").clicked() {
            commands.push(Command::Step(1));
        }
    });
    ui.add(
        egui::Slider::new(play_speed, 0.25..=30.0)
            .logarithmic(true)
            .text("cells/s"),
    );
    let mut c = selected.cursor;
    if ui
        .add(egui::Slider::new(&mut c, 0..=n).text("events"))
        .changed()
    {
        commands.push(Command::SetCursor(c));
    }
    let sum = crate::app::render::draw_data::StepSummary::at(&rec.events, selected.cursor);
    ui.label(format!(
        "running n_i = {}, n_s = {} (empty {}), inner = {}",
        sum.n_i, sum.n_s, sum.n_empty, sum.n_inner
    ))
    .on_hover_text(
        "Counters over the events shown so far; at the end they equal the ray's N_I and N_S",
    );
    if let Some((leaf, t0, t1)) = sum.leaf {
        ui.label(format!(
            "cell {leaf} entered at t = {t0:.3}, left at t = {t1:.3}"
        ));
        if sum.tests.is_empty() && sum.skipped.is_empty() {
            ui.label("no tests here (empty cell)");
        }
        for (o, t) in &sum.tests {
            match t {
                Some(t) => ui.colored_label(
                    Color32::from_rgb(120, 230, 120),
                    format!("test object {o}: hit at t = {t:.3}"),
                ),
                None => ui.colored_label(
                    Color32::from_rgb(240, 120, 110),
                    format!("test object {o}: miss"),
                ),
            };
        }
        for o in &sum.skipped {
            ui.label(format!("object {o}: skipped (mailbox)"));
        }
    }
    let o = &rec.outcome;
    ui.separator();
    match o.hit {
        Some(h) => ui.label(format!(
            "hit object {} at t = {:.3}; N_I = {}, N_S = {}",
            h.object, h.t, o.counters.n_i, o.counters.n_s
        )),
        None => ui.label(format!(
            "no hit; N_I = {}, N_S = {}",
            o.counters.n_i, o.counters.n_s
        )),
    };
}

/// The leaves the cell inspector can show, in the order it prefers them.
pub(super) struct Subject {
    /// Pinned by the user: kept while stepping and hovering.
    pub pinned: Option<u32>,
    /// Where the eye ray under the pointer finds its hit.
    pub hovered: Option<u32>,
    /// The leaf of the current step (empty ones included).
    pub current: Option<u32>,
}

/// The cell inspector: the pinned leaf of `built`, else the hovered one, else the leaf
/// of the current step, with how many of the batch's rays visited it. The cell shown
/// can be pinned, and stays outlined in the view while the ray is stepped.
pub(super) fn inspector_ui(
    built: Option<&Built>,
    subject: Subject,
    batch: Option<&BatchResults>,
    ui: &mut egui::Ui,
    commands: &mut Vec<Command>,
) {
    let Some(b) = built else { return };
    let (l, what) = match subject {
        Subject {
            pinned: Some(l), ..
        } => (l, "pinned cell"),
        Subject {
            hovered: Some(l), ..
        } => (l, "cell under the pointer"),
        Subject {
            current: Some(l), ..
        } => (l, "cell of the current step"),
        _ => {
            ui.label("Hover over an object in the view to inspect the cell where its eye ray hits, or step a ray.");
            return;
        }
    };
    let Some(cell) = b.leaves.get(l as usize) else {
        return;
    };
    ui.horizontal(|ui| {
        ui.label(what);
        if subject.pinned.is_some() {
            if ui.button("Unpin").clicked() {
                commands.push(Command::Pin(None));
            }
        } else if ui
            .button("Pin")
            .on_hover_text(
                "Keep this cell in the inspector and outlined in the view while you step or hover",
            )
            .clicked()
        {
            commands.push(Command::Pin(Some(l)));
        }
    });
    ui.label(format!("leaf {l}, depth {}", cell.depth));
    let (mn, mx) = (cell.bounds.min, cell.bounds.max);
    ui.label(format!("min ({:.3}, {:.3}, {:.3})", mn.x, mn.y, mn.z));
    ui.label(format!("max ({:.3}, {:.3}, {:.3})", mx.x, mx.y, mx.z));
    let ids: Vec<String> = cell
        .objects
        .iter()
        .take(40)
        .map(|o| o.to_string())
        .collect();
    ui.label(format!(
        "{} objects: {}{}",
        cell.objects.len(),
        ids.join(", "),
        if cell.objects.len() > 40 { ", …" } else { "" }
    ));
    if let Some(r) = batch {
        let v = r.leaf_rays.get(l as usize).copied().unwrap_or(0);
        ui.label(format!("visited by {v} of {} batch rays", r.summary.count));
    }
}
