//! The paper's Tables 1–5 (Poisson spheres, §6.1): the experiment, the published
//! values the shared paper gives (withheld rows are `None`, never guessed), and the
//! theory for each cell.

use crate::batch::{trace_all, MeanCi, RaySummary};
use crate::geom::Ray;
use crate::predict::{Counts, Model, RayContext};
use crate::rays::{check_ray_count, random_rays, scene_camera_rays, BYTES_PER_RAY};
use crate::rng::Pcg32;
use crate::scene::poisson::{generate, PoissonParams};
use crate::scene::Scene;
use crate::schemes::{
    Accel, BuildOptions, GridConfig, GridResolution, KdConfig, OctreeConfig, SchemeConfig,
};
use crate::theory;
use serde::{Deserialize, Serialize};

/// Why a table cell could not be measured.
#[derive(Debug, thiserror::Error)]
pub enum TablesError {
    /// Only Tables 1–5 are Poisson-sphere tables.
    #[error("table {0}: expected 1..=5")]
    NoSuchTable(u32),
    /// The scene could not be made.
    #[error(transparent)]
    Scene(#[from] crate::scene::SceneError),
    /// The structure could not be built.
    #[error(transparent)]
    Build(#[from] crate::schemes::BuildError),
    /// A traversal failed.
    #[error(transparent)]
    Trace(#[from] crate::trace::TraceError),
    /// The ray set could not be made.
    #[error(transparent)]
    Rays(#[from] crate::rays::RaysError),
    /// The batch was cancelled.
    #[error("cancelled")]
    Cancelled,
    /// The paper's regime could not place its origins outside the spheres.
    #[error("n = {0}, rho = {1}: the field is too dense to place the regime's origins outside every sphere")]
    TooDense(usize, f64),
}

/// The sphere counts of the tables.
pub const NS: [usize; 7] = [1000, 2000, 5000, 10000, 20000, 50000, 100000];
/// The densities of the tables.
pub const RHOS: [f64; 6] = [0.002, 0.004, 0.01, 0.02, 0.05, 0.12];

/// The n of the rows the shared paper prints (the others are withheld).
pub const PRINTED_NS: [usize; 3] = [1000, 10000, 100000];
/// Groups `items` by their options, in order of first appearance: the members of a
/// group share their scenes and traces.
pub fn group_by_options<K>(
    items: impl IntoIterator<Item = (TableOptions, K)>,
) -> Vec<(TableOptions, Vec<K>)> {
    let mut groups: Vec<(TableOptions, Vec<K>)> = Vec::new();
    for (o, k) in items {
        match groups.iter_mut().find(|g| g.0 == o) {
            Some(g) => g.1.push(k),
            None => groups.push((o, vec![k])),
        }
    }
    groups
}

/// The octree's maximum level, which also fixes the grid's cell edge.
pub const LEVELS: u32 = 6;

/// The values printed in the shared paper, rows n = 1000, 10000, 100000
/// (the others are withheld for acceptance testing).
const PAPER: [[[f64; 6]; 3]; 5] = [
    // Table 1: N_I, uniform grid.
    [
        [5.03, 5.5, 5.9, 5.9, 5.7, 5.5],
        [8.6, 8.5, 8.0, 7.4, 6.8, 6.2],
        [12.5, 11.1, 9.3, 8.3, 7.3, 6.7],
    ],
    // Table 2: N_I, octree.
    [
        [4.2, 4.4, 4.5, 4.4, 4.5, 4.7],
        [7.6, 7.2, 6.5, 6.0, 5.6, 5.3],
        [16.2, 14.0, 11.3, 9.7, 8.6, 7.6],
    ],
    // Table 3: N_I, kd-tree.
    [
        [2.8, 3.0, 2.8, 2.6, 2.8, 4.0],
        [4.9, 4.5, 3.5, 2.9, 2.6, 3.1],
        [7.0, 5.7, 4.0, 3.1, 2.7, 2.8],
    ],
    // Table 4: N_S, octree.
    [
        [30.1, 29.2, 27.4, 24.7, 22.3, 19.4],
        [50.8, 44.3, 34.8, 28.0, 22.6, 17.7],
        [61.8, 46.4, 30.6, 22.3, 16.8, 12.6],
    ],
    // Table 5: N_S, kd-tree.
    [
        [26.2, 23.8, 21.4, 19.8, 18.3, 17.5],
        [47.3, 40.4, 32.2, 27.3, 23.6, 20.7],
        [70.6, 54.6, 39.7, 32.4, 27.5, 23.5],
    ],
];

/// The paper's value for table `t` (1..=5) at (n, ρ), or `None` where the shared
/// paper withholds it.
pub fn paper_value(table: u32, n: usize, rho: f64) -> Option<f64> {
    let row = PRINTED_NS.iter().position(|&p| p == n)?;
    let col = RHOS.iter().position(|&r| r == rho)?;
    PAPER
        .get(table.checked_sub(1)? as usize)
        .map(|t| t[row][col])
}

/// What a table measures.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Quantity {
    /// Ray–object tests per ray.
    NI,
    /// Leaves visited per ray.
    NS,
}

/// The scheme of a table.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum TableScheme {
    /// Uniform grid.
    Grid,
    /// Octree.
    Octree,
    /// kd-tree.
    Kdtree,
}

/// Table `t`'s quantity and scheme.
pub fn table_meta(t: u32) -> Option<(Quantity, TableScheme)> {
    Some(match t {
        1 => (Quantity::NI, TableScheme::Grid),
        2 => (Quantity::NI, TableScheme::Octree),
        3 => (Quantity::NI, TableScheme::Kdtree),
        4 => (Quantity::NS, TableScheme::Octree),
        5 => (Quantity::NS, TableScheme::Kdtree),
        _ => return None,
    })
}

/// The ray distributions the tables can use.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum TableRays {
    /// Origins uniform in the scene box, directions uniform (the default).
    #[default]
    Random,
    /// Eye rays from outside the box through a pixel grid.
    Camera,
    /// Rays started on random sphere surfaces, leaving outwards (cosine-weighted),
    /// as secondary rays of a ray tracer are.
    Surface,
}

/// One cell of a table.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct TableCell {
    /// Number of spheres.
    pub n: usize,
    /// Density.
    pub rho: f64,
    /// Measured mean.
    pub measured: f64,
    /// Half-width of its 95% interval.
    pub ci95: f64,
    /// The paper's value, `None` where withheld.
    pub paper: Option<f64>,
    /// Theory: lower bound (or the value, for kd-tree N_I and N_S).
    pub theory_lower: f64,
    /// Theory: upper bound (equal to the lower for single values).
    pub theory_upper: f64,
    /// The prediction of `docs/THEORY.md` (eq. P1–P5, [`crate::predict::Model`]) for
    /// this cell's structure, inclusion, mailbox and rays; `None` for traversal steps
    /// (the model counts leaves, not interior nodes) and where
    /// [`TableOptions::predict`] is off.
    #[serde(default)]
    pub predicted: Option<f64>,
}

