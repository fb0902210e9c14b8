//! Speed measurements shared by `accelscope bench` and `benches/`: build time,
//! single- and multi-threaded rays per second, obvhs's own traversals as the peer,
//! and the paper's cost model T = T_o + N_I·T_I + N_S·T_S fitted per scheme.

use crate::batch::{trace_all, RaySummary};
use crate::geom::Ray;
use crate::object::{intersect_sphere, test_packed_spheres};
use crate::scene::Scene;
use crate::schemes::bvh::BvhTree;
use crate::schemes::{Accel, BuildError, BuildOptions, SchemeConfig};
use crate::theory;
use crate::trace::{Mailbox, PackedSpheres, TraceError};
use glam::Vec4;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use std::hint::black_box;
use std::time::Instant;

/// One row of `accelscope bench`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct BenchRow {
    /// `grid`, `octree`, `kdtree`, `bvh`, `obvhs-bvh2`, `obvhs-cwbvh` or `embree`.
    pub scheme: String,
    /// The parameters measured (for the grid, its refinement level).
    pub setting: String,
    /// Build time in seconds on one thread, the fastest of three builds (of one when
    /// it takes half a second or more); the peers share the `bvh` build of their
    /// layout.
    pub build_secs: f64,
    /// Rays per second on one thread (best of three runs).
    pub rays_per_sec_1t: f64,
    /// Rays per second on all threads (best of three runs).
    pub rays_per_sec_mt: f64,
    /// Mean ray–object tests per ray (NaN, serialised as null, for Embree, which
    /// counts nothing).
    pub n_i: f64,
    /// Mean leaves visited per ray (`None` for the peers, which do not report it).
    pub n_s: Option<f64>,
    /// Structure bytes per object.
    pub bytes_per_object: f64,
    /// `rays_per_sec_1t` over obvhs CWBVH's.
    pub ratio_vs_obvhs_cwbvh: f64,
    /// `rays_per_sec_1t` over Embree's; NaN, and left out of JSON, without an Embree
    /// row.
    #[serde(default = "nan", skip_serializing_if = "is_nan")]
    pub ratio_vs_embree: f64,
    /// The fitted cost model, for our own schemes.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub cost_model: Option<CostFit>,
    /// The configuration measured; `None` for the peers.
    #[serde(skip)]
    pub config: Option<SchemeConfig>,
}

/// NaN, the default of a ratio with nothing to divide by.
fn nan() -> f64 {
    f64::NAN
}

/// Whether a ratio is NaN (serde's `skip_serializing_if` takes a reference).
fn is_nan(v: &f64) -> bool {
    v.is_nan()
}

impl BenchRow {
    /// The grid's refinement level d = a/r, for a grid row built with one.
    pub fn grid_d(&self) -> Option<f64> {
        match &self.config {
            Some(SchemeConfig::Grid(crate::schemes::GridConfig {
                resolution: crate::schemes::GridResolution::Refinement(d),
            })) => Some(*d),
            _ => None,
        }
    }
}

/// The cost model fitted by least squares over per-ray times (nanoseconds).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct CostFit {
    /// Per-ray overhead T_o (locating the start cell, set-up, timer).
    pub t_o_ns: f64,
    /// Per-test cost T_I.
    pub t_i_ns: f64,
    /// Per-leaf-step cost T_S (interior steps of the trees are folded in).
    pub t_s_ns: f64,
    /// Mean measured time per ray.
    pub measured_ns: f64,
    /// Mean N_I of the rays the fit timed.
    pub n_i: f64,
    /// Mean N_S of the rays the fit timed.
    pub n_s: f64,
    /// The held-out check: the model fitted to every other group of rays (sorted by
    /// N_S) predicts the mean time per ray of the groups it did not see, from their
    /// N_I and N_S. NaN when too few groups remain to fit.
    pub predicted_ns: f64,
    /// The held-out groups' measured mean time per ray.
    pub heldout_measured_ns: f64,
    /// Root-mean-square relative error of the full fit over the groups: how far the
    /// linear model is from the group times it was fitted to.
    pub rms_error: f64,
}

/// One timed group of rays: mean N_I, mean N_S, mean nanoseconds per ray, and weight
/// (the number of rays).
#[derive(Clone, Copy, Debug, PartialEq)]
struct Group {
    n_i: f64,
    n_s: f64,
    ns: f64,
    w: f64,
}

