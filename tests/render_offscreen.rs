//! Offscreen render tests on a real renderer (lavapipe in CI): fixed scenes, seeds and
//! cameras compared with reference PNGs in `tests/reference/` within a tolerance.
//! A failure writes `-actual` and `-diff` PNGs next to the reference.
//!
//! Without an adapter the tests print a skip message, unless
//! `ACCELSCOPE_REQUIRE_ADAPTER=1` (set in CI), where they fail.
//! `ACCELSCOPE_BLESS=1` rewrites the references.

use accelscope::app::camera::OrbitCamera;
use accelscope::app::headless::{render_rgba, RenderRequest};
use accelscope::app::heatmap::HeatMetric;
use accelscope::app::render::offscreen::{read_png, write_png, Gpu};
use accelscope::app::render::{CellColour, CellFilter, Layers};
use accelscope::app::state::{preset, RaySpec, Settings};
use accelscope::engine::scene::poisson::{generate, PoissonParams};
use accelscope::engine::scene::spec::load_scene;
use accelscope::engine::scene::Scene;
use accelscope::engine::schemes::{
    Accel, BuildOptions, GridConfig, GridResolution, KdConfig, OctreeConfig, SchemeConfig,
};
use glam::Vec3;
use std::path::PathBuf;

fn gpu() -> Option<Gpu> {
    match Gpu::new() {
        Ok(g) => Some(g),
        Err(e) => {
            if std::env::var("ACCELSCOPE_REQUIRE_ADAPTER").as_deref() == Ok("1") {
                panic!("ACCELSCOPE_REQUIRE_ADAPTER=1 but: {e}");
            }
            eprintln!("skipping render test: {e}");
            None
        }
    }
}

fn scene() -> Scene {
    generate(&PoissonParams {
        n: 300,
        rho: 0.05,
        radius: 1.0,
        seed: 7,
    })
    .expect("scene")
}

fn camera() -> OrbitCamera {
    OrbitCamera {
        target: Vec3::ZERO,
        yaw: 0.7,
        pitch: 0.5,
        distance: 34.0,
        fovy_deg: 45.0,
    }
}

/// The test scene and `cfg`'s structure over it.
fn built(cfg: SchemeConfig) -> (Scene, Accel) {
    let s = scene();
    let accel = Accel::build(&s, &cfg, &BuildOptions::default()).expect("build");
    (s, accel)
}

const RAY: (Vec3, Vec3) = (Vec3::new(-8.0, -1.0, 2.0), Vec3::new(0.9, 0.1, -0.2));

/// Compares with the reference: at most `max_bad` fraction of pixels may differ by
/// more than `tol` in any channel.
fn check(name: &str, size: [u32; 2], rgba: &[u8]) {
    let dir = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/reference");
    let reference = dir.join(format!("{name}.png"));
    if std::env::var("ACCELSCOPE_BLESS").as_deref() == Ok("1") || !reference.exists() {
        write_png(&reference, size, rgba).expect("write reference");
        eprintln!("wrote reference {}", reference.display());
        return;
    }
    let (rsize, rpx) = read_png(&reference).expect("read reference");
    let actual = dir.join(format!("{name}-actual.png"));
    let diff_path = dir.join(format!("{name}-diff.png"));
    if rsize != size {
        write_png(&actual, size, rgba).ok();
        panic!(
            "{name}: size {size:?}, reference {rsize:?}; wrote {}",
            actual.display()
        );
    }
    let tol = 24u8;
    let mut bad = 0usize;
    let mut diff = vec![0u8; rgba.len()];
    for (i, (a, b)) in rgba.chunks_exact(4).zip(rpx.chunks_exact(4)).enumerate() {
        let d = (0..3).map(|c| a[c].abs_diff(b[c])).max().unwrap_or(0);
        if d > tol {
            bad += 1;
        }
        let v = d.saturating_mul(4);
        diff[i * 4..i * 4 + 4].copy_from_slice(&[v, v, v, 255]);
    }
    let n = (size[0] * size[1]) as usize;
    if bad as f64 > 0.005 * n as f64 {
        write_png(&actual, size, rgba).ok();
        write_png(&diff_path, size, &diff).ok();
        panic!(
            "{name}: {bad} of {n} pixels differ by more than {tol}; wrote {} and {}",
            actual.display(),
            diff_path.display()
        );
    }
}

