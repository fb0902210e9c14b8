//! The 3D renderer, used both inside the eframe paint callback and offscreen.
//!
//! Long-lived resources (pipelines, the uniform buffer) live in [`Renderer`]; the static
//! draw data of a scene is uploaded once into a [`SceneGpu`] (its structure's wireframe
//! added when it arrives, [`Renderer::upload_wires`]), that of a selected ray into a
//! [`RayGpu`]; what changes every frame is a [`FrameParams`].

pub mod draw_data;
pub mod gpu_types;
pub mod offscreen;
pub mod palette;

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
];

/// The blit shader (standalone).
pub const BLIT_WGSL: &str = include_str!("../../../shaders/blit.wgsl");

/// The full source of a shader: the constants shared with Rust ([`palette::wgsl`]),
/// [`COMMON_WGSL`], then the file.
pub fn shader_source(body: &str) -> String {
    format!("{}\n{COMMON_WGSL}\n{body}", palette::wgsl())
}

/// Which leaves are drawn as wireframes.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub enum CellFilter {
    /// None.
    Off,
    /// Every leaf.
    All,
    /// Leaves holding objects.
    #[default]
    NonEmpty,
    /// Only the leaves the selected ray visits.
    Visited,
}

/// How leaf wireframes are coloured.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub enum CellColour {
    /// By depth in the tree.
    #[default]
    Depth,
    /// By the number of objects (log scale).
    Occupancy,
    /// By the order in which the selected ray visits them.
    VisitOrder,
}

/// Whether leaves shown as `cells` and coloured by `colour` are drawn as the
/// subdivision's wireframe ([`draw_data::WireDraw`]) instead of one box per leaf: every
/// leaf, by depth. The app and headless renders ask for the wireframe only then.
pub fn draws_wireframe(cells: CellFilter, colour: CellColour) -> bool {
    cells == CellFilter::All && colour == CellColour::Depth
}

/// The colour map of the heatmap.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub enum ColourMap {
    /// Google's Turbo.
    #[default]
    Turbo,
    /// Matplotlib's viridis.
    Viridis,
}

/// Which layers are drawn.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(default)]
pub struct Layers {
    /// Spheres and meshes.
    pub objects: bool,
    /// With a ray selected, draw only the objects it tested (so far).
    pub tested_only: bool,
    /// Leaf wireframes (see [`CellFilter`]).
    pub cells: CellFilter,
    /// Visited cells, filled and outlined in traversal order.
    pub visited_cells: bool,
    /// The selected ray with its markers.
    pub ray: bool,
    /// Candidate space of the visited non-empty cells.
    pub candidate_space: bool,
    /// Intersection space of the ray.
    pub intersection_space: bool,
}

impl Default for Layers {
    fn default() -> Self {
        Self {
            objects: true,
            tested_only: true,
            cells: CellFilter::NonEmpty,
            visited_cells: true,
            ray: true,
            candidate_space: true,
            intersection_space: true,
        }
    }
}

/// Heatmap display settings.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct HeatParams {
    /// Value shown at the top of the colour map; larger values saturate.
    pub max: f32,
    /// Colour map.
    pub map: ColourMap,
}

/// Everything that changes per frame.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FrameParams {
    /// World to clip space.
    pub clip_from_world: Mat4,
    /// Eye position.
    pub eye_in_world: Vec3,
    /// Viewport size in pixels.
    pub size_px: [u32; 2],
    /// Events shown (the step cursor).
    pub cursor: u32,
    /// The leaf entered at the cursor.
    pub current_leaf: Option<u32>,
    /// Layers.
    pub layers: Layers,
    /// Cell colouring.
    pub cell_colour: CellColour,
    /// Opacity of the leaf wireframes.
    pub cell_alpha: f32,
    /// Heatmap instead of the shaded objects.
    pub heat: Option<HeatParams>,
    /// Background colour (display-encoded RGB).
    pub background: [f32; 3],
}

impl FrameParams {
    /// A frame of `size_px` pixels seen by `camera` around `bounds` with the given
    /// aspect ratio: the whole record shown, the default layers and colours, no
    /// heatmap. Callers change what their view differs in.
    pub fn new(
        camera: &super::camera::OrbitCamera,
        bounds: &crate::engine::geom::Aabb,
        aspect: f32,
        size_px: [u32; 2],
    ) -> Self {
        Self {
            clip_from_world: camera.clip_from_world(aspect, bounds),
            eye_in_world: camera.eye_in_world(),
            size_px,
            cursor: 0,
            current_leaf: None,
            layers: Layers::default(),
            cell_colour: CellColour::default(),
            cell_alpha: 0.5,
            heat: None,
            background: BACKGROUND,
        }
    }
}

