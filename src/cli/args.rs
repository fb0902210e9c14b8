//! Command-line arguments shared by the subcommands that build a scheme and shoot rays.

use accelscope::engine::rays::{check_ray_count, BYTES_PER_RAY};
use accelscope::engine::schemes::{
    BuildOptions, BvhConfig, BvhKind, GridConfig, GridResolution, Inclusion, KdConfig, KdSplit,
    OctreeConfig, SchemeConfig,
};
use anyhow::{bail, Result};
use clap::{Args, ValueEnum};
use std::path::PathBuf;

/// The scheme kinds.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum SchemeArg {
    /// Uniform grid (3D-DDA).
    Grid,
    /// Octree (centre subdivision).
    Octree,
    /// kd-tree (SAH or extrema splits).
    Kdtree,
    /// BVH built with obvhs.
    Bvh,
}

impl SchemeArg {
    /// The scheme's name on the command line.
    pub fn name(self) -> &'static str {
        match self {
            SchemeArg::Grid => "grid",
            SchemeArg::Octree => "octree",
            SchemeArg::Kdtree => "kdtree",
            SchemeArg::Bvh => "bvh",
        }
    }
}

/// What `accelscope bench --schemes` takes: the schemes, and Embree as a peer.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum BenchSchemeArg {
    /// Uniform grid (3D-DDA).
    Grid,
    /// Octree (centre subdivision).
    Octree,
    /// kd-tree (SAH or extrema splits).
    Kdtree,
    /// BVH built with obvhs, and obvhs's own traversals of it.
    Bvh,
    /// Intel Embree 3, one ray at a time and in packets of 8 (needs a build with
    /// `--features embree`).
    Embree,
}

impl BenchSchemeArg {
    /// The name on the command line.
    pub fn name(self) -> &'static str {
        match self {
            Self::Grid => "grid",
            Self::Octree => "octree",
            Self::Kdtree => "kdtree",
            Self::Bvh => "bvh",
            Self::Embree => "embree",
        }
    }
}

/// on/off switches.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum OnOff {
    /// Enabled.
    On,
    /// Disabled.
    Off,
}

/// Inclusion rule.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum InclusionArg {
    /// Object bounding box vs cell (the paper's and Havran's rule).
    Bbox,
    /// Exact object vs cell.
    Exact,
}

/// kd-tree split strategy.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum SplitArg {
    /// Surface area heuristic with empty-space bonus.
    Sah,
    /// Planes at the objects' extrema, cutting off empty space (§4.3).
    Extrema,
}

/// BVH layout.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum BvhArg {
    /// Binary BVH.
    Bvh2,
    /// Compressed 8-wide BVH.
    Cwbvh,
}

impl From<OnOff> for bool {
    fn from(v: OnOff) -> bool {
        v == OnOff::On
    }
}

impl From<InclusionArg> for Inclusion {
    fn from(v: InclusionArg) -> Inclusion {
        match v {
            InclusionArg::Bbox => Inclusion::BBox,
            InclusionArg::Exact => Inclusion::Exact,
        }
    }
}

impl From<SplitArg> for KdSplit {
    fn from(v: SplitArg) -> KdSplit {
        match v {
            SplitArg::Sah => KdSplit::Sah,
            SplitArg::Extrema => KdSplit::Extrema,
        }
    }
}

impl From<BvhArg> for BvhKind {
    fn from(v: BvhArg) -> BvhKind {
        match v {
            BvhArg::Bvh2 => BvhKind::Bvh2,
            BvhArg::Cwbvh => BvhKind::CwBvh,
        }
    }
}

/// Ray kinds.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum RayKindArg {
    /// Origins uniform in the scene box, directions uniform on the sphere.
    Random,
    /// Through the pixel corners of the scene's NFF view (or a default view).
    Camera,
    /// The SPD testing procedure: eye rays through the 513×513 pixel corners, shadow
    /// rays, and reflection/refraction rays up to ray-tree depth 5.
    Spd,
    /// Random-walk path rays (camera and light paths, diffuse bounces, Russian
    /// roulette); `--rays` is the number of paths of each kind.
    Path,
    /// Isotropic uniform lines through the scene box (a point uniform on its surface,
    /// a cosine-weighted direction into it), traced to the far side without stopping
    /// at a hit and without a mailbox: their mean counters are Crofton's surface-area
    /// sums over the leaves.
    Lines,
}

