//! The SPD testing procedure (Haines 1987, as Havran measured it): eye rays through the
//! pixel corners of the NFF view, shadow rays to every light the surface faces, and
//! reflection (Ks > 0) and refraction (T > 0) rays up to a ray-tree depth of 5, eye
//! rays being depth 1. Also the random-walk path rays of the paper's Tables 6–7.

use crate::geom::Ray;
use crate::rays::{camera_rays, check_ray_count, default_view, RaysError, BYTES_PER_RAY};
use crate::rng::Pcg32;
use crate::scene::Scene;
use crate::schemes::grid::woo_resolution as woo_resolution_of;
use crate::schemes::{Accel, BuildError, BuildOptions};
use crate::trace::{Mailbox, TraceError, TraceOutcome};
use glam::Vec3;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

/// The ray-tracing invariants: any correct tracer gets these, whatever the scheme.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct Invariants {
    /// Eye rays shot.
    pub eye_rays: u64,
    /// Eye rays that hit an object.
    pub eye_hits: u64,
    /// Shadow rays shot.
    pub shadow_rays: u64,
    /// Shadow rays that hit an object before the light.
    pub shadow_blocked: u64,
    /// Reflection and refraction rays shot.
    pub secondary_rays: u64,
    /// Secondary rays that hit an object.
    pub secondary_hits: u64,
}

impl Invariants {
    fn add(&mut self, o: &Invariants) {
        self.eye_rays += o.eye_rays;
        self.eye_hits += o.eye_hits;
        self.shadow_rays += o.shadow_rays;
        self.shadow_blocked += o.shadow_blocked;
        self.secondary_rays += o.secondary_rays;
        self.secondary_hits += o.secondary_hits;
    }
}

/// What kind of ray a traced ray was.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub enum RayRole {
    /// Primary ray from the eye.
    Eye,
    /// Ray towards a light.
    Shadow,
    /// Reflection or refraction ray.
    Secondary,
}

/// The SPD ray tree's maximum depth (eye rays are depth 1).
pub const SPD_MAX_DEPTH: u32 = 5;

/// How thick, on each side of its plane, `spd` boxes a polygon of more than three
/// vertices ([`Object::slab_bounds`](crate::object::Object::slab_bounds)): the rule
/// fitted to Havran's balls figures, whose one such polygon is the floor. At the
/// slabs tried from 0.019 to 0.021 every structural count of his balls tables (grids
/// and octree depths 4–7) lies within 0.64% of ours, at 0.02 within 0.35%, where the
/// objects' tight boxes leave them up to 3.3% apart (docs/REPRODUCTION.md). Tetra's
/// and mount's triangles are not affected.
pub const POLYGON_SLAB: f32 = 0.02;

/// Woo's grid resolution at voxel density `density` for an SPD scene, computed over
/// the objects' tight boxes (the root box without [`POLYGON_SLAB`]), which gives gears
/// the cell counts that agree with Havran's; over the slabs' box its D = 10 grid would
/// lose a cell on its x and y axes. The grid still spans the slabs' box.
pub fn woo_resolution(scene: &Scene, density: f64) -> Result<[u32; 3], BuildError> {
    let ext = BuildOptions::default().root_box(scene).extent();
    Ok(woo_resolution_of(ext, scene.objects.len(), density)?.to_array())
}

/// The offset that keeps a spawned ray off the surface it starts on: a fixed fraction
/// of the scene diagonal, the same for every scene.
pub fn surface_epsilon(scene: &Scene) -> f32 {
    (scene.bounds.extent().length() * 1e-5).max(1e-6)
}

/// The rays one eye ray spawned, with its share of the invariants.
type EyeTree = (Invariants, Vec<(Ray, RayRole, TraceOutcome)>);

/// Result of the SPD procedure: every traced ray with its role, plus the invariants.
pub struct SpdResult {
    /// The invariants.
    pub invariants: Invariants,
    /// Every ray traced (eye, shadow and secondary), in a fixed order.
    pub rays: Vec<(Ray, RayRole, TraceOutcome)>,
}