/// Background colour of the view (display-encoded RGB).
pub const BACKGROUND: [f32; 3] = [0.09, 0.10, 0.13];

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

/// A scene's static buffers.
pub struct SceneGpu {
    spheres: Option<wgpu::Buffer>,
    n_spheres: u32,
    mesh: Option<wgpu::Buffer>,
    n_mesh: u32,
    leaves_all: Option<wgpu::Buffer>,
    n_all: u32,
    leaves_nonempty: Option<wgpu::Buffer>,
    n_nonempty: u32,
    wire_rects: Option<wgpu::Buffer>,
    n_rects: u32,
    wire_lines: Option<wgpu::Buffer>,
    n_lines: u32,
    max_depth: u32,
    max_occupancy: u32,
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
    frame_buffer: wgpu::Buffer,
    frame_layout: wgpu::BindGroupLayout,
    heat_layout: wgpu::BindGroupLayout,
    spheres: wgpu::RenderPipeline,
    mesh: wgpu::RenderPipeline,
    wire: wgpu::RenderPipeline,
    rect: wgpu::RenderPipeline,
    fill: wgpu::RenderPipeline,
    lines: wgpu::RenderPipeline,
    volumes: wgpu::RenderPipeline,
    heatmap: wgpu::RenderPipeline,
    no_ray: RayGpu,
    /// The static index lists of the instanced primitives (see [`INDICES`]).
    indices: wgpu::Buffer,
    samples: u32,
}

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
const EDGES: std::ops::Range<u32> = 3..27;
const FACES: std::ops::Range<u32> = 27..63;
const SEGMENT: std::ops::Range<u32> = 63..65;
const OUTLINE: std::ops::Range<u32> = 65..73;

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

fn instance_layout(
    stride: usize,
    attributes: &'static [wgpu::VertexAttribute],
    step_mode: wgpu::VertexStepMode,
) -> wgpu::VertexBufferLayout<'static> {
    wgpu::VertexBufferLayout {
        array_stride: stride as u64,
        step_mode,
        attributes,
    }
}

const SPHERE_ATTRS: [wgpu::VertexAttribute; 3] =
    wgpu::vertex_attr_array![0 => Float32x4, 1 => Uint32, 2 => Uint32];
const MESH_ATTRS: [wgpu::VertexAttribute; 3] =
    wgpu::vertex_attr_array![0 => Float32x3, 1 => Float32x3, 2 => Uint32];
const BOX_ATTRS: [wgpu::VertexAttribute; 3] =
    wgpu::vertex_attr_array![0 => Float32x4, 1 => Float32x4, 2 => Uint32x4];
const LINE_ATTRS: [wgpu::VertexAttribute; 3] =
    wgpu::vertex_attr_array![0 => Float32x3, 1 => Uint32, 2 => Uint32];
const VOLUME_ATTRS: [wgpu::VertexAttribute; 3] =
    wgpu::vertex_attr_array![0 => Float32x4, 1 => Float32x4, 2 => Uint32x4];

struct PipelineSpec<'a> {
    label: &'a str,
    module: &'a wgpu::ShaderModule,
    vs: &'a str,
    buffers: &'a [Option<wgpu::VertexBufferLayout<'a>>],
    topology: wgpu::PrimitiveTopology,
    cull: Option<wgpu::Face>,
    depth_write: bool,
    blend: bool,
}

