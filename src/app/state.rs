//! What the user set: the serde-persisted settings of a session, presets and session
//! files. Engine and GPU caches live elsewhere (in the app), never here.

use super::camera::OrbitCamera;
use super::heatmap::HeatMetric;
use super::render::{CellColour, ColourMap, Layers};
use crate::engine::scene::poisson::PoissonParams;
use crate::engine::scene::triangles::TriangleParams;
use crate::engine::scene::SceneSpec;
use crate::engine::schemes::{
    BuildOptions, BvhConfig, BvhKind, GridConfig, GridResolution, Inclusion, KdConfig, KdSplit,
    OctreeConfig, SchemeConfig,
};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// Which kind of scene.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub enum SceneKind {
    /// Poisson spheres (the paper's model).
    #[default]
    Poisson,
    /// Random triangles (§6.1).
    Triangles,
    /// An OBJ or NFF file.
    File,
}

/// Scene parameters.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct SceneSettings {
    /// Which kind.
    pub kind: SceneKind,
    /// Poisson: number of spheres n.
    pub n: usize,
    /// Poisson: intensity ρ (centres per unit volume).
    pub rho: f64,
    /// Poisson: sphere radius r.
    pub radius: f64,
    /// Seed of the generators.
    pub seed: u64,
    /// Triangles: number.
    pub tri_n: usize,
    /// Triangles: centres per unit volume.
    pub tri_rho: f64,
    /// Triangles: smallest size.
    pub size_min: f64,
    /// Triangles: largest size.
    pub size_max: f64,
    /// File: path of an .obj or .nff.
    pub path: String,
}

impl Default for SceneSettings {
    fn default() -> Self {
        Self {
            kind: SceneKind::Poisson,
            n: 400,
            rho: 0.05,
            radius: 1.0,
            seed: 7,
            tri_n: 2000,
            tri_rho: 2e-4,
            size_min: 15.0,
            size_max: 30.0,
            path: String::new(),
        }
    }
}

/// Why a typed value is refused: names the quantity and the range.
pub fn check_positive(name: &str, x: f64) -> Result<(), String> {
    if !x.is_finite() {
        Err(format!("{name} must be a finite number, got {x}"))
    } else if x <= 0.0 {
        Err(format!("{name} must be > 0, got {x}"))
    } else {
        Ok(())
    }
}

impl SceneSettings {
    /// The engine spec, or why the parameters are invalid.
    pub fn spec(&self) -> Result<SceneSpec, String> {
        match self.kind {
            SceneKind::Poisson => {
                check_positive("ρ", self.rho)?;
                if !self.radius.is_finite() || self.radius < 0.0 {
                    return Err(format!("r must be finite and ≥ 0, got {}", self.radius));
                }
                if self.n == 0 {
                    return Err("n must be ≥ 1".into());
                }
                Ok(SceneSpec::Poisson(PoissonParams {
                    n: self.n,
                    rho: self.rho,
                    radius: self.radius,
                    seed: self.seed,
                }))
            }
            SceneKind::Triangles => {
                check_positive("ρ", self.tri_rho)?;
                check_positive("largest size", self.size_max)?;
                if !self.size_min.is_finite()
                    || self.size_min < 0.0
                    || self.size_min > self.size_max
                {
                    return Err(format!(
                        "smallest size must be in 0..={}, got {}",
                        self.size_max, self.size_min
                    ));
                }
                if self.tri_n == 0 {
                    return Err("n must be ≥ 1".into());
                }
                Ok(SceneSpec::Triangles(TriangleParams {
                    n: self.tri_n,
                    rho: self.tri_rho,
                    size_min: self.size_min,
                    size_max: self.size_max,
                    seed: self.seed,
                }))
            }
            SceneKind::File => {
                if self.path.trim().is_empty() {
                    return Err("choose an .obj or .nff file".into());
                }
                self.path
                    .trim()
                    .parse::<SceneSpec>()
                    .map_err(|e| e.to_string())
            }
        }
    }
}

/// Which scheme.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub enum SchemeKind {
    /// Uniform grid.
    Grid,
    /// Octree.
    Octree,
    /// kd-tree.
    #[default]
    KdTree,
    /// BVH.
    Bvh,
}

impl SchemeKind {
    /// All kinds, in menu order.
    pub const ALL: [SchemeKind; 4] = [
        SchemeKind::Grid,
        SchemeKind::Octree,
        SchemeKind::KdTree,
        SchemeKind::Bvh,
    ];

