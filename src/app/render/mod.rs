//! The 3D renderer, used both inside the eframe paint callback and offscreen.
//!
//! Long-lived resources (pipelines, the uniform buffer) live in [`Renderer`]; the static
//! draw data of a scene is uploaded once into a [`SceneGpu`] (its structure's wireframe
//! added when it arrives, [`Renderer::upload_wires`]), that of a selected ray into a
//! [`RayGpu`]; what changes every frame is a [`FrameParams`].

//!
//! Here: the formats, the shader sources, the GPU-side buffers and the draw calls. The
//! view's parameters are in `params.rs`, the pipelines in `pipelines.rs`, the blit
//! into egui's pass in `blit.rs`.
mod blit;
pub mod draw_data;
pub mod gpu_types;
pub mod offscreen;
pub mod palette;
mod params;
mod pipelines;

pub use blit::Blitter;
pub use params::*;
use pipelines::Pipelines;

use draw_data::{RayDraw, SceneDraw, WireDraw};
use eframe::egui_wgpu::wgpu;
use glam::{Mat4, Vec3};
use gpu_types::{
    BoxInstance, FrameUniform, LineVertex, MeshVertex, SphereInstance, VolumeInstance,
};
use serde::{Deserialize, Serialize};
use std::mem::size_of;
use wgpu::util::DeviceExt;

/// Colour format of the view target: display-encoded (sRGB) values in a plain RGBA8 texture.
pub const COLOUR_FORMAT: wgpu::TextureFormat = wgpu::TextureFormat::Rgba8Unorm;
/// Depth format.
pub const DEPTH_FORMAT: wgpu::TextureFormat = wgpu::TextureFormat::Depth32Float;
/// MSAA sample count of the 3D pass on a GPU, and for offscreen exports.
pub const SAMPLE_COUNT: u32 = 4;

/// The sample count for an interactive view on `adapter`: [`SAMPLE_COUNT`], except on
/// a CPU rasteriser (lavapipe, llvmpipe), where multisampling halves the frame rate of
/// a wireframe-heavy view (docs/PERFORMANCE.md) and the view runs with 1 sample.
/// `ACCELSCOPE_MSAA=1` or `=4` overrides the choice.
pub fn view_samples(adapter: &wgpu::AdapterInfo) -> u32 {
    match std::env::var("ACCELSCOPE_MSAA")
        .ok()
        .as_deref()
        .map(str::trim)
    {
        Some("1") => 1,
        Some("4") => 4,
        _ if adapter.device_type == wgpu::DeviceType::Cpu => 1,
        _ => SAMPLE_COUNT,
    }
}

/// The unit direction towards the light, in world space (shaders: `frame.light_dir`):
/// (0.4, 0.8, 0.45) normalised.
pub const LIGHT_DIR: Vec3 = Vec3::new(0.399_500_94, 0.799_001_9, 0.449_438_55);

/// The ambient share of the shading (shaders: `frame.light_dir.w`).
pub const AMBIENT: f32 = 0.35;

/// The brightness `shade` in `shaders/common.wgsl` gives a surface of unit normal `n`:
/// its base colour is multiplied by this.
pub fn shade_factor(n: Vec3) -> f32 {
    AMBIENT + (1.0 - AMBIENT) * n.dot(LIGHT_DIR).abs()
}

/// Shared WGSL prepended to every shader except the standalone ones.
pub const COMMON_WGSL: &str = include_str!("../../../shaders/common.wgsl");

/// The shaders that get [`COMMON_WGSL`] prepended, by file name.
pub const SHADERS: &[(&str, &str)] = &[
    (
        "spheres.wgsl",
        include_str!("../../../shaders/spheres.wgsl"),
    ),
    ("mesh.wgsl", include_str!("../../../shaders/mesh.wgsl")),
    ("boxes.wgsl", include_str!("../../../shaders/boxes.wgsl")),
    ("lines.wgsl", include_str!("../../../shaders/lines.wgsl")),
    (
        "volumes.wgsl",
        include_str!("../../../shaders/volumes.wgsl"),
    ),
    (
        "heatmap.wgsl",
        include_str!("../../../shaders/heatmap.wgsl"),
    ),
    ("traced.wgsl", include_str!("../../../shaders/traced.wgsl")),
];

/// The blit shader (standalone).
pub const BLIT_WGSL: &str = include_str!("../../../shaders/blit.wgsl");