/// One table.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Table {
    /// 1..=5.
    pub table: u32,
    /// The set-up it was measured with ([`crate::setups::Setup::name`]).
    #[serde(default)]
    pub setup: String,
    /// What it measures.
    pub quantity: Quantity,
    /// Which scheme.
    pub scheme: TableScheme,
    /// Cells, row-major over n then ρ.
    pub cells: Vec<TableCell>,
}

/// The rays of a table cell.
pub fn table_rays(
    scene: &Scene,
    kind: TableRays,
    n: usize,
    seed: u64,
) -> Result<Vec<Ray>, crate::rays::RaysError> {
    check_ray_count(&format!("--rays {n}"), n as u64, BYTES_PER_RAY)?;
    Ok(match kind {
        TableRays::Random => random_rays(scene, n, seed),
        TableRays::Camera => scene_camera_rays(scene, n)?,
        TableRays::Surface => {
            let mut rng = Pcg32::new(seed, 0x5f);
            let mut out = Vec::with_capacity(n);
            let eps = crate::spd::surface_epsilon(scene);
            while out.len() < n && !scene.objects.is_empty() {
                let o = &scene.objects[rng.below(scene.objects.len() as u32) as usize];
                let c = o.bounds().center();
                let nrm = rng.on_sphere();
                let r = o.bounds().extent().x * 0.5;
                let p = c + nrm * r;
                if let Ok(ray) = Ray::with_range(p, rng.cosine_hemisphere(nrm), eps, f32::INFINITY)
                {
                    out.push(ray);
                }
            }
            out
        }
    })
}

