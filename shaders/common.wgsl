// Shared by every pass: the per-frame uniform and the per-ray storage buffers.
// Prepended to each shader in Rust (see src/app/render/mod.rs, `shader_source`), after
// the constants generated from src/app/render/palette.rs (NONE, OUTCOME_*, OBJECT_*,
// CELL_COLOUR_*, COLOUR_MAP_*, VOLUME_*, TURBO_*, VIRIDIS_*).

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
    // z: cell colour mode (CELL_COLOUR_*); w: leaves visited (n_s).
    step: vec4<u32>,
    // x: heatmap max; y: colour map (COLOUR_MAP_*, as a float); z: cell line alpha; w: largest leaf occupancy.
    heat: vec4<f32>,
    // x: 1 when a ray is selected; y: max leaf depth; z: 1 = draw only tested objects;
    // w: 1 = the other cells recede (a ray selected and one of its layers shown).
    flags: vec4<u32>,
};

@group(0) @binding(0) var<uniform> frame: Frame;
// Per object: 0 = not tested, else ((event index + 1) << OUTCOME_BITS) | outcome, the
// outcome being one of OUTCOME_MISSED, OUTCOME_BEYOND, OUTCOME_CLOSEST.
@group(0) @binding(1) var<storage, read> object_state: array<u32>;
// Per leaf, two words: (Leaf event index + 1, or 0 when not visited), visit ordinal (1-based).
@group(0) @binding(2) var<storage, read> leaf_visit: array<u32>;

fn turbo(x_in: f32) -> vec3<f32> {
    // Polynomial fit of Google's Turbo colour map (Mikhailov 2019).
    let x = clamp(x_in, 0.0, 1.0);
    let v4 = vec4<f32>(1.0, x, x * x, x * x * x);
    let v2 = v4.zw * v4.z;
    let r = dot(v4, TURBO_R_LO) + dot(v2, TURBO_R_HI);
    let g = dot(v4, TURBO_G_LO) + dot(v2, TURBO_G_HI);
    let b = dot(v4, TURBO_B_LO) + dot(v2, TURBO_B_HI);
    return clamp(vec3<f32>(r, g, b), vec3<f32>(0.0), vec3<f32>(1.0));
}

fn viridis(x_in: f32) -> vec3<f32> {
    // Polynomial fit of matplotlib's viridis (sRGB-encoded output).
    let t = clamp(x_in, 0.0, 1.0);
    return clamp(VIRIDIS_C0 + t * (VIRIDIS_C1 + t * (VIRIDIS_C2 + t * (VIRIDIS_C3 + t * (VIRIDIS_C4 + t * (VIRIDIS_C5 + t * VIRIDIS_C6))))), vec3<f32>(0.0), vec3<f32>(1.0));
}

fn colour_map(x: f32) -> vec3<f32> {
    if u32(frame.heat.y + 0.5) == COLOUR_MAP_VIRIDIS {
        return viridis(x);
    }
    return turbo(x);
}

// Base colour of an object given its per-ray test state and the step cursor.
fn object_colour(object: u32) -> vec3<f32> {
    if frame.flags.x == 0u || object == NONE || object >= arrayLength(&object_state) {
        return OBJECT_IDLE;
    }
    let s = object_state[object];
    if s == 0u || (s >> OUTCOME_BITS) > frame.step.x {
        // Not tested (yet): dimmed so that the tested ones stand out.
        return OBJECT_UNTESTED;
    }
    let outcome = s & OUTCOME_MASK;
    if outcome == OUTCOME_CLOSEST {
        return OBJECT_CLOSEST;
    } else if outcome == OUTCOME_BEYOND {
        return OBJECT_BEYOND;
    }
    return OBJECT_MISSED;
}

// False when only tested objects are drawn and this one is not (yet) tested.
fn object_visible(object: u32) -> bool {
    if frame.flags.z == 0u || object == NONE || object >= arrayLength(&object_state) {
        return true;
    }
    let s = object_state[object];
    return s != 0u && (s >> OUTCOME_BITS) <= frame.step.x;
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

// The colour of a sphere instance's object, or its own colour for a marker.
fn sphere_colour(object: u32, colour: u32) -> vec3<f32> {
    if object == NONE {
        return unpack_colour(colour).rgb;
    }
    return object_colour(object);
}

// Colour and depth of a fragment that writes its depth.
struct FragOut {
    @location(0) colour: vec4<f32>,
    @builtin(frag_depth) depth: f32,
};

fn depth_colour(depth: u32) -> vec3<f32> {
    let max_depth = max(f32(frame.flags.y), 1.0);
    return turbo(0.1 + 0.8 * f32(depth) / max_depth);
}

// The colour of a leaf by the chosen mode, and whether it is drawn at all.
fn leaf_colour(leaf: u32, depth: u32, objects: u32) -> vec4<f32> {
    let mode = frame.step.z;
    let alpha = frame.heat.z;
    if mode == CELL_COLOUR_OCCUPANCY {
        if objects == 0u {
            return vec4<f32>(0.45, 0.45, 0.5, alpha * 0.5);
        }
        let x = log2(f32(objects) + 1.0) / log2(max(frame.heat.w, 1.0) + 1.0);
        return vec4<f32>(viridis(0.15 + 0.85 * x), alpha);
    } else if mode == CELL_COLOUR_VISIT_ORDER {
        let i = leaf * 2u;
        if i + 1u < arrayLength(&leaf_visit) {
            let e = leaf_visit[i];
            if e != 0u && e <= frame.step.x {
                let ord = f32(leaf_visit[i + 1u]);
                return vec4<f32>(turbo(ord / max(f32(frame.step.w), 1.0)), 1.0);
            }
        }
        return vec4<f32>(0.5, 0.5, 0.55, alpha * 0.4);
    }
    return vec4<f32>(depth_colour(depth), alpha);
}

// The colour of a scene cell's line (not a visited-cell or pinned outline): by the
// colour mode, receding while a ray's layers read first (`Layers::cells_recede`).
fn cell_line_colour(leaf: u32, depth: u32, objects: u32) -> vec4<f32> {
    var c = leaf_colour(leaf, depth, objects);
    if frame.flags.w == 1u {
        c.a = c.a * RECEDING_CELL_ALPHA;
    }
    return c;
}

// A full-screen pass's vertex `vi` of 3: one triangle that covers the viewport, at the
// near plane (it passes every depth test).
struct ScreenOut {
    @builtin(position) clip: vec4<f32>,
};

fn screen_vertex(vi: u32) -> ScreenOut {
    let uv = vec2<f32>(f32((vi << 1u) & 2u), f32(vi & 2u));
    return ScreenOut(vec4<f32>(uv * 2.0 - 1.0, 0.0, 1.0));
}
