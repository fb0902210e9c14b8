//! Predicted N_I and N_S for the settings actually in use, the paper's closed forms
//! beside them, and the chain of effects that leads from the paper's regime to the
//! current settings. The equations are derived in `docs/THEORY.md`; each function
//! names the one it implements.
//!
//! The prediction is derived, never measured: it walks each ray through the built
//! structure's leaves (geometry only, no ray–object test) and weights every leaf by
//! the probability that a ray of the Poisson model reaches it,
//!
//! - `E[N_S | ray] = Σ_j S(t_j)` (THEORY.md eq. P1),
//! - `E[N_I | ray] = Σ_j S(t_j) · e_j` (eq. P2),
//!
//! where `t_j` is where the ray enters leaf `j`, `S(t)` the probability that no hit
//! lies before `t` (eq. P3, with the centres' box and spheres around the origin), and
//! `e_j` the tests leaf `j` costs: its references not met before with a mailbox (eq.
//! P4), or all of them less those that would have stopped the ray already (eq. P5).
//! For lines (no stopping), the expectation is Crofton's exact surface-area sum
//! ([`crofton`], eq. C1–C2).

use crate::geom::{Aabb, Ray};
use crate::object::Object;
use crate::regime;
use crate::scene::{PoissonModel, Scene};
use crate::schemes::{Accel, BuildError, BuildOptions, Inclusion, KdSplit, LeafCell, SchemeConfig};
use crate::theory;
use crate::trace::{Mailbox, TraceError, TraceEvent, TraceMode, TraceSink};
use glam::DVec3;
use rayon::prelude::*;
use serde::Serialize;
use std::f64::consts::PI;

/// Why a prediction could not be made.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum PredictError {
    /// A structure for one step of the chain could not be built.
    #[error("building the structure for the {step} step: {source}")]
    Build {
        /// The step.
        step: &'static str,
        /// Why.
        source: BuildError,
    },
    /// A walk through the structure failed.
    #[error("walking the structure: {0}")]
    Trace(#[from] TraceError),
}

/// How a ray set relates to the model.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct RayContext {
    /// The origins were drawn outside every sphere (the regime's rays). Otherwise an
    /// origin may lie inside a sphere, as uniform origins do with probability
    /// `1 − e^{−ρ 4πr³/3}`.
    pub origins_free: bool,
    /// How the rays are traced: [`TraceMode::Through`] for lines.
    pub mode: TraceMode,
}

impl RayContext {
    /// Ordinary rays that stop at their first hit, origins anywhere.
    pub const SHOOTING: RayContext = RayContext {
        origins_free: false,
        mode: TraceMode::FirstHit,
    };
    /// The regime's rays: origins outside every sphere.
    pub const REGIME: RayContext = RayContext {
        origins_free: true,
        mode: TraceMode::FirstHit,
    };
    /// Lines through the box, traced without stopping.
    pub const LINES: RayContext = RayContext {
        origins_free: false,
        mode: TraceMode::Through,
    };
}

/// A prediction of the mean counters.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Predicted {
    /// Expected ray–object tests per ray.
    pub n_i: f64,
    /// Expected leaves visited per ray.
    pub n_s: f64,
    /// Which model gave it.
    pub model: String,
    /// True when the value bounds the mean from above rather than predicting it: the
    /// surface-area sums for rays that stop at a hit (scenes without the Poisson
    /// model).
    pub upper_bound: bool,
}

/// The change one step of the chain makes (see [`analyse`]).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Effect {
    /// The step's key: `leaf_rule`, `inclusion`, `mailbox`, `directions` or `rays`.
    pub name: &'static str,
    /// What the step switches to, in words ("bbox inclusion").
    pub label: String,
    /// Change of the predicted N_I.
    pub n_i: f64,
    /// Change of the predicted N_S.
    pub n_s: f64,
}

