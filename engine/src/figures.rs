//! The measured points of the paper's Figures 7 and 8 (§6), for `accelscope figure`
//! and the app's sweeps alike: which scenes, schemes and settings each point uses, and
//! how it is measured, in the set-up the user chose and in the paper's regime.
//!
//! - Figure 7: E\[N_I\] against d = a/r: the grid at [`FIG7_GRID_D`], the octree
//!   refined to its minimum cells at [`FIG7_OCTREE_DEPTHS`], and the SAH kd-tree,
//!   whose §4.3 cell is a = 2r.
//! - Figure 8: E\[N_S\] against ρa³ at a = [`FIG8_D`]·r: Poisson scenes at
//!   [`FIG8_RHO_A3`], with the grid, an octree whose minimum cells are exactly a wide,
//!   and the SAH kd-tree.
//!
//! A regime point ([`regime_point`]) is traced with exact inclusion, a mailbox, the
//! regime's leaf rules and its deep rays (isotropic for N_I, axis-parallel for N_S),
//! on a field large enough to keep them in it ([`regime_spheres`]).

use crate::batch::{trace_all, MeanCi, Progress, RaySummary};
use crate::geom::Ray;
use crate::rays::random_rays;
use crate::regime;
use crate::scene::poisson::{generate, PoissonParams};
use crate::scene::{Scene, SceneError};
use crate::schemes::{
    Accel, BuildError, BuildOptions, GridConfig, GridResolution, Inclusion, KdConfig, OctreeConfig,
    SchemeConfig,
};
use crate::trace::TraceError;

/// Figure 7's grid refinement levels d = a/r.
pub const FIG7_GRID_D: [f64; 10] = [0.25, 0.5, 0.75, 1.0, 1.5, 2.0, 3.0, 4.0, 5.0, 6.0];
/// Figure 7's octree depths (minimum cells refined to).
pub const FIG7_OCTREE_DEPTHS: [u32; 5] = [4, 5, 6, 7, 8];
/// Figure 7's intensity ρ for the scene `accelscope figure` generates.
pub const FIG7_RHO: f64 = 0.05;
/// Figure 8's grid refinement d = a/r.
pub const FIG8_D: f64 = 2.0;
/// Figure 8's values of ρa³ (at r = 1, ρ from 0.00125 to 0.25).
pub const FIG8_RHO_A3: [f64; 9] = [0.01, 0.02, 0.04, 0.08, 0.16, 0.4, 0.8, 1.6, 2.0];
/// Spheres in each scene `accelscope figure` generates.
pub const SPHERES: usize = 20_000;
/// Spheres in each Figure 8 scene of the app's live sweep.
pub const QUICK_SPHERES: usize = 3000;
/// The largest field a regime point generates.
pub const REGIME_MAX_SPHERES: usize = 200_000;

/// Why a figure point could not be measured.
#[derive(Debug, thiserror::Error)]
pub enum FigureError {
    /// A Poisson scene could not be generated.
    #[error("generating {params}: {source}")]
    Scene {
        /// What was asked for.
        params: PoissonParams,
        /// Why it failed.
        source: SceneError,
    },
    /// A structure could not be built.
    #[error("building the {scheme} over {scene}: {source}")]
    Build {
        /// The scheme's name.
        scheme: &'static str,
        /// The scene's name.
        scene: String,
        /// Why it failed.
        source: BuildError,
    },
    /// A ray could not be traced.
    #[error(transparent)]
    Trace(#[from] TraceError),
    /// The regime found no room for its ray origins outside the spheres.
    #[error("{0}: no room for the regime's origins outside the spheres")]
    NoRegimeRoom(String),
}

/// One measured point.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Point {
    /// The x coordinate: d = a/r (Figure 7) or ρa³ (Figure 8).
    pub x: f64,
    /// The leaf edge a the point was measured with.
    pub a: f64,
    /// Ray–object tests per ray.
    pub n_i: MeanCi,
    /// Leaves visited per ray (for a regime point, over its axis-parallel rays).
    pub n_s: MeanCi,
    /// Leaves plus interior nodes visited per ray (traversal steps).
    pub steps: MeanCi,
}

/// The set-up measured beside the paper's regime: build options (the inclusion rule)
/// and mailboxing.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Setup {
    /// Build options.
    pub options: BuildOptions,
    /// Test each object at most once per ray.
    pub mailbox: bool,
}

/// What a sweep reports as it goes.
#[derive(Clone, Copy, Debug)]
pub enum Measured<'a> {
    /// A Figure 8 scene was generated, at this ρa³.
    Scene {
        /// The scene's parameters.
        params: &'a PoissonParams,
        /// Its ρa³.
        x: f64,
    },
    /// A point of the named series was measured.
    Point {
        /// The series.
        series: &'a str,
        /// The point.
        point: &'a Point,
    },
}