    /// Display name.
    pub fn label(self) -> &'static str {
        match self {
            SchemeKind::Grid => "Uniform grid",
            SchemeKind::Octree => "Octree",
            SchemeKind::KdTree => "kd-tree",
            SchemeKind::Bvh => "BVH",
        }
    }
}

/// Scheme parameters.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct SchemeSettings {
    /// Which scheme.
    pub kind: SchemeKind,
    /// Grid: refinement level d = a/r.
    pub grid_d: f64,
    /// Octree: maximum depth.
    pub octree_max_depth: u32,
    /// Octree: leaf size.
    pub octree_leaf_size: u32,
    /// Octree: refine every non-empty leaf to the maximum depth (§4.2).
    pub refine_to_min: bool,
    /// kd-tree: maximum depth, 0 = automatic (8 + 1.3 log2 N).
    pub kd_max_depth: u32,
    /// kd-tree: split strategy.
    pub kd_split: KdSplit,
    /// kd-tree: SAH traversal cost.
    pub traversal_cost: f32,
    /// kd-tree: SAH intersection cost.
    pub intersection_cost: f32,
    /// kd-tree: empty-space bonus.
    pub empty_bonus: f32,
    /// BVH layout.
    pub bvh_kind: BvhKind,
    /// Inclusion rule.
    pub inclusion: Inclusion,
    /// Mailboxing.
    pub mailbox: bool,
    /// Measure in the paper's regime: exact inclusion, mailbox on, the octree refined
    /// to the minimum cell, the kd-tree by extrema planes, and the regime's rays
    /// (isotropic for N_I, axis-parallel for N_S, deep in the field). Overrides those
    /// settings while on; they come back when it is off.
    pub paper_regime: bool,
}

impl Default for SchemeSettings {
    fn default() -> Self {
        let kd = KdConfig::default();
        Self {
            kind: SchemeKind::KdTree,
            grid_d: 2.0,
            octree_max_depth: 6,
            octree_leaf_size: 1,
            refine_to_min: false,
            kd_max_depth: 0,
            kd_split: kd.split,
            traversal_cost: kd.traversal_cost,
            intersection_cost: kd.intersection_cost,
            empty_bonus: kd.empty_bonus,
            bvh_kind: BvhKind::default(),
            inclusion: Inclusion::BBox,
            mailbox: false,
            paper_regime: false,
        }
    }
}

impl SchemeSettings {
    /// These settings as they are built: with the paper's regime on, its overrides
    /// applied (exact inclusion, mailbox, refined octree, extrema kd-tree).
    pub fn effective(&self) -> SchemeSettings {
        if !self.paper_regime {
            return self.clone();
        }
        SchemeSettings {
            refine_to_min: true,
            kd_split: KdSplit::Extrema,
            inclusion: Inclusion::Exact,
            mailbox: true,
            ..self.clone()
        }
    }

    /// The engine configuration (of [`SchemeSettings::effective`]).
    pub fn config(&self) -> SchemeConfig {
        let s = self.effective();
        s.config_as_set()
    }

    fn config_as_set(&self) -> SchemeConfig {
        match self.kind {
            SchemeKind::Grid => SchemeConfig::Grid(GridConfig {
                resolution: GridResolution::Refinement(self.grid_d),
            }),
            SchemeKind::Octree => SchemeConfig::Octree(OctreeConfig {
                max_depth: self.octree_max_depth,
                leaf_size: self.octree_leaf_size,
                refine_to_min: self.refine_to_min,
                cubic_root: true,
            }),
            SchemeKind::KdTree => SchemeConfig::KdTree(KdConfig {
                max_depth: (self.kd_max_depth > 0).then_some(self.kd_max_depth),
                leaf_size: 0,
                traversal_cost: self.traversal_cost,
                intersection_cost: self.intersection_cost,
                empty_bonus: self.empty_bonus,
                split: self.kd_split,
            }),
            SchemeKind::Bvh => SchemeConfig::Bvh(BvhConfig {
                kind: self.bvh_kind,
            }),
        }
    }

    /// Build options (of [`SchemeSettings::effective`]).
    pub fn build_options(&self) -> BuildOptions {
        BuildOptions {
            inclusion: self.effective().inclusion,
            ..Default::default()
        }
    }

    /// Whether the mailbox is on as built (the regime turns it on).
    pub fn mailbox_on(&self) -> bool {
        self.mailbox || self.paper_regime
    }
}