/// The steps of the chain, in their fixed order, with the section of `docs/THEORY.md`
/// that derives each.
pub const STEPS: [(&str, &str); 5] = [
    ("leaf_rule", "THEORY.md §E1: the leaf rule changes the cells walked"),
    ("inclusion", "THEORY.md §E2: bbox inclusion grows each cell's reference region from the rounded box (Steiner) to the box grown by r"),
    ("mailbox", "THEORY.md §E3 (eq. P5): without a mailbox every visited cell tests its references again, less those that would have stopped the ray"),
    ("directions", "THEORY.md §E4: isotropic rays cross |dx|+|dy|+|dz| (mean 3/2) cells per cell edge; §5 counts along an axis"),
    ("rays", "THEORY.md §E5 (eq. P3): rays that leave the finite box, start near its faces, inside a sphere, or outside the field"),
];

/// The paper's closed forms for one scheme at `ρ`, `r` and `d`, with the keys
/// `accelscope theory` uses for that scheme.
#[derive(Clone, Debug, PartialEq, Serialize)]
#[serde(untagged)]
pub enum PaperValues {
    /// §4.1 and §5.1.
    Grid {
        /// Intensity.
        rho: f64,
        /// Sphere radius.
        radius: f64,
        /// a / r.
        d: f64,
        /// §4.1 lower bound.
        n_i_lower: f64,
        /// §4.1 upper bound.
        n_i_upper: f64,
        /// §5.1.
        n_s: f64,
    },
    /// §4.2 and §5.2 (typo corrected), `d` from the octree's minimum leaf edge.
    Octree {
        /// Intensity.
        rho: f64,
        /// Sphere radius.
        radius: f64,
        /// Minimum leaf edge over r.
        d: f64,
        /// §4.2 lower bound.
        n_i_lower: f64,
        /// §4.2 upper bound.
        n_i_upper: f64,
        /// §5.2 lower bound.
        n_s_lower: f64,
        /// §5.2 upper bound.
        n_s_upper: f64,
    },
    /// §4.3 and §5.3, for the extrema-split kd-tree (`d = 2`).
    KdTree {
        /// Intensity.
        rho: f64,
        /// Sphere radius.
        radius: f64,
        /// 2 (cells fitted to their sphere).
        d: f64,
        /// 6/π.
        n_i: f64,
        /// §5.3.
        n_s: f64,
    },
}

impl PaperValues {
    /// The closed forms for `config` over `scene` as `accel` built it; `None` where
    /// none applies (not Poisson spheres, r = 0, a SAH kd-tree, a BVH).
    pub fn of(scene: &Scene, config: &SchemeConfig, accel: &Accel) -> Option<Self> {
        let m = scene.model?;
        let (rho, r) = (m.rho, m.radius);
        if !(r > 0.0 && rho > 0.0) {
            return None;
        }
        Some(match config {
            SchemeConfig::Grid(_) => {
                let a = grid_cell_edge(accel)?;
                let d = a / r;
                PaperValues::Grid {
                    rho,
                    radius: r,
                    d,
                    n_i_lower: theory::grid_n_i_lower(d),
                    n_i_upper: theory::grid_n_i_upper(d),
                    n_s: theory::grid_n_s(rho, a, r),
                }
            }
            SchemeConfig::Octree(c) => {
                let root = accel.root_box().extent().max_element() as f64;
                let a = root / 2f64.powi(c.max_depth as i32);
                let d = a / r;
                PaperValues::Octree {
                    rho,
                    radius: r,
                    d,
                    n_i_lower: theory::octree_n_i_lower(d),
                    n_i_upper: theory::octree_n_i_upper(d),
                    n_s_lower: theory::octree_n_s_lower(rho, a, r),
                    n_s_upper: theory::octree_n_s_upper(rho, a, r),
                }
            }
            SchemeConfig::KdTree(c) if c.split == KdSplit::Extrema => PaperValues::KdTree {
                rho,
                radius: r,
                d: 2.0,
                n_i: theory::kdtree_n_i(),
                n_s: theory::kdtree_n_s(rho, r),
            },
            _ => return None,
        })
    }

