// The traversal-counter heatmap: one value per camera ray, mapped to a colour.

@group(1) @binding(0) var heat_values: texture_2d<f32>;

@vertex
fn vs_main(@builtin(vertex_index) vi: u32) -> ScreenOut {
    return screen_vertex(vi);
}

@fragment
fn fs_main(in: ScreenOut) -> @location(0) vec4<f32> {
    let size = vec2<f32>(textureDimensions(heat_values));
    let px = clamp(vec2<i32>(in.clip.xy / frame.viewport.xy * size), vec2<i32>(0), vec2<i32>(size) - 1);
    let v = textureLoad(heat_values, px, 0).r;
    let x = v / max(frame.heat.x, 1e-6);
    return vec4<f32>(colour_map(x), 1.0);
}