/// The full source of a shader: the constants shared with Rust ([`palette::wgsl`]),
/// [`COMMON_WGSL`], then the file.
pub fn shader_source(body: &str) -> String {
    format!("{}\n{COMMON_WGSL}\n{body}", palette::wgsl())
}

/// Colour, depth and resolve textures of one view.
pub struct ViewTarget {
    /// Size in pixels.
    pub size_px: [u32; 2],
    /// The multisampled colour target (none with 1 sample: the pass draws straight
    /// into [`ViewTarget::resolved`]).
    msaa_view: Option<wgpu::TextureView>,
    depth_view: wgpu::TextureView,
    /// The resolved colour (single sample), to blit or read back.
    pub resolved: wgpu::Texture,
    /// A view of [`ViewTarget::resolved`].
    pub resolved_view: wgpu::TextureView,
}

impl ViewTarget {
    /// Textures of `size_px` (each side at least 1) for `renderer` to draw into, with
    /// its sample count.
    pub fn new(device: &wgpu::Device, renderer: &Renderer, size_px: [u32; 2]) -> Self {
        let samples = renderer.samples;
        let size = wgpu::Extent3d {
            width: size_px[0].max(1),
            height: size_px[1].max(1),
            depth_or_array_layers: 1,
        };
        let tex = |label, format, samples, usage| {
            device.create_texture(&wgpu::TextureDescriptor {
                label: Some(label),
                size,
                mip_level_count: 1,
                sample_count: samples,
                dimension: wgpu::TextureDimension::D2,
                format,
                usage,
                view_formats: &[],
            })
        };
        let msaa = (samples > 1).then(|| {
            tex(
                "view msaa colour",
                COLOUR_FORMAT,
                samples,
                wgpu::TextureUsages::RENDER_ATTACHMENT,
            )
        });
        let depth = tex(
            "view depth",
            DEPTH_FORMAT,
            samples,
            wgpu::TextureUsages::RENDER_ATTACHMENT,
        );
        let resolved = tex(
            "view colour",
            COLOUR_FORMAT,
            1,
            wgpu::TextureUsages::RENDER_ATTACHMENT
                | wgpu::TextureUsages::TEXTURE_BINDING
                | wgpu::TextureUsages::COPY_SRC,
        );
        Self {
            size_px: [size.width, size.height],
            msaa_view: msaa.map(|t| t.create_view(&Default::default())),
            depth_view: depth.create_view(&Default::default()),
            resolved_view: resolved.create_view(&Default::default()),
            resolved,
        }
    }
}

/// One instance buffer and its length (no buffer when empty).
#[derive(Default)]
struct Instances {
    buf: Option<wgpu::Buffer>,
    n: u32,
}

impl Instances {
    fn new<T: bytemuck::Pod>(device: &wgpu::Device, label: &str, data: &[T]) -> Self {
        Self {
            buf: buffer_init(device, label, data, wgpu::BufferUsages::VERTEX),
            n: data.len() as u32,
        }
    }

    /// The buffer, when it holds any instance.
    fn get(&self) -> Option<(&wgpu::Buffer, u32)> {
        self.buf.as_ref().map(|b| (b, self.n))
    }
}

/// The instances a frame draws spheres and cells from: the whole scene's, or those of
/// a visible set ([`Renderer::upload_visible`]) with its pixel maps.
#[derive(Default)]
struct DrawSet {
    spheres: Instances,
    mesh: Instances,
    leaves_all: Instances,
    leaves_nonempty: Instances,
    rects: Instances,
    lines: Instances,
    traced: Option<TracedGpu>,
}

impl DrawSet {
    /// Uploads `d` and the wireframe `w`, the buffers labelled with `prefix`.
    fn upload(device: &wgpu::Device, prefix: &str, d: &SceneDraw, w: &WireDraw) -> Self {
        let label = |what: &str| format!("{prefix}{what}");
        let mut set = Self {
            spheres: Instances::new(device, &label("spheres"), &d.spheres),
            mesh: Instances::new(device, &label("mesh"), &d.mesh),
            leaves_all: Instances::new(device, &label("leaves"), &d.leaves_all),
            leaves_nonempty: Instances::new(device, &label("non-empty leaves"), &d.leaves_nonempty),
            ..Self::default()
        };
        set.upload_wires(device, prefix, w);
        set
    }

