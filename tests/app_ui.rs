//! The app driven through egui_kittest with the wgpu renderer (lavapipe in CI): sliders
//! rebuild the scene and the results, choosing a scheme rebuilds the structure, the
//! step-through advances, every leaf by depth draws the structure's wireframe, the
//! screenshot command writes a file, and a seeded monkey test of 1000 random UI events
//! does not panic.

use accelscope::app::render::offscreen::Gpu;
use accelscope::app::state::Settings;
use accelscope::app::AccelApp;
use accelscope::engine::figures;
use accelscope::engine::rng::Pcg32;
use eframe::egui::{self, accesskit::Role};
use egui_kittest::kittest::Queryable;
use egui_kittest::Harness;
use std::time::{Duration, Instant};

fn adapter_or_skip() -> bool {
    match Gpu::new() {
        Ok(_) => true,
        Err(e) => {
            if std::env::var("ACCELSCOPE_REQUIRE_ADAPTER").as_deref() == Ok("1") {
                panic!("ACCELSCOPE_REQUIRE_ADAPTER=1 but: {e}");
            }
            eprintln!("skipping app test: {e}");
            false
        }
    }
}

fn small_settings() -> Settings {
    let mut s = Settings::default();
    s.scene.n = 200;
    s.scene.rho = 0.05;
    s.batch_rays = 2000;
    s
}

fn harness(s: Settings) -> Harness<'static, AccelApp> {
    Harness::builder()
        .with_size(egui::vec2(1280.0, 800.0))
        .wgpu()
        .build_eframe(move |cc| AccelApp::new(cc, Some(s), false))
}

/// Steps the harness until `done` holds, failing with `what` after `secs` seconds.
fn step_until(
    h: &mut Harness<'static, AccelApp>,
    secs: u64,
    what: &str,
    done: impl Fn(&AccelApp) -> bool,
) {
    let start = Instant::now();
    while !done(h.state()) {
        assert!(start.elapsed() < Duration::from_secs(secs), "{what}");
        std::thread::sleep(Duration::from_millis(10));
        h.step();
    }
    h.step();
}

/// Steps until the background jobs are done and the batch results are in.
fn settle(h: &mut Harness<'static, AccelApp>) {
    let start = Instant::now();
    loop {
        h.step();
        if h.state().idle() && h.state().results().is_some() && h.state().built().is_some() {
            h.step();
            return;
        }
        assert!(
            start.elapsed() < Duration::from_secs(120),
            "background jobs did not finish"
        );
        std::thread::sleep(Duration::from_millis(10));
    }
}

#[test]
fn moving_the_rho_slider_changes_the_scene_and_the_results() {
    if !adapter_or_skip() {
        return;
    }
    let mut h = harness(small_settings());
    settle(&mut h);
    let before_box = h.state().built().map(|b| b.scene.bounds).expect("built");
    let before_ns = h
        .state()
        .results()
        .map(|r| r.summary.n_s.mean)
        .expect("results");
    h.get_by_role_and_label(Role::Slider, "ρ")
        .set_value_accesskit(0.01);
    h.step();
    settle(&mut h);
    assert!((h.state().settings.scene.rho - 0.01).abs() < 1e-9);
    let b = h.state().built().expect("built");
    assert_ne!(
        b.scene.bounds, before_box,
        "a lower ρ spreads the same n over a larger box"
    );
    assert_eq!(b.scene.model.map(|m| m.rho), Some(0.01));
    let after_ns = h
        .state()
        .results()
        .map(|r| r.summary.n_s.mean)
        .expect("results");
    assert_ne!(before_ns, after_ns);
    // The 3D view (paint callback) renders inside egui.
    let img = h.render().expect("render");
    let (w, hgt) = img.dimensions();
    let centre = img.get_pixel(w / 2, hgt / 2 - 60);
    let distinct = (0..200)
        .map(|i| img.get_pixel(w / 4 + i * (w / 2) / 200, hgt / 3).0)
        .collect::<std::collections::HashSet<_>>()
        .len();
    assert!(
        distinct > 3,
        "the view looks uniform (centre pixel {centre:?})"
    );
}

/// The 3D view draws a frame only when what it shows changed; otherwise it shows the
/// frame it drew last. Repaints with nothing changed keep the picture, and a camera
/// change draws a new one.
#[test]
fn the_view_keeps_its_frame_and_redraws_after_a_change() {
    if !adapter_or_skip() {
        return;
    }
    let mut h = harness(small_settings());
    settle(&mut h);
    // Pixels of the 3D view (the middle of the window; the status bar's frame counter
    // changes on every repaint), as (x, y, colour).
    let view_pixels = |h: &mut Harness<'static, AccelApp>| {
        let img = h.render().expect("render");
        let (w, hgt) = img.dimensions();
        (0..64)
            .flat_map(|i| {
                (0..64).map(move |j| (w * 3 / 10 + i * w / 160, hgt / 10 + j * hgt / 128))
            })
            .map(|(x, y)| (x, y, img.get_pixel(x, y).0))
            .collect::<Vec<_>>()
    };
    let first = view_pixels(&mut h);
    for _ in 0..3 {
        h.step();
    }
    assert!(
        view_pixels(&mut h) == first,
        "a repaint with nothing changed altered the view"
    );
    h.get_by_label("+x").click();
    h.step();
    h.step();
    let turned = view_pixels(&mut h);
    let changed = first.iter().zip(&turned).filter(|(a, b)| a != b).count();
    assert!(
        changed > 100,
        "the view did not redraw after the camera turned ({changed} of 4096 pixels changed)"
    );
}