/// Measurement regimes.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum RegimeArg {
    /// The paper's model: exact inclusion, mailbox on, the octree refined to the
    /// minimum cell, the kd-tree by §4.3's extrema planes, rays from deep inside the
    /// Poisson field and outside every sphere; N_I traced with isotropic directions,
    /// N_S with axis-parallel ones (a second ray set). Overrides the options it
    /// conflicts with, with a note.
    Paper,
    /// The settings as given (the default).
    AsSet,
}

/// Scene and scheme selection.
#[derive(Args, Debug, Clone)]
pub struct SchemeArgs {
    /// Scene: `poisson:n=10000,rho=0.05,r=1,seed=7`, `triangles:n=…,rho=…,size=15..30,seed=…`,
    /// or a path to an .obj or .nff file. Every coordinate (a vertex, a sphere's centre ±
    /// r, a ray origin) must lie within ±1e12, where the f32 intersection tests stay
    /// finite; a scene or ray beyond it is refused.
    #[arg(long, default_value = "poisson:n=10000,rho=0.05,r=1,seed=1")]
    pub scene: String,
    /// Acceleration scheme.
    #[arg(long, value_enum, default_value_t = SchemeArg::Kdtree)]
    pub scheme: SchemeArg,
    /// Grid: refinement level d = a/r (cell edge a = d·r). Default 2.
    #[arg(long, allow_negative_numbers = true, help_heading = "Grid")]
    pub d: Option<f64>,
    /// Grid: explicit resolution `nx,ny,nz`.
    #[arg(long, value_parser = parse_resolution, help_heading = "Grid")]
    pub resolution: Option<[u32; 3]>,
    /// Grid: Woo's method with voxel density D (about D·N voxels).
    #[arg(long, allow_negative_numbers = true, help_heading = "Grid")]
    pub woo: Option<f64>,
    /// Octree / kd-tree: maximum depth (root = 0). Octree default 6; kd-tree 8 + 1.3·log2 N.
    #[arg(long, help_heading = "Trees")]
    pub max_depth: Option<u32>,
    /// Octree / kd-tree: a node with at most this many objects becomes a leaf.
    /// Octree default 1; kd-tree default 0 (the SAH decides).
    #[arg(long, help_heading = "Trees")]
    pub leaf_size: Option<u32>,
    /// Octree: refine every non-empty leaf down to the maximum depth (§4.2).
    #[arg(long, help_heading = "Trees")]
    pub refine_to_min: bool,
    /// Octree: subdivide the scene's bounding cube instead of its box.
    #[arg(long, help_heading = "Trees")]
    pub cubic_root: bool,
    /// kd-tree: SAH traversal cost.
    #[arg(long, allow_negative_numbers = true, default_value_t = KdConfig::default().traversal_cost, help_heading = "Trees")]
    pub traversal_cost: f32,
    /// kd-tree: SAH intersection cost.
    #[arg(long, allow_negative_numbers = true, default_value_t = KdConfig::default().intersection_cost, help_heading = "Trees")]
    pub intersection_cost: f32,
    /// kd-tree: SAH empty-space bonus in [0, 1).
    #[arg(long, allow_negative_numbers = true, default_value_t = KdConfig::default().empty_bonus, help_heading = "Trees")]
    pub empty_bonus: f32,
    /// kd-tree: split strategy.
    #[arg(long, value_enum, default_value_t = SplitArg::Sah, help_heading = "Trees")]
    pub split: SplitArg,
    /// BVH layout.
    #[arg(long, value_enum, default_value_t = BvhArg::Cwbvh, help_heading = "BVH")]
    pub bvh: BvhArg,
    /// Object-to-cell inclusion test.
    #[arg(long, value_enum, default_value_t = InclusionArg::Bbox)]
    pub inclusion: InclusionArg,
    /// Mailboxing: test each object at most once per ray.
    #[arg(long, value_enum, default_value_t = OnOff::Off)]
    pub mailbox: OnOff,
    /// Refuse structures and scenes estimated to need more memory than this
    /// (default: half of the available memory).
    #[arg(long)]
    pub memory_limit_mib: Option<u64>,
}