    /// Uploads the wireframe `w` in place of any before.
    fn upload_wires(&mut self, device: &wgpu::Device, prefix: &str, w: &WireDraw) {
        self.rects = Instances::new(device, &format!("{prefix}split rectangles"), &w.rects);
        self.lines = Instances::new(device, &format!("{prefix}wireframe lines"), &w.lines);
    }
}

/// A visible set's pixel maps ([`crate::app::visible::PixelMaps`]) on the GPU.
struct TracedGpu {
    size_px: [u32; 2],
    /// The list of cells its line map covers and their colour mode (`None`: no map).
    cells: Option<(CellList, CellColour)>,
    /// Whether the set has a sphere (else the spheres' pass is skipped).
    spheres: bool,
    group: wgpu::BindGroup,
}

impl TracedGpu {
    /// Uploads `v`'s maps, or `None` when a map is larger than a storage binding may be.
    fn upload(
        device: &wgpu::Device,
        layout: &wgpu::BindGroupLayout,
        v: &crate::app::visible::VisibleDraw,
    ) -> Option<Self> {
        let m = &v.pixels;
        let pixels = m.size_px[0] as u64 * m.size_px[1] as u64;
        let bytes = pixels * size_of::<[u32; 4]>() as u64;
        if m.spheres.len() as u64 != pixels
            || !(m.lines.is_empty() || m.lines.len() as u64 == pixels)
            || bytes > device.limits().max_storage_buffer_binding_size
        {
            return None;
        }
        let storage = |label: &str, words: &[[u32; 4]], none: [u32; 4]| {
            // A binding may not be empty: one record of "none" stands in.
            let none = [none];
            let data = if words.is_empty() { &none[..] } else { words };
            device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
                label: Some(label),
                contents: bytemuck::cast_slice(data),
                usage: wgpu::BufferUsages::STORAGE,
            })
        };
        let spheres = storage("sphere map", &m.spheres, [gpu_types::NONE; 4]);
        // No line: a count of 0.
        let pieces = storage("cell line map", &m.lines, [0; 4]);
        let group = device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some("traced"),
            layout,
            entries: &[
                wgpu::BindGroupEntry {
                    binding: 0,
                    resource: spheres.as_entire_binding(),
                },
                wgpu::BindGroupEntry {
                    binding: 1,
                    resource: pieces.as_entire_binding(),
                },
            ],
        });
        Some(Self {
            size_px: m.size_px,
            cells: (!m.lines.is_empty()).then_some(m.cells),
            spheres: !v.scene.spheres.is_empty(),
            group,
        })
    }
}

/// A scene's static buffers.
pub struct SceneGpu {
    all: DrawSet,
    /// The visible set in use, with its generation.
    visible: Option<(u64, DrawSet)>,
    max_depth: u32,
    max_occupancy: u32,
}

impl SceneGpu {
    /// The instances frames draw from now.
    fn drawn(&self) -> &DrawSet {
        self.visible.as_ref().map_or(&self.all, |v| &v.1)
    }

    /// The pixel maps of the visible set in use, when they are `size_px`.
    fn traced(&self, size_px: [u32; 2]) -> Option<&TracedGpu> {
        self.drawn()
            .traced
            .as_ref()
            .filter(|t| t.size_px == size_px)
    }

    /// The generation of the visible set the scene draws from, if any.
    pub fn visible_generation(&self) -> Option<u64> {
        self.visible.as_ref().map(|v| v.0)
    }

    /// Draws the whole scene again.
    pub fn clear_visible(&mut self) {
        self.visible = None;
    }
}

/// A selected ray's buffers and the bind group that carries its per-object state.
pub struct RayGpu {
    bind_group: wgpu::BindGroup,
    visited: Option<wgpu::Buffer>,
    n_visited: u32,
    lines: Option<wgpu::Buffer>,
    n_lines: u32,
    markers: Option<wgpu::Buffer>,
    n_markers: u32,
    volumes: Option<wgpu::Buffer>,
    n_volumes: u32,
    n_s: u32,
    selected: bool,
}

/// A heatmap's values as a texture.
pub struct HeatGpu {
    bind_group: wgpu::BindGroup,
    size_px: [u32; 2],
}

/// Pipelines and the uniform buffer.
pub struct Renderer {
    pipelines: Pipelines,
    frame_buffer: wgpu::Buffer,
    frame_layout: wgpu::BindGroupLayout,
    heat_layout: wgpu::BindGroupLayout,
    traced_layout: wgpu::BindGroupLayout,
    no_ray: RayGpu,
    /// The pinned cell's outline: [`PIN_COPIES`] nested boxes, so that it reads thicker
    /// than the one-pixel cell lines.
    pinned: wgpu::Buffer,
    /// The static index lists of the instanced primitives (see [`INDICES`]).
    indices: wgpu::Buffer,
    samples: u32,
}

