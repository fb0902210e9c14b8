//! Plain-old-data types shared with the WGSL in `shaders/`. Each is `#[repr(C)]`,
//! `bytemuck::Pod` and a multiple of 16 bytes, with the padding spelled out as in the
//! shader structs.

use bytemuck::{Pod, Zeroable};

/// Marks "no object" in [`SphereInstance::object`] (the colour is used as given).
pub const NONE: u32 = u32::MAX;

/// Per-frame uniform; mirrors `Frame` in `shaders/common.wgsl`.
#[repr(C)]
#[derive(Clone, Copy, Debug, Pod, Zeroable)]
pub struct FrameUniform {
    /// World to clip space (wgpu depth range 0..1).
    pub clip_from_world: [[f32; 4]; 4],
    /// Clip to world space.
    pub world_from_clip: [[f32; 4]; 4],
    /// xyz: eye position; w: unused.
    pub eye_in_world: [f32; 4],
    /// xyz: direction towards the light; w: ambient term.
    pub light_dir: [f32; 4],
    /// x, y: viewport size in pixels; z, w: heatmap size.
    pub viewport: [f32; 4],
    /// x: events shown; y: leaf entered at the cursor; z: cell colour mode; w: n_s.
    pub step: [u32; 4],
    /// x: heatmap max; y: colour map; z: cell line alpha; w: largest leaf occupancy.
    pub heat: [f32; 4],
    /// x: a ray is selected; y: max leaf depth; z: only the tested objects are drawn;
    /// w: the other cells recede ([`Layers::cells_recede`](super::Layers::cells_recede)).
    pub flags: [u32; 4],
}

/// One sphere impostor.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq, Pod, Zeroable)]
pub struct SphereInstance {
    /// Centre (xyz) and radius (w).
    pub center_radius: [f32; 4],
    /// Object index, or [`NONE`] for a marker drawn in `colour`.
    pub object: u32,
    /// RGBA8 colour for markers.
    pub colour: u32,
    /// Padding to 32 bytes.
    pub _pad: [u32; 2],
}

/// One vertex of the flat-shaded triangle mesh.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq, Pod, Zeroable)]
pub struct MeshVertex {
    /// Position.
    pub p_in_world: [f32; 3],
    /// Face normal.
    pub normal: [f32; 3],
    /// Object index.
    pub object: u32,
    /// Padding to 32 bytes.
    pub _pad: u32,
}

/// One leaf cell box.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq, Pod, Zeroable)]
pub struct BoxInstance {
    /// Lower corner (xyz); w unused.
    pub min: [f32; 4],
    /// Upper corner (xyz); w unused.
    pub max: [f32; 4],
    /// x: leaf index; y: depth; z: number of objects; w: 1 for a visited-cell outline.
    pub ids: [u32; 4],
}

/// One vertex of a line list.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq, Pod, Zeroable)]
pub struct LineVertex {
    /// Position.
    pub p_in_world: [f32; 3],
    /// RGBA8 colour.
    pub colour: u32,
    /// Shown once the step cursor reaches this (event index + 1); 0 = always.
    pub event: u32,
    /// Padding to 32 bytes.
    pub _pad: [u32; 3],
}

/// One translucent SDF volume (candidate or intersection space).
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq, Pod, Zeroable)]
pub struct VolumeInstance {
    /// Kind 0: box centre; kind 1: segment start. w: radius r.
    pub a: [f32; 4],
    /// Kind 0: box half extents; kind 1: segment end.
    pub b: [f32; 4],
    /// x: RGBA8 colour; y: kind; z: revealing event index + 1; w: padding.
    pub ids: [u32; 4],
}

/// Packs straight-alpha RGBA (0..=255) into the `unpack4x8unorm` layout.
pub const fn rgba(r: u8, g: u8, b: u8, a: u8) -> u32 {
    (r as u32) | ((g as u32) << 8) | ((b as u32) << 16) | ((a as u32) << 24)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sizes_are_multiples_of_16() {
        assert_eq!(std::mem::size_of::<FrameUniform>(), 224);
        for s in [
            std::mem::size_of::<SphereInstance>(),
            std::mem::size_of::<MeshVertex>(),
            std::mem::size_of::<BoxInstance>(),
            std::mem::size_of::<LineVertex>(),
            std::mem::size_of::<VolumeInstance>(),
        ] {
            assert_eq!(s % 16, 0);
        }
    }
}