    /// `(ρ, r, d)`.
    pub fn params(&self) -> (f64, f64, f64) {
        match *self {
            PaperValues::Grid { rho, radius, d, .. }
            | PaperValues::Octree { rho, radius, d, .. }
            | PaperValues::KdTree { rho, radius, d, .. } => (rho, radius, d),
        }
    }

    /// `E[N_I]` as (lower, upper); equal for a value.
    pub fn n_i(&self) -> (f64, f64) {
        match *self {
            PaperValues::Grid {
                n_i_lower,
                n_i_upper,
                ..
            }
            | PaperValues::Octree {
                n_i_lower,
                n_i_upper,
                ..
            } => (n_i_lower, n_i_upper),
            PaperValues::KdTree { n_i, .. } => (n_i, n_i),
        }
    }

    /// `E[N_S]` as (lower, upper); equal for a value. §5 counts boundaries crossed,
    /// so a measured N_S holds one more leaf: the one the ray starts in.
    pub fn n_s(&self) -> (f64, f64) {
        match *self {
            PaperValues::Grid { n_s, .. } | PaperValues::KdTree { n_s, .. } => (n_s, n_s),
            PaperValues::Octree {
                n_s_lower,
                n_s_upper,
                ..
            } => (n_s_lower, n_s_upper),
        }
    }
}

/// The grid's cell edge `a` (the mean of its three edges; they are equal for
/// `--d`), or `None` for another scheme.
fn grid_cell_edge(accel: &Accel) -> Option<f64> {
    match accel {
        Accel::Grid(g) => Some(g.cell_size.as_dvec3().element_sum() / 3.0),
        _ => None,
    }
}

// ---------------------------------------------------------------- the walk

/// One leaf a ray crosses.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Span {
    /// Index into the structure's leaves.
    pub leaf: u32,
    /// Where the ray enters it.
    pub t_enter: f32,
    /// Where the ray leaves it.
    pub t_exit: f32,
}

struct SpanSink(Vec<Span>);

impl TraceSink for SpanSink {
    const RECORDS: bool = true;
    const MODE: TraceMode = TraceMode::Walk;
    #[inline]
    fn event(&mut self, e: TraceEvent) {
        if let TraceEvent::Leaf {
            leaf,
            t_enter,
            t_exit,
        } = e
        {
            self.0.push(Span {
                leaf,
                t_enter,
                t_exit,
            });
        }
    }
}

/// The leaves `ray` crosses up to its `t_max`, in traversal order, without testing
/// any object ([`TraceMode::Walk`]).
pub fn walk(accel: &Accel, objects: &[Object], ray: &Ray) -> Result<Vec<Span>, TraceError> {
    let (_, sink) = accel.trace_into(objects, ray, None, SpanSink(Vec::new()))?;
    Ok(sink.0)
}

// ---------------------------------------------------------------- the field

/// The Poisson field of a scene: intensity, radius and the centres' box.
#[derive(Clone, Copy, Debug)]
struct Field {
    rho: f64,
    r: f64,
    lo: DVec3,
    hi: DVec3,
}

impl Field {
    fn of(m: &PoissonModel) -> Self {
        Self {
            rho: m.rho,
            r: m.radius,
            lo: m.centre_box.min.as_dvec3(),
            hi: m.centre_box.max.as_dvec3(),
        }
    }

    /// The share of the disc of radius `r` around `p`, perpendicular to `u`, that
    /// lies in the centres' box (eq. P3's `f`): a linear ramp across each face, over
    /// the disc's half-width `r·√(1 − u_k²)` along that axis, multiplied over axes.
    fn disc_share(&self, p: DVec3, u: DVec3) -> f64 {
        let mut f = 1.0;
        for k in 0..3 {
            let h = self.r * (1.0 - u[k] * u[k]).max(0.0).sqrt();
            let inside = (p[k] - self.lo[k]).min(self.hi[k] - p[k]);
            let fk = if h <= 1e-9 * self.r {
                f64::from(u8::from(inside >= 0.0))
            } else {
                let cap = ((self.hi[k] - self.lo[k]) / (2.0 * h)).min(1.0);
                ((inside + h) / (2.0 * h)).clamp(0.0, cap)
            };
            f *= fk;
        }
        f
    }