fn not_uniform(rgba: &[u8]) -> bool {
    rgba.chunks_exact(4).any(|p| p != &rgba[0..4])
}

// The references use the grid and the octree, whose cells follow from their parameters
// alone, so that tuning the kd-tree's SAH does not invalidate the images.
#[test]
fn octree_ray_with_candidate_and_intersection_space() {
    let Some(gpu) = gpu() else { return };
    let (s, accel) = built(SchemeConfig::Octree(OctreeConfig::default()));
    // With the legend and caption that exports carry.
    let req = RenderRequest {
        camera: Some(camera()),
        ray: Some(RAY),
        size_px: [960, 600],
        ..Default::default()
    };
    let img = render_rgba(&gpu, &s, &accel, &req).expect("render");
    assert!(not_uniform(&img));
    check("octree_ray", req.size_px, &img);
}

/// Each of the ray's layers is drawn on its own, as the View panel offers them. With a
/// ray selected and all four off, nothing of it is drawn, the other cells keep their
/// opacity, and the picture (objects hidden) is the one without a ray; the ray's line
/// shown makes them recede; its visited cells are drawn without its line.
#[test]
fn the_rays_layers_are_drawn_each_on_its_own() {
    let Some(gpu) = gpu() else { return };
    let (s, accel) = built(SchemeConfig::KdTree(KdConfig::default()));
    let cells_only = Layers {
        objects: false,
        tested_only: false,
        cells: CellFilter::All,
        visited_cells: false,
        ray: false,
        candidate_space: false,
        intersection_space: false,
    };
    let render = |ray: Option<(Vec3, Vec3)>, layers: Layers| {
        let req = RenderRequest {
            camera: Some(camera()),
            ray,
            layers,
            size_px: [480, 320],
            legend: false,
            ..Default::default()
        };
        render_rgba(&gpu, &s, &accel, &req).expect("render")
    };
    let differing = |a: &[u8], b: &[u8]| {
        a.chunks_exact(4)
            .zip(b.chunks_exact(4))
            .filter(|(p, q)| p != q)
            .count()
    };
    let no_ray = render(None, cells_only);
    assert!(not_uniform(&no_ray));
    let all_off = render(Some(RAY), cells_only);
    assert_eq!(
        differing(&no_ray, &all_off),
        0,
        "a ray with no layer shown changed the picture"
    );
    let line = render(
        Some(RAY),
        Layers {
            ray: true,
            ..cells_only
        },
    );
    // On lavapipe: 64 k of the 153.6 k pixels recede, the visited cells change 64 k
    // and the line about 95.
    let receded = differing(&no_ray, &line);
    assert!(
        receded > 5_000,
        "the cells did not recede behind the ray's line: {receded} pixels differ"
    );
    let visited = render(
        Some(RAY),
        Layers {
            visited_cells: true,
            ..cells_only
        },
    );
    let both = render(
        Some(RAY),
        Layers {
            visited_cells: true,
            ray: true,
            ..cells_only
        },
    );
    let cells = differing(&all_off, &visited);
    let line_px = differing(&visited, &both);
    assert!(
        cells > 1_000,
        "the visited cells were not drawn on their own: {cells} pixels"
    );
    assert!(
        line_px > 30,
        "the line was drawn with only the visited cells on: {line_px} pixels differ once it is on"
    );
}

#[test]
fn grid_all_cells_by_visit_order() {
    let Some(gpu) = gpu() else { return };
    let (s, accel) = built(SchemeConfig::Grid(GridConfig {
        resolution: GridResolution::Refinement(3.0),
    }));
    let req = RenderRequest {
        camera: Some(camera()),
        ray: Some(RAY),
        layers: Layers {
            cells: CellFilter::All,
            tested_only: true,
            ..Default::default()
        },
        cell_colour: CellColour::VisitOrder,
        size_px: [480, 320],
        legend: false,
        ..Default::default()
    };
    let img = render_rgba(&gpu, &s, &accel, &req).expect("render");
    assert!(not_uniform(&img));
    check("grid_visit_order", req.size_px, &img);
}