/// Nested copies of the pinned cell's outline.
const PIN_COPIES: u32 = 3;

/// Index lists of the instanced primitives, one after another: a sphere impostor's
/// triangle over its 3 corners, a box's 12 edges and its 12 triangles over its 8
/// corners (bit 0: upper x, bit 1: upper y, bit 2: upper z). Indexed draws let the
/// vertex shader run once per corner instead of once per use: a CPU rasteriser such
/// as lavapipe shades vertices on one thread, and 10⁵ boxes × 24 line ends dominate
/// its frame. An impostor is one triangle around the sphere's disc rather than a
/// two-triangle quad: per-primitive setup, not fill, limits such a rasteriser.
const INDICES: [u16; 73] = [
    // Sphere impostor triangle (3).
    0, 1, 2, //
    // Box edges along x, y, z (24).
    0, 1, 2, 3, 4, 5, 6, 7, 0, 2, 1, 3, 4, 6, 5, 7, 0, 4, 1, 5, 2, 6, 3, 7, //
    // Box faces -x +x -y +y -z +z, two triangles each (36).
    0, 4, 6, 0, 6, 2, 1, 3, 7, 1, 7, 5, 0, 1, 5, 0, 5, 4, 2, 6, 7, 2, 7, 3, 0, 2, 3, 0, 3, 1, 4, 5,
    7, 4, 7, 6, //
    // A segment stored as a box, from its min to its max (2).
    0, 7, //
    // A rectangle's outline over its 4 corners (8).
    0, 1, 1, 3, 3, 2, 2, 0,
];
const IMPOSTOR: std::ops::Range<u32> = 0..3;
pub(crate) const EDGES: std::ops::Range<u32> = 3..27;
const FACES: std::ops::Range<u32> = 27..63;
pub(crate) const SEGMENT: std::ops::Range<u32> = 63..65;
pub(crate) const OUTLINE: std::ops::Range<u32> = 65..73;

/// The corner pairs that the line list `range` of [`INDICES`] draws ([`EDGES`],
/// [`SEGMENT`] or [`OUTLINE`]): what the visible set's line map rasterises on the CPU.
pub(crate) fn line_pairs(range: std::ops::Range<u32>) -> impl Iterator<Item = (u32, u32)> {
    INDICES[range.start as usize..range.end as usize]
        .chunks_exact(2)
        .map(|p| (u32::from(p[0]), u32::from(p[1])))
}

fn buffer_init<T: bytemuck::Pod>(
    device: &wgpu::Device,
    label: &str,
    data: &[T],
    usage: wgpu::BufferUsages,
) -> Option<wgpu::Buffer> {
    (!data.is_empty()).then(|| {
        device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
            label: Some(label),
            contents: bytemuck::cast_slice(data),
            usage,
        })
    })
}