impl<'a> PipelineSpec<'a> {
    /// The common case: `vs_main` and `fs_main`, no vertex buffers, a triangle list with no
    /// culling, depth tested but not written, alpha blended. Specs override what differs.
    fn new(label: &'a str, module: &'a wgpu::ShaderModule) -> Self {
        Self {
            label,
            module,
            vs: "vs_main",
            buffers: &[],
            topology: wgpu::PrimitiveTopology::TriangleList,
            cull: None,
            depth_write: false,
            blend: true,
        }
    }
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
        let module = |name: &str| {
            let body = SHADERS
                .iter()
                .find(|(n, _)| *n == name)
                .map(|(_, s)| *s)
                .unwrap_or_default();
            device.create_shader_module(wgpu::ShaderModuleDescriptor {
                label: Some(name),
                source: wgpu::ShaderSource::Wgsl(shader_source(body).into()),
            })
        };
        let make = |spec: PipelineSpec, layout: &wgpu::PipelineLayout| {
            let blend = if spec.blend {
                Some(wgpu::BlendState::ALPHA_BLENDING)
            } else {
                None
            };
            device.create_render_pipeline(&wgpu::RenderPipelineDescriptor {
                label: Some(spec.label),
                layout: Some(layout),
                vertex: wgpu::VertexState {
                    module: spec.module,
                    entry_point: Some(spec.vs),
                    compilation_options: Default::default(),
                    buffers: spec.buffers,
                },
                primitive: wgpu::PrimitiveState {
                    topology: spec.topology,
                    cull_mode: spec.cull,
                    ..Default::default()
                },
                depth_stencil: Some(wgpu::DepthStencilState {
                    format: DEPTH_FORMAT,
                    depth_write_enabled: Some(spec.depth_write),
                    depth_compare: Some(wgpu::CompareFunction::LessEqual),
                    stencil: Default::default(),
                    bias: Default::default(),
                }),
                multisample: wgpu::MultisampleState {
                    count: samples,
                    ..Default::default()
                },
                fragment: Some(wgpu::FragmentState {
                    module: spec.module,
                    entry_point: Some("fs_main"),
                    compilation_options: Default::default(),
                    targets: &[Some(wgpu::ColorTargetState {
                        format: COLOUR_FORMAT,
                        blend,
                        write_mask: wgpu::ColorWrites::ALL,
                    })],
                }),
                multiview_mask: None,
                cache: None,
            })
        };
        let inst = wgpu::VertexStepMode::Instance;
        let vert = wgpu::VertexStepMode::Vertex;
        let sphere_mod = module("spheres.wgsl");
        let spheres = make(
            PipelineSpec {
                buffers: &[Some(instance_layout(
                    size_of::<SphereInstance>(),
                    &SPHERE_ATTRS,
                    inst,
                ))],
                depth_write: true,
                blend: false,
                ..PipelineSpec::new("spheres", &sphere_mod)
            },
            &layout,
        );
        let mesh_mod = module("mesh.wgsl");
        let mesh = make(
            PipelineSpec {
                buffers: &[Some(instance_layout(
                    size_of::<MeshVertex>(),
                    &MESH_ATTRS,
                    vert,
                ))],
                depth_write: true,
                blend: false,
                ..PipelineSpec::new("mesh", &mesh_mod)
            },
            &layout,
        );
        let box_mod = module("boxes.wgsl");
        let wire = make(
            PipelineSpec {
                vs: "vs_wire",
                buffers: &[Some(instance_layout(
                    size_of::<BoxInstance>(),
                    &BOX_ATTRS,
                    inst,
                ))],
                topology: wgpu::PrimitiveTopology::LineList,
                ..PipelineSpec::new("cell wireframes", &box_mod)
            },
            &layout,
        );
        let rect = make(
            PipelineSpec {
                vs: "vs_rect",
                buffers: &[Some(instance_layout(
                    size_of::<BoxInstance>(),
                    &BOX_ATTRS,
                    inst,
                ))],
                topology: wgpu::PrimitiveTopology::LineList,
                ..PipelineSpec::new("split rectangles", &box_mod)
            },
            &layout,
        );
        let fill = make(
            PipelineSpec {
                vs: "vs_fill",
                buffers: &[Some(instance_layout(
                    size_of::<BoxInstance>(),
                    &BOX_ATTRS,
                    inst,
                ))],
                ..PipelineSpec::new("visited cells", &box_mod)
            },
            &layout,
        );
        let line_mod = module("lines.wgsl");
        let lines = make(
            PipelineSpec {
                buffers: &[Some(instance_layout(
                    size_of::<LineVertex>(),
                    &LINE_ATTRS,
                    vert,
                ))],
                topology: wgpu::PrimitiveTopology::LineList,
                ..PipelineSpec::new("lines", &line_mod)
            },
            &layout,
        );
        let vol_mod = module("volumes.wgsl");
        let volumes = make(
            PipelineSpec {
                buffers: &[Some(instance_layout(
                    size_of::<VolumeInstance>(),
                    &VOLUME_ATTRS,
                    inst,
                ))],
                // Back faces only: the march runs from the eye (or the box) to them.
                cull: Some(wgpu::Face::Front),
                ..PipelineSpec::new("volumes", &vol_mod)
            },
            &layout,
        );
        let heat_mod = module("heatmap.wgsl");
        let heatmap = make(
            PipelineSpec {
                blend: false,
                ..PipelineSpec::new("heatmap", &heat_mod)
            },
            &heat_pipeline_layout,
        );
        let no_ray = make_ray_gpu(device, &frame_layout, &frame_buffer, None);
        let indices = device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
            label: Some("primitive indices"),
            contents: bytemuck::cast_slice(&INDICES),
            usage: wgpu::BufferUsages::INDEX,
        });
        Self {
            no_ray,
            indices,
            samples,
            frame_buffer,
            frame_layout,
            heat_layout,
            spheres,
            mesh,
            wire,
            rect,
            fill,
            lines,
            volumes,
            heatmap,
        }
    }

    /// Samples per pixel of the pipelines (and of the targets they draw into).
    pub fn samples(&self) -> u32 {
        self.samples
    }

    /// Uploads a scene's static draw data.
    pub fn upload_scene(&self, device: &wgpu::Device, d: &SceneDraw) -> SceneGpu {
        let v = wgpu::BufferUsages::VERTEX;
        SceneGpu {
            spheres: buffer_init::<SphereInstance>(device, "spheres", &d.spheres, v),
            n_spheres: d.spheres.len() as u32,
            mesh: buffer_init::<MeshVertex>(device, "mesh", &d.mesh, v),
            n_mesh: d.mesh.len() as u32,
            leaves_all: buffer_init::<BoxInstance>(device, "leaves", &d.leaves_all, v),
            n_all: d.leaves_all.len() as u32,
            leaves_nonempty: buffer_init::<BoxInstance>(
                device,
                "non-empty leaves",
                &d.leaves_nonempty,
                v,
            ),
            n_nonempty: d.leaves_nonempty.len() as u32,
            wire_rects: None,
            n_rects: 0,
            wire_lines: None,
            n_lines: 0,
            max_depth: d.max_depth,
            max_occupancy: d.max_occupancy,
        }
    }

    /// Uploads a subdivision's wireframe into `scene`, replacing any before: drawn
    /// instead of the leaf boxes when every leaf is shown coloured by depth.
    pub fn upload_wires(&self, device: &wgpu::Device, scene: &mut SceneGpu, w: &WireDraw) {
        let v = wgpu::BufferUsages::VERTEX;
        scene.wire_rects = buffer_init::<BoxInstance>(device, "split rectangles", &w.rects, v);
        scene.n_rects = w.rects.len() as u32;
        scene.wire_lines = buffer_init::<BoxInstance>(device, "wireframe lines", &w.lines, v);
        scene.n_lines = w.lines.len() as u32;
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
        let light = Vec3::new(0.4, 0.8, 0.45).normalize();
        let u = FrameUniform {
            clip_from_world: frame.clip_from_world.to_cols_array_2d(),
            world_from_clip: frame.clip_from_world.inverse().to_cols_array_2d(),
            eye_in_world: frame.eye_in_world.extend(0.0).to_array(),
            light_dir: [light.x, light.y, light.z, 0.35],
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
                (frame.layers.tested_only && ray.selected) as u32,
                0,
            ],
        };
        queue.write_buffer(&self.frame_buffer, 0, bytemuck::bytes_of(&u));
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
        let selected = ray.selected && layers.ray;
        match (frame.heat, heat) {
            (Some(_), Some(h)) => {
                pass.set_pipeline(&self.heatmap);
                pass.set_bind_group(1, &h.bind_group, &[]);
                pass.draw(0..3, 0..1);
                pass.set_bind_group(0, &ray.bind_group, &[]);
            }
            _ => {
                if let (Some(s), true) = (scene, layers.objects) {
                    if let Some(buf) = &s.spheres {
                        self.draw_indexed(&mut pass, &self.spheres, buf, IMPOSTOR, 0..s.n_spheres);
                    }
                    if let Some(buf) = &s.mesh {
                        draw_buffer(&mut pass, &self.mesh, buf, 0..s.n_mesh, 0..1);
                    }
                }
            }
        }
        // Every leaf coloured by depth: the subdivision's split rectangles and lines
        // instead, the same edges once each rather than once per leaf that has them.
        let split_wires = scene.filter(|s| {
            draws_wireframe(layers.cells, frame.cell_colour) && s.n_rects + s.n_lines > 0
        });
        if let Some(s) = split_wires {
            if let Some(buf) = &s.wire_rects {
                self.draw_indexed(&mut pass, &self.rect, buf, OUTLINE, 0..s.n_rects);
            }
            if let Some(buf) = &s.wire_lines {
                self.draw_indexed(&mut pass, &self.wire, buf, SEGMENT, 0..s.n_lines);
            }
        } else if let Some(s) = scene {
            let cells = match layers.cells {
                CellFilter::Off => None,
                CellFilter::All => s.leaves_all.as_ref().map(|b| (b, s.n_all)),
                CellFilter::NonEmpty => s.leaves_nonempty.as_ref().map(|b| (b, s.n_nonempty)),
                CellFilter::Visited => None,
            };
            if let Some((buf, n)) = cells {
                self.draw_indexed(&mut pass, &self.wire, buf, EDGES, 0..n);
            }
        }
        if selected {
            if let Some(m) = &ray.markers {
                self.draw_indexed(&mut pass, &self.spheres, m, IMPOSTOR, 0..ray.n_markers);
            }
            if let Some(v) = &ray.visited {
                if layers.visited_cells || layers.cells == CellFilter::Visited {
                    self.draw_indexed(&mut pass, &self.wire, v, EDGES, 0..ray.n_visited);
                }
                if layers.visited_cells {
                    self.draw_indexed(&mut pass, &self.fill, v, FACES, 0..ray.n_visited);
                }
            }
            if let Some(l) = &ray.lines {
                draw_buffer(&mut pass, &self.lines, l, 0..ray.n_lines, 0..1);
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
                    draw_buffer(&mut pass, &self.volumes, v, 0..36, first..last);
                }
            }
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

