//! Rendering without a window: an own wgpu device, a texture target, and read-back
//! to RGBA8 or PNG. Used by `accelscope render`, "Export view" and the render tests.

use super::draw_data::{RayDraw, SceneDraw, WireDraw};
use super::{FrameParams, Renderer, ViewTarget, SAMPLE_COUNT};
use crate::app::visible::VisibleDraw;
use crate::engine::output::Outputs;
use eframe::egui;
use eframe::egui_wgpu::{self, wgpu};
use std::path::Path;

/// The largest image side accepted (3840×2160 and more fit).
pub const MAX_SIDE: u32 = 8192;

/// Why an offscreen render failed.
#[derive(Debug, thiserror::Error)]
pub enum RenderError {
    /// No adapter: no GPU driver, or every backend disabled.
    #[error("no GPU adapter found: install a Vulkan driver, or mesa-vulkan-drivers for CPU rendering ({0})")]
    NoAdapter(String),
    /// The adapter refused a device.
    #[error("the GPU adapter refused a device: {0}")]
    Device(String),
    /// A size of zero or over [`MAX_SIDE`].
    #[error("image size {0}×{1} is out of range: each side must be 1..={MAX_SIDE}")]
    Size(u32, u32),
    /// Read-back failed.
    #[error("reading the image back from the GPU failed: {0}")]
    Readback(String),
    /// The PNG could not be written.
    #[error(transparent)]
    Write(#[from] crate::engine::output::OutputError),
}

/// An own device and queue with a [`Renderer`].
pub struct Gpu {
    /// The device.
    pub device: wgpu::Device,
    /// Its queue.
    pub queue: wgpu::Queue,
    /// The renderer.
    pub renderer: Renderer,
    /// Adapter name and backend, for messages.
    pub adapter: String,
}

impl Gpu {
    /// Opens the first adapter the environment allows (`WGPU_BACKEND` is honoured).
    pub fn new() -> Result<Self, RenderError> {
        let instance =
            wgpu::Instance::new(wgpu::InstanceDescriptor::new_without_display_handle_from_env());
        let adapter = pollster::block_on(instance.request_adapter(&wgpu::RequestAdapterOptions {
            power_preference: wgpu::PowerPreference::HighPerformance,
            force_fallback_adapter: false,
            compatible_surface: None,
            apply_limit_buckets: false,
        }))
        .map_err(|e| RenderError::NoAdapter(e.to_string()))?;
        let info = adapter.get_info();
        let limits = wgpu::Limits::default().using_resolution(adapter.limits());
        let (device, queue) = pollster::block_on(adapter.request_device(&wgpu::DeviceDescriptor {
            label: Some("accelscope offscreen"),
            required_features: wgpu::Features::empty(),
            required_limits: limits,
            ..Default::default()
        }))
        .map_err(|e| RenderError::Device(e.to_string()))?;
        // Exports are not interactive: they always get the full multisampling.
        let renderer = Renderer::new(&device, SAMPLE_COUNT);
        Ok(Self {
            device,
            queue,
            renderer,
            adapter: format!("{} ({:?})", info.name, info.backend),
        })
    }

    /// Renders one frame and returns tightly packed RGBA8 rows, top row first.
    /// `overlay` paints egui on top (a legend), at its pixels per point.
    pub fn render_rgba(
        &self,
        frame: &FrameParams,
        scene: &SceneDraw,
        wires: Option<&WireDraw>,
        ray: Option<&RayDraw>,
        heat: Option<(&[f32], [u32; 2])>,
        overlay: Option<&Overlay<'_>>,
    ) -> Result<Vec<u8>, RenderError> {
        let inputs = (scene, wires, None);
        self.render_inner(&self.renderer, frame, inputs, ray, heat, overlay)
    }

    /// Renders one frame of a scene, its wireframe and a visible set
    /// ([`crate::app::visible`]) with `renderer` (of any sample count), as the
    /// interactive view draws it; returns RGBA8 rows, top row first.
    pub fn render_view_rgba(
        &self,
        renderer: &Renderer,
        frame: &FrameParams,
        scene: &SceneDraw,
        wires: Option<&WireDraw>,
        visible: Option<&VisibleDraw>,
    ) -> Result<Vec<u8>, RenderError> {
        self.render_inner(renderer, frame, (scene, wires, visible), None, None, None)
    }