/// What a sweep measures, and with how many rays.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Plan {
    /// The set-up beside the regime.
    pub setup: Setup,
    /// Rays per point (per ray set for regime points).
    pub rays: usize,
    /// Seed of the generated scenes and of the rays.
    pub seed: u64,
    /// Also measure the paper's regime.
    pub regime: bool,
    /// Also measure the octree series.
    pub octree: bool,
}

/// Builds `config` over `scene`, traces `rays` and summarises them, with the traversal
/// steps. `None` when cancelled.
pub fn measure(
    scene: &Scene,
    rays: &[Ray],
    config: &SchemeConfig,
    setup: &Setup,
    progress: Option<&Progress>,
) -> Result<Option<(Accel, RaySummary, MeanCi)>, FigureError> {
    let accel =
        Accel::build(scene, config, &setup.options).map_err(|source| FigureError::Build {
            scheme: config.name(),
            scene: scene.name.clone(),
            source,
        })?;
    let Some(out) = trace_all(scene, &accel, rays, setup.mailbox, progress)? else {
        return Ok(None);
    };
    let steps = MeanCi::of(
        out.iter()
            .map(|o| f64::from(o.counters.n_s) + f64::from(o.counters.n_inner)),
    );
    Ok(Some((accel, RaySummary::of(&out), steps)))
}

/// A point from a summary.
fn point(x: f64, a: f64, s: &RaySummary, steps: MeanCi) -> Point {
    Point {
        x,
        a,
        n_i: s.n_i,
        n_s: s.n_s,
        steps,
    }
}

/// A point of `config` measured in the paper's regime, with `n_rays` rays in each of
/// its two sets, and the larger share of them that left the field before a hit. Its
/// `n_s` holds the steps §5 counts: the leaves visited less the one the ray starts in.
/// `None` when cancelled.
#[allow(clippy::too_many_arguments)]
pub fn regime_point(
    scene: &Scene,
    config: &SchemeConfig,
    options: &BuildOptions,
    x: f64,
    a: f64,
    n_rays: usize,
    seed: u64,
    progress: Option<&Progress>,
) -> Result<Option<(Point, f64)>, FigureError> {
    let setup = Setup {
        options: BuildOptions {
            inclusion: Inclusion::Exact,
            ..*options
        },
        mailbox: true,
    };
    let cfg = regime::paper_config(config);
    let (iso, axis) = regime::regime_sets(scene, n_rays, seed)
        .ok_or_else(|| FigureError::NoRegimeRoom(scene.name.clone()))?;
    let Some((_, s_i, _)) = measure(scene, &iso, &cfg, &setup, progress)? else {
        return Ok(None);
    };
    let Some((_, s_s, steps)) = measure(scene, &axis, &cfg, &setup, progress)? else {
        return Ok(None);
    };
    let left = s_i.left_fraction().max(s_s.left_fraction());
    let n_s = MeanCi {
        mean: s_s.n_s.mean - 1.0,
        ci95: s_s.n_s.ci95,
    };
    Ok(Some((
        Point {
            x,
            a,
            n_i: s_i.n_i,
            n_s,
            steps,
        },
        left,
    )))
}

/// Spheres of a regime field at intensity ρ and radius r: 14/(ρ²r⁶), enough to keep
/// 98% of the regime's rays in the field (docs/THEORY.md §4), within `min` and
/// [`REGIME_MAX_SPHERES`].
pub fn regime_spheres(rho: f64, radius: f64, min: usize) -> usize {
    let r = radius.max(1e-6);
    ((14.0 / (rho * rho * r.powi(6))) as usize).clamp(min, REGIME_MAX_SPHERES.max(min))
}

/// The octree depth, and build options whose root margin pads the bounding cube to
/// `leaf · 2^depth`, that make the octree's minimum cells exactly `leaf` wide.
///
/// Without the padding the leaf edge would be the scene's extent over a power of two,
/// anywhere within a factor √2 of `leaf`. The padding is empty space outside the
/// scene, which rays only cross on their way out.
pub fn octree_for_leaf_edge(scene: &Scene, leaf: f64) -> (u32, BuildOptions) {
    let extent = f64::from(scene.bounds.extent().max_element()).max(leaf);
    let depth = (extent / leaf).log2().ceil().max(0.0) as u32;
    let cube = leaf * 2f64.powi(depth as i32);
    // The root box grows by margin · extent on each side (`BuildOptions::root_box`).
    let margin = ((cube / extent - 1.0) / 2.0).max(0.0);
    let opts = BuildOptions {
        root_margin: margin as f32,
        ..BuildOptions::default()
    };
    (depth, opts)
}

