// Translucent SDF volumes, sphere-traced inside their bounding boxes:
// kind VOLUME_CANDIDATE = candidate space of a cell (box ⊕ ball of radius r, a rounded box),
// kind VOLUME_INTERSECTION = intersection space of the ray (capsule of radius r around the segment).

struct VolumeIn {
    // kind 0: box centre; kind 1: segment start. w: radius r.
    @location(0) a: vec4<f32>,
    // kind 0: box half extents; kind 1: segment end. w: unused.
    @location(1) b: vec4<f32>,
    // x: rgba8 colour; y: kind; z: event index that reveals it; w: unused.
    @location(2) ids: vec4<u32>,
};

struct VolumeOut {
    @builtin(position) clip: vec4<f32>,
    @location(0) p_in_world: vec3<f32>,
    @location(1) @interpolate(flat) a: vec4<f32>,
    @location(2) @interpolate(flat) b: vec4<f32>,
    @location(3) @interpolate(flat) ids: vec4<u32>,
};

fn bounds_min(a: vec4<f32>, b: vec4<f32>, kind: u32) -> vec3<f32> {
    if kind == VOLUME_CANDIDATE {
        return a.xyz - b.xyz - vec3<f32>(a.w);
    }
    return min(a.xyz, b.xyz) - vec3<f32>(a.w);
}

fn bounds_max(a: vec4<f32>, b: vec4<f32>, kind: u32) -> vec3<f32> {
    if kind == VOLUME_CANDIDATE {
        return a.xyz + b.xyz + vec3<f32>(a.w);
    }
    return max(a.xyz, b.xyz) + vec3<f32>(a.w);
}

fn sdf(p: vec3<f32>, a: vec4<f32>, b: vec4<f32>, kind: u32) -> f32 {
    if kind == VOLUME_CANDIDATE {
        // Distance to the box, minus r: the Minkowski sum with a ball.
        let q = abs(p - a.xyz) - b.xyz;
        return length(max(q, vec3<f32>(0.0))) + min(max(q.x, max(q.y, q.z)), 0.0) - a.w;
    }
    let pa = p - a.xyz;
    let ba = b.xyz - a.xyz;
    let h = clamp(dot(pa, ba) / max(dot(ba, ba), 1e-20), 0.0, 1.0);
    return length(pa - ba * h) - a.w;
}

@vertex
fn vs_main(@builtin(vertex_index) vi: u32, inst: VolumeIn) -> VolumeOut {
    let kind = inst.ids.y;
    let lo = bounds_min(inst.a, inst.b, kind);
    let hi = bounds_max(inst.a, inst.b, kind);
    let i = box_fill_corner(vi);
    let p = vec3<f32>(
        select(lo.x, hi.x, (i & 1u) != 0u),
        select(lo.y, hi.y, (i & 2u) != 0u),
        select(lo.z, hi.z, (i & 4u) != 0u),
    );
    var out: VolumeOut;
    out.p_in_world = p;
    out.clip = frame.clip_from_world * vec4<f32>(p, 1.0);
    out.a = inst.a;
    out.b = inst.b;
    out.ids = inst.ids;
    if inst.ids.z > frame.step.x {
        out.clip = vec4<f32>(0.0, 0.0, -2.0, 1.0);
    }
    return out;
}

@fragment
fn fs_main(in: VolumeOut) -> FragOut {
    let eye = frame.eye_in_world.xyz;
    let to_p = in.p_in_world - eye;
    // The rasterised face is a back face, so the march ends here.
    let t_far = length(to_p);
    let dir = to_p / t_far;
    let kind = in.ids.y;
    let lo = bounds_min(in.a, in.b, kind);
    let hi = bounds_max(in.a, in.b, kind);
    // Enter the bounding box (slab test), or start at the eye when inside it.
    let inv = 1.0 / dir;
    let t0 = (lo - eye) * inv;
    let t1 = (hi - eye) * inv;
    let tmin = min(t0, t1);
    var t = max(max(max(tmin.x, tmin.y), tmin.z), 0.0);
    let eps = 1e-4 * max(in.a.w, 1e-3);
    var hit = false;
    for (var i = 0; i < 64; i = i + 1) {
        let d = sdf(eye + dir * t, in.a, in.b, kind);
        if d < eps * (1.0 + t) {
            hit = true;
            break;
        }
        t = t + d;
        if t > t_far {
            break;
        }
    }
    if !hit {
        discard;
    }
    let p = eye + dir * t;
    // Normal from central differences of the SDF.
    let h = max(in.a.w, 1e-3) * 1e-3;
    let n = normalize(vec3<f32>(
        sdf(p + vec3<f32>(h, 0.0, 0.0), in.a, in.b, kind) - sdf(p - vec3<f32>(h, 0.0, 0.0), in.a, in.b, kind),
        sdf(p + vec3<f32>(0.0, h, 0.0), in.a, in.b, kind) - sdf(p - vec3<f32>(0.0, h, 0.0), in.a, in.b, kind),
        sdf(p + vec3<f32>(0.0, 0.0, h), in.a, in.b, kind) - sdf(p - vec3<f32>(0.0, 0.0, h), in.a, in.b, kind),
    ));
    let c = unpack_colour(in.ids.x);
    // A rim term makes the silhouette of the translucent shell readable.
    let rim = 1.0 - abs(dot(n, dir));
    var out: FragOut;
    out.colour = vec4<f32>(shade(c.rgb, n), clamp(c.a + 0.5 * rim * rim, 0.0, 0.9));
    out.depth = depth_of(p);
    return out;
}
