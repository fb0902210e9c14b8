// Flat-shaded triangle meshes (OBJ and NFF triangles and triangulated polygons).

struct MeshIn {
    @location(0) p_in_world: vec3<f32>,
    @location(1) normal: vec3<f32>,
    @location(2) object: u32,
};

struct MeshOut {
    @builtin(position) clip: vec4<f32>,
    @location(0) normal: vec3<f32>,
    @location(1) @interpolate(flat) colour: vec3<f32>,
};

@vertex
fn vs_main(v: MeshIn) -> MeshOut {
    var out: MeshOut;
    out.clip = frame.clip_from_world * vec4<f32>(v.p_in_world, 1.0);
    out.normal = v.normal;
    out.colour = object_colour(v.object);
    if !object_visible(v.object) {
        out.clip = vec4<f32>(0.0, 0.0, -2.0, 1.0);
    }
    return out;
}

@fragment
fn fs_main(in: MeshOut) -> @location(0) vec4<f32> {
    return vec4<f32>(shade(in.colour, normalize(in.normal)), 1.0);
}
