//! Rendering a scene, a structure and a ray to an image without a window
//! (`accelscope render`, "Export view", and the render tests).

use super::camera::OrbitCamera;
use super::heatmap::{self, HeatMetric};
use super::legend::{self, HeatLegend, LegendSpec};
use super::render::draw_data::{RayDraw, SceneDraw, WireDraw};
use super::render::offscreen::{write_png, Gpu, Overlay, RenderError};
use super::render::{draws_wireframe, CellColour, ColourMap, FrameParams, HeatParams, Layers};
use crate::engine::geom::{Ray, RayError};
use crate::engine::scene::Scene;
use crate::engine::schemes::Accel;
use crate::engine::trace::{Mailbox, TraceError, TraceRecord};
use eframe::egui;
use glam::Vec3;
use std::path::Path;

pub use super::render::BACKGROUND;

/// What to render.
#[derive(Clone, Debug)]
pub struct RenderRequest {
    /// The camera; `None` fits the scene from the default direction.
    pub camera: Option<OrbitCamera>,
    /// The selected ray: origin and direction.
    pub ray: Option<(Vec3, Vec3)>,
    /// Show this counter's heatmap instead of the shaded objects.
    pub heatmap: Option<HeatMetric>,
    /// Heatmap max (`None`: the image's largest value).
    pub heat_max: Option<f32>,
    /// Heatmap colour map.
    pub colour_map: ColourMap,
    /// Layers.
    pub layers: Layers,
    /// Cell colouring.
    pub cell_colour: CellColour,
    /// Image size in pixels.
    pub size_px: [u32; 2],
    /// Mailboxing for the traces.
    pub mailbox: bool,
    /// Opacity of the leaf wireframes.
    pub cell_alpha: f32,
    /// Draw the legend (and the heatmap's colour bar) into the image, with a caption
    /// naming the scheme, the scene and the ray's counters.
    pub legend: bool,
    /// The leaf outlined as pinned (an index into the structure's leaves).
    pub pinned_leaf: Option<u32>,
}

impl Default for RenderRequest {
    fn default() -> Self {
        Self {
            camera: None,
            ray: None,
            heatmap: None,
            heat_max: None,
            colour_map: ColourMap::Turbo,
            layers: Layers::default(),
            cell_colour: CellColour::Depth,
            size_px: [1280, 800],
            mailbox: false,
            cell_alpha: FrameParams::DEFAULT_CELL_ALPHA,
            legend: true,
            pinned_leaf: None,
        }
    }
}

impl RenderRequest {
    /// The render of what the app shows for `settings`: their ray, layers, colours,
    /// heatmap, mailbox and legend switch, seen by `camera` (`None` frames the ray from
    /// the side, as the app does, or fits the scene), at `size_px`. "Export view" uses it.
    pub fn of_settings(
        settings: &super::state::Settings,
        camera: Option<OrbitCamera>,
        size_px: [u32; 2],
    ) -> Self {
        let v = &settings.view;
        Self {
            camera,
            ray: settings
                .ray
                .map(|r| (Vec3::from(r.origin), Vec3::from(r.dir))),
            heatmap: v.heatmap.then_some(v.heat_metric),
            heat_max: (v.heat_max > 0.0).then_some(v.heat_max),
            colour_map: v.colour_map,
            layers: v.layers,
            cell_colour: v.cell_colour,
            size_px,
            mailbox: settings.scheme.mailbox_on(),
            cell_alpha: v.cell_alpha,
            legend: v.export_legend,
            pinned_leaf: None,
        }
    }
}