/// The leaf edge a of both grid and octree: the scene box's longest edge over 2^6.
/// The centres fill a cube of volume n/ρ; the spheres reach r beyond it, and the
/// structures cover the spheres, so a = (V^{1/3} + 2r)/2^6 (the paper: V^{1/3}/2^6).
pub fn leaf_edge(scene: &Scene) -> f64 {
    scene.bounds.extent().max_element() as f64 / (1u32 << LEVELS) as f64
}

/// How the tables are measured where the paper leaves it open.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct TableOptions {
    /// Rays per (n, ρ) cell.
    pub rays: usize,
    /// Seed for scenes and rays.
    pub seed: u64,
    /// The ray distribution.
    pub kind: TableRays,
    /// Mailboxing.
    pub mailbox: bool,
    /// The kd-tree's split strategy.
    pub kd_split: crate::schemes::KdSplit,
    /// Measure in the paper's regime ([`crate::regime`]): exact inclusion,
    /// mailbox on, the octree refined to the minimum cell, the kd-tree by extrema
    /// planes, and the regime's own rays (isotropic for N_I, axis-parallel for N_S).
    /// Overrides `kind`, `mailbox`, `kd_split` and `octree_refined`.
    pub regime: bool,
    /// The octree refines every non-empty leaf to the minimum cell (§4.2) instead of
    /// stopping at one object (MO = 1).
    pub octree_refined: bool,
    /// Predict each cell by the model of `docs/THEORY.md` ([`TableCell::predicted`]);
    /// the fit, which compares measurements with the paper only, turns it off.
    pub predict: bool,
}

/// Which structure and ray set a cell was traced with.
type TraceKey = (TableScheme, Quantity);
/// One trace's summary, its traversal steps and the model's prediction for it (`None`
/// where no table of the call needs one).
type Traced = (RaySummary, MeanCi, Option<Counts>);