    fn render_inner(
        &self,
        r: &Renderer,
        frame: &FrameParams,
        (scene, wires, visible): (&SceneDraw, Option<&WireDraw>, Option<&VisibleDraw>),
        ray: Option<&RayDraw>,
        heat: Option<(&[f32], [u32; 2])>,
        overlay: Option<&Overlay<'_>>,
    ) -> Result<Vec<u8>, RenderError> {
        let [w, h] = frame.size_px;
        if w == 0 || h == 0 || w > MAX_SIDE || h > MAX_SIDE {
            return Err(RenderError::Size(w, h));
        }
        let mut scene_gpu = r.upload_scene(&self.device, scene);
        if let Some(w) = wires {
            r.upload_wires(&self.device, &mut scene_gpu, w);
        }
        if let Some(v) = visible {
            r.upload_visible(&self.device, &mut scene_gpu, 0, v);
        }
        let ray_gpu = ray.map(|d| r.upload_ray(&self.device, Some(d)));
        let heat_gpu = heat.map(|(v, s)| r.upload_heat(&self.device, &self.queue, v, s));
        let target = ViewTarget::new(&self.device, r, [w, h]);
        r.prepare(
            &self.queue,
            frame,
            Some(&scene_gpu),
            ray_gpu.as_ref(),
            heat_gpu.as_ref(),
        );
        let mut enc = self.device.create_command_encoder(&Default::default());
        r.draw(
            &mut enc,
            &target,
            frame,
            Some(&scene_gpu),
            ray_gpu.as_ref(),
            heat_gpu.as_ref(),
        );
        let mut extra = Vec::new();
        if let Some(o) = overlay {
            extra = self.paint_egui(&mut enc, &target, o);
        }
        let row = (w * 4).div_ceil(wgpu::COPY_BYTES_PER_ROW_ALIGNMENT)
            * wgpu::COPY_BYTES_PER_ROW_ALIGNMENT;
        let buffer = self.device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("read-back"),
            size: row as u64 * h as u64,
            usage: wgpu::BufferUsages::COPY_DST | wgpu::BufferUsages::MAP_READ,
            mapped_at_creation: false,
        });
        enc.copy_texture_to_buffer(
            wgpu::TexelCopyTextureInfo {
                texture: &target.resolved,
                mip_level: 0,
                origin: wgpu::Origin3d::ZERO,
                aspect: wgpu::TextureAspect::All,
            },
            wgpu::TexelCopyBufferInfo {
                buffer: &buffer,
                layout: wgpu::TexelCopyBufferLayout {
                    offset: 0,
                    bytes_per_row: Some(row),
                    rows_per_image: Some(h),
                },
            },
            wgpu::Extent3d {
                width: w,
                height: h,
                depth_or_array_layers: 1,
            },
        );
        self.queue.submit(extra.into_iter().chain([enc.finish()]));
        let slice = buffer.slice(..);
        let (tx, rx) = std::sync::mpsc::channel();
        slice.map_async(wgpu::MapMode::Read, move |res| {
            let _ = tx.send(res);
        });
        self.device
            .poll(wgpu::PollType::wait_indefinitely())
            .map_err(|e| RenderError::Readback(e.to_string()))?;
        rx.recv()
            .map_err(|e| RenderError::Readback(e.to_string()))?
            .map_err(|e| RenderError::Readback(e.to_string()))?;
        let mapped = slice
            .get_mapped_range()
            .map_err(|e| RenderError::Readback(e.to_string()))?;
        let mut out = Vec::with_capacity((w * h * 4) as usize);
        for y in 0..h as usize {
            let start = y * row as usize;
            out.extend_from_slice(&mapped[start..start + (w * 4) as usize]);
        }
        drop(mapped);
        buffer.unmap();
        Ok(out)
    }
}

/// egui painted over an offscreen frame: a legend in an export.
pub struct Overlay<'a> {
    /// Pixels per point: text and keys scale with it.
    pub pixels_per_point: f32,
    /// Paints on the context; the screen is the image, in points.
    pub paint: &'a dyn Fn(&egui::Context),
}

