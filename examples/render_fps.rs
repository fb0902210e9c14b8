//! Frame rate of the renderer offscreen (no UI): `cargo run --release --example render_fps
//! [n_spheres] [WxH] [frames]`. Prints frames per second for a few layer settings, with
//! the exports' 4× MSAA and with the single sample of the view on a CPU adapter, then
//! with the view's visible set (`app::visible`, its own time reported apart).
//! A measurement, not a test.

use accelscope::app::camera::OrbitCamera;
use accelscope::app::render::draw_data::{SceneDraw, WireDraw};
use accelscope::app::render::{
    CellColour, CellFilter, CellList, FrameParams, Layers, Renderer, ViewTarget, SAMPLE_COUNT,
};
use accelscope::app::visible::{EyeView, VisibleDraw};
use accelscope::engine::scene::poisson::{generate, PoissonParams};
use accelscope::engine::schemes::{Accel, BuildOptions, KdConfig, SchemeConfig};
use eframe::egui_wgpu::wgpu;
use std::sync::atomic::AtomicBool;
use std::time::Instant;

fn main() -> anyhow::Result<()> {
    let args: Vec<String> = std::env::args().collect();
    let n: usize = args.get(1).and_then(|s| s.parse().ok()).unwrap_or(100_000);
    let size: [u32; 2] = args
        .get(2)
        .and_then(|s| s.split_once('x'))
        .and_then(|(w, h)| Some([w.parse().ok()?, h.parse().ok()?]))
        .unwrap_or([1280, 800]);
    let frames: u32 = args.get(3).and_then(|s| s.parse().ok()).unwrap_or(10);
    let scene = generate(&PoissonParams {
        n,
        rho: 0.05,
        radius: 1.0,
        seed: 1,
    })?;
    let accel = Accel::build(
        &scene,
        &SchemeConfig::KdTree(KdConfig::default()),
        &BuildOptions::default(),
    )?;
    let leaves = accel.leaves();
    let draw = SceneDraw::new(&scene, &leaves);
    let wires = accel.wireframe().map(|w| WireDraw::new(&w));
    let gpu = accelscope::app::render::offscreen::Gpu::new()?;
    println!(
        "{} spheres, {} leaves ({} wireframe pieces), {}×{} px on {}",
        n,
        leaves.len(),
        wires.as_ref().map_or(0, |w| w.rects.len() + w.lines.len()),
        size[0],
        size[1],
        gpu.adapter
    );

    let mut cam = OrbitCamera::default();
    cam.fit(&scene.bounds);
    let layers = [
        ("empty frame", CellFilter::Off),
        ("spheres only", CellFilter::Off),
        ("spheres + non-empty leaves", CellFilter::NonEmpty),
        ("spheres + all leaves", CellFilter::All),
    ];
    // The frame of the `i`th step of a turn, with `name`'s layers.
    let frame_at = |cam: &mut OrbitCamera, i: u32, name: &str, cells| {
        cam.orbit(glam::Vec2::new(3.0 * i as f32, 0.0));
        FrameParams {
            layers: Layers {
                cells,
                objects: name != "empty frame",
                tested_only: false,
                ..Default::default()
            },
            cell_colour: CellColour::Depth,
            cell_alpha: 0.15,
            ..FrameParams::new(cam, &scene.bounds, size[0] as f32 / size[1] as f32, size)
        }
    };
    // The exports' multisampling, then the single sample the view uses on a CPU adapter,
    // then that single sample drawing from the view's visible set, made once per pose as
    // the view makes it when the camera stops (its time reported apart).
    for (samples, visible) in [(SAMPLE_COUNT, false), (1, false), (1, true)] {
        let r = Renderer::new(&gpu.device, samples);
        let mut scene_gpu = r.upload_scene(&gpu.device, &draw);
        if let Some(w) = &wires {
            r.upload_wires(&gpu.device, &mut scene_gpu, w);
        }
        let target = ViewTarget::new(&gpu.device, &r, size);
        for (name, cells) in layers.iter().skip(usize::from(visible)) {
            let (mut draw_secs, mut set_secs, mut kept) = (0.0, 0.0, [0usize; 2]);
            for i in 0..frames {
                let frame = frame_at(&mut cam, i, name, *cells);
                if visible {
                    let start = Instant::now();
                    let eye = EyeView::trace(
                        &scene,
                        &accel,
                        frame.clip_from_world,
                        size,
                        &AtomicBool::new(false),
                    )?
                    .expect("not cancelled, no sphere at the near plane");
                    let list = CellList::of(*cells, frame.cell_colour, wires.is_some());
                    let set =
                        VisibleDraw::new(&eye, &draw, wires.as_ref(), (list, frame.cell_colour));
                    set_secs += start.elapsed().as_secs_f64();
                    kept[0] += set.scene.spheres.len();
                    kept[1] += set.wires.rects.len() + set.wires.lines.len();
                    r.upload_visible(&gpu.device, &mut scene_gpu, i as u64, &set);
                }
                let start = Instant::now();
                r.prepare(&gpu.queue, &frame, Some(&scene_gpu), None, None);
                let mut enc = gpu.device.create_command_encoder(&Default::default());
                r.draw(&mut enc, &target, &frame, Some(&scene_gpu), None, None);
                gpu.queue.submit([enc.finish()]);
                gpu.device.poll(wgpu::PollType::wait_indefinitely())?;
                draw_secs += start.elapsed().as_secs_f64();
            }
            let f = frames as f64;
            let set = if visible {
                format!(
                    "; the set {:.0} ms; {:.0} spheres, {:.0} wireframe pieces kept",
                    1e3 * set_secs / f,
                    kept[0] as f64 / f,
                    kept[1] as f64 / f
                )
            } else {
                String::new()
            };
            let how = if visible { ", visible set" } else { "" };
            println!(
                "{samples}× MSAA{how}, {name}: {:.1} fps ({:.0} ms/frame{set})",
                f / draw_secs,
                1e3 * draw_secs / f,
            );
        }
    }
    Ok(())
}
