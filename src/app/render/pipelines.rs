//! The render pipelines of the 3D view, one per primitive, over one shared layout.

use super::*;

pub(super) fn instance_layout(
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

pub(super) const SPHERE_ATTRS: [wgpu::VertexAttribute; 3] =
    wgpu::vertex_attr_array![0 => Float32x4, 1 => Uint32, 2 => Uint32];
pub(super) const MESH_ATTRS: [wgpu::VertexAttribute; 3] =
    wgpu::vertex_attr_array![0 => Float32x3, 1 => Float32x3, 2 => Uint32];
pub(super) const BOX_ATTRS: [wgpu::VertexAttribute; 3] =
    wgpu::vertex_attr_array![0 => Float32x4, 1 => Float32x4, 2 => Uint32x4];
pub(super) const LINE_ATTRS: [wgpu::VertexAttribute; 3] =
    wgpu::vertex_attr_array![0 => Float32x3, 1 => Uint32, 2 => Uint32];
pub(super) const VOLUME_ATTRS: [wgpu::VertexAttribute; 3] =
    wgpu::vertex_attr_array![0 => Float32x4, 1 => Float32x4, 2 => Uint32x4];

pub(super) struct PipelineSpec<'a> {
    pub(super) label: &'a str,
    pub(super) module: &'a wgpu::ShaderModule,
    pub(super) vs: &'a str,
    pub(super) fs: &'a str,
    pub(super) buffers: &'a [Option<wgpu::VertexBufferLayout<'a>>],
    pub(super) topology: wgpu::PrimitiveTopology,
    pub(super) cull: Option<wgpu::Face>,
    pub(super) depth_write: bool,
    pub(super) blend: bool,
}

impl<'a> PipelineSpec<'a> {
    /// The common case: `vs_main` and `fs_main`, no vertex buffers, a triangle list with no
    /// culling, depth tested but not written, alpha blended. Specs override what differs.
    pub(super) fn new(label: &'a str, module: &'a wgpu::ShaderModule) -> Self {
        Self {
            label,
            module,
            vs: "vs_main",
            fs: "fs_main",
            buffers: &[],
            topology: wgpu::PrimitiveTopology::TriangleList,
            cull: None,
            depth_write: false,
            blend: true,
        }
    }
}

/// One pipeline per primitive the view draws.
pub(super) struct Pipelines {
    pub(super) spheres: wgpu::RenderPipeline,
    pub(super) mesh: wgpu::RenderPipeline,
    pub(super) wire: wgpu::RenderPipeline,
    pub(super) rect: wgpu::RenderPipeline,
    pub(super) fill: wgpu::RenderPipeline,
    pub(super) lines: wgpu::RenderPipeline,
    pub(super) volumes: wgpu::RenderPipeline,
    pub(super) heatmap: wgpu::RenderPipeline,
    /// A visible set's spheres from its pixel map (`traced.wgsl`).
    pub(super) traced_spheres: wgpu::RenderPipeline,
    /// A visible set's cell lines from its pixel map.
    pub(super) traced_lines: wgpu::RenderPipeline,
}

impl Pipelines {
    /// Compiles the shaders and builds every pipeline for `samples` samples per pixel,
    /// over `layout` (the frame bind group), `heat_pipeline_layout` (frame and heat
    /// texture) and `traced_layout` (frame and a visible set's pixel maps).
    pub(super) fn new(
        device: &wgpu::Device,
        samples: u32,
        layout: &wgpu::PipelineLayout,
        heat_pipeline_layout: &wgpu::PipelineLayout,
        traced_layout: &wgpu::PipelineLayout,
    ) -> Self {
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
                    entry_point: Some(spec.fs),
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
            layout,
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
            layout,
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
            layout,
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
            layout,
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
            layout,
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
            layout,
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
            layout,
        );
        let heat_mod = module("heatmap.wgsl");
        let heatmap = make(
            PipelineSpec {
                blend: false,
                ..PipelineSpec::new("heatmap", &heat_mod)
            },
            heat_pipeline_layout,
        );
        let traced_mod = module("traced.wgsl");
        let traced_spheres = make(
            PipelineSpec {
                depth_write: true,
                blend: false,
                ..PipelineSpec::new("traced spheres", &traced_mod)
            },
            traced_layout,
        );
        let traced_lines = make(
            PipelineSpec {
                fs: "fs_lines",
                ..PipelineSpec::new("traced cell lines", &traced_mod)
            },
            traced_layout,
        );
        Self {
            traced_spheres,
            traced_lines,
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
}
