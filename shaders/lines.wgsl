// Coloured line segments (the selected ray, its per-cell pieces, the axes).

struct LineIn {
    @location(0) p_in_world: vec3<f32>,
    @location(1) colour: u32,
    // Shown once the step cursor has passed this event index (0 = always).
    @location(2) event: u32,
};

struct LineOut {
    @builtin(position) clip: vec4<f32>,
    @location(0) colour: vec4<f32>,
};

@vertex
fn vs_main(v: LineIn) -> LineOut {
    var out: LineOut;
    out.clip = frame.clip_from_world * vec4<f32>(v.p_in_world, 1.0);
    out.colour = unpack_colour(v.colour);
    if v.event > frame.step.x {
        out.clip = vec4<f32>(0.0, 0.0, -2.0, 1.0);
    }
    return out;
}

@fragment
fn fs_main(in: LineOut) -> @location(0) vec4<f32> {
    return in.colour;
}