/// T_o and T_S by weighted least squares of the time left after N_I·T_I against N_S
/// (`None` when the groups' N_S do not vary).
fn fit_groups(groups: &[Group], t_i: f64) -> Option<(f64, f64)> {
    let w: f64 = groups.iter().map(|g| g.w).sum();
    let y = |g: &Group| g.ns - g.n_i * t_i;
    let mx = groups.iter().map(|g| g.w * g.n_s).sum::<f64>() / w;
    let my = groups.iter().map(|g| g.w * y(g)).sum::<f64>() / w;
    let (sxx, sxy) = groups.iter().fold((0.0, 0.0), |a, g| {
        let (dx, dy) = (g.n_s - mx, y(g) - my);
        (a.0 + g.w * dx * dx, a.1 + g.w * dx * dy)
    });
    if sxx.is_nan() || sxx <= 1e-12 {
        return None;
    }
    let t_s = sxy / sxx;
    Some((my - t_s * mx, t_s))
}

/// The weighted mean of `f` over `groups`.
fn mean_over(groups: &[Group], f: impl Fn(&Group) -> f64) -> f64 {
    groups.iter().map(|g| g.w * f(g)).sum::<f64>() / groups.iter().map(|g| g.w).sum::<f64>()
}

/// The cost model from timed groups: the fit over all of them, its RMS relative
/// error, and the held-out prediction (fitted to the even-numbered groups, checked on
/// the odd-numbered ones, which span the same range of N_S).
fn fit_cost(groups: &[Group], t_i: f64) -> Option<CostFit> {
    let (t_o, t_s) = fit_groups(groups, t_i)?;
    let model = |g: &Group, t_o: f64, t_s: f64| t_o + g.n_i * t_i + g.n_s * t_s;
    let rms = mean_over(groups, |g| ((model(g, t_o, t_s) - g.ns) / g.ns).powi(2)).sqrt();
    let even: Vec<Group> = groups.iter().step_by(2).copied().collect();
    let odd: Vec<Group> = groups.iter().skip(1).step_by(2).copied().collect();
    let predicted = match fit_groups(&even, t_i) {
        Some((ho, hs)) if !odd.is_empty() => mean_over(&odd, |g| model(g, ho, hs)),
        _ => f64::NAN,
    };
    Some(CostFit {
        t_o_ns: t_o,
        t_i_ns: t_i,
        t_s_ns: t_s,
        measured_ns: mean_over(groups, |g| g.ns),
        n_i: mean_over(groups, |g| g.n_i),
        n_s: mean_over(groups, |g| g.n_s),
        predicted_ns: predicted,
        heldout_measured_ns: if odd.is_empty() {
            f64::NAN
        } else {
            mean_over(&odd, |g| g.ns)
        },
        rms_error: rms,
    })
}

impl CostFit {
    /// As the theory module's model (seconds).
    pub fn model(&self) -> theory::CostModel {
        theory::CostModel {
            t_o: self.t_o_ns * 1e-9,
            t_i: self.t_i_ns * 1e-9,
            t_s: self.t_s_ns * 1e-9,
        }
    }
}

/// Seconds for one pass of `f` (best of `reps`).
fn best_of(reps: usize, mut f: impl FnMut() -> Result<(), TraceError>) -> Result<f64, TraceError> {
    let mut best = f64::INFINITY;
    for _ in 0..reps {
        let t = Instant::now();
        f()?;
        best = best.min(t.elapsed().as_secs_f64());
    }
    Ok(best)
}