#[test]
fn heatmap_of_n_i() {
    let Some(gpu) = gpu() else { return };
    let (s, accel) = built(SchemeConfig::Grid(GridConfig {
        resolution: GridResolution::Refinement(2.0),
    }));
    let req = RenderRequest {
        camera: Some(camera()),
        heatmap: Some(HeatMetric::NI),
        layers: Layers {
            cells: CellFilter::Off,
            ..Default::default()
        },
        // Large enough for the colour bar to leave most of the image free.
        size_px: [640, 400],
        ..Default::default()
    };
    let img = render_rgba(&gpu, &s, &accel, &req).expect("render");
    assert!(not_uniform(&img));
    check("heatmap_n_i", req.size_px, &img);
}

/// The legend is drawn into the lower left corner and nowhere else: with and without
/// it, the images agree outside the corner and differ inside it.
#[test]
fn the_legend_is_drawn_in_its_corner_only() {
    let Some(gpu) = gpu() else { return };
    let (s, accel) = built(SchemeConfig::Octree(OctreeConfig::default()));
    let render = |legend| {
        let req = RenderRequest {
            camera: Some(camera()),
            ray: Some(RAY),
            size_px: [640, 400],
            legend,
            ..Default::default()
        };
        render_rgba(&gpu, &s, &accel, &req).expect("render")
    };
    let (with, without) = (render(true), render(false));
    let (w, h) = (640usize, 400usize);
    // At 640×400 the legend scale is 0.75: its box is under 300×200 pixels.
    let in_corner = |x: usize, y: usize| x < 300 && y > h - 200;
    let (mut inside, mut outside) = (0usize, 0usize);
    for y in 0..h {
        for x in 0..w {
            let k = (y * w + x) * 4;
            if with[k..k + 3] != without[k..k + 3] {
                if in_corner(x, y) {
                    inside += 1;
                } else {
                    outside += 1;
                }
            }
        }
    }
    eprintln!("legend: {inside} pixels changed in the corner, {outside} outside");
    assert_eq!(outside, 0, "the legend drew outside its corner");
    assert!(inside > 5000, "the legend changed only {inside} pixels");
}

/// A pinned cell is outlined in its own colour, whether or not the cell filter shows
/// it: the pixels of that colour appear only with the pin.
#[test]
fn a_pinned_cell_is_outlined() {
    let Some(gpu) = gpu() else { return };
    let (s, accel) = built(SchemeConfig::Grid(GridConfig {
        resolution: GridResolution::Refinement(3.0),
    }));
    // An empty cell, so that the non-empty filter does not draw it anyway.
    let leaf = accel
        .leaves()
        .iter()
        .position(|l| l.objects.is_empty())
        .expect("an empty cell") as u32;
    let render = |pinned_leaf| {
        let req = RenderRequest {
            camera: Some(camera()),
            size_px: [480, 320],
            legend: false,
            pinned_leaf,
            ..Default::default()
        };
        render_rgba(&gpu, &s, &accel, &req).expect("render")
    };
    let pink = |img: &[u8]| {
        img.chunks_exact(4)
            .filter(|p| p[0] > 200 && p[1] < 140 && p[2] > 200)
            .count()
    };
    let (with, without) = (pink(&render(Some(leaf))), pink(&render(None)));
    eprintln!("pinned-colour pixels: {with} with the pin, {without} without");
    assert_eq!(without, 0);
    assert!(with > 50, "only {with} pixels of the pinned colour");
}

/// What "Export view" writes for the app's settings, with no camera of its own: the
/// scene and structure the settings make, their selected ray (or the one a scene opens
/// with) framed from the side as the app frames it.
fn render_settings(gpu: &Gpu, settings: &Settings, size_px: [u32; 2]) -> Vec<u8> {
    let spec = settings.scene.spec().expect("scene spec");
    let scene = load_scene(&spec).expect("scene");
    let accel = Accel::build(
        &scene,
        &settings.scheme.config(),
        &settings.scheme.build_options(),
    )
    .expect("structure");
    let mut req = RenderRequest::of_settings(settings, None, size_px);
    if req.ray.is_none() {
        let r = RaySpec::default_for(&scene.bounds).expect("a ray");
        req.ray = Some((r.origin.into(), r.dir.into()));
    }
    render_rgba(gpu, &scene, &accel, &req).expect("render")
}

