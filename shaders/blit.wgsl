// standalone: common.wgsl is not prepended to this file.
// Copies the 3D view's colour target into egui's render pass.

@group(0) @binding(0) var view_colour: texture_2d<f32>;
@group(0) @binding(1) var view_sampler: sampler;

struct BlitOut {
    @builtin(position) clip: vec4<f32>,
    @location(0) uv: vec2<f32>,
};

@vertex
fn vs_main(@builtin(vertex_index) vi: u32) -> BlitOut {
    let uv = vec2<f32>(f32((vi << 1u) & 2u), f32(vi & 2u));
    var out: BlitOut;
    out.clip = vec4<f32>(uv * 2.0 - 1.0, 0.0, 1.0);
    out.uv = vec2<f32>(uv.x, 1.0 - uv.y);
    return out;
}

// The view target holds display (sRGB-encoded) values; a non-sRGB target takes them as they are.
@fragment
fn fs_main(in: BlitOut) -> @location(0) vec4<f32> {
    return textureSample(view_colour, view_sampler, in.uv);
}

// An sRGB target re-encodes on write, so decode first.
@fragment
fn fs_srgb(in: BlitOut) -> @location(0) vec4<f32> {
    let c = textureSample(view_colour, view_sampler, in.uv);
    let lo = c.rgb / 12.92;
    let hi = pow((c.rgb + 0.055) / 1.055, vec3<f32>(2.4));
    return vec4<f32>(select(hi, lo, c.rgb <= vec3<f32>(0.04045)), c.a);
}