/// The octree refined to its minimum cells at `depth`, as both figures use it.
fn refined_octree(depth: u32) -> SchemeConfig {
    SchemeConfig::Octree(OctreeConfig {
        max_depth: depth,
        refine_to_min: true,
        cubic_root: true,
        ..OctreeConfig::default()
    })
}

/// The grid at refinement level `d`.
fn grid(d: f64) -> SchemeConfig {
    SchemeConfig::Grid(GridConfig {
        resolution: GridResolution::Refinement(d),
    })
}

/// Figure 7's measured series.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Figure7 {
    /// The grid at each d, in the set-up.
    pub grid_setup: Vec<Point>,
    /// The grid at each d, in the regime (empty unless planned).
    pub grid_regime: Vec<Point>,
    /// The refined octree at each depth (empty unless planned).
    pub octree: Vec<Point>,
    /// The SAH kd-tree, at d = 2.
    pub kdtree: Option<Point>,
    /// The SAH kd-tree in the regime.
    pub kd_regime: Option<Point>,
    /// The largest share of regime rays that left the field before a hit.
    pub left: f64,
}

/// The Poisson scene `accelscope figure 7` measures: n = [`SPHERES`], ρ =
/// [`FIG7_RHO`], r = 1.
pub fn figure7_params(seed: u64) -> PoissonParams {
    PoissonParams {
        n: SPHERES,
        rho: FIG7_RHO,
        radius: 1.0,
        seed,
    }
}

/// Rays traced by [`figure7`], for a progress bar.
pub fn figure7_rays(plan: &Plan, kd: bool) -> usize {
    let per_d = 1 + 2 * usize::from(plan.regime);
    let kd = usize::from(kd) * per_d;
    let oct = if plan.octree {
        FIG7_OCTREE_DEPTHS.len()
    } else {
        0
    };
    plan.rays * (FIG7_GRID_D.len() * per_d + oct + kd)
}

/// Figure 7 over `scene`, whose spheres have radius `radius`: the grid at every
/// [`FIG7_GRID_D`], the octree series if planned, and the kd-tree if `kd`. `report`
/// gets each point as it is measured. `None` when cancelled.
pub fn figure7(
    scene: &Scene,
    radius: f64,
    plan: &Plan,
    kd: bool,
    progress: Option<&Progress>,
    mut report: impl FnMut(Measured<'_>),
) -> Result<Option<Figure7>, FigureError> {
    let rays = random_rays(scene, plan.rays, plan.seed);
    let mut out = Figure7::default();
    for d in FIG7_GRID_D {
        let cfg = grid(d);
        let Some((_, s, steps)) = measure(scene, &rays, &cfg, &plan.setup, progress)? else {
            return Ok(None);
        };
        let p = point(d, d * radius, &s, steps);
        report(Measured::Point {
            series: "grid",
            point: &p,
        });
        out.grid_setup.push(p);
        if plan.regime {
            let opts = &plan.setup.options;
            let r = regime_point(
                scene,
                &cfg,
                opts,
                d,
                d * radius,
                plan.rays,
                plan.seed,
                progress,
            )?;
            let Some((p, l)) = r else {
                return Ok(None);
            };
            report(Measured::Point {
                series: "grid, paper's regime",
                point: &p,
            });
            out.left = out.left.max(l);
            out.grid_regime.push(p);
        }
    }
    if plan.octree {
        for depth in FIG7_OCTREE_DEPTHS {
            let cfg = refined_octree(depth);
            let Some((accel, s, steps)) = measure(scene, &rays, &cfg, &plan.setup, progress)?
            else {
                return Ok(None);
            };
            let a = f64::from(accel.root_box().extent().max_element()) / 2f64.powi(depth as i32);
            let p = point(a / radius, a, &s, steps);
            report(Measured::Point {
                series: &format!("octree, depth {depth}"),
                point: &p,
            });
            out.octree.push(p);
        }
    }
    if kd {
        let cfg = SchemeConfig::KdTree(KdConfig::default());
        let Some((_, s, steps)) = measure(scene, &rays, &cfg, &plan.setup, progress)? else {
            return Ok(None);
        };
        // The paper's kd-tree cell is a = 2r (§4.3), so its point sits at d = 2.
        let p = point(2.0, 2.0 * radius, &s, steps);
        report(Measured::Point {
            series: "kd-tree (SAH)",
            point: &p,
        });
        out.kdtree = Some(p);
        if plan.regime {
            let opts = &plan.setup.options;
            let r = regime_point(
                scene,
                &cfg,
                opts,
                2.0,
                2.0 * radius,
                plan.rays,
                plan.seed,
                progress,
            )?;
            let Some((p, l)) = r else {
                return Ok(None);
            };
            report(Measured::Point {
                series: "kd-tree, paper's regime",
                point: &p,
            });
            out.left = out.left.max(l);
            out.kd_regime = Some(p);
        }
    }
    Ok(Some(out))
}

/// Figure 8's measured series, one point per ρa³ each.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Figure8 {
    /// The grid at d = [`FIG8_D`].
    pub grid: Vec<Point>,
    /// The octree with minimum cells a wide (empty unless planned).
    pub octree: Vec<Point>,
    /// The SAH kd-tree.
    pub kdtree: Vec<Point>,
    /// The grid in the regime (empty unless planned).
    pub grid_regime: Vec<Point>,
    /// The SAH kd-tree in the regime (empty unless planned).
    pub kd_regime: Vec<Point>,
    /// Per ρa³, the share of the regime's rays that left the field before a hit.
    pub left: Vec<f64>,
}

