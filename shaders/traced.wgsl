// The still frame of a visible set, shaded from what the engine found at each pixel
// (`app::visible::PixelMaps`): one full-screen pass for the spheres and one for the
// cell lines, instead of rasterising 10⁴–10⁵ impostors and lines. What depends only on
// the camera (the hit's brightness and depth, which lines pass in front of it) comes
// precomputed; what a frame may change (an object's colour by the selected ray and the
// step cursor, a cell's colour by the colour mode) is computed here by the functions
// the impostor and line shaders use.

// Per pixel, row-major from the top row: the object first hit there (NONE: none, or
// not a sphere), the bits of its brightness (`shade`'s factor) and of its depth.
@group(1) @binding(0) var<storage, read> sphere_at: array<vec4<u32>>;
// Per pixel (`app::visible::PieceMap`), eight 16-bit slots, two a word, the low half
// first: the number of cell lines drawn there, then the colour keys (depth or number of
// objects) of the last seven (`app::visible::LAYERS`), the most recent first.
@group(1) @binding(1) var<storage, read> cells_at: array<vec4<u32>>;

@vertex
fn vs_main(@builtin(vertex_index) vi: u32) -> ScreenOut {
    return screen_vertex(vi);
}

// The index of this fragment's pixel in the per-pixel arrays.
fn pixel_index(clip: vec4<f32>) -> u32 {
    return u32(clip.y) * u32(frame.viewport.x) + u32(clip.x);
}

@fragment
fn fs_main(in: ScreenOut) -> FragOut {
    let i = pixel_index(in.clip);
    if i >= arrayLength(&sphere_at) {
        discard;
    }
    let s = sphere_at[i];
    if s.x == NONE {
        discard;
    }
    return FragOut(vec4<f32>(object_colour(s.x) * bitcast<f32>(s.y), 1.0), bitcast<f32>(s.z));
}

// Slot `s` (1..8) of a pixel's line record `c`.
fn slot(c: vec4<u32>, s: u32) -> u32 {
    return (c[s / 2u] >> (16u * (s % 2u))) & 0xffffu;
}

// The colour of a line of colour key `key`: the cell's depth or its number of objects,
// `leaf_colour` reading the one its mode needs.
fn key_colour(key: u32) -> vec4<f32> {
    return cell_line_colour(NONE, key, key);
}

@fragment
fn fs_lines(in: ScreenOut) -> @location(0) vec4<f32> {
    let i = pixel_index(in.clip);
    if i >= arrayLength(&cells_at) {
        discard;
    }
    let c = cells_at[i];
    let count = c.x & 0xffffu;
    if count == 0u {
        discard;
    }
    if count == 1u {
        return key_colour(c.x >> 16u);
    }
    // The lines from the deepest kept one up, as one straight-alpha colour over the
    // target (premultiplied while blended). The deepest kept one stands for itself and
    // every line under it that was not kept.
    let kept = min(count, 7u);
    let deep = key_colour(slot(c, kept));
    let a = 1.0 - pow(1.0 - deep.a, f32(count - kept + 1u));
    var acc = vec4<f32>(deep.rgb * a, a);
    // Counted up, so that no count runs below zero in a lane that left early.
    for (var j = 1u; j < kept; j = j + 1u) {
        let l = key_colour(slot(c, kept - j));
        acc = vec4<f32>(l.rgb * l.a + acc.rgb * (1.0 - l.a), l.a + acc.a * (1.0 - l.a));
    }
    return vec4<f32>(acc.rgb / max(acc.a, 1e-6), acc.a);
}