/// The app's default view and the octree preset, as exported: the ray, its cells,
/// candidate space and capsule framed from the side and reading first.
#[test]
fn the_default_view_and_the_octree_preset_frame_their_ray() {
    let Some(gpu) = gpu() else { return };
    let size = [640, 400];
    let default = render_settings(&gpu, &Settings::default(), size);
    check("default_view", size, &default);
    let octree = preset("octree = grid").expect("preset");
    let img = render_settings(&gpu, &octree, size);
    check("octree_preset", size, &img);
}

/// A ray shot by a click: from the eye of the scene's fitted camera through a pixel,
/// then framed from the side, as a click in the app frames it.
#[test]
fn a_clicked_ray_is_framed_from_the_side() {
    let Some(gpu) = gpu() else { return };
    let (s, accel) = built(SchemeConfig::Grid(GridConfig {
        resolution: GridResolution::Refinement(2.0),
    }));
    let size = [640, 400];
    let eye = OrbitCamera::for_scene(&s);
    let (o, d) = eye.ray_through_pixel(glam::Vec2::new(300.0, 180.0), size);
    let req = RenderRequest {
        ray: Some((o, d)),
        size_px: size,
        ..Default::default()
    };
    let img = render_rgba(&gpu, &s, &accel, &req).expect("render");
    check("clicked_ray", size, &img);
}

#[test]
fn uhd_export_size_renders() {
    let Some(gpu) = gpu() else { return };
    let (s, accel) = built(SchemeConfig::KdTree(KdConfig::default()));
    let req = RenderRequest {
        camera: Some(camera()),
        ray: Some(RAY),
        size_px: [3840, 2160],
        ..Default::default()
    };
    let img = render_rgba(&gpu, &s, &accel, &req).expect("render");
    assert_eq!(img.len(), 3840 * 2160 * 4);
    assert!(not_uniform(&img));
}

/// With every leaf coloured by depth the view draws the subdivision's split rectangles
/// and lines instead of each leaf's 12 edges. They are the same edges, so they light
/// all but a few of the pixels the per-leaf boxes do (drawn for the occupancy colouring;
/// small pieces are culled by their own size, not their leaves'), for the kd-tree, the
/// octree and the grid; the kd-tree's image is also kept as a reference.
#[test]
fn split_wireframes_cover_the_leaf_boxes() {
    let Some(gpu) = gpu() else { return };
    let s = scene();
    for (name, cfg) in [
        ("kdtree", SchemeConfig::KdTree(KdConfig::default())),
        ("octree", SchemeConfig::Octree(OctreeConfig::default())),
        (
            "grid",
            SchemeConfig::Grid(GridConfig {
                resolution: GridResolution::Refinement(3.0),
            }),
        ),
    ] {
        let accel = Accel::build(&s, &cfg, &BuildOptions::default()).expect("build");
        let render = |cell_colour| {
            let req = RenderRequest {
                camera: Some(camera()),
                layers: Layers {
                    objects: false,
                    cells: CellFilter::All,
                    ..Default::default()
                },
                cell_colour,
                size_px: [480, 320],
                // The two colourings' legends differ; the test compares the cells.
                legend: false,
                ..Default::default()
            };
            render_rgba(&gpu, &s, &accel, &req).expect("render")
        };
        let (split, boxes) = (render(CellColour::Depth), render(CellColour::Occupancy));
        // Lit: anything but the background of the image's corner.
        let lit = |img: &[u8]| -> Vec<bool> {
            let bg = [img[0], img[1], img[2]];
            img.chunks_exact(4).map(|p| p[..3] != bg).collect()
        };
        let (a, b) = (lit(&split), lit(&boxes));
        let both = a.iter().zip(&b).filter(|(x, y)| **x && **y).count();
        let either = a.iter().zip(&b).filter(|(x, y)| **x || **y).count();
        let agree = both as f64 / either.max(1) as f64;
        eprintln!("{name}: {both} of {either} lit pixels shared");
        assert!(either > 5000, "{name}: only {either} lit pixels");
        assert!(agree > 0.98, "{name}: {both} of {either} lit pixels shared");
        if name == "kdtree" {
            check("kdtree_split_planes", [480, 320], &split);
        }
    }
}