impl Renderer {
    /// Compiles the shaders and builds the pipelines for `samples` samples per pixel
    /// ([`SAMPLE_COUNT`] or 1).
    pub fn new(device: &wgpu::Device, samples: u32) -> Self {
        let buffer = |binding, ty| wgpu::BindGroupLayoutEntry {
            binding,
            visibility: wgpu::ShaderStages::VERTEX_FRAGMENT,
            ty: wgpu::BindingType::Buffer {
                ty,
                has_dynamic_offset: false,
                min_binding_size: None,
            },
            count: None,
        };
        let storage = wgpu::BufferBindingType::Storage { read_only: true };
        let frame_layout = device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
            label: Some("frame"),
            entries: &[
                buffer(0, wgpu::BufferBindingType::Uniform),
                buffer(1, storage),
                buffer(2, storage),
            ],
        });
        let heat_layout = device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
            label: Some("heat"),
            entries: &[wgpu::BindGroupLayoutEntry {
                binding: 0,
                visibility: wgpu::ShaderStages::FRAGMENT,
                ty: wgpu::BindingType::Texture {
                    sample_type: wgpu::TextureSampleType::Float { filterable: false },
                    view_dimension: wgpu::TextureViewDimension::D2,
                    multisampled: false,
                },
                count: None,
            }],
        });
        let traced_layout = device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
            label: Some("traced"),
            entries: &[0, 1].map(|binding| wgpu::BindGroupLayoutEntry {
                visibility: wgpu::ShaderStages::FRAGMENT,
                ..buffer(binding, storage)
            }),
        });
        let frame_buffer = device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("frame uniform"),
            size: std::mem::size_of::<FrameUniform>() as u64,
            usage: wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        });
        let layout = device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
            label: Some("scene"),
            bind_group_layouts: &[Some(&frame_layout)],
            immediate_size: 0,
        });
        let heat_pipeline_layout = device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
            label: Some("heatmap"),
            bind_group_layouts: &[Some(&frame_layout), Some(&heat_layout)],
            immediate_size: 0,
        });
        let traced_pipeline_layout =
            device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
                label: Some("traced"),
                bind_group_layouts: &[Some(&frame_layout), Some(&traced_layout)],
                immediate_size: 0,
            });
        let pipelines = Pipelines::new(
            device,
            samples,
            &layout,
            &heat_pipeline_layout,
            &traced_pipeline_layout,
        );
        let no_ray = make_ray_gpu(device, &frame_layout, &frame_buffer, None);
        let indices = device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
            label: Some("primitive indices"),
            contents: bytemuck::cast_slice(&INDICES),
            usage: wgpu::BufferUsages::INDEX,
        });
        let pinned = device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("pinned cell"),
            size: (PIN_COPIES as usize * std::mem::size_of::<BoxInstance>()) as u64,
            usage: wgpu::BufferUsages::VERTEX | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        });
        Self {
            no_ray,
            pinned,
            indices,
            samples,
            frame_buffer,
            frame_layout,
            heat_layout,
            traced_layout,
            pipelines,
        }
    }

    /// Samples per pixel of the pipelines (and of the targets they draw into).
    pub fn samples(&self) -> u32 {
        self.samples
    }

    /// Uploads a scene's static draw data.
    pub fn upload_scene(&self, device: &wgpu::Device, d: &SceneDraw) -> SceneGpu {
        SceneGpu {
            all: DrawSet::upload(device, "", d, &WireDraw::default()),
            visible: None,
            max_depth: d.max_depth,
            max_occupancy: d.max_occupancy,
        }
    }

    /// Uploads a subdivision's wireframe into `scene`, replacing any before: drawn
    /// instead of the leaf boxes when every leaf is shown coloured by depth. Drops the
    /// visible set, which was made for the frames of another wireframe.
    pub fn upload_wires(&self, device: &wgpu::Device, scene: &mut SceneGpu, w: &WireDraw) {
        scene.all.upload_wires(device, "", w);
        scene.visible = None;
    }

    /// Uploads a visible set ([`crate::app::visible`]) into `scene`, tagged
    /// `generation`: its frames draw the set's spheres and cells instead of all of
    /// them, until [`SceneGpu::clear_visible`].
    pub fn upload_visible(
        &self,
        device: &wgpu::Device,
        scene: &mut SceneGpu,
        generation: u64,
        v: &crate::app::visible::VisibleDraw,
    ) {
        let mut set = DrawSet::upload(device, "visible ", &v.scene, &v.wires);
        set.traced = TracedGpu::upload(device, &self.traced_layout, v);
        scene.visible = Some((generation, set));
    }

    /// Uploads a ray's draw data (`None`: no ray selected).
    pub fn upload_ray(&self, device: &wgpu::Device, d: Option<&RayDraw>) -> RayGpu {
        make_ray_gpu(device, &self.frame_layout, &self.frame_buffer, d)
    }

    /// Uploads heatmap values (`size_px[0] * size_px[1]`, row-major, top row first).
    pub fn upload_heat(
        &self,
        device: &wgpu::Device,
        queue: &wgpu::Queue,
        values: &[f32],
        size_px: [u32; 2],
    ) -> HeatGpu {
        let size = wgpu::Extent3d {
            width: size_px[0].max(1),
            height: size_px[1].max(1),
            depth_or_array_layers: 1,
        };
        let n = (size.width * size.height) as usize;
        let mut data = values.to_vec();
        data.resize(n, 0.0);
        let tex = device.create_texture(&wgpu::TextureDescriptor {
            label: Some("heatmap"),
            size,
            mip_level_count: 1,
            sample_count: 1,
            dimension: wgpu::TextureDimension::D2,
            format: wgpu::TextureFormat::R32Float,
            usage: wgpu::TextureUsages::TEXTURE_BINDING | wgpu::TextureUsages::COPY_DST,
            view_formats: &[],
        });
        queue.write_texture(
            wgpu::TexelCopyTextureInfo {
                texture: &tex,
                mip_level: 0,
                origin: wgpu::Origin3d::ZERO,
                aspect: wgpu::TextureAspect::All,
            },
            bytemuck::cast_slice(&data),
            wgpu::TexelCopyBufferLayout {
                offset: 0,
                bytes_per_row: Some(size.width * 4),
                rows_per_image: Some(size.height),
            },
            size,
        );
        let view = tex.create_view(&Default::default());
        let bind_group = device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some("heatmap"),
            layout: &self.heat_layout,
            entries: &[wgpu::BindGroupEntry {
                binding: 0,
                resource: wgpu::BindingResource::TextureView(&view),
            }],
        });
        HeatGpu {
            bind_group,
            size_px: [size.width, size.height],
        }
    }

    /// Writes this frame's uniform.
    pub fn prepare(
        &self,
        queue: &wgpu::Queue,
        frame: &FrameParams,
        scene: Option<&SceneGpu>,
        ray: Option<&RayGpu>,
        heat: Option<&HeatGpu>,
    ) {
        let ray = ray.unwrap_or(&self.no_ray);
        let heat_size = heat.map(|h| h.size_px).unwrap_or([1, 1]);
        let light = LIGHT_DIR;
        let u = FrameUniform {
            clip_from_world: frame.clip_from_world.to_cols_array_2d(),
            world_from_clip: frame.clip_from_world.inverse().to_cols_array_2d(),
            eye_in_world: frame.eye_in_world.extend(0.0).to_array(),
            light_dir: [light.x, light.y, light.z, AMBIENT],
            viewport: [
                frame.size_px[0] as f32,
                frame.size_px[1] as f32,
                heat_size[0] as f32,
                heat_size[1] as f32,
            ],
            step: [
                frame.cursor,
                frame.current_leaf.unwrap_or(gpu_types::NONE),
                frame.cell_colour.code(),
                ray.n_s,
            ],
            heat: [
                frame.heat.map(|h| h.max).unwrap_or(1.0),
                frame.heat.map_or(ColourMap::Turbo, |h| h.map).code() as f32,
                frame.cell_alpha,
                scene.map(|s| s.max_occupancy as f32).unwrap_or(1.0),
            ],
            flags: [
                ray.selected as u32,
                scene.map(|s| s.max_depth).unwrap_or(0),
                frame.layers.only_tested(ray.selected) as u32,
                frame.layers.cells_recede(ray.selected) as u32,
            ],
        };
        queue.write_buffer(&self.frame_buffer, 0, bytemuck::bytes_of(&u));
        if let Some(b) = frame.pinned {
            let grow = b.extent().length() * 0.006;
            let copies: Vec<BoxInstance> = (0..PIN_COPIES)
                .map(|k| {
                    let g = glam::Vec3::splat(grow * k as f32);
                    BoxInstance {
                        min: (b.min - g).extend(0.0).to_array(),
                        max: (b.max + g).extend(0.0).to_array(),
                        ids: [gpu_types::NONE, 0, 0, palette::OUTLINE_PINNED],
                    }
                })
                .collect();
            queue.write_buffer(&self.pinned, 0, bytemuck::cast_slice(&copies));
        }
    }

    /// Records the 3D pass into `target`.
    pub fn draw(
        &self,
        encoder: &mut wgpu::CommandEncoder,
        target: &ViewTarget,
        frame: &FrameParams,
        scene: Option<&SceneGpu>,
        ray: Option<&RayGpu>,
        heat: Option<&HeatGpu>,
    ) {
        let ray = ray.unwrap_or(&self.no_ray);
        let [r, g, b] = frame.background;
        let mut pass = encoder.begin_render_pass(&wgpu::RenderPassDescriptor {
            label: Some("3d view"),
            color_attachments: &[Some(wgpu::RenderPassColorAttachment {
                view: target.msaa_view.as_ref().unwrap_or(&target.resolved_view),
                depth_slice: None,
                resolve_target: target.msaa_view.as_ref().map(|_| &target.resolved_view),
                ops: wgpu::Operations {
                    load: wgpu::LoadOp::Clear(wgpu::Color {
                        r: r as f64,
                        g: g as f64,
                        b: b as f64,
                        a: 1.0,
                    }),
                    store: if target.msaa_view.is_some() {
                        wgpu::StoreOp::Discard
                    } else {
                        wgpu::StoreOp::Store
                    },
                },
            })],
            depth_stencil_attachment: Some(wgpu::RenderPassDepthStencilAttachment {
                view: &target.depth_view,
                depth_ops: Some(wgpu::Operations {
                    load: wgpu::LoadOp::Clear(1.0),
                    store: wgpu::StoreOp::Discard,
                }),
                stencil_ops: None,
            }),
            timestamp_writes: None,
            occlusion_query_set: None,
            multiview_mask: None,
        });
        pass.set_bind_group(0, &ray.bind_group, &[]);
        let layers = frame.layers;
        match (frame.heat, heat) {
            (Some(_), Some(h)) => {
                pass.set_pipeline(&self.pipelines.heatmap);
                pass.set_bind_group(1, &h.bind_group, &[]);
                pass.draw(0..3, 0..1);
                pass.set_bind_group(0, &ray.bind_group, &[]);
            }
            _ => {
                if let (Some(s), true) = (scene, layers.objects) {
                    if let Some(t) = s.traced(frame.size_px) {
                        // Shaded where the engine found each sphere, not rasterised.
                        if t.spheres {
                            pass.set_pipeline(&self.pipelines.traced_spheres);
                            pass.set_bind_group(1, &t.group, &[]);
                            pass.draw(0..3, 0..1);
                        }
                    } else if let Some((buf, n)) = s.drawn().spheres.get() {
                        self.draw_indexed(&mut pass, &self.pipelines.spheres, buf, IMPOSTOR, 0..n);
                    }
                    if let Some((buf, n)) = s.drawn().mesh.get() {
                        draw_buffer(&mut pass, &self.pipelines.mesh, buf, 0..n, 0..1);
                    }
                }
            }
        }
        // Every leaf coloured by depth: the subdivision's split rectangles and lines
        // instead, the same edges once each rather than once per leaf that has them.
        let list = scene.map_or(CellList::None, |s| {
            CellList::of(
                layers.cells,
                frame.cell_colour,
                s.all.rects.n + s.all.lines.n > 0,
            )
        });
        let traced = scene
            .and_then(|s| s.traced(frame.size_px))
            .filter(|t| list != CellList::None && t.cells == Some((list, frame.cell_colour)));
        if let Some(t) = traced {
            // Shaded from the lines the visible set's job rasterised, not rasterised.
            pass.set_pipeline(&self.pipelines.traced_lines);
            pass.set_bind_group(1, &t.group, &[]);
            pass.draw(0..3, 0..1);
        } else if let Some(s) = scene {
            let set = s.drawn();
            match list {
                CellList::None => {}
                CellList::Wireframe => {
                    if let Some((buf, n)) = set.rects.get() {
                        self.draw_indexed(&mut pass, &self.pipelines.rect, buf, OUTLINE, 0..n);
                    }
                    if let Some((buf, n)) = set.lines.get() {
                        self.draw_indexed(&mut pass, &self.pipelines.wire, buf, SEGMENT, 0..n);
                    }
                }
                CellList::All | CellList::NonEmpty => {
                    let cells = if list == CellList::All {
                        &set.leaves_all
                    } else {
                        &set.leaves_nonempty
                    };
                    if let Some((buf, n)) = cells.get() {
                        self.draw_indexed(&mut pass, &self.pipelines.wire, buf, EDGES, 0..n);
                    }
                }
            }
        }
        // Each of the ray's layers on its own, as the View panel offers them.
        if ray.selected {
            if let Some(m) = ray.markers.as_ref().filter(|_| layers.ray) {
                self.draw_indexed(
                    &mut pass,
                    &self.pipelines.spheres,
                    m,
                    IMPOSTOR,
                    0..ray.n_markers,
                );
            }
            if let Some(v) = &ray.visited {
                if layers.visited_cells || layers.cells == CellFilter::Visited {
                    self.draw_indexed(&mut pass, &self.pipelines.wire, v, EDGES, 0..ray.n_visited);
                }
                if layers.visited_cells {
                    self.draw_indexed(&mut pass, &self.pipelines.fill, v, FACES, 0..ray.n_visited);
                }
            }
            if let Some(l) = ray.lines.as_ref().filter(|_| layers.ray) {
                draw_buffer(&mut pass, &self.pipelines.lines, l, 0..ray.n_lines, 0..1);
            }
            if let Some(v) = &ray.volumes {
                // Instance 0 is the intersection space; the rest are candidate spaces.
                let first = if layers.intersection_space { 0 } else { 1 };
                let last = if layers.candidate_space {
                    ray.n_volumes
                } else {
                    1
                };
                if first < last {
                    draw_buffer(&mut pass, &self.pipelines.volumes, v, 0..36, first..last);
                }
            }
        }
        if frame.pinned.is_some() {
            self.draw_indexed(
                &mut pass,
                &self.pipelines.wire,
                &self.pinned,
                EDGES,
                0..PIN_COPIES,
            );
        }
    }
}