    /// The share of the ball of radius `r` around `o` inside the centres' box.
    fn ball_share(&self, o: DVec3) -> f64 {
        (0..3)
            .map(|k| {
                let inside = (o[k] - self.lo[k]).min(self.hi[k] - o[k]);
                ((inside + self.r) / (2.0 * self.r)).clamp(0.0, 1.0)
            })
            .product()
    }

    /// `ρ πr² ∫_{t0}^{t1} f(o + s u) ds`, the expected number of centres whose sphere
    /// the ray meets first between `t0` and `t1` (eq. P3), by Simpson's rule on
    /// pieces of `2r` (at most 32 pieces a span: the ramps are linear, so a longer
    /// piece over uniform field loses nothing).
    fn hazard(&self, o: DVec3, u: DVec3, t0: f64, t1: f64) -> f64 {
        if t1 <= t0 {
            return 0.0;
        }
        let len = t1 - t0;
        let pieces = (len / (2.0 * self.r)).ceil().clamp(1.0, 32.0) as usize;
        let h = len / pieces as f64;
        let f = |t: f64| self.disc_share(o + u * t, u);
        let mut sum = 0.0;
        for i in 0..pieces {
            let a = t0 + h * i as f64;
            sum += h / 6.0 * (f(a) + 4.0 * f(a + 0.5 * h) + f(a + h));
        }
        self.rho * PI * self.r * self.r * sum
    }

    /// `V_in(t)`: the volume of centres within `r` of the origin whose sphere the ray
    /// leaves before `t` (eq. P3b): `πr²t − πt³/12` for `t < 2r`, then `4πr³/3`.
    fn origin_ball_volume(&self, t: f64) -> f64 {
        let r = self.r;
        if t >= 2.0 * r {
            4.0 * PI * r * r * r / 3.0
        } else {
            PI * r * r * t - PI * t * t * t / 12.0
        }
    }

    /// Volume of a leaf's reference region: the centres whose object the leaf holds.
    /// Exact inclusion: the leaf's Minkowski sum with a ball of radius `r`
    /// (Steiner: `V + S r + M r² + 4πr³/3`, `M = π(e_x + e_y + e_z)`); bbox inclusion:
    /// the leaf grown by `r` on every side.
    fn region_volume(&self, cell: &Aabb, inclusion: Inclusion) -> f64 {
        let e = cell.extent().as_dvec3().max(DVec3::ZERO);
        let r = self.r;
        match inclusion {
            Inclusion::BBox => (e + DVec3::splat(2.0 * r)).element_product(),
            Inclusion::Exact => {
                e.element_product()
                    + 2.0 * r * (e.x * e.y + e.y * e.z + e.z * e.x)
                    + PI * r * r * e.element_sum()
                    + 4.0 * PI * r * r * r / 3.0
            }
        }
    }

    /// `φ_j` of eq. P5: the share of leaf `cell`'s reference region whose spheres the
    /// ray would already have hit before entering it at `t` (point `p`): the half
    /// ball ahead of `p` and the cylinder of radius `r` behind it, as far back as the
    /// region reaches (the leaf grown by `r`).
    fn seen_share(&self, cell: &Aabb, inclusion: Inclusion, p: DVec3, u: DVec3, t: f64) -> f64 {
        if t <= 0.0 {
            return 0.0;
        }
        let r = self.r;
        let lo = cell.min.as_dvec3() - DVec3::splat(r);
        let hi = cell.max.as_dvec3() + DVec3::splat(r);
        // Distance from p backwards along −u to where the grown leaf ends.
        let mut back = f64::INFINITY;
        for k in 0..3 {
            let d = -u[k];
            if d > 0.0 {
                back = back.min((hi[k] - p[k]) / d);
            } else if d < 0.0 {
                back = back.min((lo[k] - p[k]) / d);
            }
        }
        let back = back.max(0.0).min(t);
        // Only centres in the field count, ahead of p and along the cylinder behind it
        // (taken at its middle); the leaf's objects are spread over the part of its
        // region inside the field.
        let ahead = 2.0 * PI * r * r * r / 3.0 * self.ball_share(p);
        let behind = PI * r * r * back * self.disc_share(p - u * (0.5 * back), u);
        let grown = (hi - lo).max(DVec3::ZERO).element_product();
        let inside = (hi.min(self.hi) - lo.max(self.lo))
            .max(DVec3::ZERO)
            .element_product();
        let clip = if grown > 0.0 { inside / grown } else { 0.0 };
        let region = self.region_volume(cell, inclusion) * clip;
        if region.is_nan() || region <= 0.0 {
            return 0.0;
        }
        ((ahead + behind) / region).min(1.0)
    }
}