impl Gpu {
    /// Runs `overlay` in a fresh egui context over `target` and records its drawing into
    /// `enc`; returns the command buffers that must be submitted before `enc`.
    fn paint_egui(
        &self,
        enc: &mut wgpu::CommandEncoder,
        target: &ViewTarget,
        overlay: &Overlay<'_>,
    ) -> Vec<wgpu::CommandBuffer> {
        let ppp = overlay.pixels_per_point.max(0.1);
        let [w, h] = target.size_px;
        let ctx = egui::Context::default();
        let mut raw = egui::RawInput {
            screen_rect: Some(egui::Rect::from_min_size(
                egui::Pos2::ZERO,
                egui::vec2(w as f32 / ppp, h as f32 / ppp),
            )),
            ..Default::default()
        };
        raw.viewports
            .entry(egui::ViewportId::ROOT)
            .or_default()
            .native_pixels_per_point = Some(ppp);
        // A new area is measured in its first frame and drawn from the second; the
        // font atlas comes with the first.
        let mut textures = Vec::new();
        let mut output = None;
        for _ in 0..3 {
            let out = ctx.run_pass(raw.clone(), |ctx| (overlay.paint)(ctx));
            for (id, deltas) in &out.textures_delta.set {
                textures.extend(deltas.iter().map(|d| (*id, d.clone())));
            }
            output = Some(out);
        }
        let Some(out) = output else {
            return Vec::new();
        };
        let prims = ctx.tessellate(out.shapes, out.pixels_per_point);
        let screen = egui_wgpu::ScreenDescriptor {
            size_in_pixels: [w, h],
            pixels_per_point: out.pixels_per_point,
        };
        let mut painter =
            egui_wgpu::Renderer::new(&self.device, super::COLOUR_FORMAT, Default::default());
        for (id, delta) in &textures {
            painter.update_texture(&self.device, &self.queue, *id, delta);
        }
        let extra = painter.update_buffers(&self.device, &self.queue, enc, &prims, &screen);
        let pass = enc.begin_render_pass(&wgpu::RenderPassDescriptor {
            label: Some("export overlay"),
            color_attachments: &[Some(wgpu::RenderPassColorAttachment {
                view: &target.resolved_view,
                resolve_target: None,
                depth_slice: None,
                ops: wgpu::Operations {
                    load: wgpu::LoadOp::Load,
                    store: wgpu::StoreOp::Store,
                },
            })],
            ..Default::default()
        });
        painter.render(&mut pass.forget_lifetime(), &prims, &screen);
        extra
    }
}

/// Writes tightly packed RGBA8 rows as a PNG.
pub fn write_png(path: &Path, size_px: [u32; 2], rgba: &[u8]) -> Result<(), RenderError> {
    // The PNG appears whole, or the old file stays.
    let mut out = Outputs::open([path])?;
    out.write(0, |w| {
        let mut enc = png::Encoder::new(w, size_px[0], size_px[1]);
        enc.set_color(png::ColorType::Rgba);
        enc.set_depth(png::BitDepth::Eight);
        let mut png = enc.write_header().map_err(std::io::Error::other)?;
        png.write_image_data(rgba)
            .and_then(|_| png.finish())
            .map_err(std::io::Error::other)
    })?;
    Ok(out.commit()?)
}

/// Reads a PNG as RGBA8 (for tests and reference images).
pub fn read_png(path: &Path) -> Result<([u32; 2], Vec<u8>), String> {
    let file = std::fs::File::open(path).map_err(|e| format!("{}: {e}", path.display()))?;
    let mut dec = png::Decoder::new(std::io::BufReader::new(file));
    dec.set_transformations(png::Transformations::EXPAND | png::Transformations::ALPHA);
    let mut reader = dec
        .read_info()
        .map_err(|e| format!("{}: {e}", path.display()))?;
    let mut buf = vec![0; reader.output_buffer_size().unwrap_or(0)];
    let info = reader
        .next_frame(&mut buf)
        .map_err(|e| format!("{}: {e}", path.display()))?;
    buf.truncate(info.buffer_size());
    let rgba = match info.color_type {
        png::ColorType::Rgba => buf,
        png::ColorType::Rgb => buf
            .chunks_exact(3)
            .flat_map(|c| [c[0], c[1], c[2], 255])
            .collect(),
        png::ColorType::GrayscaleAlpha => buf
            .chunks_exact(2)
            .flat_map(|c| [c[0], c[0], c[0], c[1]])
            .collect(),
        png::ColorType::Grayscale => buf.iter().flat_map(|&g| [g, g, g, 255]).collect(),
        png::ColorType::Indexed => return Err(format!("{}: unexpanded palette", path.display())),
    };
    Ok(([info.width, info.height], rgba))
}