/// T_I by a micro-benchmark: each ray of `rays` against 64 objects (mostly misses, as
/// most tests in a traversal are), through the code the traversal's leaves run. For a
/// scene of spheres that is the packed, four-wide screened test
/// ([`test_packed_spheres`]) over four runs of 16 consecutive spheres at random places
/// in the scene's spheres packed in scene order, as leaves lay them out: hot data only
/// would leave out the memory a leaf's spheres come from and halve T_I. Other scenes
/// test 64 objects drawn at random with [`crate::object::Object::intersect`].
/// Nanoseconds per test.
pub fn measure_t_i(scene: &Scene, rays: &[Ray]) -> f64 {
    const RUN: usize = 16;
    if scene.objects.is_empty() || rays.is_empty() {
        return 0.0;
    }
    let mut rng = crate::rng::Pcg32::new(7, 7);
    let n = scene.objects.len() as u32;
    let packed: Option<Vec<Vec4>> = PackedSpheres::all_spheres(&scene.objects)
        .then(|| scene.objects.iter().map(PackedSpheres::data).collect());
    // Four run starts per ray for spheres, 64 objects for the rest.
    let (starts, picks): (Vec<usize>, Vec<u32>) = if packed.is_some() {
        let top = n.saturating_sub(RUN as u32).max(1);
        let starts = (0..rays.len() * 4).map(|_| rng.below(top) as usize);
        (starts.collect(), Vec::new())
    } else {
        (Vec::new(), (0..64).map(|_| rng.below(n)).collect())
    };
    let mut best = f64::INFINITY;
    for _ in 0..3 {
        let t = Instant::now();
        for (i, r) in rays.iter().enumerate() {
            match &packed {
                Some(p) => {
                    for &s in &starts[4 * i..4 * i + 4] {
                        let run = &p[s..(s + RUN).min(p.len())];
                        test_packed_spheres(black_box(r), run, f32::INFINITY, |k, t| {
                            black_box((k, t));
                            f32::INFINITY
                        });
                    }
                }
                None => {
                    for &o in &picks {
                        black_box(scene.objects[o as usize].intersect(black_box(r), f32::INFINITY));
                    }
                }
            }
        }
        best = best.min(t.elapsed().as_nanos() as f64);
    }
    let tests = match &packed {
        Some(p) => rays.len() * 4 * RUN.min(p.len()),
        None => rays.len() * picks.len(),
    };
    best / tests as f64
}

/// Fits the cost model in two stages: T_I from [`measure_t_i`], then T_o and T_S by
/// least squares of the time per ray left after N_I·T_I against N_S (one thread).
/// Rays are sorted by N_S into 16 groups and each group is timed as a whole (best of
/// three), because a clock read per ray costs more than a short traversal on some
/// machines. N_I and N_S are correlated across rays, so fitting all three at once
/// would trade T_I against T_S. The fit's intercept makes its prediction at the mean
/// N_I and N_S equal the measured mean, so the check it reports is held out: a fit to
/// half the groups predicting the other half ([`CostFit::predicted_ns`]).
pub fn measure_cost(
    scene: &Scene,
    accel: &Accel,
    rays: &[Ray],
) -> Result<Option<CostFit>, TraceError> {
    if rays.len() < 32 {
        return Ok(None);
    }
    let t_i = measure_t_i(scene, &rays[..rays.len().min(2000)]);
    let mut order: Vec<(u32, u32, usize)> = Vec::with_capacity(rays.len());
    for (k, r) in rays.iter().enumerate() {
        let o = accel.trace(&scene.objects, r, None)?;
        order.push((o.counters.n_s, o.counters.n_i, k));
    }
    order.sort_unstable();
    let mut groups = Vec::with_capacity(16);
    for g in order.chunks(order.len().div_ceil(16)) {
        // Each group's rays are copied next to each other first: read through the sort
        // order, every ray would be a cache miss of its own (at 10⁵ rays, 170 ns of a
        // 290 ns grid trace), which the traversal does not pay when it streams a batch.
        let group: Vec<Ray> = g.iter().map(|&(_, _, k)| rays[k]).collect();
        let secs = best_of(3, || {
            for r in &group {
                black_box(accel.trace(&scene.objects, black_box(r), None)?);
            }
            Ok(())
        })?;
        let m = g.len() as f64;
        groups.push(Group {
            n_i: g.iter().map(|x| x.1 as f64).sum::<f64>() / m,
            n_s: g.iter().map(|x| x.0 as f64).sum::<f64>() / m,
            ns: secs * 1e9 / m,
            w: m,
        });
    }
    Ok(fit_cost(&groups, t_i))
}

/// A cost fit's held-out error above which it recommends nothing.
pub const MAX_HELDOUT_ERROR: f64 = 0.2;

impl CostFit {
    /// The relative error of the held-out prediction, |predicted − measured| / measured
    /// (NaN when too few groups remained to hold some out).
    pub fn heldout_error(&self) -> f64 {
        (self.predicted_ns - self.heldout_measured_ns).abs() / self.heldout_measured_ns
    }

