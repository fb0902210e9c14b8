//! The 3D view inside egui: the paint callback and the GPU resources it keeps in
//! egui_wgpu's `callback_resources`.
//!
//! The renderer draws into its own colour and depth targets (the same code path as the
//! offscreen export), then the callback blits that target into egui's pass. This keeps
//! MSAA and a depth buffer independent of how eframe configured the window. On a CPU
//! adapter the view draws with 1 sample instead of 4 ([`view_samples`]).

use super::render::draw_data::{RayDraw, SceneDraw, WireDraw};
use super::render::{
    view_samples, Blitter, FrameParams, HeatGpu, RayGpu, Renderer, SceneGpu, ViewTarget,
};
use super::visible::VisibleDraw;
use eframe::egui_wgpu::{self, wgpu, CallbackResources, CallbackTrait, ScreenDescriptor};
use std::sync::Arc;

/// Long-lived GPU state of the 3D view (stored once in `callback_resources`).
pub struct ViewResources {
    renderer: Renderer,
    blitter: Blitter,
    target: Option<(ViewTarget, wgpu::BindGroup)>,
    scene: Option<(u64, SceneGpu)>,
    /// The generation of the wireframe uploaded into `scene`.
    wires: Option<u64>,
    ray: Option<(u64, RayGpu)>,
    heat: Option<(u64, HeatGpu)>,
    /// What the target was last drawn from.
    drawn: Option<DrawKey>,
    /// Whether a frame blitted the target since it was drawn: egui records the 3D pass
    /// before it acquires the window's surface, and drops the frame (pass included) when
    /// that fails, so a frame counts as shown only once its paint callback ran.
    shown: std::sync::atomic::AtomicBool,
}

/// Everything a 3D frame is drawn from: its parameters and the generations of the
/// static data. A frame with the same key as the last one shown is already in the
/// target, so it is not drawn again: the UI repaints (hovering, panels, plots, progress) cost a
/// blit, not a 3D pass, which matters on a CPU adapter where that pass takes up to a
/// second with 10⁵ spheres and all leaves.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DrawKey {
    frame: FrameParams,
    scene: Option<u64>,
    wires: Option<u64>,
    ray: Option<u64>,
    heat: Option<u64>,
    visible: Option<u64>,
}

impl DrawKey {
    /// The key of `cb`'s frame.
    pub fn of(cb: &ViewCallback) -> Self {
        Self {
            frame: cb.frame,
            scene: cb.scene.as_ref().map(|s| s.0),
            wires: cb.wires.as_ref().map(|s| s.0),
            ray: cb.ray.as_ref().map(|s| s.0),
            heat: cb.heat.as_ref().map(|s| s.0),
            visible: cb.visible.as_ref().map(|s| s.0),
        }
    }
}

impl ViewResources {
    /// Pipelines for a window whose egui pass writes `target_format`, drawing with
    /// `samples` samples per pixel.
    pub fn new(device: &wgpu::Device, target_format: wgpu::TextureFormat, samples: u32) -> Self {
        Self {
            renderer: Renderer::new(device, samples),
            blitter: Blitter::new(device, target_format),
            target: None,
            scene: None,
            wires: None,
            ray: None,
            heat: None,
            drawn: None,
            shown: std::sync::atomic::AtomicBool::new(false),
        }
    }
}

/// The resources of each 3D view: the main one, and compare mode's second view,
/// made when it is first drawn.
pub struct ViewSlots {
    views: Vec<ViewResources>,
    target_format: wgpu::TextureFormat,
    samples: u32,
}

/// Installs the view's resources into an eframe render state; returns the samples per
/// pixel the view draws with.
pub fn install(rs: &egui_wgpu::RenderState) -> u32 {
    let samples = view_samples(&rs.adapter.get_info());
    let main = ViewResources::new(&rs.device, rs.target_format, samples);
    rs.renderer.write().callback_resources.insert(ViewSlots {
        views: vec![main],
        target_format: rs.target_format,
        samples,
    });
    samples
}

/// Heatmap values for upload.
#[derive(Clone, Debug)]
pub struct HeatUpload {
    /// Values, row-major.
    pub values: Arc<Vec<f32>>,
    /// Size.
    pub size_px: [u32; 2],
}