/// Why a headless render failed.
#[derive(Debug, thiserror::Error)]
pub enum HeadlessError {
    /// GPU side.
    #[error(transparent)]
    Render(#[from] RenderError),
    /// The ray is invalid.
    #[error("--ray: {0}")]
    Ray(#[from] RayError),
    /// The traversal failed.
    #[error("tracing the ray failed: {0}")]
    Trace(#[from] TraceError),
}

/// The camera the request asks for, or one fitted to the scene.
pub fn camera_for(scene: &Scene, camera: Option<OrbitCamera>) -> OrbitCamera {
    camera.unwrap_or_else(|| OrbitCamera::for_scene(scene))
}

/// Points `camera` at the part of `record`'s ray inside the scene box, from the side
/// ([`OrbitCamera::frame_segment_from_side`]): its visited cells, candidate space and
/// capsule show at once, with the eye outside the capsule of radius r.
pub fn frame_ray(camera: &mut OrbitCamera, scene: &Scene, record: &TraceRecord, aspect: f32) {
    let bounds = &scene.bounds;
    let t = crate::app::render::draw_data::ray_end_t(record, bounds);
    let t0 = Ray::new(record.origin, record.dir)
        .ok()
        .and_then(|ray| bounds.clip(&ray))
        .map_or(0.0, |(t0, _)| t0.clamp(0.0, t));
    camera.frame_segment_from_side(
        record.origin + record.dir * t0,
        record.origin + record.dir * t,
        scene.characteristic_radius() as f32,
        aspect,
    );
}

/// Traces one ray with the event record.
pub fn trace_record(
    scene: &Scene,
    accel: &Accel,
    origin: Vec3,
    dir: Vec3,
    mailbox: bool,
) -> Result<TraceRecord, HeadlessError> {
    let ray = Ray::new(origin, dir)?;
    let mut mb = mailbox.then(|| Mailbox::new(scene.objects.len()));
    Ok(accel.trace_recorded(&scene.objects, &ray, mb.as_mut())?)
}

/// Renders the request with `gpu`; returns tightly packed RGBA8.
pub fn render_rgba(
    gpu: &Gpu,
    scene: &Scene,
    accel: &Accel,
    req: &RenderRequest,
) -> Result<Vec<u8>, HeadlessError> {
    let leaves = accel.leaves();
    let scene_draw = SceneDraw::new(scene, &leaves);
    // Drawn only for every leaf coloured by depth.
    let wires = draws_wireframe(req.layers.cells, req.cell_colour)
        .then(|| accel.wireframe().map(|w| WireDraw::new(&w)))
        .flatten();
    let record = match req.ray {
        Some((o, d)) => Some(trace_record(scene, accel, o, d, req.mailbox)?),
        None => None,
    };
    // Without a camera asked for: the ray's part inside the scene, seen from the side,
    // when there is a ray and no heatmap (which is about the whole scene); else the scene.
    let mut camera = camera_for(scene, req.camera);
    if let (None, Some(r), None) = (req.camera, &record, req.heatmap) {
        frame_ray(
            &mut camera,
            scene,
            r,
            req.size_px[0] as f32 / req.size_px[1].max(1) as f32,
        );
    }
    let radius = scene.characteristic_radius() as f32;
    let ray_draw = record
        .as_ref()
        .map(|r| RayDraw::new(r, &leaves, scene.objects.len(), &scene.bounds, radius));
    // Heatmaps are traced at up to 1280 pixels across and stretched over the image.
    let heat_scale = (1280.0 / req.size_px[0].max(1) as f32).min(1.0);
    let heat_size = [
        ((req.size_px[0] as f32 * heat_scale) as u32).max(1),
        ((req.size_px[1] as f32 * heat_scale) as u32).max(1),
    ];
    let heat = req.heatmap.and_then(|m| {
        heatmap::compute(scene, accel, &camera, heat_size, req.mailbox, None).map(|h| (m, h))
    });
    let [w, h] = req.size_px;
    let frame = FrameParams {
        cursor: record.as_ref().map(|r| r.events.len() as u32).unwrap_or(0),
        layers: req.layers,
        cell_colour: req.cell_colour,
        cell_alpha: req.cell_alpha,
        pinned: req
            .pinned_leaf
            .and_then(|l| leaves.get(l as usize).map(|c| c.bounds)),
        heat: heat.as_ref().map(|(m, hv)| HeatParams {
            max: req.heat_max.unwrap_or_else(|| hv.max(*m)),
            map: req.colour_map,
        }),
        ..FrameParams::new(
            &camera,
            &scene.bounds,
            w as f32 / h.max(1) as f32,
            req.size_px,
        )
    };
    let heat_slice = heat.as_ref().map(|(m, hv)| (hv.values(*m), hv.size_px));
    let spec = LegendSpec {
        caption: caption(scene, accel, record.as_ref()),
        heat: heat.as_ref().zip(frame.heat).map(|((m, _), p)| HeatLegend {
            metric: m.name().to_string(),
            map: p.map,
            max: p.max,
        }),
        ray: record.is_some(),
        pinned: req.pinned_leaf.is_some(),
        layers: req.layers,
        cell_colour: req.cell_colour,
        max_depth: scene_draw.max_depth,
        max_occupancy: scene_draw.max_occupancy,
    };
    let paint = |ctx: &egui::Context| {
        let corner = ctx.content_rect().left_bottom() + egui::vec2(8.0, -8.0);
        legend::show(ctx, egui::Id::unique("export legend"), corner, &spec, false);
    };
    let overlay = Overlay {
        pixels_per_point: legend_scale(req.size_px),
        paint: &paint,
    };
    Ok(gpu.render_rgba(
        &frame,
        &scene_draw,
        wires.as_ref(),
        ray_draw.as_ref(),
        heat_slice,
        req.legend.then_some(&overlay),
    )?)
}

/// Pixels per point of an export's legend: the app's look in a 1280×800 image, scaled
/// with the image's smaller ratio to that, and never below 0.75 (9-pixel text).
pub fn legend_scale([w, h]: [u32; 2]) -> f32 {
    (w as f32 / 1280.0).min(h as f32 / 800.0).clamp(0.75, 8.0)
}

/// The caption of an exported view: the scheme and scene, then the ray's counters.
pub fn caption(scene: &Scene, accel: &Accel, record: Option<&TraceRecord>) -> Vec<String> {
    let mut lines = vec![format!(
        "{} · {} · {} objects",
        accel.name(),
        scene.name,
        scene.objects.len()
    )];
    if let Some(r) = record {
        let c = r.outcome.counters;
        let hit = match r.outcome.hit {
            Some(h) => format!("hit at t = {:.3}", h.t),
            None => "no hit".to_string(),
        };
        lines.push(format!(
            "ray: N_I = {} tests, N_S = {} cells ({} empty), {hit}",
            c.n_i, c.n_s, c.n_empty
        ));
    }
    lines
}

/// Renders the request to a PNG file, opening its own GPU device.
pub fn render_png(
    scene: &Scene,
    accel: &Accel,
    req: &RenderRequest,
    out: &Path,
) -> Result<(), HeadlessError> {
    let gpu = Gpu::new()?;
    let rgba = render_rgba(&gpu, scene, accel, req)?;
    write_png(out, req.size_px, &rgba)?;
    Ok(())
}