// ---------------------------------------------------------------- the model

/// How many of `ids` the ray has not met before, marking them: the mailbox's own rule.
fn fresh(mailbox: &mut Mailbox, ids: &[u32]) -> usize {
    ids.iter().filter(|&&o| !mailbox.seen(o)).count()
}

/// The model's means over a ray set: N_I with and without a mailbox (one walk gives
/// both), and N_S, which the mailbox does not change.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Counts {
    /// E\[N_I\] with a mailbox (eq. P4).
    pub n_i_mailbox: f64,
    /// E\[N_I\] without one (eq. P5).
    pub n_i_repeated: f64,
    /// E\[N_S\] (eq. P1).
    pub n_s: f64,
}

impl Counts {
    /// `(E[N_I], E[N_S])` with the mailbox on or off.
    pub fn with(&self, mailbox: bool) -> (f64, f64) {
        let n_i = if mailbox {
            self.n_i_mailbox
        } else {
            self.n_i_repeated
        };
        (n_i, self.n_s)
    }
}

/// The model for one structure: its leaves and how it was built.
pub struct Model<'a> {
    scene: &'a Scene,
    accel: &'a Accel,
    leaves: &'a [LeafCell],
    inclusion: Inclusion,
}

impl<'a> Model<'a> {
    /// The model of `accel` over `scene`, whose leaves are `leaves`
    /// (`accel.leaves()`), built with `inclusion`.
    pub fn new(
        scene: &'a Scene,
        accel: &'a Accel,
        leaves: &'a [LeafCell],
        inclusion: Inclusion,
    ) -> Self {
        Self {
            scene,
            accel,
            leaves,
            inclusion,
        }
    }

    /// The means over `rays` by eq. P1–P5, for a Poisson scene; `None` without the
    /// model, or for no rays.
    pub fn poisson(&self, rays: &[Ray], ctx: RayContext) -> Result<Option<Counts>, TraceError> {
        let Some(m) = self.scene.model else {
            return Ok(None);
        };
        if rays.is_empty() || m.radius <= 0.0 {
            return Ok(None);
        }
        let field = Field::of(&m);
        let n = self.scene.objects.len();
        let sums = rays
            .par_chunks(256)
            .map_init(
                || Mailbox::new(n),
                |mailbox, chunk| -> Result<Counts, TraceError> {
                    let mut acc = Counts::default();
                    for ray in chunk {
                        let c = self.poisson_ray(&field, ray, ctx, mailbox)?;
                        acc.n_i_mailbox += c.n_i_mailbox;
                        acc.n_i_repeated += c.n_i_repeated;
                        acc.n_s += c.n_s;
                    }
                    Ok(acc)
                },
            )
            .collect::<Result<Vec<_>, _>>()?;
        let k = rays.len() as f64;
        Ok(Some(sums.iter().fold(Counts::default(), |a, b| Counts {
            n_i_mailbox: a.n_i_mailbox + b.n_i_mailbox / k,
            n_i_repeated: a.n_i_repeated + b.n_i_repeated / k,
            n_s: a.n_s + b.n_s / k,
        })))
    }