/// View settings.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct ViewSettings {
    /// Layers.
    pub layers: Layers,
    /// Cell colouring.
    pub cell_colour: CellColour,
    /// Opacity of cell wireframes.
    pub cell_alpha: f32,
    /// Heatmap mode.
    pub heatmap: bool,
    /// Heatmap counter.
    pub heat_metric: HeatMetric,
    /// Heatmap colour map.
    pub colour_map: ColourMap,
    /// Heatmap max; 0 = the image's largest value.
    pub heat_max: f32,
    /// Step-through speed in cells per second.
    pub play_speed: f32,
    /// Fraction of the resolution used for big scenes while the camera moves.
    pub moving_scale: f32,
    /// Whether big scenes draw their leaf wireframes while the camera moves (off: the
    /// spheres turn at a few times the frame rate on a CPU renderer, and the cells come
    /// back when the camera stops).
    pub cells_while_moving: bool,
    /// Whether big scenes drawn at one sample per pixel draw only what the eye sees
    /// once the camera stops ([`crate::app::visible`]): the same picture, several
    /// times faster on a CPU renderer.
    pub visible_set: bool,
    /// "Export view" size.
    pub export_size: [u32; 2],
    /// The legend over the view.
    pub legend: bool,
    /// The legend (and colour bar) drawn into exported views.
    pub export_legend: bool,
}

impl Default for ViewSettings {
    fn default() -> Self {
        Self {
            layers: Layers::default(),
            cell_colour: CellColour::Depth,
            cell_alpha: 0.15,
            heatmap: false,
            heat_metric: HeatMetric::NI,
            colour_map: ColourMap::Turbo,
            heat_max: 0.0,
            play_speed: 2.0,
            moving_scale: 0.5,
            cells_while_moving: false,
            visible_set: true,
            export_size: [3840, 2160],
            legend: true,
            export_legend: true,
        }
    }
}

/// A ray: origin and direction.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct RaySpec {
    /// Origin.
    pub origin: [f32; 3],
    /// Direction (need not be unit).
    pub dir: [f32; 3],
}

impl RaySpec {
    /// The ray a scene opens with: from near the middle of the box's −x face towards
    /// +x, slightly tilted. `None` for an empty box.
    pub fn default_for(bounds: &crate::engine::geom::Aabb) -> Option<Self> {
        if bounds.is_empty() {
            return None;
        }
        let (c, e) = (bounds.center(), bounds.extent());
        let origin = c + glam::Vec3::new(-0.47 * e.x, 0.06 * e.y, 0.04 * e.z);
        Some(RaySpec {
            origin: origin.to_array(),
            dir: glam::Vec3::new(1.0, 0.12, -0.08).normalize().to_array(),
        })
    }
}

/// Everything a session saves.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct Settings {
    /// Scene.
    pub scene: SceneSettings,
    /// Scheme.
    pub scheme: SchemeSettings,
    /// View.
    pub view: ViewSettings,
    /// The selected ray; `None` picks a default one through the scene.
    pub ray: Option<RaySpec>,
    /// Rays in the background batch.
    pub batch_rays: usize,
    /// Camera; `None` fits the scene.
    pub camera: Option<OrbitCamera>,
    /// The preset this came from, if any.
    pub preset: Option<String>,
    /// What the preset wants the student to see.
    pub note: String,
    /// Compare mode: a second scheme built over the same scene, traced with the same
    /// ray and batch, drawn beside the first with the camera linked.
    pub compare: Option<SchemeSettings>,
}

impl Default for Settings {
    fn default() -> Self {
        Self {
            scene: SceneSettings::default(),
            scheme: SchemeSettings::default(),
            view: ViewSettings::default(),
            ray: None,
            batch_rays: 10_000,
            camera: None,
            preset: None,
            note: String::new(),
            compare: None,
        }
    }
}

/// A built-in preset.
#[derive(Clone, Debug)]
pub struct Preset {
    /// Its name.
    pub name: &'static str,
    /// Its settings (JSON in `assets/presets/`).
    pub json: &'static str,
}

/// The built-in presets.
pub const PRESETS: &[Preset] = &[
    Preset {
        name: "Figure 1: grid candidate space vs intersection space",
        json: include_str!("../../assets/presets/figure1.json"),
    },
    Preset {
        name: "kd-tree cells hug the spheres",
        json: include_str!("../../assets/presets/kdtree-hugs.json"),
    },
    Preset {
        name: "octree = grid in N_I, fewer steps in empty space",
        json: include_str!("../../assets/presets/octree-vs-grid.json"),
    },
    Preset {
        name: "Why measured differs from the paper",
        json: include_str!("../../assets/presets/why-measured-differs.json"),
    },
    Preset {
        name: "refinement level sweep",
        json: include_str!("../../assets/presets/refinement-sweep.json"),
    },
    Preset {
        name: "grid at a/r = 3 vs kd-tree (compare mode)",
        json: include_str!("../../assets/presets/grid-vs-kdtree.json"),
    },
    Preset {
        name: "100k spheres and every kd-tree leaf (stress)",
        json: include_str!("../../assets/presets/stress-100k.json"),
    },
    Preset {
        name: "100k spheres, heatmap of N_I",
        json: include_str!("../../assets/presets/heatmap-100k.json"),
    },
];