/// Draws `cams` views of `s` (a kd-tree over it: every leaf by depth, the non-empty
/// leaves' boxes by occupancy, then by visit order) in full and from the visible set at
/// one sample per pixel; checks that the first two shade the set's pixel maps and the
/// third rasterises the set's boxes, that at most 0.5% of the pixels differ by more
/// than 8 in a channel and the mean difference is under half a level, that the set
/// leaves most objects out, and that it keeps at most `cells_kept` of the wireframe
/// pieces and non-empty leaves. Skips without an adapter.
fn check_visible_set(s: &Scene, cams: &[(OrbitCamera, &str)], cells_kept: f64) {
    use accelscope::app::render::draw_data::{SceneDraw, WireDraw};
    use accelscope::app::render::{CellList, FrameParams, Renderer};
    use accelscope::app::visible::{EyeView, VisibleDraw};
    use std::sync::atomic::AtomicBool;
    let Some(gpu) = gpu() else { return };
    let accel = Accel::build(
        s,
        &SchemeConfig::KdTree(KdConfig::default()),
        &BuildOptions::default(),
    )
    .expect("kd-tree");
    let draw = SceneDraw::new(s, &accel.leaves());
    let wires = accel.wireframe().map(|w| WireDraw::new(&w));
    let pieces = wires.as_ref().map_or(0, |w| w.rects.len() + w.lines.len());
    let renderer = Renderer::new(&gpu.device, 1);
    let size = [480u32, 320];
    for (cam, where_) in cams {
        // One trace per camera; a set per layer setting (as the view makes them).
        let clip = FrameParams::new(cam, &s.bounds, 1.5, size).clip_from_world;
        let eye = EyeView::trace(s, &accel, clip, size, &AtomicBool::new(false))
            .expect("trace")
            .expect("not cancelled");
        for (cells, colour) in [
            (CellFilter::All, CellColour::Depth),
            (CellFilter::NonEmpty, CellColour::Occupancy),
            (CellFilter::NonEmpty, CellColour::VisitOrder),
        ] {
            let frame = FrameParams {
                layers: Layers {
                    cells,
                    tested_only: false,
                    ..Default::default()
                },
                cell_colour: colour,
                cell_alpha: 0.4,
                ..FrameParams::new(cam, &s.bounds, 1.5, size)
            };
            let list = CellList::of(cells, colour, wires.is_some());
            let set = VisibleDraw::new(&eye, &draw, wires.as_ref(), (list, frame.cell_colour));
            let full = gpu
                .render_view_rgba(&renderer, &frame, &draw, wires.as_ref(), None)
                .expect("full");
            let culled = gpu
                .render_view_rgba(&renderer, &frame, &draw, wires.as_ref(), Some(&set))
                .expect("visible set");
            assert!(not_uniform(&full), "{where_}: an empty picture");
            assert_eq!(
                set.pixels.lines.is_empty(),
                colour == CellColour::VisitOrder,
                "{where_}, {colour:?}: the lines are shaded from a map except by visit order"
            );
            let bad = full
                .chunks_exact(4)
                .zip(culled.chunks_exact(4))
                .filter(|(a, b)| (0..3).any(|c| a[c].abs_diff(b[c]) > 8))
                .count();
            let n = (size[0] * size[1]) as usize;
            let mean = full
                .chunks_exact(4)
                .zip(culled.chunks_exact(4))
                .map(|(a, b)| (0..3).map(|c| a[c].abs_diff(b[c]) as f64).sum::<f64>())
                .sum::<f64>()
                / (3 * n) as f64;
            if bad * 200 > n || mean >= 0.5 {
                let dir = std::env::temp_dir();
                write_png(&dir.join(format!("visible-{where_}-full.png")), size, &full).ok();
                write_png(
                    &dir.join(format!("visible-{where_}-set.png")),
                    size,
                    &culled,
                )
                .ok();
            }
            assert!(
                bad * 200 <= n && mean < 0.5,
                "{where_}, {cells:?}, {colour:?}: {bad} of {n} pixels differ, by {mean:.2} on average"
            );
            let kept_objects = set.scene.spheres.len() + set.scene.mesh.len() / 3;
            let objects = draw.spheres.len() + draw.mesh.len() / 3;
            let kept_pieces = set.wires.rects.len() + set.wires.lines.len();
            let kept_leaves = set.scene.leaves_nonempty.len();
            eprintln!(
                "{where_}, {cells:?}, {colour:?}: {bad} pixels differ (mean {mean:.2}); kept {kept_objects} of {objects} objects, {kept_pieces} of {pieces} pieces, {kept_leaves} of {} non-empty leaves",
                draw.leaves_nonempty.len()
            );
            assert!(kept_objects * 2 < objects, "{where_}: objects not culled");
            assert!(
                kept_pieces as f64 <= cells_kept * pieces as f64,
                "{where_}: pieces not culled"
            );
            assert!(
                kept_leaves as f64 <= cells_kept * draw.leaves_nonempty.len() as f64,
                "{where_}: leaves not culled"
            );
        }
    }
}