/// Copies a [`ViewTarget`] into another render pass (egui's).
pub struct Blitter {
    pipeline: wgpu::RenderPipeline,
    layout: wgpu::BindGroupLayout,
    sampler: wgpu::Sampler,
}

impl Blitter {
    /// A blitter that writes to `target_format`.
    pub fn new(device: &wgpu::Device, target_format: wgpu::TextureFormat) -> Self {
        let layout = device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
            label: Some("blit"),
            entries: &[
                wgpu::BindGroupLayoutEntry {
                    binding: 0,
                    visibility: wgpu::ShaderStages::FRAGMENT,
                    ty: wgpu::BindingType::Texture {
                        sample_type: wgpu::TextureSampleType::Float { filterable: true },
                        view_dimension: wgpu::TextureViewDimension::D2,
                        multisampled: false,
                    },
                    count: None,
                },
                wgpu::BindGroupLayoutEntry {
                    binding: 1,
                    visibility: wgpu::ShaderStages::FRAGMENT,
                    ty: wgpu::BindingType::Sampler(wgpu::SamplerBindingType::Filtering),
                    count: None,
                },
            ],
        });
        let pl = device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
            label: Some("blit"),
            bind_group_layouts: &[Some(&layout)],
            immediate_size: 0,
        });
        let module = device.create_shader_module(wgpu::ShaderModuleDescriptor {
            label: Some("blit.wgsl"),
            source: wgpu::ShaderSource::Wgsl(BLIT_WGSL.into()),
        });
        let pipeline = device.create_render_pipeline(&wgpu::RenderPipelineDescriptor {
            label: Some("blit"),
            layout: Some(&pl),
            vertex: wgpu::VertexState {
                module: &module,
                entry_point: Some("vs_main"),
                compilation_options: Default::default(),
                buffers: &[],
            },
            primitive: Default::default(),
            depth_stencil: None,
            multisample: Default::default(),
            fragment: Some(wgpu::FragmentState {
                module: &module,
                entry_point: Some(if target_format.is_srgb() {
                    "fs_srgb"
                } else {
                    "fs_main"
                }),
                compilation_options: Default::default(),
                targets: &[Some(target_format.into())],
            }),
            multiview_mask: None,
            cache: None,
        });
        let sampler = device.create_sampler(&wgpu::SamplerDescriptor {
            label: Some("blit"),
            mag_filter: wgpu::FilterMode::Linear,
            min_filter: wgpu::FilterMode::Linear,
            ..Default::default()
        });
        Self {
            pipeline,
            layout,
            sampler,
        }
    }

    /// A bind group that reads `target`.
    pub fn bind(&self, device: &wgpu::Device, target: &ViewTarget) -> wgpu::BindGroup {
        device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some("blit"),
            layout: &self.layout,
            entries: &[
                wgpu::BindGroupEntry {
                    binding: 0,
                    resource: wgpu::BindingResource::TextureView(&target.resolved_view),
                },
                wgpu::BindGroupEntry {
                    binding: 1,
                    resource: wgpu::BindingResource::Sampler(&self.sampler),
                },
            ],
        })
    }

    /// Draws the bound target over the current viewport.
    pub fn paint(&self, pass: &mut wgpu::RenderPass<'_>, bind_group: &wgpu::BindGroup) {
        pass.set_pipeline(&self.pipeline);
        pass.set_bind_group(0, bind_group, &[]);
        pass.draw(0..3, 0..1);
    }
}