/// The settings of a preset, by name (case-insensitive, or a unique prefix). A prefix
/// that several presets share is an error naming them.
pub fn preset(name: &str) -> Result<Settings, String> {
    let lower = name.to_lowercase();
    let exact = PRESETS.iter().find(|p| p.name.to_lowercase() == lower);
    let prefixed: Vec<&Preset> = PRESETS
        .iter()
        .filter(|p| p.name.to_lowercase().starts_with(&lower))
        .collect();
    let p = match (exact, prefixed.as_slice()) {
        (Some(p), _) => p,
        (None, [p]) => *p,
        (None, []) => {
            let names: Vec<&str> = PRESETS.iter().map(|p| p.name).collect();
            return Err(format!(
                "no preset named '{name}'; the presets are: {}",
                names.join("; ")
            ));
        }
        (None, many) => {
            let names: Vec<&str> = many.iter().map(|p| p.name).collect();
            return Err(format!(
                "'{name}' names {} presets: {}; give more of the name",
                names.len(),
                names.join("; ")
            ));
        }
    };
    let mut s: Settings =
        serde_json::from_str(p.json).map_err(|e| format!("preset '{}': {e}", p.name))?;
    s.preset = Some(p.name.to_string());
    Ok(s)
}

/// Writes a session file.
pub fn save_session(path: &Path, s: &Settings) -> Result<(), String> {
    let text = serde_json::to_string_pretty(s).map_err(|e| e.to_string())?;
    std::fs::write(path, text).map_err(|e| format!("{}: {e}", path.display()))
}

/// Reads a session file. A corrupt file gives defaults and a message naming the file,
/// line and what was wrong.
pub fn load_session(path: &Path) -> (Settings, Option<String>) {
    match std::fs::read_to_string(path) {
        Err(e) => (
            Settings::default(),
            Some(format!("{}: {e}; using defaults", path.display())),
        ),
        Ok(text) => match serde_json::from_str::<Settings>(&text) {
            Ok(s) => (s, None),
            Err(e) => (
                Settings::default(),
                Some(format!(
                    "{}:{}: {}; using defaults",
                    path.display(),
                    e.line(),
                    e
                )),
            ),
        },
    }
}

/// Default session file name in the working directory.
pub fn default_session_path() -> PathBuf {
    PathBuf::from("accelscope-session.json")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_preset_parses() {
        for p in PRESETS {
            preset(p.name).unwrap_or_else(|e| panic!("{e}"));
        }
        assert!(preset("kd-tree").is_ok());
        assert!(preset("nope").is_err());
        // Two presets start with "100k": an error that names both, not the first.
        let e = preset("100k").unwrap_err();
        assert!(
            e.contains("names 2 presets") && e.contains("heatmap") && e.contains("stress"),
            "{e}"
        );
        assert!(preset("100k spheres, heat").is_ok());
        assert_eq!(
            preset("why").map(|s| s.preset),
            Ok(Some("Why measured differs from the paper".to_string()))
        );
    }

    #[test]
    fn invalid_values_are_refused_with_reasons() {
        let mut s = SceneSettings {
            rho: f64::NAN,
            ..Default::default()
        };
        assert!(s.spec().unwrap_err().contains("finite"));
        s.rho = -1.0;
        assert!(s.spec().unwrap_err().contains("> 0"));
        s.rho = 0.05;
        s.radius = -1.0;
        assert!(s.spec().is_err());
    }

    #[test]
    fn corrupt_session_loads_defaults_with_message() {
        let dir = std::env::temp_dir().join(format!("accelscope-test-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let p = dir.join("bad.json");
        std::fs::write(&p, "{ \"scene\": { \"n\": \"many\" } }").unwrap();
        let (s, msg) = load_session(&p);
        assert_eq!(s, Settings::default());
        assert!(msg.unwrap().contains("bad.json:1"));
        let good = dir.join("good.json");
        let mut want = Settings::default();
        want.scene.n = 123;
        save_session(&good, &want).unwrap();
        assert_eq!(load_session(&good), (want, None));
    }
}