/// The view's visible set draws the picture of the full scene at one sample per pixel
/// (the GPU's sphere test and the engine's round differently on a silhouette), from
/// outside a 20 000-sphere cloud and from inside it; and gives none with the eye
/// inside a sphere, which the rasteriser clips away (that needs no adapter).
#[test]
fn the_visible_set_draws_the_full_picture_of_spheres() {
    use accelscope::app::visible::EyeView;
    use accelscope::engine::object::Object;
    use std::sync::atomic::AtomicBool;
    let s = generate(&PoissonParams {
        n: 20_000,
        rho: 0.05,
        radius: 1.0,
        seed: 3,
    })
    .expect("scene");
    let mut outside = OrbitCamera::default();
    outside.fit(&s.bounds);
    // An eye inside the cloud, in a gap near the centre: the near plane cuts no sphere
    // there, and the nearest is far enough for the view to show many.
    let clear_of_spheres = |eye: Vec3, margin: f32| {
        s.objects.iter().all(|o| match o {
            Object::Sphere { center, radius } => (eye - *center).length() > radius + margin,
            _ => true,
        })
    };
    let in_gap = OrbitCamera {
        target: s.bounds.center(),
        distance: 6.0,
        ..outside
    };
    let inside = (0..2000)
        .map(|k| OrbitCamera {
            target: in_gap.target + Vec3::new(0.37, 0.21, 0.13) * k as f32 * 0.05,
            ..in_gap
        })
        .find(|c| clear_of_spheres(c.eye_in_world(), 1.5))
        .expect("a gap");
    check_visible_set(&s, &[(outside, "outside"), (inside, "inside")], 0.5);
    // The eye inside a sphere.
    let Some(&Object::Sphere { center, radius }) = s.objects.first() else {
        panic!("a sphere");
    };
    let inside_sphere = OrbitCamera {
        target: center,
        distance: 0.3 * radius,
        ..outside
    };
    let accel = Accel::build(
        &s,
        &SchemeConfig::KdTree(KdConfig::default()),
        &BuildOptions::default(),
    )
    .expect("kd-tree");
    let m = inside_sphere.clip_from_world(1.5, &s.bounds);
    let eye = EyeView::trace(&s, &accel, m, [480, 320], &AtomicBool::new(false));
    assert!(eye.expect("trace").is_none(), "a set from inside a sphere");
}

/// The same for 20 000 random triangles: the set keeps the triangles seen.
#[test]
fn the_visible_set_draws_the_full_picture_of_triangles() {
    let spec = "triangles:n=20000,rho=0.3,size=2..3,seed=2"
        .parse()
        .expect("spec");
    let s = load_scene(&spec).expect("scene");
    let mut outside = OrbitCamera::default();
    outside.fit(&s.bounds);
    // Thin triangles hide less of the cells behind them than spheres do.
    check_visible_set(&s, &[(outside, "triangles")], 0.85);
}