/// This frame's draw request. Static data comes as `Arc`s tagged with a generation;
/// it is uploaded only when the generation changes.
pub struct ViewCallback {
    /// Which view: 0 the main one, 1 compare mode's second.
    pub slot: usize,
    /// Per-frame parameters.
    pub frame: FrameParams,
    /// The scene's static draw data.
    pub scene: Option<(u64, Arc<SceneDraw>)>,
    /// Its structure's wireframe, once computed (the scene's generation).
    pub wires: Option<(u64, Arc<WireDraw>)>,
    /// The selected ray's draw data.
    pub ray: Option<(u64, Arc<RayDraw>)>,
    /// Heatmap values.
    pub heat: Option<(u64, HeatUpload)>,
    /// The visible set to draw from instead of every sphere and cell: given only for
    /// the frames it was made for ([`crate::app::visible`]).
    pub visible: Option<(u64, Arc<VisibleDraw>)>,
}

impl CallbackTrait for ViewCallback {
    fn prepare(
        &self,
        device: &wgpu::Device,
        queue: &wgpu::Queue,
        _screen: &ScreenDescriptor,
        encoder: &mut wgpu::CommandEncoder,
        resources: &mut CallbackResources,
    ) -> Vec<wgpu::CommandBuffer> {
        let Some(slots) = resources.get_mut::<ViewSlots>() else {
            return Vec::new();
        };
        while slots.views.len() <= self.slot {
            let v = ViewResources::new(device, slots.target_format, slots.samples);
            slots.views.push(v);
        }
        let res = &mut slots.views[self.slot];
        // Upload static data only when it changed.
        match &self.scene {
            Some((g, d)) if res.scene.as_ref().map(|s| s.0) != Some(*g) => {
                res.scene = Some((*g, res.renderer.upload_scene(device, d)));
                res.wires = None;
            }
            None => res.scene = None,
            _ => {}
        }
        if let (Some((g, w)), Some((sg, s))) = (&self.wires, &mut res.scene) {
            if g == sg && res.wires != Some(*g) {
                res.renderer.upload_wires(device, s, w);
                res.wires = Some(*g);
            }
        }
        if let Some((_, s)) = &mut res.scene {
            match &self.visible {
                Some((g, v)) if s.visible_generation() != Some(*g) => {
                    res.renderer.upload_visible(device, s, *g, v);
                }
                None => s.clear_visible(),
                _ => {}
            }
        }
        match &self.ray {
            Some((g, d)) if res.ray.as_ref().map(|s| s.0) != Some(*g) => {
                res.ray = Some((*g, res.renderer.upload_ray(device, Some(d))));
            }
            None => res.ray = None,
            _ => {}
        }
        match &self.heat {
            Some((g, h)) if res.heat.as_ref().map(|s| s.0) != Some(*g) => {
                res.heat = Some((
                    *g,
                    res.renderer
                        .upload_heat(device, queue, &h.values, h.size_px),
                ));
            }
            None => res.heat = None,
            _ => {}
        }
        let size = [self.frame.size_px[0].max(1), self.frame.size_px[1].max(1)];
        if res.target.as_ref().map(|t| t.0.size_px) != Some(size) {
            let t = ViewTarget::new(device, &res.renderer, size);
            let bg = res.blitter.bind(device, &t);
            res.target = Some((t, bg));
            res.drawn = None;
        }
        let key = DrawKey::of(self);
        if res.drawn == Some(key) && res.shown.load(std::sync::atomic::Ordering::Acquire) {
            return Vec::new();
        }
        let scene = res.scene.as_ref().map(|s| &s.1);
        let ray = res.ray.as_ref().map(|s| &s.1);
        let heat = res.heat.as_ref().map(|s| &s.1);
        res.renderer.prepare(queue, &self.frame, scene, ray, heat);
        if let Some((target, _)) = &res.target {
            res.renderer
                .draw(encoder, target, &self.frame, scene, ray, heat);
            res.drawn = Some(key);
            res.shown.store(false, std::sync::atomic::Ordering::Release);
        }
        Vec::new()
    }

    fn paint(
        &self,
        _info: eframe::egui::PaintCallbackInfo,
        pass: &mut wgpu::RenderPass<'static>,
        resources: &CallbackResources,
    ) {
        if let Some(res) = resources
            .get::<ViewSlots>()
            .and_then(|s| s.views.get(self.slot))
        {
            if let Some((_, bg)) = &res.target {
                res.blitter.paint(pass, bg);
                res.shown.store(true, std::sync::atomic::Ordering::Release);
            }
        }
    }
}