    /// Why the fit cannot be trusted, or `None`: a negative coefficient (a time cannot
    /// be), or a held-out error above [`MAX_HELDOUT_ERROR`] or not measurable. A fit
    /// like T_o = −61 ns with a 45% held-out error describes the noise, not the
    /// structure, and recommends nothing.
    pub fn distrust(&self) -> Option<String> {
        let negative: Vec<String> = [
            ("T_o", self.t_o_ns),
            ("T_I", self.t_i_ns),
            ("T_S", self.t_s_ns),
        ]
        .iter()
        .filter(|(_, v)| *v < 0.0)
        .map(|(k, v)| format!("{k} = {v:.1} ns is negative"))
        .collect();
        if !negative.is_empty() {
            return Some(negative.join(", "));
        }
        let e = self.heldout_error();
        if !e.is_finite() {
            return Some("too few ray groups to check it on held-out rays".into());
        }
        (e > MAX_HELDOUT_ERROR).then(|| {
            format!(
                "its held-out error is {:.0}%, over {:.0}%",
                100.0 * e,
                100.0 * MAX_HELDOUT_ERROR
            )
        })
    }
}

/// The grid refinement level d = a/r that minimises the predicted time per ray at
/// (ρ, r), using the theory's E\[N_I\] (midpoint of the §4.1 bounds) and E\[N_S\]
/// (§5.1) with the measured T_o, T_I and T_S. Searched over d in [0.1, 16]. `None`
/// when the fit is not to be trusted ([`CostFit::distrust`]).
pub fn optimal_grid_d(fit: &CostFit, rho: f64, r: f64) -> Option<f64> {
    if fit.distrust().is_some() {
        return None;
    }
    let cost = |d: f64| {
        let ni = 0.5 * (theory::grid_n_i_lower(d) + theory::grid_n_i_upper(d));
        let ns = theory::grid_n_s(rho, d * r, r);
        fit.t_o_ns + ni * fit.t_i_ns + ns * fit.t_s_ns
    };
    let mut best = (f64::INFINITY, 1.0);
    let mut d = 0.1f64;
    while d <= 16.0 {
        let c = cost(d);
        if c < best.0 {
            best = (c, d);
        }
        d *= 1.01;
    }
    Some(best.1)
}