/// Why the SPD or path ray set could not be made.
#[derive(Debug, thiserror::Error)]
pub enum SpdError {
    /// The set's size: no rays, or more than memory holds.
    #[error(transparent)]
    Rays(#[from] RaysError),
    /// A ray could not be traced.
    #[error(transparent)]
    Trace(#[from] TraceError),
}

/// Runs the SPD procedure with `accel` over the scene's NFF view (or a default view
/// at 512×512 when it has none).
pub fn spd_rays(scene: &Scene, accel: &Accel, mailbox: bool) -> Result<SpdResult, SpdError> {
    let view = scene
        .view
        .unwrap_or_else(|| default_view(scene, [512, 512]));
    let eye = camera_rays(&view)?;
    let eps = surface_epsilon(scene);
    let n = scene.objects.len();
    let per_eye: Vec<Result<EyeTree, TraceError>> = eye
        .par_iter()
        .map_init(
            || mailbox.then(|| Mailbox::new(n)),
            |mb, r| {
                let mut inv = Invariants {
                    eye_rays: 1,
                    ..Default::default()
                };
                let mut out = Vec::new();
                shade(
                    scene,
                    accel,
                    r,
                    RayRole::Eye,
                    1,
                    eps,
                    mb,
                    &mut inv,
                    &mut out,
                )?;
                Ok((inv, out))
            },
        )
        .collect();
    let mut invariants = Invariants::default();
    let mut rays = Vec::new();
    for r in per_eye {
        let (inv, out) = r?;
        invariants.add(&inv);
        rays.extend(out);
    }
    Ok(SpdResult { invariants, rays })
}

#[allow(clippy::too_many_arguments)]
fn shade(
    scene: &Scene,
    accel: &Accel,
    ray: &Ray,
    role: RayRole,
    depth: u32,
    eps: f32,
    mb: &mut Option<Mailbox>,
    inv: &mut Invariants,
    out: &mut Vec<(Ray, RayRole, TraceOutcome)>,
) -> Result<(), TraceError> {
    let o = accel.trace(&scene.objects, ray, mb.as_mut())?;
    out.push((*ray, role, o));
    let Some(hit) = o.hit else {
        return Ok(());
    };
    match role {
        RayRole::Eye => inv.eye_hits += 1,
        RayRole::Secondary => inv.secondary_hits += 1,
        RayRole::Shadow => unreachable!("shadow rays are not shaded"),
    }
    let p = ray.at(hit.t);
    let obj = &scene.objects[hit.object as usize];
    let n_geo = obj.normal_at(p);
    let entering = n_geo.dot(ray.dir) < 0.0;
    // The normal on the side the ray came from.
    let n = if entering { n_geo } else { -n_geo };
    let m = scene.material_of(hit.object as usize);
    // Which lights the surface faces: an opaque surface by the side that is seen; a
    // transmitting one by its own normal (a sphere's outward one), whichever side the
    // ray came from, as Haines' procedure says. A ray inside a glass sphere then sends no
    // shadow ray towards a light behind the wall it hits, which would only cross the
    // sphere and be blocked by it.
    let facing = if m.t > 0.0 { n_geo } else { n };
    for light in &scene.lights {
        let to_l = light.position - p;
        let dist = to_l.length();
        if facing.dot(to_l) <= 0.0 || dist.is_nan() || dist <= 2.0 * eps {
            continue;
        }
        let Ok(sr) = Ray::with_range(p, to_l, eps, dist - eps) else {
            continue;
        };
        inv.shadow_rays += 1;
        // Occlusion only: the first blocker found ends the ray (Havran's counts fit
        // this; docs/REPRODUCTION.md).
        let so = accel.trace_any(&scene.objects, &sr, mb.as_mut())?;
        inv.shadow_blocked += so.hit.is_some() as u64;
        out.push((sr, RayRole::Shadow, so));
    }
    if depth >= SPD_MAX_DEPTH {
        return Ok(());
    }
    let spawn = |dir: Vec3, inv: &mut Invariants, out: &mut Vec<_>, mb: &mut Option<Mailbox>| {
        if let Ok(r) = Ray::with_range(p, dir, eps, f32::INFINITY) {
            inv.secondary_rays += 1;
            shade(
                scene,
                accel,
                &r,
                RayRole::Secondary,
                depth + 1,
                eps,
                mb,
                inv,
                out,
            )
        } else {
            Ok(())
        }
    };
    // Haines' testing procedure: a reflective or a transmitting surface spawns one
    // reflection ray; a transmitting one also a refraction ray by Snell's law, unless
    // total internal reflection leaves only the reflection ray.
    let reflect = ray.dir - 2.0 * ray.dir.dot(n) * n;
    if m.ks > 0.0 || m.t > 0.0 {
        spawn(reflect, inv, out, mb)?;
    }
    if m.t > 0.0 {
        let eta = if entering { 1.0 / m.ior } else { m.ior };
        let cos_i = -ray.dir.dot(n);
        let k = 1.0 - eta * eta * (1.0 - cos_i * cos_i);
        if k >= 0.0 {
            let refr = eta * ray.dir + (eta * cos_i - k.sqrt()) * n;
            spawn(refr, inv, out, mb)?;
        }
    }
    Ok(())
}

/// Random-walk path rays, as a bidirectional path tracer shoots them (the paper's
/// Tables 6–7): `n_paths` camera paths from the view through random pixels and as many
/// light paths from the lights (or from random points in the scene box when it has
/// none), each bouncing diffusely (cosine-weighted) with Russian roulette after the
/// second segment (survival 0.7), at most `max_depth` segments. Hits do not depend on
/// the scheme, so `accel` only decides the speed; every scheme then traces this set.
pub fn path_rays(
    scene: &Scene,
    accel: &Accel,
    n_paths: usize,
    max_depth: u32,
    seed: u64,
) -> Result<Vec<Ray>, SpdError> {
    // A camera path and a light path per path asked for, each up to `max_depth` rays.
    let both = (n_paths as u64).saturating_mul(2);
    let per_path = BYTES_PER_RAY.saturating_mul(u64::from(max_depth.max(1)));
    check_ray_count(&format!("{n_paths} paths of each kind"), both, per_path)?;
    let view = scene
        .view
        .unwrap_or_else(|| default_view(scene, [512, 512]));
    let eps = surface_epsilon(scene);
    let fwd = (view.at - view.from).normalize_or(-Vec3::Z);
    let right = fwd.cross(view.up).normalize_or(Vec3::X);
    let up = right.cross(fwd);
    let half = (view.angle_deg.to_radians() * 0.5).tan();
    let paths: Vec<Result<Vec<Ray>, TraceError>> = (0..2 * n_paths)
        .into_par_iter()
        .map(|i| {
            // Each path has its own stream: the set does not depend on scheduling.
            let mut rng = Pcg32::new(seed, i as u64);
            let (o, d) = if i % 2 == 0 {
                let u = (2.0 * rng.next_f32() - 1.0) * half;
                let v = (2.0 * rng.next_f32() - 1.0) * half;
                (view.from, fwd + right * u + up * v)
            } else if scene.lights.is_empty() {
                (
                    rng.in_box(scene.bounds.min, scene.bounds.max),
                    rng.on_sphere(),
                )
            } else {
                let l = scene.lights[rng.below(scene.lights.len() as u32) as usize];
                (l.position, rng.on_sphere())
            };
            let mut rays = Vec::new();
            let Ok(mut ray) = Ray::new(o, d) else {
                return Ok(rays);
            };
            for seg in 0..max_depth {
                rays.push(ray);
                let Some(hit) = accel.trace(&scene.objects, &ray, None)?.hit else {
                    break;
                };
                if seg >= 1 && rng.next_f32() >= 0.7 {
                    break;
                }
                let p = ray.at(hit.t);
                let mut n = scene.objects[hit.object as usize].normal_at(p);
                if n.dot(ray.dir) > 0.0 {
                    n = -n;
                }
                match Ray::with_range(p, rng.cosine_hemisphere(n), eps, f32::INFINITY) {
                    Ok(r) => ray = r,
                    Err(_) => break,
                }
            }
            Ok(rays)
        })
        .collect();
    let mut out = Vec::new();
    for p in paths {
        out.extend(p?);
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scene::nff::parse_nff;
    use crate::schemes::{BuildOptions, GridConfig, GridResolution, SchemeConfig};

    /// A glass sphere (T = 0.9, Ks = 0) seen from +z with a light on the eye's side.
    fn glass(light_z: f32) -> (Scene, Accel) {
        let text = format!(
            "v\nfrom 0 0 5\nat 0 0 0\nup 0 1 0\nangle 20\nhither 0.01\nresolution 16 16\n\
             l 0 0 {light_z}\nf 1 1 1 0.5 0 10 0.9 1.5\ns 0 0 0 1\n"
        );
        let scene = parse_nff(&text, "glass.nff").expect("scene");
        let cfg = SchemeConfig::Grid(GridConfig {
            resolution: GridResolution::Explicit([4, 4, 4]),
        });
        let accel = Accel::build(&scene, &cfg, &BuildOptions::default()).expect("grid");
        (scene, accel)
    }

    /// Haines: a transmitting surface spawns a reflection ray as well as its refraction
    /// ray, with Ks = 0. A glass pane filling the view: every eye ray hits it and spawns
    /// exactly two rays, which both leave the scene.
    #[test]
    fn a_transmitting_hit_spawns_reflection_and_refraction() {
        let text = "v\nfrom 0 0 5\nat 0 0 0\nup 0 1 0\nangle 20\nhither 0.01\nresolution 16 16\n\
                    l 0 0 10\nf 1 1 1 0.5 0 10 0.9 1.5\np 4\n-3 -3 0\n3 -3 0\n3 3 0\n-3 3 0\n";
        let scene = parse_nff(text, "pane.nff").expect("scene");
        let cfg = SchemeConfig::Grid(GridConfig {
            resolution: GridResolution::Explicit([2, 2, 1]),
        });
        let accel = Accel::build(&scene, &cfg, &BuildOptions::default()).expect("grid");
        let i = spd_rays(&scene, &accel, false).expect("spd").invariants;
        assert_eq!(i.eye_hits, i.eye_rays, "{i:?}");
        assert_eq!(i.secondary_rays, 2 * i.eye_hits, "{i:?}");
        assert_eq!(i.secondary_hits, 0, "{i:?}");
    }

    /// Haines: a transmitting surface faces the lights its own (outward) normal faces,
    /// from either side. Inside the sphere, the wall away from the light sends no shadow
    /// ray (one would cross the sphere and be blocked by it); the entry points facing the
    /// light send unblocked ones.
    #[test]
    fn a_transmitting_surface_faces_lights_by_its_own_normal() {
        let (scene, accel) = glass(10.0);
        let i = spd_rays(&scene, &accel, false).expect("spd").invariants;
        assert!(i.shadow_rays >= i.eye_hits, "{i:?}");
        assert_eq!(i.shadow_blocked, 0, "{i:?}");
    }
}