/// Rays traced by [`figure8`], for a progress bar.
pub fn figure8_rays(plan: &Plan) -> usize {
    let per_x = 2 + usize::from(plan.octree) + 4 * usize::from(plan.regime);
    plan.rays * FIG8_RHO_A3.len() * per_x
}

/// Figure 8: a Poisson scene of `spheres` spheres of radius `radius` at every
/// [`FIG8_RHO_A3`], with the grid at d = [`FIG8_D`], the octree if planned, and the
/// kd-tree; in the regime on fields of [`regime_spheres`]. `report` gets each scene
/// and point as it is measured. `None` when cancelled.
pub fn figure8(
    spheres: usize,
    radius: f64,
    plan: &Plan,
    progress: Option<&Progress>,
    mut report: impl FnMut(Measured<'_>),
) -> Result<Option<Figure8>, FigureError> {
    let a = FIG8_D * radius;
    let poisson = |params: PoissonParams| {
        generate(&params).map_err(|source| FigureError::Scene { params, source })
    };
    let mut out = Figure8::default();
    for x in FIG8_RHO_A3 {
        let rho = x / a.powi(3);
        let params = PoissonParams {
            n: spheres,
            rho,
            radius,
            seed: plan.seed,
        };
        let scene = poisson(params)?;
        report(Measured::Scene { params: &params, x });
        let rays = random_rays(&scene, plan.rays, plan.seed);
        let grid = grid(FIG8_D);
        let Some((_, s, steps)) = measure(&scene, &rays, &grid, &plan.setup, progress)? else {
            return Ok(None);
        };
        let p = point(x, a, &s, steps);
        report(Measured::Point {
            series: "grid",
            point: &p,
        });
        out.grid.push(p);

        if plan.octree {
            let (depth, padded) = octree_for_leaf_edge(&scene, a);
            let setup = Setup {
                options: BuildOptions {
                    inclusion: plan.setup.options.inclusion,
                    ..padded
                },
                ..plan.setup
            };
            let cfg = refined_octree(depth);
            let Some((accel, s, steps)) = measure(&scene, &rays, &cfg, &setup, progress)? else {
                return Ok(None);
            };
            let leaf = f64::from(accel.root_box().extent().max_element()) / 2f64.powi(depth as i32);
            let p = point(rho * leaf.powi(3), leaf, &s, steps);
            report(Measured::Point {
                series: &format!("octree, depth {depth}"),
                point: &p,
            });
            out.octree.push(p);
        }

        let kd = SchemeConfig::KdTree(KdConfig::default());
        let Some((_, s, steps)) = measure(&scene, &rays, &kd, &plan.setup, progress)? else {
            return Ok(None);
        };
        let p = point(x, a, &s, steps);
        report(Measured::Point {
            series: "kd-tree (SAH)",
            point: &p,
        });
        out.kdtree.push(p);

        if plan.regime {
            let deep = poisson(PoissonParams {
                n: regime_spheres(rho, radius, spheres),
                ..params
            })?;
            let opts = &plan.setup.options;
            let mut left: f64 = 0.0;
            for (cfg, series, name) in [
                (&grid, &mut out.grid_regime, "grid, paper's regime"),
                (&kd, &mut out.kd_regime, "kd-tree, paper's regime"),
            ] {
                let r = regime_point(&deep, cfg, opts, x, a, plan.rays, plan.seed, progress)?;
                let Some((p, l)) = r else {
                    return Ok(None);
                };
                report(Measured::Point {
                    series: name,
                    point: &p,
                });
                series.push(p);
                left = left.max(l);
            }
            out.left.push(left);
        }
    }
    Ok(Some(out))
}