/// The rays `stats` and `trace` shoot unless told otherwise.
pub const DEFAULT_RAYS: usize = 10_000;

/// Ray selection.
#[derive(Args, Debug, Clone)]
pub struct RayArgs {
    /// Number of rays, at least 1 (for `camera` without an NFF view: about this many).
    #[arg(long, default_value_t = DEFAULT_RAYS)]
    pub rays: usize,
    /// Seed for random rays.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Which rays.
    #[arg(long, value_enum, default_value_t = RayKindArg::Random)]
    pub ray_kind: RayKindArg,
    /// Read rays from a CSV with the header `ox,oy,oz,dx,dy,dz` instead (or the per-ray
    /// CSV that `trace --out` writes, so that exported rays can be traced again).
    #[arg(long)]
    pub rays_file: Option<PathBuf>,
    /// Measure in the paper's regime (Poisson scenes only); see `docs/THEORY.md`.
    #[arg(long, value_enum, default_value_t = RegimeArg::AsSet)]
    pub regime: RegimeArg,
}

impl RayArgs {
    /// Refuses ray options that the chosen rays do not use, and a ray count of 0 or one
    /// too large for memory, before anything is allocated.
    pub fn check(&self) -> Result<()> {
        let defaults = RayArgs {
            rays: DEFAULT_RAYS,
            seed: 1,
            ray_kind: RayKindArg::Random,
            rays_file: None,
            regime: RegimeArg::AsSet,
        };
        let mut unused = Vec::new();
        let source = if self.rays_file.is_some() {
            if self.ray_kind != defaults.ray_kind {
                unused.push("--ray-kind");
            }
            if self.rays != defaults.rays {
                unused.push("--rays");
            }
            if self.seed != defaults.seed {
                unused.push("--seed");
            }
            "--rays-file (the file gives the rays)"
        } else {
            match self.ray_kind {
                RayKindArg::Spd => {
                    if self.rays != defaults.rays {
                        unused.push("--rays");
                    }
                    if self.seed != defaults.seed {
                        unused.push("--seed");
                    }
                    "--ray-kind spd (the SPD procedure shoots its ray tree through the view's pixel corners)"
                }
                RayKindArg::Camera => {
                    if self.seed != defaults.seed {
                        unused.push("--seed");
                    }
                    "--ray-kind camera (the rays go through the view's pixel corners)"
                }
                _ => "",
            }
        };
        if !unused.is_empty() {
            bail!(
                "{} {} not apply to {source}; leave {} out",
                unused.join(", "),
                if unused.len() == 1 { "does" } else { "do" },
                if unused.len() == 1 { "it" } else { "them" },
            );
        }
        if self.rays_file.is_none() && self.ray_kind != RayKindArg::Spd {
            // The paper's regime traces two sets of this many rays.
            let sets = if self.regime == RegimeArg::Paper {
                2
            } else {
                1
            };
            check_ray_count(
                &format!("--rays {}", self.rays),
                self.rays as u64,
                sets * BYTES_PER_RAY,
            )?;
        }
        Ok(())
    }
}

fn parse_resolution(s: &str) -> Result<[u32; 3], String> {
    let parts: Vec<&str> = s.split(',').map(str::trim).collect();
    if parts.len() != 3 {
        return Err(format!("'{s}': expected three integers nx,ny,nz"));
    }
    let mut r = [0u32; 3];
    for (i, p) in parts.iter().enumerate() {
        r[i] = p
            .parse()
            .map_err(|_| format!("'{p}' in '{s}': expected a whole number ≥ 1"))?;
    }
    Ok(r)
}