#[test]
fn choosing_a_scheme_rebuilds_it() {
    if !adapter_or_skip() {
        return;
    }
    let mut h = harness(small_settings());
    settle(&mut h);
    assert_eq!(h.state().built().map(|b| b.accel.name()), Some("kdtree"));
    h.get_by_role_and_label(Role::ComboBox, "scheme").click();
    h.step();
    h.step();
    h.get_by_label("Uniform grid").click();
    h.step();
    settle(&mut h);
    assert_eq!(h.state().built().map(|b| b.accel.name()), Some("grid"));
    let rec = h.state().record().expect("the ray is traced again");
    assert!(!rec.events.is_empty());
}

#[test]
fn results_show_the_cost_model_and_its_optimal_grid() {
    if !adapter_or_skip() {
        return;
    }
    let mut h = harness(small_settings());
    settle(&mut h);
    step_until(&mut h, 120, "the cost model did not arrive", |a| {
        a.cost().is_some()
    });
    let c = h.state().cost().expect("cost");
    // The held-out prediction and its groups' time are real numbers (how close they are
    // is timing, not checked here), and the kd-tree's fit comes with a grid fit for the
    // optimum.
    assert!(c.fit.t_i_ns > 0.0 && c.fit.measured_ns > 0.0, "{c:?}");
    assert!(
        c.fit.predicted_ns.is_finite() && c.fit.heldout_measured_ns > 0.0,
        "{c:?}"
    );
    assert!(
        c.fit.rms_error.is_finite() && c.fit.rms_error >= 0.0,
        "{c:?}"
    );
    // The cost model sits under Results, the step-through and the inspector: fold
    // those so that it is on screen.
    for section in ["Results", "Step-through", "Cell inspector"] {
        h.get_by_label(section).click();
        h.step();
    }
    h.get_by_label_contains("time per ray: predicted");
    // A fit with a negative coefficient or a held-out error over 20% (timing noise on a
    // busy machine) says so and recommends nothing; a trusted one recommends an a/r.
    let grid = c.grid.expect("a Poisson scene gets a grid fit");
    if let Some(why) = grid.distrust() {
        assert_eq!(c.optimal_d, None, "{why}");
        assert!(h.query_by_label_contains("optimal a/r ≈").is_none());
        h.get_by_label_contains("not trustworthy");
        println!("untrusted fit, so no optimum to use: {why}");
        return;
    }
    let d = c.optimal_d.expect("a trusted grid fit recommends an a/r");
    assert!((0.1..=16.0).contains(&d), "{d}");
    h.get_by_label_contains("optimal a/r ≈");
    h.get_by_label("use it").click();
    h.step();
    settle(&mut h);
    assert_eq!(h.state().built().map(|b| b.accel.name()), Some("grid"));
    let want = ((d * 100.0).round() / 100.0).clamp(0.25, 8.0);
    assert_eq!(h.state().settings.scheme.grid_d, want);
}

#[test]
fn step_through_advances_one_cell_at_a_time() {
    if !adapter_or_skip() {
        return;
    }
    let mut s = small_settings();
    // A fine grid makes the ray cross several cells before its hit.
    s.scheme.kind = accelscope::app::state::SchemeKind::Grid;
    s.scheme.grid_d = 0.5;
    let mut h = harness(s);
    settle(&mut h);
    let n = h
        .state()
        .record()
        .map(|r| r.events.len())
        .expect("a ray is selected at start");
    assert!(n > 0);
    assert_eq!(h.state().cursor(), n, "the whole trace is shown at first");
    h.get_by_role_and_label(Role::Slider, "events")
        .set_value_accesskit(0.0);
    h.step();
    assert_eq!(h.state().cursor(), 0);
    h.get_by_label("Step").click();
    h.step();
    let c1 = h.state().cursor();
    assert!(c1 > 0, "step moved the cursor");
    h.get_by_label("Step").click();
    h.step();
    let c2 = h.state().cursor();
    assert!(c2 > c1 || c2 == n);
    h.get_by_label("Back").click();
    h.step();
    assert_eq!(h.state().cursor(), c1);
}

/// The cell of the current step (empty or not) can be pinned: it stays the inspector's
/// subject while the ray is stepped on, until it is unpinned.
#[test]
fn a_pinned_cell_stays_while_stepping() {
    if !adapter_or_skip() {
        return;
    }
    let mut s = small_settings();
    s.scheme.kind = accelscope::app::state::SchemeKind::Grid;
    s.scheme.grid_d = 0.5;
    let mut h = harness(s);
    settle(&mut h);
    h.get_by_role_and_label(Role::Slider, "events")
        .set_value_accesskit(0.0);
    h.step();
    h.get_by_label("Step").click();
    h.step();
    let first_leaf = |h: &Harness<'static, AccelApp>| {
        let rec = h.state().record().expect("a ray");
        rec.events[..h.state().cursor()]
            .iter()
            .rev()
            .find_map(|e| match e {
                accelscope::engine::trace::TraceEvent::Leaf { leaf, .. } => Some(*leaf),
                _ => None,
            })
    };
    let pinned = first_leaf(&h).expect("a leaf after one step");
    // Fold Results, so that the inspector under the step-through is on screen.
    h.get_by_label("Results").click();
    h.step();
    h.get_by_label("Pin").click();
    h.step();
    assert_eq!(h.state().pinned(), Some(pinned));
    for _ in 0..3 {
        h.get_by_label("Step").click();
        h.step();
    }
    assert_ne!(
        first_leaf(&h),
        Some(pinned),
        "the steps moved on to other cells"
    );
    assert_eq!(
        h.state().pinned(),
        Some(pinned),
        "the pin stays while stepping"
    );
    // In the inspector and in the view's legend.
    assert_eq!(h.query_all_by_label("pinned cell").count(), 2);
    // A step's command runs after its frame: one more frame lays the panel out for
    // the new cursor, so that the button is where the click goes.
    h.step();
    h.get_by_label("Unpin").click();
    h.step();
    assert_eq!(h.state().pinned(), None);
}

