// Shared by every pass: the per-frame uniform and the per-ray storage buffers.
// Prepended to each shader in Rust (see src/app/render/mod.rs, `shader_source`).

// Mirrors `FrameUniform` in src/app/render/gpu_types.rs (16-byte aligned, same padding).
struct Frame {
    clip_from_world: mat4x4<f32>,
    world_from_clip: mat4x4<f32>,
    // xyz: eye position in world space; w: unused.
    eye_in_world: vec4<f32>,
    // xyz: direction towards the light; w: ambient term.
    light_dir: vec4<f32>,
    // x, y: viewport size in pixels; z, w: heatmap texture size.
    viewport: vec4<f32>,
    // x: events shown (the step cursor); y: leaf entered at the cursor (or NONE);
    // z: cell colour mode (0 depth, 1 occupancy, 2 visit order); w: leaves visited (n_s).
    step: vec4<u32>,
    // x: heatmap max; y: colour map (0 turbo, 1 viridis); z: cell line alpha; w: largest leaf occupancy.
    heat: vec4<f32>,
    // x: 1 when a ray is selected; y: max leaf depth; z: 1 = draw only tested objects; w: unused.
    flags: vec4<u32>,
};

@group(0) @binding(0) var<uniform> frame: Frame;
// Per object: 0 = not tested, else ((event index + 1) << 2) | outcome, where outcome
// 1 = tested and missed, 2 = intersected but not the closest, 3 = the closest hit.
@group(0) @binding(1) var<storage, read> object_state: array<u32>;
// Per leaf, two words: (Leaf event index + 1, or 0 when not visited), visit ordinal (1-based).
@group(0) @binding(2) var<storage, read> leaf_visit: array<u32>;

const NONE: u32 = 0xffffffffu;

fn turbo(x_in: f32) -> vec3<f32> {
    // Polynomial fit of Google's Turbo colour map (Mikhailov 2019).
    let x = clamp(x_in, 0.0, 1.0);
    let v4 = vec4<f32>(1.0, x, x * x, x * x * x);
    let v2 = v4.zw * v4.z;
    let r = dot(v4, vec4<f32>(0.13572138, 4.61539260, -42.66032258, 132.13108234)) + dot(v2, vec2<f32>(-152.94239396, 59.28637943));
    let g = dot(v4, vec4<f32>(0.09140261, 2.19418839, 4.84296658, -14.18503333)) + dot(v2, vec2<f32>(4.27729857, 2.82956604));
    let b = dot(v4, vec4<f32>(0.10667330, 12.64194608, -60.58204836, 110.36276771)) + dot(v2, vec2<f32>(-89.90310912, 27.34824973));
    return clamp(vec3<f32>(r, g, b), vec3<f32>(0.0), vec3<f32>(1.0));
}

fn viridis(x_in: f32) -> vec3<f32> {
    // Polynomial fit of matplotlib's viridis (sRGB-encoded output).
    let t = clamp(x_in, 0.0, 1.0);
    let c0 = vec3<f32>(0.2777273272234177, 0.005407344544966578, 0.3340998053353061);
    let c1 = vec3<f32>(0.1050930431085774, 1.404613529898575, 1.384590162594685);
    let c2 = vec3<f32>(-0.3308618287255563, 0.214847559468213, 0.09509516302823659);
    let c3 = vec3<f32>(-4.634230498983486, -5.799100973351585, -19.33244095627987);
    let c4 = vec3<f32>(6.228269936347081, 14.17993336680509, 56.69055260068105);
    let c5 = vec3<f32>(4.776384997670288, -13.74514537774601, -65.35303263337234);
    let c6 = vec3<f32>(-5.435455855934631, 4.645852612178535, 26.3124352495832);
    return clamp(c0 + t * (c1 + t * (c2 + t * (c3 + t * (c4 + t * (c5 + t * c6))))), vec3<f32>(0.0), vec3<f32>(1.0));
}

fn colour_map(x: f32) -> vec3<f32> {
    if frame.heat.y > 0.5 {
        return viridis(x);
    }
    return turbo(x);
}

// Base colour of an object given its per-ray test state and the step cursor.
fn object_colour(object: u32) -> vec3<f32> {
    let untested = vec3<f32>(0.72, 0.74, 0.78);
    if frame.flags.x == 0u || object == NONE || object >= arrayLength(&object_state) {
        return untested;
    }
    let s = object_state[object];
    if s == 0u || (s >> 2u) > frame.step.x {
        // Not tested (yet): dimmed so that the tested ones stand out.
        return vec3<f32>(0.55, 0.57, 0.62);
    }
    let outcome = s & 3u;
    if outcome == 3u {
        return vec3<f32>(0.15, 0.85, 0.25); // the closest hit
    } else if outcome == 2u {
        return vec3<f32>(0.95, 0.75, 0.1); // intersected, not the closest
    }
    return vec3<f32>(0.95, 0.25, 0.2); // tested and missed
}

// False when only tested objects are drawn and this one is not (yet) tested.
fn object_visible(object: u32) -> bool {
    if frame.flags.z == 0u || object == NONE || object >= arrayLength(&object_state) {
        return true;
    }
    let s = object_state[object];
    return s != 0u && (s >> 2u) <= frame.step.x;
}

fn shade(base: vec3<f32>, normal: vec3<f32>) -> vec3<f32> {
    let l = normalize(frame.light_dir.xyz);
    let diffuse = abs(dot(normal, l));
    return base * (frame.light_dir.w + (1.0 - frame.light_dir.w) * diffuse);
}

fn unpack_colour(c: u32) -> vec4<f32> {
    return unpack4x8unorm(c);
}

fn depth_of(p_in_world: vec3<f32>) -> f32 {
    let c = frame.clip_from_world * vec4<f32>(p_in_world, 1.0);
    return c.z / c.w;
}

// The box corner (bit 0: upper x, bit 1: upper y, bit 2: upper z) of vertex `vi` when a
// box is drawn as 12 triangles, two per face, faces -x +x -y +y -z +z.
fn box_fill_corner(vi: u32) -> u32 {
    var tris = array<u32, 36>(
        0u, 4u, 6u, 0u, 6u, 2u,
        1u, 3u, 7u, 1u, 7u, 5u,
        0u, 1u, 5u, 0u, 5u, 4u,
        2u, 6u, 7u, 2u, 7u, 3u,
        0u, 2u, 3u, 0u, 3u, 1u,
        4u, 5u, 7u, 4u, 7u, 6u,
    );
    return tris[vi];
}