impl SchemeArgs {
    /// The options given (set away from their defaults) that the chosen scheme does not
    /// use, by flag.
    pub fn unused_options(&self) -> Vec<&'static str> {
        use SchemeArg::{Bvh, Grid, Kdtree, Octree};
        let kd = KdConfig::default();
        let options: [(&str, bool, &[SchemeArg]); 13] = [
            ("--d", self.d.is_some(), &[Grid]),
            ("--resolution", self.resolution.is_some(), &[Grid]),
            ("--woo", self.woo.is_some(), &[Grid]),
            ("--max-depth", self.max_depth.is_some(), &[Octree, Kdtree]),
            ("--leaf-size", self.leaf_size.is_some(), &[Octree, Kdtree]),
            ("--refine-to-min", self.refine_to_min, &[Octree]),
            ("--cubic-root", self.cubic_root, &[Octree]),
            (
                "--traversal-cost",
                self.traversal_cost != kd.traversal_cost,
                &[Kdtree],
            ),
            (
                "--intersection-cost",
                self.intersection_cost != kd.intersection_cost,
                &[Kdtree],
            ),
            (
                "--empty-bonus",
                self.empty_bonus != kd.empty_bonus,
                &[Kdtree],
            ),
            ("--split", self.split != SplitArg::Sah, &[Kdtree]),
            ("--bvh", self.bvh != BvhArg::Cwbvh, &[Bvh]),
            // A BVH partitions objects, not space: no cell to include an object in.
            (
                "--inclusion",
                self.inclusion != InclusionArg::Bbox,
                &[Grid, Octree, Kdtree],
            ),
        ];
        options
            .iter()
            .filter(|(_, given, applies)| *given && !applies.contains(&self.scheme))
            .map(|(flag, _, _)| *flag)
            .collect()
    }

    /// The scheme configuration these arguments describe; an option given for another
    /// scheme is an error that names it.
    pub fn config(&self) -> Result<SchemeConfig> {
        let unused = self.unused_options();
        if !unused.is_empty() {
            bail!(
                "{} {} not apply to --scheme {}; leave {} out or choose the scheme {} for",
                unused.join(", "),
                if unused.len() == 1 { "does" } else { "do" },
                self.scheme.name(),
                if unused.len() == 1 { "it" } else { "them" },
                if unused.len() == 1 {
                    "it is"
                } else {
                    "they are"
                },
            );
        }
        Ok(match self.scheme {
            SchemeArg::Grid => {
                let given = [
                    self.d.is_some(),
                    self.resolution.is_some(),
                    self.woo.is_some(),
                ];
                if given.iter().filter(|g| **g).count() > 1 {
                    bail!("give only one of --d, --resolution and --woo");
                }
                let resolution = if let Some(r) = self.resolution {
                    GridResolution::Explicit(r)
                } else if let Some(w) = self.woo {
                    GridResolution::Woo(w)
                } else {
                    GridResolution::Refinement(self.d.unwrap_or(2.0))
                };
                SchemeConfig::Grid(GridConfig { resolution })
            }
            SchemeArg::Octree => SchemeConfig::Octree(OctreeConfig {
                max_depth: self.max_depth.unwrap_or(6),
                leaf_size: self.leaf_size.unwrap_or(1),
                refine_to_min: self.refine_to_min,
                cubic_root: self.cubic_root,
            }),
            SchemeArg::Kdtree => SchemeConfig::KdTree(KdConfig {
                max_depth: self.max_depth,
                leaf_size: self.leaf_size.unwrap_or(0),
                traversal_cost: self.traversal_cost,
                intersection_cost: self.intersection_cost,
                empty_bonus: self.empty_bonus,
                split: self.split.into(),
            }),
            SchemeArg::Bvh => SchemeConfig::Bvh(BvhConfig {
                kind: self.bvh.into(),
            }),
        })
    }

    /// The build options.
    pub fn build_options(&self) -> BuildOptions {
        let mut o = BuildOptions {
            inclusion: self.inclusion.into(),
            ..Default::default()
        };
        if let Some(m) = self.memory_limit_mib {
            o.memory_limit = m.saturating_mul(1 << 20);
        }
        o
    }

    /// Whether mailboxing is on.
    pub fn mailbox(&self) -> bool {
        self.mailbox.into()
    }
}