    /// Eq. P1–P5 for one ray, with the mailbox of its thread.
    fn poisson_ray(
        &self,
        field: &Field,
        ray: &Ray,
        ctx: RayContext,
        mailbox: &mut Mailbox,
    ) -> Result<Counts, TraceError> {
        let spans = walk(self.accel, &self.scene.objects, ray)?;
        mailbox.next_ray(self.scene.objects.len());
        let o = ray.origin.as_dvec3();
        let u = ray.dir.as_dvec3();
        let stops = ctx.mode == TraceMode::FirstHit;
        let ball = if ctx.origins_free {
            0.0
        } else {
            field.ball_share(o)
        };
        let t_start = f64::from(ray.t_min.max(0.0));
        let front_at_origin = field.ball_share(o + u * t_start);
        // Cumulative hazard up to `t_done`.
        let (mut hz, mut t_done) = (0.0, t_start);
        let mut c = Counts::default();
        for sp in &spans {
            let t = f64::from(sp.t_enter).max(t_start);
            let h_t = if t >= t_done {
                hz += field.hazard(o, u, t_done, t);
                t_done = t;
                hz
            } else {
                // A BVH may enter an overlapping leaf behind the last one.
                hz - field.hazard(o, u, t, t_done)
            };
            let survive = if stops {
                // The capsule's front half ball moves with the ray: it adds the
                // centres ahead of the point that lie in the field, less those ahead of
                // the origin, which the cylinder already holds (eq. P3).
                let caps = field.rho
                    * (2.0 * PI * field.r.powi(3) / 3.0)
                    * (field.ball_share(o + u * t) - front_at_origin);
                (-(h_t + caps + field.rho * ball * field.origin_ball_volume(t - t_start))).exp()
            } else {
                1.0
            };
            let cell = &self.leaves[sp.leaf as usize];
            c.n_s += survive;
            c.n_i_mailbox += survive * fresh(mailbox, &cell.objects) as f64;
            let repeated = if stops {
                let p = o + u * t;
                let phi = field.seen_share(&cell.bounds, self.inclusion, p, u, t - t_start);
                cell.objects.len() as f64 * (1.0 - phi)
            } else {
                cell.objects.len() as f64
            };
            c.n_i_repeated += survive * repeated;
        }
        Ok(c)
    }
}

/// Crofton's formula for isotropic uniform lines through box `b` traced without
/// stopping and without a mailbox (THEORY.md eq. C1–C2): a convex leaf is crossed with
/// probability `area(leaf ∩ b) / area(b)`, so
/// `E[N_S] = Σ area(leaf ∩ b) / area(b)` and
/// `E[N_I] = Σ area(leaf ∩ b) · |objects(leaf)| / area(b)`.
pub fn crofton(leaves: &[LeafCell], b: Aabb) -> (f64, f64) {
    let total = f64::from(b.surface_area());
    if total.is_nan() || total <= 0.0 {
        return (0.0, 0.0);
    }
    let (mut n_i, mut n_s) = (0.0, 0.0);
    for l in leaves {
        let part = l.bounds.intersection(b);
        if part.is_empty() {
            continue;
        }
        let a = f64::from(part.surface_area()) / total;
        n_s += a;
        n_i += a * l.objects.len() as f64;
    }
    (n_i, n_s)
}

// ---------------------------------------------------------------- the chain

/// What the chain starts from: the current set-up.
pub struct Setup<'a> {
    /// The scene.
    pub scene: &'a Scene,
    /// The scheme as configured.
    pub config: &'a SchemeConfig,
    /// Its build options (the inclusion rule in use).
    pub options: &'a BuildOptions,
    /// The structure built from them.
    pub accel: &'a Accel,
    /// Whether the mailbox is on.
    pub mailbox: bool,
    /// The rays in use (for N_I, where the regime traces two sets).
    pub rays: &'a [Ray],
    /// The regime's axis-parallel rays for N_S, when the set-up is the regime.
    pub rays_n_s: Option<&'a [Ray]>,
    /// What kind of rays they are.
    pub ctx: RayContext,
}