/// Measures one (n, ρ) scene for the requested tables, each with whether its N_S
/// counts interior nodes too (traversal steps, Havran's N_TS) rather than leaves only;
/// returns a (table, cell) pair for each request, in order. Requests that differ only
/// in that share one trace, which gives both counts.
pub fn measure_cell(
    n: usize,
    rho: f64,
    tables: &[(u32, bool)],
    o: &TableOptions,
) -> Result<Vec<(u32, TableCell)>, TablesError> {
    let (rays_per_cell, seed, kind) = (o.rays, o.seed, o.kind);
    let r = 1.0;
    let scene = generate(&PoissonParams {
        n,
        rho,
        radius: r,
        seed,
    })?;
    let a = leaf_edge(&scene);
    let d = a / r;
    // The regime traces its own sets instead.
    let (rays, iso, axis) = if o.regime {
        let (iso, axis) = crate::regime::regime_sets(&scene, rays_per_cell, seed.wrapping_add(1))
            .ok_or(TablesError::TooDense(n, rho))?;
        (Vec::new(), iso, axis)
    } else {
        let rays = table_rays(&scene, kind, rays_per_cell, seed.wrapping_add(1))?;
        (rays, Vec::new(), Vec::new())
    };
    let opts = BuildOptions {
        inclusion: if o.regime {
            crate::schemes::Inclusion::Exact
        } else {
            crate::schemes::Inclusion::BBox
        },
        ..BuildOptions::default()
    };
    let mailbox = o.mailbox || o.regime;
    let mut out = Vec::new();
    // Surface rays start outside their own sphere and leave it: the model's origins
    // outside every sphere is the nearer of its two cases.
    let ctx = if o.regime || kind == TableRays::Surface {
        RayContext::REGIME
    } else {
        RayContext::SHOOTING
    };
    // Outside the regime one ray set serves both quantities.
    let key_of = |sch: TableScheme, q: Quantity| (sch, if o.regime { q } else { Quantity::NI });
    // The model walks every ray once more, so it runs only for a trace whose tables
    // show a prediction: N_I, or N_S as leaves; traversal steps have none.
    let predicted_for = |key: TraceKey| {
        o.predict
            && tables
                .iter()
                .filter_map(|&(t, steps)| Some((table_meta(t)?, steps)))
                .any(|((q, sch), steps)| key_of(sch, q) == key && (q == Quantity::NI || !steps))
    };
    let mut done: Vec<(TraceKey, Traced)> = Vec::new();
    for &(t, all_steps) in tables {
        let Some((q, sch)) = table_meta(t) else {
            return Err(TablesError::NoSuchTable(t));
        };
        let key = key_of(sch, q);
        let rays = match (o.regime, q) {
            (false, _) => &rays,
            (true, Quantity::NI) => &iso,
            (true, Quantity::NS) => &axis,
        };
        let summary = match done.iter().find(|(s, _)| *s == key) {
            Some((_, s)) => *s,
            None => {
                let cfg = match sch {
                    // Cubic cells of edge a from the box's corner: the octree's finest level.
                    TableScheme::Grid => SchemeConfig::Grid(GridConfig {
                        resolution: GridResolution::Refinement(d),
                    }),
                    TableScheme::Octree => SchemeConfig::Octree(OctreeConfig {
                        max_depth: LEVELS,
                        leaf_size: 1,
                        refine_to_min: o.regime || o.octree_refined,
                        cubic_root: true,
                    }),
                    TableScheme::Kdtree => SchemeConfig::KdTree(KdConfig {
                        split: if o.regime {
                            crate::schemes::KdSplit::Extrema
                        } else {
                            o.kd_split
                        },
                        ..KdConfig::default()
                    }),
                };
                let accel = Accel::build(&scene, &cfg, &opts)?;
                let res = trace_all(&scene, &accel, rays, mailbox, None)?
                    .ok_or(TablesError::Cancelled)?;
                let s = RaySummary::of(&res);
                let steps = MeanCi::of(
                    res.iter()
                        .map(|r| (r.counters.n_s + r.counters.n_inner) as f64),
                );
                let counts = if predicted_for(key) {
                    let leaves = accel.leaves();
                    let model = Model::new(&scene, &accel, &leaves, opts.inclusion);
                    Some(model.poisson(rays, ctx)?.unwrap_or_default())
                } else {
                    None
                };
                done.push((key, (s, steps, counts)));
                (s, steps, counts)
            }
        };
        let (m, predicted): (MeanCi, Option<f64>) = match q {
            Quantity::NI => (summary.0.n_i, summary.2.map(|c| c.with(mailbox).0)),
            Quantity::NS if all_steps => (summary.1, None),
            Quantity::NS => (summary.0.n_s, summary.2.map(|c| c.n_s)),
        };
        let (lo, hi) = match (q, sch) {
            (Quantity::NI, TableScheme::Grid | TableScheme::Octree) => {
                (theory::grid_n_i_lower(d), theory::grid_n_i_upper(d))
            }
            (Quantity::NI, TableScheme::Kdtree) => (theory::kdtree_n_i(), theory::kdtree_n_i()),
            (Quantity::NS, TableScheme::Grid) => {
                let v = theory::grid_n_s(rho, a, r);
                (v, v)
            }
            (Quantity::NS, TableScheme::Octree) => (
                theory::octree_n_s_lower(rho, a, r),
                theory::octree_n_s_upper(rho, a, r),
            ),
            (Quantity::NS, TableScheme::Kdtree) => {
                let v = theory::kdtree_n_s(rho, r);
                (v, v)
            }
        };
        out.push((
            t,
            TableCell {
                n,
                rho,
                measured: m.mean,
                ci95: m.ci95,
                paper: paper_value(t, n, rho),
                theory_lower: lo,
                theory_upper: hi,
                predicted,
            },
        ));
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn paper_values_and_withheld_rows() {
        assert_eq!(paper_value(1, 1000, 0.002), Some(5.03));
        assert_eq!(paper_value(5, 100000, 0.12), Some(23.5));
        assert_eq!(paper_value(3, 10000, 0.05), Some(2.6));
        assert_eq!(paper_value(2, 2000, 0.05), None);
        assert_eq!(paper_value(4, 50000, 0.002), None);
        assert_eq!(paper_value(6, 1000, 0.002), None);
    }
}