#[test]
fn save_screenshot_writes_a_file() {
    if !adapter_or_skip() {
        return;
    }
    let dir = std::env::temp_dir().join(format!("accelscope-kittest-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("temp dir");
    let mut h = harness(small_settings());
    settle(&mut h);
    h.state_mut().set_export_dir(dir.display().to_string());
    h.get_by_label("Save screenshot").click();
    let start = Instant::now();
    let path = dir.join("accelscope-screenshot-1.png");
    while !path.exists() {
        h.step();
        assert!(
            start.elapsed() < Duration::from_secs(60),
            "no screenshot written"
        );
        std::thread::sleep(Duration::from_millis(10));
    }
    for _ in 0..5 {
        h.step();
    }
    let bytes = std::fs::read(&path).expect("read screenshot");
    assert!(bytes.starts_with(b"\x89PNG"));
    assert!(h
        .state()
        .messages()
        .iter()
        .any(|m| !m.error && m.text.contains("accelscope-screenshot-1.png")));
}

/// The exported results say what they came from: scene, structure, rules and rays.
#[test]
fn exported_results_name_their_scene_scheme_and_settings() {
    if !adapter_or_skip() {
        return;
    }
    let dir = std::env::temp_dir().join(format!("accelscope-export-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("temp dir");
    let mut h = harness(small_settings());
    settle(&mut h);
    step_until(&mut h, 120, "the batch did not finish", |a| {
        a.results().is_some()
    });
    h.state_mut().set_export_dir(dir.display().to_string());
    h.get_by_label("Export stats").click();
    h.step();
    let text = std::fs::read_to_string(dir.join("accelscope-results.csv")).expect("results");
    let lines: Vec<&str> = text.lines().collect();
    assert!(lines[0].starts_with("# accelscope "), "{text}");
    assert!(
        lines[1].starts_with("# scene: poisson:n=200,rho=0.05")
            && lines[1].ends_with("(200 objects)"),
        "{text}"
    );
    assert!(lines[2].starts_with("# scheme: {\"KdTree\""), "{text}");
    assert_eq!(
        lines[3],
        "# inclusion: BBox, mailbox: off, regime: as set (random rays)"
    );
    assert_eq!(lines[4], "# rays: 2000 (seed 1)");
    assert_eq!(lines[5], "quantity,mean,ci95,theory_lower,theory_upper");
    assert!(lines[6].starts_with("N_I,"), "{text}");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn export_to_an_unwritable_path_shows_the_error() {
    if !adapter_or_skip() {
        return;
    }
    let mut h = harness(small_settings());
    settle(&mut h);
    h.state_mut()
        .set_export_dir("/nonexistent/dir/for/accelscope");
    h.get_by_label("Export stats").click();
    h.step();
    let m = h.state().messages().last().cloned().expect("a message");
    assert!(m.error && m.text.contains("/nonexistent/dir"), "{m:?}");
}

#[test]
fn monkey_1000_random_events_do_not_panic() {
    if !adapter_or_skip() {
        return;
    }
    let mut h = harness(small_settings());
    settle(&mut h);
    let mut rng = Pcg32::new(20_261_213, 7);
    let keys = [
        egui::Key::ArrowLeft,
        egui::Key::ArrowRight,
        egui::Key::Tab,
        egui::Key::Enter,
        egui::Key::Escape,
        egui::Key::Space,
        egui::Key::Backspace,
    ];
    let mut pos = egui::pos2(640.0, 400.0);
    for _ in 0..1000 {
        let x = rng.next_f32() * 1280.0;
        let y = rng.next_f32() * 800.0;
        match rng.below(7) {
            0 | 1 => {
                pos = egui::pos2(x, y);
                h.event(egui::Event::PointerMoved(pos));
                h.event(egui::Event::PointerButton {
                    pos,
                    button: egui::PointerButton::Primary,
                    pressed: true,
                    modifiers: Default::default(),
                });
                h.event(egui::Event::PointerButton {
                    pos,
                    button: egui::PointerButton::Primary,
                    pressed: false,
                    modifiers: Default::default(),
                });
            }
            2 => {
                let to = egui::pos2(
                    pos.x + rng.next_f32() * 80.0 - 40.0,
                    pos.y + rng.next_f32() * 80.0 - 40.0,
                );
                let button = if rng.below(2) == 0 {
                    egui::PointerButton::Primary
                } else {
                    egui::PointerButton::Secondary
                };
                h.event(egui::Event::PointerButton {
                    pos,
                    button,
                    pressed: true,
                    modifiers: Default::default(),
                });
                h.event(egui::Event::PointerMoved(to));
                h.event(egui::Event::PointerButton {
                    pos: to,
                    button,
                    pressed: false,
                    modifiers: Default::default(),
                });
                pos = to;
            }
            3 => {
                let key = keys[rng.below(keys.len() as u32) as usize];
                h.event(egui::Event::Key {
                    key,
                    physical_key: None,
                    pressed: true,
                    repeat: false,
                    modifiers: Default::default(),
                });
                h.event(egui::Event::Key {
                    key,
                    physical_key: None,
                    pressed: false,
                    repeat: false,
                    modifiers: Default::default(),
                });
            }
            4 => {
                let text =
                    ["-1", "NaN", "0", "1e9", "abc", "0.02", "inf", "3"][rng.below(8) as usize];
                h.event(egui::Event::Text(text.into()));
            }
            5 => {
                h.event(egui::Event::MouseWheel {
                    unit: egui::MouseWheelUnit::Point,
                    delta: egui::vec2(0.0, rng.next_f32() * 200.0 - 100.0),
                    phase: egui::TouchPhase::Move,
                    modifiers: Default::default(),
                    source: egui::MouseWheelSource::Wheel,
                });
            }
            _ => {
                pos = egui::pos2(x, y);
                h.event(egui::Event::PointerMoved(pos));
            }
        }
        h.step();
    }
    // Still usable afterwards.
    h.step();
}

#[test]
fn clicking_the_view_shoots_a_ray_from_the_eye() {
    if !adapter_or_skip() {
        return;
    }
    let mut h = harness(small_settings());
    settle(&mut h);
    let before = h
        .state()
        .record()
        .map(|r| (r.origin, r.dir))
        .expect("a ray");
    // The middle of the window lies in the 3D view.
    let pos = egui::pos2(640.0, 250.0);
    h.event(egui::Event::PointerMoved(pos));
    h.step();
    for pressed in [true, false] {
        h.event(egui::Event::PointerButton {
            pos,
            button: egui::PointerButton::Primary,
            pressed,
            modifiers: Default::default(),
        });
    }
    h.step();
    h.step();
    let after = h
        .state()
        .record()
        .map(|r| (r.origin, r.dir))
        .expect("a ray");
    assert_ne!(before, after, "the click selected a new ray");
    assert!(after.1.is_normalized());
    // The camera stepped aside: its eye is outside the intersection-space capsule (more
    // than r from the ray), looking at the middle of the shot segment.
    let rec = h.state().record().expect("a ray").clone();
    let b = h.state().built().expect("built");
    let t = accelscope::app::render::draw_data::ray_end_t(&rec, &b.scene.bounds);
    let r = b.scene.characteristic_radius() as f32;
    let cam = h.state().camera();
    let eye = cam.eye_in_world();
    let along = (eye - rec.origin).dot(rec.dir).clamp(0.0, t);
    let gap = (eye - (rec.origin + rec.dir * along)).length();
    assert!(gap > 2.0 * r, "the eye is {gap} from the ray, r = {r}");
    // Framed: the part of the ray inside the scene box, seen from its middle.
    let ray = accelscope::engine::geom::Ray::new(rec.origin, rec.dir).expect("ray");
    let t0 = b
        .scene
        .bounds
        .clip(&ray)
        .map_or(0.0, |(t0, _)| t0.clamp(0.0, t));
    let middle = rec.origin + rec.dir * (0.5 * (t0 + t));
    assert!((cam.target - middle).length() < 1e-3 * t.max(1.0));
}

#[test]
fn typing_nan_for_rho_marks_the_field_and_keeps_the_scene() {
    if !adapter_or_skip() {
        return;
    }
    let mut h = harness(small_settings());
    settle(&mut h);
    let field = h.get_by_role_and_label(Role::TextInput, "ρ =");
    field.focus();
    h.step();
    h.get_by_role_and_label(Role::TextInput, "ρ =")
        .set_text_value_accesskit("NaN");
    h.step();
    h.step();
    assert_eq!(
        h.state().settings.scene.rho,
        0.05,
        "the last good value is kept"
    );
    assert!(h
        .query_by_label_contains("keeping the last good scene")
        .is_some());
}

/// With every leaf shown by depth, the app asks for the structure's wireframe (one
/// rectangle per interior node), and the view with it lights nearly the same pixels as
/// the leaf boxes drawn for another colouring. Before that view, no wireframe is made.
/// (That the renderer draws the uploaded wireframe is checked offscreen, against a
/// reference image, in `render_offscreen.rs`.)
#[test]
fn every_leaf_by_depth_draws_the_wireframe() {
    if !adapter_or_skip() {
        return;
    }
    let mut s = small_settings();
    s.view.layers.objects = false;
    let mut h = harness(s.clone());
    settle(&mut h);
    assert!(
        h.state().wireframe().is_none(),
        "made for a view without it"
    );
    s.view.layers.cells = accelscope::app::render::CellFilter::All;
    let mut h = harness(s);
    settle(&mut h);
    let rects = h.state().wireframe().map(|w| w.rects.len());
    let interior = h.state().built().map(|b| b.accel.stats().interior as usize);
    assert!(
        rects.is_some_and(|r| r > 0) && rects == interior,
        "{rects:?} rectangles, {interior:?} interior nodes"
    );
    // The 3D view's middle: each pixel's colour and whether it is lit (not the
    // background at the view's corner).
    let view = |h: &mut Harness<'static, AccelApp>| {
        let img = h.render().expect("render");
        let (w, hgt) = img.dimensions();
        let bg = img.get_pixel(w * 3 / 10, hgt / 10).0;
        (w * 3 / 10..w * 7 / 10)
            .flat_map(|x| (hgt / 10..hgt * 6 / 10).map(move |y| (x, y)))
            .map(|(x, y)| {
                let p = img.get_pixel(x, y).0;
                (p, p != bg)
            })
            .collect::<Vec<_>>()
    };
    let split = view(&mut h);
    // Fold the sections above View, so that its combo box is on screen.
    for section in ["Scene", "Scheme", "Compare"] {
        h.get_by_label(section).click();
        h.step();
    }
    h.step();
    h.get_by_role_and_label(Role::ComboBox, "cell colour")
        .click();
    h.step();
    h.step();
    h.get_by_label("Occupancy").click();
    h.step();
    h.step();
    let boxes = view(&mut h);
    // Redrawn in the other colouring...
    let recoloured = split.iter().zip(&boxes).filter(|(a, b)| a.0 != b.0).count();
    assert!(recoloured > 2000, "only {recoloured} pixels changed colour");
    // ...over the same lines.
    let both = split.iter().zip(&boxes).filter(|(a, b)| a.1 && b.1).count();
    let either = split.iter().zip(&boxes).filter(|(a, b)| a.1 || b.1).count();
    eprintln!("{both} of {either} lit pixels shared");
    assert!(either > 2000, "only {either} lit pixels");
    assert!(
        both as f64 > 0.9 * either as f64,
        "{both} of {either} lit pixels shared"
    );
}

/// Writes the harness's current frame to `name` under the test's temporary folder, for
/// looking at; returns the path.
fn save_frame(h: &mut Harness<'static, AccelApp>, name: &str) -> std::path::PathBuf {
    let img = h.render().expect("a rendered frame");
    let path = std::path::PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join(name);
    let file = std::fs::File::create(&path).expect("create the PNG");
    let mut enc = png::Encoder::new(std::io::BufWriter::new(file), img.width(), img.height());
    enc.set_color(png::ColorType::Rgba);
    enc.set_depth(png::BitDepth::Eight);
    let mut w = enc.write_header().expect("PNG header");
    w.write_image_data(img.as_raw()).expect("PNG data");
    eprintln!("frame saved to {}", path.display());
    path
}

/// Results set measured, predicted and the paper's value side by side with the
/// effects under them; "paper's assumptions" traces the regime's two ray sets, whose
/// effects are all zero.
#[test]
fn results_show_measured_predicted_paper_and_the_effects_in_both_regimes() {
    if !adapter_or_skip() {
        return;
    }
    let mut s = Settings::default();
    s.scene.n = 20_000;
    s.scene.rho = 0.02;
    s.scheme.kind = accelscope::app::state::SchemeKind::Grid;
    s.batch_rays = 3000;
    let mut h = harness(s);
    settle(&mut h);
    h.get_by_label("predicted");
    h.get_by_label("paper");
    h.get_by_label("bbox inclusion");
    h.get_by_label("no mailbox");
    let a = h.state().analysis().expect("the prediction").clone();
    let p = a.predicted.expect("a Poisson scene is predicted");
    let m = h.state().results().expect("results").summary;
    assert!(
        (p.n_i / m.n_i.mean - 1.0).abs() < 0.1,
        "{} vs {}",
        p.n_i,
        m.n_i.mean
    );
    save_frame(&mut h, "results-as-set.png");

    h.get_by_label("paper's assumptions").click();
    h.step();
    settle(&mut h);
    assert!(h.state().settings.scheme.paper_regime);
    let b = h.state().results().expect("results");
    assert!(
        b.n_s_set.is_some(),
        "the regime traces its axis-parallel set"
    );
    h.get_by_label_contains("of the rays left the field");
    let a = h.state().analysis().expect("the prediction");
    assert!(
        a.effects.iter().all(|e| e.n_i == 0.0 && e.n_s == 0.0),
        "{:?}",
        a.effects
    );
    assert!(h.query_by_label("bbox inclusion").is_none());
    save_frame(&mut h, "results-paper.png");
}

/// While a new batch runs, the previous measurement stays on screen marked stale.
#[test]
fn the_previous_batch_is_marked_stale_while_a_new_one_runs() {
    if !adapter_or_skip() {
        return;
    }
    let mut s = small_settings();
    s.batch_rays = 400_000;
    let mut h = harness(s);
    settle(&mut h);
    h.get_by_role_and_label(Role::Slider, "ρ")
        .set_value_accesskit(0.02);
    h.step();
    h.step();
    assert!(
        h.state().results().is_none(),
        "the new batch is still running"
    );
    assert!(h.state().previous_results().is_some());
    h.get_by_label("measured and predicted values are stale: they belong to the previous settings");
    settle(&mut h);
    assert!(h.state().previous_results().is_none());
    assert!(h
        .query_by_label(
            "measured and predicted values are stale: they belong to the previous settings"
        )
        .is_none());
}

/// "Run sweep" measures Figures 7 and 8 twice, at the current settings and in the
/// paper's regime, and both series are drawn with their error bars.
#[test]
fn the_sweep_measures_the_paper_regime_beside_the_current_settings() {
    if !adapter_or_skip() {
        return;
    }
    let mut h = harness(small_settings());
    settle(&mut h);
    h.get_by_label("Run sweep").click();
    step_until(&mut h, 300, "the sweep did not finish", |a| {
        a.sweep().is_some()
    });
    let s = h.state().sweep().expect("sweep").clone();
    // The app measures the figures' own points, those of `accelscope figure`.
    let (f7, f8) = (&s.figure7, &s.figure8);
    let d: Vec<f64> = f7.grid_setup.iter().map(|p| p.x).collect();
    assert_eq!(d, figures::FIG7_GRID_D);
    assert_eq!(
        f7.grid_regime.len(),
        d.len(),
        "a Poisson scene has the regime's series"
    );
    let x: Vec<f64> = f8.kdtree.iter().map(|p| p.x).collect();
    assert_eq!(x, figures::FIG8_RHO_A3);
    assert_eq!(f8.kd_regime.len(), x.len());
    // Real measurements: coarser cells test more spheres in the regime (a mailbox,
    // exact inclusion) and, from d = 1 on, in the set-up, whose repeated tests without
    // a mailbox rise again in the finest cells; and the two series differ (in this
    // small box the rays in use leave it before most hits, and bbox inclusion and
    // repeated tests add tests: the effects).
    for (v, from) in [(&f7.grid_setup, 3), (&f7.grid_regime, 0)] {
        assert!(
            v.iter().all(|p| p.n_i.mean > 0.0 && p.n_i.ci95 > 0.0),
            "{v:?}"
        );
        assert!(
            v[from..].windows(2).all(|w| w[1].n_i.mean > w[0].n_i.mean),
            "{v:?}"
        );
    }
    assert!(f7
        .grid_setup
        .iter()
        .zip(&f7.grid_regime)
        .any(|(a, b)| (a.n_i.mean - b.n_i.mean).abs() > a.n_i.ci95 + b.n_i.ci95));
    h.get_by_label("grid, paper's regime (measured)");
    save_frame(&mut h, "figure7-app.png");
    h.get_by_label("Figure 8: E[N_S] vs ρa³").click();
    h.step();
    h.step();
    h.get_by_label("kd-tree, paper's regime, N_S − 1 (measured)");
    save_frame(&mut h, "figure8-app.png");
}

/// A sphere count past the slider (typed: the slider no longer clamps it to 200 000
/// without a word) too large for memory is refused with the engine's message; the
/// scene on screen and its results stay.
#[test]
fn a_scene_too_large_for_memory_is_refused_and_the_old_one_stays() {
    if !adapter_or_skip() {
        return;
    }
    let mut h = harness(small_settings());
    settle(&mut h);
    h.state_mut().settings.scene.n = 1_000_000_000_000;
    step_until(&mut h, 120, "no error for n = 10^12", |a| {
        a.messages().iter().any(|m| m.error)
    });
    for _ in 0..5 {
        h.step();
    }
    let error = h
        .state()
        .messages()
        .iter()
        .find(|m| m.error)
        .expect("error");
    assert!(
        error.text.contains("1000000000000 objects need about")
            && error.text.contains("use a smaller n"),
        "{}",
        error.text
    );
    assert_eq!(h.state().built().map(|b| b.scene.objects.len()), Some(200));
    assert!(
        h.state().results().is_some(),
        "the old results were dropped"
    );
}

/// A preset's name and note describe its scene: loading a file drops them, while a
/// change of a/r within the preset keeps them.
#[test]
fn loading_a_file_drops_the_preset_name_and_note() {
    if !adapter_or_skip() {
        return;
    }
    let mut h = harness(accelscope::app::state::preset("kd-tree cells hug").expect("preset"));
    settle(&mut h);
    assert!(h.state().settings.preset.is_some());
    assert!(!h.state().settings.note.is_empty());
    h.state_mut().settings.scheme.grid_d = 3.0;
    settle(&mut h);
    assert!(
        h.state().settings.preset.is_some(),
        "a/r is part of the lesson"
    );
    let dir = std::env::temp_dir().join(format!("accelscope-preset-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("temp dir");
    let obj = dir.join("quad.obj");
    std::fs::write(&obj, "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nf 1 2 3 4\n").expect("obj");
    let s = &mut h.state_mut().settings.scene;
    s.kind = accelscope::app::state::SceneKind::File;
    s.path = obj.display().to_string();
    settle(&mut h);
    assert_eq!(h.state().built().map(|b| b.scene.objects.len()), Some(2));
    assert_eq!(h.state().settings.preset, None);
    assert!(h.state().settings.note.is_empty());
    assert!(h.query_by_label_contains("About this preset").is_none());
    let _ = std::fs::remove_dir_all(&dir);
}

/// The side panels keep their widths whatever the scheme shows, so the 3D view keeps
/// its size (the right panel went from 275 to 330 px between the kd-tree and the grid).
#[test]
fn the_view_keeps_its_size_across_schemes() {
    use accelscope::app::state::SchemeKind;
    if !adapter_or_skip() {
        return;
    }
    let mut h = harness(small_settings());
    settle(&mut h);
    let width = |h: &Harness<'static, AccelApp>| h.state().view_size_px()[0];
    let first = width(&h);
    for kind in [
        SchemeKind::Grid,
        SchemeKind::Octree,
        SchemeKind::Bvh,
        SchemeKind::KdTree,
    ] {
        h.state_mut().settings.scheme.kind = kind;
        settle(&mut h);
        assert_eq!(width(&h), first, "{kind:?}");
    }
}

/// Every new scene refits the camera to itself: switching the scene kind framed the old
/// scene (a single sphere filled the view).
#[test]
fn the_camera_refits_to_every_new_scene() {
    use accelscope::app::camera::OrbitCamera;
    use accelscope::app::state::SceneKind;
    if !adapter_or_skip() {
        return;
    }
    let mut h = harness(small_settings());
    settle(&mut h);
    // Fitted to the scene, then to the selected ray's part inside it, from the side.
    let fitted = |h: &Harness<'static, AccelApp>| {
        let b = h.state().built().expect("built");
        let mut want = OrbitCamera::for_scene(&b.scene);
        let rec = h
            .state()
            .record()
            .expect("a ray is selected on every scene");
        let [w, hh] = h.state().view_size_px();
        accelscope::app::headless::frame_ray(&mut want, &b.scene, rec, w as f32 / hh as f32);
        (h.state().camera(), want)
    };
    let (now, want) = fitted(&h);
    assert_eq!(now, want);
    h.state_mut().settings.scene.kind = SceneKind::Triangles;
    settle(&mut h);
    let (now, want) = fitted(&h);
    assert_eq!(now, want, "not refitted to the triangles");
    h.state_mut().settings.scene.kind = SceneKind::Poisson;
    h.state_mut().settings.scene.n = 20;
    settle(&mut h);
    let (now, want) = fitted(&h);
    assert_eq!(now, want, "not refitted to 20 spheres");
}

/// "Browse…" opens the app's own file dialog (no GTK or portal): it lists the folder of
/// the current file, and choosing another file there opens it as the scene.
#[test]
fn the_file_dialog_opens_a_scene() {
    use accelscope::app::state::SceneKind;
    if !adapter_or_skip() {
        return;
    }
    let dir = std::env::temp_dir().join(format!("accelscope-dialog-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("temp dir");
    let tri = "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 1\n";
    std::fs::write(dir.join("one.obj"), format!("{tri}f 1 2 3\n")).expect("write");
    std::fs::write(
        dir.join("tetra.obj"),
        format!("{tri}f 1 2 3\nf 1 2 4\nf 1 3 4\nf 2 3 4\n"),
    )
    .expect("write");
    std::fs::write(dir.join("notes.txt"), "not listed").expect("write");
    let mut s = small_settings();
    s.scene.kind = SceneKind::File;
    s.scene.path = dir.join("one.obj").display().to_string();
    let mut h = harness(s);
    settle(&mut h);
    assert_eq!(h.state().built().map(|b| b.scene.objects.len()), Some(1));
    h.get_by_label("Browse…").click();
    // The click's frame opens the dialog; a new window is measured in its first frame
    // and shown from its second.
    for _ in 0..3 {
        h.step();
    }
    assert!(
        h.query_by_label("notes.txt").is_none(),
        "only OBJ and NFF files are listed"
    );
    h.get_by_label("tetra.obj").click();
    h.step();
    h.get_by_label("Open an OBJ or NFF scene");
    // The dialog's button, not the scene panel's.
    let open = h
        .query_all_by_label("Open")
        .last()
        .expect("the dialog's Open");
    open.click();
    h.step();
    settle(&mut h);
    step_until(&mut h, 60, "the chosen file did not load", |a| {
        a.built().is_some_and(|b| b.scene.objects.len() == 4)
    });
    assert!(
        h.query_by_label("Open an OBJ or NFF scene").is_none(),
        "the dialog closed"
    );
    std::fs::remove_dir_all(&dir).ok();
}

/// Compare mode: the second scheme is built over the same scene, traces the same batch
/// rays and the same selected ray, and its counters are that scheme's own (checked by
/// tracing each ray again); the view splits in two halves with one camera.
#[test]
fn compare_mode_traces_the_same_rays_through_a_second_scheme() {
    use accelscope::app::state::SchemeKind;
    use accelscope::engine::trace::Mailbox;
    if !adapter_or_skip() {
        return;
    }
    let mut s = small_settings();
    s.scheme.kind = SchemeKind::Grid;
    s.scheme.grid_d = 3.0;
    let mut second = s.scheme.clone();
    second.kind = SchemeKind::KdTree;
    second.mailbox = true;
    s.compare = Some(second);
    let mut h = harness(s);
    settle(&mut h);
    step_until(&mut h, 120, "the second scheme did not arrive", |a| {
        a.compared().is_some() && a.compare_record().is_some()
    });
    let app = h.state();
    let (main, main_batch) = (app.built().expect("built"), app.results().expect("batch"));
    let c = app.compared().expect("compared");
    assert_eq!(main.accel.name(), "grid");
    assert_eq!(c.built.accel.name(), "kdtree");
    assert!(
        std::sync::Arc::ptr_eq(&main.scene, &c.built.scene),
        "one scene"
    );
    assert_eq!(*main_batch.rays, *c.batch.rays, "the same batch rays");
    // The second batch's counters are the kd-tree's, with its mailbox.
    let objects = &c.built.scene.objects;
    let mut mb = Mailbox::new(objects.len());
    let mut n_i = 0u64;
    for (ray, o) in c.batch.rays.iter().zip(c.batch.outcomes.iter()) {
        let again = c
            .built
            .accel
            .trace(objects, ray, Some(&mut mb))
            .expect("trace");
        assert_eq!(again.counters, o.counters);
        n_i += again.counters.n_i as u64;
    }
    let mean = n_i as f64 / c.batch.rays.len() as f64;
    assert!(
        (mean - c.batch.summary.n_i.mean).abs() < 1e-9,
        "{mean} vs {:?}",
        c.batch.summary.n_i
    );
    assert_ne!(
        c.batch.summary.n_i.mean, main_batch.summary.n_i.mean,
        "two schemes, two measurements"
    );
    // The selected ray, in both.
    let (r0, r1) = (
        app.record().expect("main ray"),
        app.compare_record().expect("second ray"),
    );
    assert_eq!((r0.origin, r0.dir), (r1.origin, r1.dir));
    assert_eq!(
        r0.outcome.hit.map(|h| h.object),
        r1.outcome.hit.map(|h| h.object)
    );
    // Two halves of the central area.
    let [w, _] = app.view_size_px();
    assert!(w < 400, "each view is half the central area, {w} px wide");
}

/// More than [`accelscope::app::visible::MIN_OBJECTS`] spheres with every object drawn:
/// a scene that gets a visible set on a CPU adapter.
fn big_scene_settings() -> Settings {
    let mut s = small_settings();
    s.scene.n = 25_000;
    s.view.layers.tested_only = false;
    s
}

/// Whether the view draws one sample per pixel (a CPU adapter), where it uses visible
/// sets; says so when it does not.
fn one_sample_or_skip(h: &Harness<'_, AccelApp>) -> bool {
    let one = h.state().view_samples() == Some(1);
    if !one {
        eprintln!(
            "skipping: the view draws {:?} samples per pixel, and visible sets need 1",
            h.state().view_samples()
        );
    }
    one
}

/// The big scene's app once the view draws from a visible set; `None`, having said why,
/// without an adapter or where the view draws more than one sample per pixel.
fn big_scene_with_a_set() -> Option<Harness<'static, AccelApp>> {
    if !adapter_or_skip() {
        return None;
    }
    let mut h = harness(big_scene_settings());
    if !one_sample_or_skip(&h) {
        return None;
    }
    settle(&mut h);
    step_until(&mut h, 60, "no visible set arrived", |a| {
        a.visible_in_use().is_some()
    });
    Some(h)
}

/// A scene of more than 20 000 spheres on a CPU adapter (one sample per pixel): once
/// the camera stops, the view draws only what one ray per pixel sees, and the picture
/// is the full one (at most 0.1% of the view's pixels differ by more than 8).
#[test]
fn a_big_scene_draws_only_what_the_eye_sees_and_the_same_picture() {
    let Some(mut h) = big_scene_with_a_set() else {
        return;
    };
    let (kept, all) = (
        h.state()
            .visible_in_use()
            .map_or(0, |v| v.scene.spheres.len()),
        h.state().built().map_or(0, |b| b.draw.spheres.len()),
    );
    assert!(kept > 0 && kept * 2 < all, "{kept} of {all} spheres kept");
    let with_set = h.render().expect("render");
    h.state_mut().settings.view.visible_set = false;
    h.step();
    h.step();
    assert!(h.state().visible_in_use().is_none());
    let full = h.render().expect("render");
    let [w, ht] = h.state().view_size_px();
    assert!(w > 100 && ht > 100);
    let bad = with_set
        .pixels()
        .zip(full.pixels())
        .filter(|(a, b)| (0..3).any(|c| a.0[c].abs_diff(b.0[c]) > 8))
        .count();
    assert!(
        bad * 1000 <= (w * ht) as usize,
        "{bad} pixels differ with the visible set"
    );
}

/// A still camera keeps its visible set when only the cells' colour mode changes: the
/// view goes on drawing the set (its lines rasterised) until the set whose line map
/// is for the new mode arrives, instead of falling back to the full draw.
#[test]
fn a_new_cell_colour_keeps_the_visible_set_until_its_own_arrives() {
    use accelscope::app::render::CellColour;
    let Some(mut h) = big_scene_with_a_set() else {
        return;
    };
    let colour = |a: &AccelApp| a.visible_in_use().map(|v| v.pixels.cells.1);
    assert_eq!(
        colour(h.state()),
        Some(CellColour::Depth),
        "the default mode's set"
    );
    let before = h.state().visible_requests();
    h.state_mut().settings.view.cell_colour = CellColour::Occupancy;
    h.step();
    assert_eq!(
        colour(h.state()),
        Some(CellColour::Depth),
        "the set of the same view is dropped when the colour mode changes"
    );
    step_until(&mut h, 60, "no set for the new colour mode arrived", |a| {
        colour(a) == Some(CellColour::Occupancy)
    });
    assert!(
        h.state().visible_requests() > before,
        "no new set was asked for"
    );
}

/// With the eye inside a sphere of a big scene there is no visible set (the rasteriser
/// clips that sphere away): the job ends without one, the view draws everything, and
/// the app goes idle rather than waiting for a set.
#[test]
fn a_view_from_inside_a_sphere_gets_no_visible_set_and_goes_idle() {
    use accelscope::app::camera::OrbitCamera;
    use accelscope::engine::object::Object;
    use accelscope::engine::scene::poisson::{generate, PoissonParams};
    if !adapter_or_skip() {
        return;
    }
    let mut s = big_scene_settings();
    let scene = generate(&PoissonParams {
        n: s.scene.n,
        rho: s.scene.rho,
        radius: s.scene.radius,
        seed: s.scene.seed,
    })
    .expect("scene");
    let Some(&Object::Sphere { center, radius }) = scene.objects.first() else {
        panic!("a sphere");
    };
    s.camera = Some(OrbitCamera {
        target: center,
        distance: 0.3 * radius,
        ..OrbitCamera::default()
    });
    let mut h = harness(s);
    if !one_sample_or_skip(&h) {
        return;
    }
    settle(&mut h);
    // Two still frames ask for the set; its job ends without one.
    for _ in 0..4 {
        std::thread::sleep(Duration::from_millis(120));
        h.step();
    }
    assert!(
        h.state().visible_requests() > 0,
        "no visible set was asked for"
    );
    step_until(&mut h, 30, "the visible-set job did not end", |a| a.idle());
    assert!(h.state().visible_in_use().is_none());
    assert_eq!(h.state().camera().target, center, "the camera was kept");
}
