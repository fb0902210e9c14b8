// Sphere impostors: one camera-facing triangle per sphere (its inscribed circle is
// the sphere's silhouette), ray-cast per fragment.

struct SphereIn {
    @location(0) center_radius: vec4<f32>,
    @location(1) object: u32,
    @location(2) colour: u32,
};

struct SphereOut {
    @builtin(position) clip: vec4<f32>,
    @location(0) p_in_world: vec3<f32>,
    @location(1) @interpolate(flat) center_radius: vec4<f32>,
    @location(2) @interpolate(flat) colour: vec3<f32>,
};

@vertex
fn vs_main(@builtin(vertex_index) vi: u32, inst: SphereIn) -> SphereOut {
    // Drawn indexed: the 3 corners of an equilateral triangle whose inscribed circle
    // has radius 1.
    var corners = array<vec2<f32>, 3>(
        vec2<f32>(0.0, 2.0), vec2<f32>(-1.7320508, -1.0), vec2<f32>(1.7320508, -1.0),
    );
    var out: SphereOut;
    let c = inst.center_radius.xyz;
    let r = inst.center_radius.w;
    let to_eye = frame.eye_in_world.xyz - c;
    let d = length(to_eye);
    out.center_radius = inst.center_radius;
    out.colour = sphere_colour(inst.object, inst.colour);
    if d <= r * 1.0001 || r <= 0.0 || !object_visible(inst.object) {
        // The eye is inside the sphere: draw nothing.
        out.clip = vec4<f32>(0.0, 0.0, -2.0, 1.0);
        out.p_in_world = c;
        return out;
    }
    let w = to_eye / d;
    var up = vec3<f32>(0.0, 1.0, 0.0);
    if abs(w.y) > 0.99 {
        up = vec3<f32>(1.0, 0.0, 0.0);
    }
    let u = normalize(cross(up, w));
    let v = cross(w, u);
    // Radius of the silhouette cone where it crosses the plane through the centre.
    let half = r * d / sqrt(d * d - r * r);
    let k = corners[vi];
    let p = c + (u * k.x + v * k.y) * half;
    out.p_in_world = p;
    out.clip = frame.clip_from_world * vec4<f32>(p, 1.0);
    return out;
}

// What a sphere shows along the eye ray in direction `dir`: its shaded colour and the
// depth of the nearer hit, or no hit.
struct SphereFragment {
    hit: bool,
    colour: vec4<f32>,
    depth: f32,
};

fn sphere_fragment(center_radius: vec4<f32>, base: vec3<f32>, dir: vec3<f32>) -> SphereFragment {
    let eye = frame.eye_in_world.xyz;
    let c = center_radius.xyz;
    let r = center_radius.w;
    // Solve |eye + t dir - c|² = r² for the nearer root.
    let oc = eye - c;
    let b = dot(oc, dir);
    let disc = b * b - (dot(oc, oc) - r * r);
    var out: SphereFragment;
    out.hit = disc >= 0.0;
    let t = -b - sqrt(max(disc, 0.0));
    let hit = eye + dir * t;
    let n = normalize(hit - c);
    out.colour = vec4<f32>(shade(base, n), 1.0);
    out.depth = depth_of(hit);
    return out;
}

@fragment
fn fs_main(in: SphereOut) -> FragOut {
    let f = sphere_fragment(in.center_radius, in.colour, normalize(in.p_in_world - frame.eye_in_world.xyz));
    if !f.hit {
        discard;
    }
    return FragOut(f.colour, f.depth);
}