/// Why a benchmark could not run.
#[derive(Debug, thiserror::Error)]
pub enum BenchError {
    /// A build failed.
    #[error(transparent)]
    Build(#[from] BuildError),
    /// A traversal failed.
    #[error(transparent)]
    Trace(#[from] TraceError),
    /// Embree failed, or its hits differ from the engine's.
    #[cfg(feature = "embree")]
    #[error(transparent)]
    Embree(#[from] crate::embree::EmbreeError),
}

/// Builds `cfg` over `scene` on one thread, as the build targets are stated: the
/// kd-tree's builder and obvhs's (which the BVH uses) otherwise run on all of rayon's
/// threads. Falls back to the global pool if a one-thread pool cannot be made.
pub fn build_one_thread(
    scene: &Scene,
    cfg: &SchemeConfig,
    opts: &BuildOptions,
) -> Result<Accel, BuildError> {
    static POOL: std::sync::OnceLock<Option<rayon::ThreadPool>> = std::sync::OnceLock::new();
    let pool = POOL.get_or_init(|| rayon::ThreadPoolBuilder::new().num_threads(1).build().ok());
    match pool {
        Some(p) => p.install(|| Accel::build(scene, cfg, opts)),
        None => Accel::build(scene, cfg, opts),
    }
}

/// Traces every ray of `rays` through `accel` on this thread, keeping nothing: the
/// timed loop of the one-thread measurements.
pub fn trace_each(scene: &Scene, accel: &Accel, rays: &[Ray]) -> Result<(), TraceError> {
    for r in rays {
        black_box(accel.trace(&scene.objects, black_box(r), None)?);
    }
    Ok(())
}

/// What a per-thread mailbox (an object already tested for the ray is not tested
/// again) does to one structure, on one thread over the same rays.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct MailboxCost {
    /// Rays per second without a mailbox (best of three).
    pub rays_per_sec_1t: f64,
    /// Rays per second with one (best of three).
    pub rays_per_sec_1t_mailbox: f64,
    /// Mean tests per ray without a mailbox.
    pub n_i: f64,
    /// Mean tests per ray with one: the duplicates the mailbox skipped are the
    /// difference.
    pub n_i_mailbox: f64,
}

/// Measures [`MailboxCost`] for `accel` over `rays`. With a mailbox a leaf's objects
/// are checked against it one by one, so the packed-sphere path that reads an id only
/// on a hit is not taken: the cost includes that.
pub fn mailbox_cost(scene: &Scene, accel: &Accel, rays: &[Ray]) -> Result<MailboxCost, TraceError> {
    let mut mb = Mailbox::new(scene.objects.len());
    let mut n_i = [0u64; 2];
    for r in rays {
        n_i[0] += u64::from(accel.trace(&scene.objects, r, None)?.counters.n_i);
        n_i[1] += u64::from(accel.trace(&scene.objects, r, Some(&mut mb))?.counters.n_i);
    }
    let plain = best_of(3, || trace_each(scene, accel, rays))?;
    let boxed = best_of(3, || {
        for r in rays {
            black_box(accel.trace(&scene.objects, black_box(r), Some(&mut mb))?);
        }
        Ok(())
    })?;
    let m = rays.len().max(1) as f64;
    Ok(MailboxCost {
        rays_per_sec_1t: rays.len() as f64 / plain,
        rays_per_sec_1t_mailbox: rays.len() as f64 / boxed,
        n_i: n_i[0] as f64 / m,
        n_i_mailbox: n_i[1] as f64 / m,
    })
}

/// Builds timed per scheme, at most: the fastest is reported.
const BUILD_REPS: usize = 3;

/// Runs `build` (which returns what it built and its time) once, and builds of under
/// half a second twice more, keeping the fastest time, as the traversals are timed:
/// the first build in a process also pays for its fresh pages. Builds are
/// deterministic, so the structure kept is the same; the older one is dropped before
/// the next build, so that it can reuse its memory.
fn fastest_build<T, E>(mut build: impl FnMut() -> Result<(T, f64), E>) -> Result<(T, f64), E> {
    let (mut built, mut best) = build()?;
    for _ in 1..BUILD_REPS {
        if best >= 0.5 {
            break;
        }
        drop(built);
        let (next, secs) = build()?;
        built = next;
        best = best.min(secs);
    }
    Ok((built, best))
}

/// Measures our scheme `cfg` and, for BVH layouts, obvhs's own traversal of the same
/// tree with the same intersection closure as the peer.
pub fn bench_scheme(
    scene: &Scene,
    cfg: &SchemeConfig,
    rays: &[Ray],
    cost_rays: usize,
) -> Result<(BenchRow, Option<BenchRow>), BenchError> {
    let (accel, build_secs) = fastest_build(|| {
        let a = build_one_thread(scene, cfg, &BuildOptions::default())?;
        let secs = a.stats().build_secs;
        Ok::<_, BuildError>((a, secs))
    })?;
    let mut st = accel.stats();
    st.build_secs = build_secs;
    let n_obj = scene.objects.len().max(1) as f64;
    let secs = best_of(3, || trace_each(scene, &accel, rays))?;
    let mut out = Vec::new();
    let mt = best_of(3, || {
        out = trace_all(scene, &accel, rays, false, None)?.unwrap_or_default();
        Ok(())
    })?;
    let s = RaySummary::of(&out);
    let name = match cfg {
        SchemeConfig::Bvh(b) => match b.kind {
            crate::schemes::BvhKind::Bvh2 => "bvh-bvh2",
            crate::schemes::BvhKind::CwBvh => "bvh",
        },
        c => c.name(),
    };
    let cost = measure_cost(scene, &accel, &rays[..cost_rays.min(rays.len())])?;
    let row = BenchRow {
        scheme: name.to_string(),
        setting: String::new(),
        build_secs: st.build_secs,
        rays_per_sec_1t: rays.len() as f64 / secs,
        rays_per_sec_mt: rays.len() as f64 / mt,
        n_i: s.n_i.mean,
        n_s: Some(s.n_s.mean),
        bytes_per_object: st.bytes as f64 / n_obj,
        ratio_vs_obvhs_cwbvh: f64::NAN,
        ratio_vs_embree: f64::NAN,
        cost_model: cost,
        config: Some(cfg.clone()),
    };
    let peer = match &accel {
        Accel::Bvh(b) => peer_row(scene, b, rays, st.build_secs, st.bytes as f64 / n_obj),
        _ => None,
    };
    Ok((row, peer))
}

/// obvhs's own `ray_traverse` over a tree our BVH scheme built, with our object test
/// as the closure. In sphere scenes the closure reads the spheres packed in the tree's
/// primitive order, as our schemes pack their leaves and as an obvhs user would arrange
/// them.
pub struct PeerTracer<'a> {
    bvh: &'a crate::schemes::Bvh,
    objects: &'a [crate::object::Object],
    packed: PackedSpheres,
}

impl<'a> PeerTracer<'a> {
    /// The peer over `bvh`, built from `scene`.
    pub fn new(scene: &'a Scene, bvh: &'a crate::schemes::Bvh) -> Self {
        let order = match &bvh.tree {
            BvhTree::Bvh2(t) => &t.primitive_indices[..],
            BvhTree::CwBvh(t) => &t.primitive_indices[..],
            BvhTree::Empty => &[][..],
        };
        // Gathered boxes (`Bvh::prim_objects`) make a primitive several objects, which
        // the closure tests one by one instead of reading a packed sphere.
        let packed = if bvh.prims_are_objects() {
            PackedSpheres::new(&scene.objects, order)
        } else {
            PackedSpheres::default()
        };
        Self {
            bvh,
            objects: &scene.objects,
            packed,
        }
    }

