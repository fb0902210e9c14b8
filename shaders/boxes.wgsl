// Leaf cells as instanced boxes over their 8 corners, drawn indexed: wireframe (line
// list, 24 indices) or translucent fill (triangle list, 36 indices) for the cells the
// selected ray visits; a subdivision's split rectangles (8 indices over 4 corners) and
// segments (corners 0 and 7) as the same instances.

struct BoxIn {
    @location(0) min_leaf: vec4<f32>,
    @location(1) max_depth: vec4<f32>,
    @location(2) ids: vec4<u32>,
};

struct BoxOut {
    @builtin(position) clip: vec4<f32>,
    @location(0) colour: vec4<f32>,
};

fn corner(bmin: vec3<f32>, bmax: vec3<f32>, i: u32) -> vec3<f32> {
    return vec3<f32>(
        select(bmin.x, bmax.x, (i & 1u) != 0u),
        select(bmin.y, bmax.y, (i & 2u) != 0u),
        select(bmin.z, bmax.z, (i & 4u) != 0u),
    );
}

// Screen-space size in pixels of a box's diagonal (0 when it crosses the eye plane it counts as big).
fn box_px(bmin: vec3<f32>, bmax: vec3<f32>) -> f32 {
    let a = frame.clip_from_world * vec4<f32>(bmin, 1.0);
    let b = frame.clip_from_world * vec4<f32>(bmax, 1.0);
    if a.w <= 0.0 || b.w <= 0.0 {
        return 1e9;
    }
    let d = (a.xy / a.w - b.xy / b.w) * 0.5 * frame.viewport.xy;
    return length(d);
}

// One corner (bit 0 = x, bit 1 = y, bit 2 = z) of a wireframe box, coloured.
fn wire_vertex(inst: BoxIn, vi: u32) -> BoxOut {
    let leaf = inst.ids.x;
    let p = corner(inst.min_leaf.xyz, inst.max_depth.xyz, vi);
    var out: BoxOut;
    out.clip = frame.clip_from_world * vec4<f32>(p, 1.0);
    // With a ray selected and shown, the other cells recede so that its visited cells,
    // candidate space and capsule read first (`Layers::cells_recede`); the outlines
    // (ids.w 1 and OUTLINE_PINNED) set their own colours below.
    out.colour = cell_line_colour(leaf, inst.ids.y, inst.ids.z);
    // Skip boxes under about a pixel and a half on screen: with 10⁵ leaves, line setup in a
    // CPU rasteriser dominates the frame and such boxes only add noise.
    if inst.ids.w == 0u && box_px(inst.min_leaf.xyz, inst.max_depth.xyz) < 1.5 {
        out.clip = vec4<f32>(0.0, 0.0, -2.0, 1.0);
    }
    // ids.w = 1: a visited-cell outline, which is shown once the step cursor reaches it.
    if inst.ids.w == 1u {
        let e = leaf_visit[leaf * 2u];
        if e == 0u || e > frame.step.x {
            out.clip = vec4<f32>(0.0, 0.0, -2.0, 1.0);
        }
        let ord = f32(leaf_visit[leaf * 2u + 1u]);
        out.colour = vec4<f32>(turbo(ord / max(f32(frame.step.w), 1.0)), 1.0);
        if leaf == frame.step.y {
            out.colour = vec4<f32>(1.0, 1.0, 1.0, 1.0);
        }
    }
    // The cell pinned in the inspector: always drawn, never receding.
    if inst.ids.w == OUTLINE_PINNED {
        out.colour = vec4<f32>(PINNED_CELL, 1.0);
    }
    return out;
}

@vertex
fn vs_wire(@builtin(vertex_index) vi: u32, inst: BoxIn) -> BoxOut {
    // Drawn indexed: `vi` is the corner; the renderer's index list pairs corners into
    // the 12 edges (or, for a segment stored as a box, joins corners 0 and 7).
    return wire_vertex(inst, vi);
}

// A split rectangle (a box flat along one axis), drawn indexed over its 4 corners:
// `vi` bit 0 selects the upper end of the axis after the flat one, bit 1 of the next.
@vertex
fn vs_rect(@builtin(vertex_index) vi: u32, inst: BoxIn) -> BoxOut {
    let ext = inst.max_depth.xyz - inst.min_leaf.xyz;
    var flat = 2u;
    if ext.x == 0.0 {
        flat = 0u;
    } else if ext.y == 0.0 {
        flat = 1u;
    }
    let u = (flat + 1u) % 3u;
    let v = (flat + 2u) % 3u;
    return wire_vertex(inst, ((vi & 1u) << u) | (((vi >> 1u) & 1u) << v));
}

@vertex
fn vs_fill(@builtin(vertex_index) vi: u32, inst: BoxIn) -> BoxOut {
    let leaf = inst.ids.x;
    // Drawn indexed: `vi` is the corner; the index list makes the 12 triangles.
    let p = corner(inst.min_leaf.xyz, inst.max_depth.xyz, vi);
    var out: BoxOut;
    out.clip = frame.clip_from_world * vec4<f32>(p, 1.0);
    let e = leaf_visit[leaf * 2u];
    let ord = f32(leaf_visit[leaf * 2u + 1u]);
    var a = 0.10;
    if leaf == frame.step.y {
        a = 0.28;
    }
    out.colour = vec4<f32>(turbo(ord / max(f32(frame.step.w), 1.0)), a);
    if e == 0u || e > frame.step.x {
        out.clip = vec4<f32>(0.0, 0.0, -2.0, 1.0);
    }
    return out;
}

@fragment
fn fs_main(in: BoxOut) -> @location(0) vec4<f32> {
    return in.colour;
}