/// The prediction for the current set-up and the steps to it from the regime.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Analysis {
    /// For the settings and rays in use.
    pub predicted: Option<Predicted>,
    /// The model in the paper's regime (the chain's start); `None` without a model.
    pub regime: Option<Predicted>,
    /// The steps from `regime` to `predicted`, in the order of [`STEPS`]; their sum
    /// is `predicted − regime`.
    pub effects: Vec<Effect>,
}

/// The number of regime rays each step of the chain walks, at most.
pub const CHAIN_RAYS: usize = 20_000;

/// The model's name for the current rays.
fn model_name(scene: &Scene, ctx: RayContext, mailbox: bool) -> String {
    match (scene.model.is_some(), ctx.mode) {
        (_, TraceMode::Through) if !mailbox => {
            "crofton: surface-area sum over the leaves (exact for lines)".into()
        }
        (true, _) => "poisson: leaf walk with the free-path law (THEORY.md eq. P1-P5)".into(),
        (false, _) => {
            "crofton: surface-area sum over the leaves, an upper bound (rays that stop at a hit, or a mailbox, test less)"
                .into()
        }
    }
}

/// The prediction for `setup` and, for a Poisson scene, the chain from the paper's
/// regime to it: regime (exact inclusion, mailbox, the regime's leaf rule, isotropic
/// rays for N_I and axis-parallel ones for N_S, deep origins) → the leaf rule in use →
/// the inclusion in use → the mailbox in use → isotropic directions for N_S → the rays
/// in use. Each step changes one assumption; effects interact, so the order matters.
/// `regime_rays` is how many regime rays the chain draws (at most [`CHAIN_RAYS`]).
pub fn analyse(setup: &Setup, regime_rays: usize, seed: u64) -> Result<Analysis, PredictError> {
    let scene = setup.scene;
    let leaves = setup.accel.leaves();
    let current = Model::new(scene, setup.accel, &leaves, setup.options.inclusion);
    let lines_exact = setup.ctx.mode == TraceMode::Through && !setup.mailbox;
    let crofton_now = || crofton(&leaves, scene.bounds);
    let current_value = if lines_exact || scene.model.is_none() {
        Some(crofton_now())
    } else {
        let both = current
            .poisson(setup.rays, setup.ctx)?
            .map(|c| c.with(setup.mailbox));
        match setup.rays_n_s {
            Some(axis) => {
                let n_s = current.poisson(axis, setup.ctx)?;
                both.zip(n_s).map(|((n_i, _), c)| (n_i, c.n_s))
            }
            None => both,
        }
    };
    let predicted = current_value.map(|(n_i, n_s)| Predicted {
        n_i,
        n_s,
        model: model_name(scene, setup.ctx, setup.mailbox),
        upper_bound: !lines_exact && scene.model.is_none(),
    });
    let Some(_) = scene.model else {
        return Ok(Analysis {
            predicted,
            regime: None,
            effects: Vec::new(),
        });
    };
    let n = regime_rays.clamp(1, CHAIN_RAYS);
    // A field too dense to place the regime's origins outside the spheres has no regime.
    let Some((iso, axis)) = regime::regime_sets(scene, n, seed) else {
        return Ok(Analysis {
            predicted,
            regime: None,
            effects: Vec::new(),
        });
    };
    // The structures the chain needs: the regime's, and the current leaf rule's with
    // exact inclusion; the current structure where a step's settings equal it.
    let exact = BuildOptions {
        inclusion: Inclusion::Exact,
        ..*setup.options
    };
    let paper_cfg = regime::paper_config(setup.config);
    let same_incl = setup.options.inclusion == Inclusion::Exact;
    let build = |cfg: &SchemeConfig, step: &'static str| {
        Accel::build(scene, cfg, &exact).map_err(|source| PredictError::Build { step, source })
    };
    let regime_accel = if paper_cfg == *setup.config && same_incl {
        None
    } else {
        Some(build(&paper_cfg, "regime")?)
    };
    let rule_accel = if paper_cfg == *setup.config || same_incl {
        None
    } else {
        Some(build(setup.config, "leaf rule")?)
    };
    let regime_ref = regime_accel.as_ref().unwrap_or(setup.accel);
    let rule_ref = match (&rule_accel, paper_cfg == *setup.config) {
        (Some(a), _) => a,
        (None, true) => regime_ref,
        (None, false) => setup.accel,
    };
    let regime_leaves = regime_accel.as_ref().map(|a| a.leaves());
    let rule_leaves = rule_accel.as_ref().map(|a| a.leaves());
    let leaves_of = |a: &Accel| -> &[LeafCell] {
        if std::ptr::eq(a, setup.accel) {
            &leaves
        } else if regime_accel.as_ref().is_some_and(|r| std::ptr::eq(a, r)) {
            regime_leaves.as_deref().unwrap_or(&[])
        } else {
            rule_leaves.as_deref().unwrap_or(&[])
        }
    };
    // One walk of each structure over each regime set gives every count the steps use.
    let counts = |a: &Accel, incl: Inclusion| -> Result<(Counts, Counts), PredictError> {
        let model = Model::new(scene, a, leaves_of(a), incl);
        let of = |rays: &[Ray]| -> Result<Counts, PredictError> {
            Ok(model.poisson(rays, RayContext::REGIME)?.unwrap_or_default())
        };
        Ok((of(&iso)?, of(&axis)?))
    };
    let incl = setup.options.inclusion;
    let regime_counts = counts(regime_ref, Inclusion::Exact)?;
    let rule_counts = if std::ptr::eq(rule_ref, regime_ref) {
        regime_counts
    } else {
        counts(rule_ref, Inclusion::Exact)?
    };
    let current_counts = if std::ptr::eq(setup.accel, rule_ref) {
        rule_counts
    } else {
        counts(setup.accel, incl)?
    };
    // N_I from the isotropic set, N_S from the axis-parallel one.
    let pair = |(iso, axis): (Counts, Counts), mailbox: bool| (iso.with(mailbox).0, axis.n_s);
    let p0 = pair(regime_counts, true);
    let p1 = pair(rule_counts, true);
    let p2 = pair(current_counts, true);
    let p3 = pair(current_counts, setup.mailbox);
    let p4 = if setup.rays_n_s.is_some() {
        p3
    } else {
        (p3.0, current_counts.0.n_s)
    };
    let p5 = current_value.unwrap_or(p4);
    let labels = step_labels(setup);
    let points = [p0, p1, p2, p3, p4, p5];
    let effects = (0..5)
        .map(|k| Effect {
            name: STEPS[k].0,
            label: labels[k].clone(),
            n_i: points[k + 1].0 - points[k].0,
            n_s: points[k + 1].1 - points[k].1,
        })
        .collect();
    Ok(Analysis {
        predicted,
        regime: Some(Predicted {
            n_i: p0.0,
            n_s: p0.1,
            model: "poisson: leaf walk in the paper's regime".into(),
            upper_bound: false,
        }),
        effects,
    })
}

/// Words for what each step switches to.
fn step_labels(setup: &Setup) -> [String; 5] {
    let rule = match setup.config {
        SchemeConfig::Octree(c) if !c.refine_to_min => {
            format!("octree leaves of up to {} objects", c.leaf_size)
        }
        SchemeConfig::KdTree(c) if c.split == KdSplit::Sah => "SAH kd-tree".into(),
        _ => "leaf rule as in the paper".into(),
    };
    let incl = match setup.options.inclusion {
        Inclusion::BBox => "bbox inclusion",
        Inclusion::Exact => "exact inclusion",
    };
    let mb = if setup.mailbox {
        "mailbox on"
    } else {
        "no mailbox"
    };
    let rays = match setup.ctx.mode {
        TraceMode::Through => "lines through the box (no stopping)",
        _ => "the rays in use (finite box, origins)",
    };
    [
        rule,
        incl.into(),
        mb.into(),
        "isotropic directions".into(),
        rays.into(),
    ]
}