impl Renderer {
    /// Draws the index range `indices` of [`INDICES`] × `instances` with `pipeline`,
    /// reading per-instance data from `buffer`.
    fn draw_indexed(
        &self,
        pass: &mut wgpu::RenderPass<'_>,
        pipeline: &wgpu::RenderPipeline,
        buffer: &wgpu::Buffer,
        indices: std::ops::Range<u32>,
        instances: std::ops::Range<u32>,
    ) {
        pass.set_pipeline(pipeline);
        pass.set_vertex_buffer(0, buffer.slice(..));
        pass.set_index_buffer(self.indices.slice(..), wgpu::IndexFormat::Uint16);
        pass.draw_indexed(indices, 0, instances);
    }
}

/// Draws `vertices` × `instances` with `pipeline`, reading vertex buffer slot 0 from `buffer`.
fn draw_buffer(
    pass: &mut wgpu::RenderPass<'_>,
    pipeline: &wgpu::RenderPipeline,
    buffer: &wgpu::Buffer,
    vertices: std::ops::Range<u32>,
    instances: std::ops::Range<u32>,
) {
    pass.set_pipeline(pipeline);
    pass.set_vertex_buffer(0, buffer.slice(..));
    pass.draw(vertices, instances);
}

fn make_ray_gpu(
    device: &wgpu::Device,
    frame_layout: &wgpu::BindGroupLayout,
    frame_buffer: &wgpu::Buffer,
    d: Option<&RayDraw>,
) -> RayGpu {
    let empty = RayDraw::default();
    let d_ref = d.unwrap_or(&empty);
    let storage_init = |label, xs: &[u32]| {
        let data = if xs.is_empty() {
            vec![0u32; 2]
        } else {
            xs.to_vec()
        };
        device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
            label: Some(label),
            contents: bytemuck::cast_slice(&data),
            usage: wgpu::BufferUsages::STORAGE,
        })
    };
    let state = storage_init("object state", &d_ref.object_state);
    let visit = storage_init("leaf visits", &d_ref.leaf_visit);
    let bind_group = device.create_bind_group(&wgpu::BindGroupDescriptor {
        label: Some("frame"),
        layout: frame_layout,
        entries: &[
            wgpu::BindGroupEntry {
                binding: 0,
                resource: frame_buffer.as_entire_binding(),
            },
            wgpu::BindGroupEntry {
                binding: 1,
                resource: state.as_entire_binding(),
            },
            wgpu::BindGroupEntry {
                binding: 2,
                resource: visit.as_entire_binding(),
            },
        ],
    });
    let v = wgpu::BufferUsages::VERTEX;
    RayGpu {
        bind_group,
        visited: buffer_init::<BoxInstance>(device, "visited", &d_ref.visited, v),
        n_visited: d_ref.visited.len() as u32,
        lines: buffer_init::<LineVertex>(device, "ray lines", &d_ref.lines, v),
        n_lines: d_ref.lines.len() as u32,
        markers: buffer_init::<SphereInstance>(device, "markers", &d_ref.markers, v),
        n_markers: d_ref.markers.len() as u32,
        volumes: buffer_init::<VolumeInstance>(device, "volumes", &d_ref.volumes, v),
        n_volumes: d_ref.volumes.len() as u32,
        n_s: d_ref.n_s,
        selected: d.is_some(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_light_is_its_direction_normalised() {
        let want = Vec3::new(0.4, 0.8, 0.45).normalize();
        assert!((LIGHT_DIR - want).abs().max_element() < 1e-6, "{want}");
        assert!((shade_factor(LIGHT_DIR) - 1.0).abs() < 1e-6);
        assert!((shade_factor(Vec3::new(0.0, 0.0, 0.0)) - AMBIENT).abs() < 1e-6);
    }
}