    /// Traces every ray of `rays` on this thread, keeping nothing but the count of
    /// closure calls in `tests`: the timed loop of the one-thread measurements.
    pub fn trace_each(&self, rays: &[Ray], tests: &mut u64) {
        for r in rays {
            black_box(self.trace(black_box(r), tests));
        }
    }

    /// Traces `r`, adding the closure's calls to `tests`; returns the hit object's
    /// position in the tree's primitive order.
    #[inline]
    pub fn trace(&self, r: &Ray, tests: &mut u64) -> Option<u32> {
        let ray = obvhs::ray::Ray::new(r.origin.into(), r.dir.into(), r.t_min, r.t_max);
        let mut hit = obvhs::ray::RayHit::none();
        let objects = self.objects;
        let bvh = self.bvh;
        let packed = self.packed.as_slice();
        let mut f = |ray: &obvhs::ray::Ray, id: usize, idx: &[u32]| {
            *tests += 1;
            match packed {
                Some(p) => intersect_sphere(p[id].truncate(), p[id].w, r, ray.tmax),
                None => bvh
                    .prim_objects(&idx[id])
                    .iter()
                    .filter_map(|&o| objects[o as usize].intersect(r, ray.tmax))
                    .reduce(f32::min),
            }
            .unwrap_or(f32::INFINITY)
        };
        let found = match &self.bvh.tree {
            BvhTree::Bvh2(t) => {
                t.ray_traverse(ray, &mut hit, |ray, id| f(ray, id, &t.primitive_indices))
            }
            BvhTree::CwBvh(t) => {
                t.ray_traverse(ray, &mut hit, |ray, id| f(ray, id, &t.primitive_indices))
            }
            BvhTree::Empty => false,
        };
        found.then_some(hit.primitive_id)
    }
}

/// One loop timed in [`interleaved_matrix`]: traces every ray of the slice on this
/// thread, keeping nothing.
pub type TimedLoop<'a> = &'a dyn Fn(&[Ray]) -> Result<(), TraceError>;

/// The interleaved ratios of every loop of `loops` to each of the first `references`
/// of them: `rounds` rounds each time every loop once over `rays` (each after an untimed
/// warm-up on a tenth of the rays, so that it starts with its own data in cache rather
/// than the previous one's), and entry `[p][k]` is the median over the rounds of loop
/// `p`'s time over loop `k`'s, i.e. loop `k`'s speed relative to reference `p`.
/// On a machine whose speed drifts (a shared VM), this is steadier than the ratio of
/// best times taken seconds apart.
pub fn interleaved_matrix(
    rays: &[Ray],
    loops: &[TimedLoop],
    references: usize,
    rounds: usize,
) -> Result<Vec<Vec<f64>>, TraceError> {
    let warm = &rays[..rays.len() / 10];
    let mut secs = vec![Vec::with_capacity(rounds); loops.len()];
    for _ in 0..rounds.max(1) {
        for (f, out) in loops.iter().zip(&mut secs) {
            f(warm)?;
            let t = Instant::now();
            f(rays)?;
            out.push(t.elapsed().as_secs_f64());
        }
    }
    Ok(secs
        .iter()
        .take(references)
        .map(|p| {
            secs.iter()
                .map(|k| {
                    let mut r: Vec<f64> = p.iter().zip(k).map(|(a, b)| a / b).collect();
                    crate::batch::median(&mut r)
                })
                .collect()
        })
        .collect())
}

/// The peer's row: [`PeerTracer`] timed on one and on all threads.
fn peer_row(
    scene: &Scene,
    b: &crate::schemes::Bvh,
    rays: &[Ray],
    build_secs: f64,
    bpo: f64,
) -> Option<BenchRow> {
    let peer = PeerTracer::new(scene, b);
    let name = match &b.tree {
        BvhTree::Bvh2(_) => "obvhs-bvh2",
        BvhTree::CwBvh(_) => "obvhs-cwbvh",
        BvhTree::Empty => return None,
    };
    let mut tests = 0u64;
    let secs = best_of(3, || {
        tests = 0;
        peer.trace_each(rays, &mut tests);
        Ok(())
    })
    .ok()?;
    let mt = best_of(3, || {
        let _: u64 = rays
            .par_iter()
            .map(|r| {
                let mut k = 0;
                black_box(peer.trace(r, &mut k));
                k
            })
            .sum();
        Ok(())
    })
    .ok()?;
    Some(BenchRow {
        scheme: name.to_string(),
        setting: "medium_build".to_string(),
        build_secs,
        rays_per_sec_1t: rays.len() as f64 / secs,
        rays_per_sec_mt: rays.len() as f64 / mt,
        n_i: tests as f64 / rays.len().max(1) as f64,
        n_s: None,
        bytes_per_object: bpo,
        ratio_vs_obvhs_cwbvh: f64::NAN,
        ratio_vs_embree: f64::NAN,
        cost_model: None,
        config: None,
    })
}

/// Embree's rows: its build over `scene` on `device` (fastest of three, or of one when
/// it takes half a second or more, as for the schemes), then `rtcIntersect1` (row
/// `embree`) and `rtcIntersect8` on packets of eight consecutive rays (row
/// `embree-packet8`, the same build) timed on one and on all threads. `n_i` and `n_s`
/// are NaN (null in JSON): Embree counts nothing. The hits are checked against the
/// engine's, both ways, by [`crate::embree::EmbreeScene::check_hits`], which the
/// caller runs.
#[cfg(feature = "embree")]
pub fn embree_rows(
    scene: &Scene,
    device: &crate::embree::Device,
    rays: &[Ray],
) -> Result<Vec<BenchRow>, BenchError> {
    use crate::embree::EmbreeScene;
    let (es, build_secs) = fastest_build(|| {
        let t = Instant::now();
        let es = EmbreeScene::new(device, &scene.objects)?;
        Ok::<_, BenchError>((es, t.elapsed().as_secs_f64()))
    })?;
    // The geometry types; the device configuration is in [`crate::embree::Device`].
    let geometry = if PackedSpheres::all_spheres(&scene.objects) {
        "sphere points"
    } else {
        "triangles"
    };
    let mut rows = Vec::new();
    // Each row's timed loop: one ray at a time or packets of eight.
    type Loop = fn(&EmbreeScene, &[Ray]);
    let ways: [(&str, Loop, String); 2] = [
        ("embree", EmbreeScene::trace_each, geometry.to_string()),
        (
            "embree-packet8",
            EmbreeScene::trace_each_packet8,
            format!("{geometry}, packets of 8"),
        ),
    ];
    for (name, trace, setting) in ways {
        let each = |rs: &[Ray]| trace(&es, rs);
        let secs = best_of(3, || {
            each(rays);
            Ok(())
        })?;
        // In chunks, so that each sets flush-to-zero once (as the loops do).
        let mt = best_of(3, || {
            rays.par_chunks(1024).for_each(each);
            Ok(())
        })?;
        rows.push(BenchRow {
            scheme: name.to_string(),
            setting,
            build_secs,
            rays_per_sec_1t: rays.len() as f64 / secs,
            rays_per_sec_mt: rays.len() as f64 / mt,
            n_i: f64::NAN,
            n_s: None,
            bytes_per_object: es.bytes() as f64 / scene.objects.len().max(1) as f64,
            ratio_vs_obvhs_cwbvh: f64::NAN,
            ratio_vs_embree: f64::NAN,
            cost_model: None,
            config: None,
        });
    }
    Ok(rows)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn optimal_d_balances_tests_and_steps() {
        // With free steps the best grid is the finest; with free tests, the coarsest.
        let fit = |t_i: f64, t_s: f64| CostFit {
            t_o_ns: 0.0,
            t_i_ns: t_i,
            t_s_ns: t_s,
            measured_ns: 0.0,
            n_i: 0.0,
            n_s: 0.0,
            predicted_ns: 100.0,
            heldout_measured_ns: 110.0,
            rms_error: 0.0,
        };
        let best = |f: &CostFit| optimal_grid_d(f, 0.05, 1.0).expect("a trusted fit");
        assert!(best(&fit(10.0, 0.0)) < 0.11);
        assert!(best(&fit(0.0, 10.0)) > 15.0);
        let d = best(&fit(50.0, 20.0));
        assert!(d > 0.5 && d < 8.0, "{d}");
    }

    /// A negative coefficient or a held-out error over 20% is named, and recommends no
    /// a/r (the app once showed T_o = −61 ns with 43–48% error and still an optimum).
    #[test]
    fn untrustworthy_fits_recommend_nothing() {
        let ok = CostFit {
            t_o_ns: 100.0,
            t_i_ns: 5.0,
            t_s_ns: 20.0,
            measured_ns: 300.0,
            n_i: 10.0,
            n_s: 5.0,
            predicted_ns: 290.0,
            heldout_measured_ns: 300.0,
            rms_error: 0.05,
        };
        assert_eq!(ok.distrust(), None);
        assert!(optimal_grid_d(&ok, 0.05, 1.0).is_some());
        let negative = CostFit {
            t_o_ns: -61.0,
            ..ok
        };
        assert_eq!(
            negative.distrust().as_deref(),
            Some("T_o = -61.0 ns is negative")
        );
        assert_eq!(optimal_grid_d(&negative, 0.05, 1.0), None);
        let off = CostFit {
            predicted_ns: 440.0,
            ..ok
        };
        assert_eq!(
            off.distrust().as_deref(),
            Some("its held-out error is 47%, over 20%")
        );
        assert_eq!(optimal_grid_d(&off, 0.05, 1.0), None);
        let unchecked = CostFit {
            predicted_ns: f64::NAN,
            ..ok
        };
        assert!(unchecked.distrust().is_some());
    }

    /// Groups at N_S = 1..=16 with N_I = 3·N_S + 1 and times from `time(n_i, n_s)`.
    fn groups(time: impl Fn(f64, f64) -> f64) -> Vec<Group> {
        (1..=16)
            .map(|k| {
                let (n_s, n_i) = (k as f64, 3.0 * k as f64 + 1.0);
                Group {
                    n_i,
                    n_s,
                    ns: time(n_i, n_s),
                    w: 100.0 + k as f64,
                }
            })
            .collect()
    }

    #[test]
    fn the_fit_recovers_a_linear_model_and_predicts_the_held_out_groups() {
        let g = groups(|n_i, n_s| 120.0 + 4.0 * n_i + 30.0 * n_s);
        let f = fit_cost(&g, 4.0).expect("a fit");
        assert!(
            (f.t_o_ns - 120.0).abs() < 1e-9 && (f.t_s_ns - 30.0).abs() < 1e-9,
            "{f:?}"
        );
        assert!(f.rms_error < 1e-12, "{f:?}");
        // The odd groups' weighted mean: N_S 2, 4, ..., 16 with weights 102..116.
        let (w, ws): (f64, f64) = (1..=8).fold((0.0, 0.0), |a, j| {
            let k = 2 * j;
            (a.0 + (100 + k) as f64, a.1 + (100 + k) as f64 * k as f64)
        });
        let expect = 120.0 + 4.0 * (3.0 * ws / w + 1.0) + 30.0 * ws / w;
        assert!((f.heldout_measured_ns - expect).abs() < 1e-9, "{f:?}");
        assert!((f.predicted_ns - expect).abs() < 1e-9, "{f:?}");
    }

    #[test]
    fn a_model_that_does_not_fit_shows_in_its_errors() {
        // Time quadratic in N_S: the straight line misses the groups, and the half fitted
        // to the even groups mispredicts the odd ones.
        let g = groups(|n_i, n_s| 100.0 + 4.0 * n_i + 2.0 * n_s * n_s);
        let f = fit_cost(&g, 4.0).expect("a fit");
        assert!(f.rms_error > 0.05, "{f:?}");
        assert!(
            (f.predicted_ns - f.heldout_measured_ns).abs() > 1.0,
            "{f:?}"
        );
        // One N_S for all groups: no slope to fit.
        let flat: Vec<Group> = g.iter().map(|x| Group { n_s: 2.0, ..*x }).collect();
        assert!(fit_cost(&flat, 4.0).is_none());
    }
}
