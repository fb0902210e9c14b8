//! `accelscope tables` and `accelscope spd`: the paper's Tables 1–5 and Havran's SPD
//! statistics, as Markdown, CSV or JSON.

use accelscope::engine::batch::RaySummary;
use accelscope::engine::scene::{load_scene, SceneSpec};
use accelscope::engine::schemes::{
    Accel, BuildOptions, GridConfig, GridResolution, OctreeConfig, SchemeConfig,
};
use accelscope::engine::setups::{default_setup, fit, FitRow, PartialSetup, Setup, SetupRays};
use accelscope::engine::spd::{self, spd_rays, Invariants};
use accelscope::engine::tables::{
    group_by_options, measure_cell, table_meta, Table, TableCell, TableOptions, NS, PRINTED_NS,
    RHOS,
};
use anyhow::{bail, Context, Result};
use clap::ValueEnum;
use indicatif::{ProgressBar, ProgressStyle};
use serde::Serialize;
use std::path::Path;

/// Output formats of the reproduction commands.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum ReproFormat {
    /// Markdown tables.
    Md,
    /// CSV.
    Csv,
    /// JSON.
    Json,
}

/// Ray distributions for the tables.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum TableRaysArg {
    /// Origins uniform in the scene box, directions uniform.
    Random,
    /// Eye rays from outside through a pixel grid.
    Camera,
    /// Rays leaving random sphere surfaces.
    Surface,
}

impl From<TableRaysArg> for SetupRays {
    fn from(k: TableRaysArg) -> Self {
        match k {
            TableRaysArg::Random => SetupRays::Random,
            TableRaysArg::Camera => SetupRays::Camera,
            TableRaysArg::Surface => SetupRays::Surface,
        }
    }
}

fn progress(len: u64, what: &str) -> ProgressBar {
    let pb = ProgressBar::new(len);
    if let Ok(style) =
        ProgressStyle::with_template("{msg} [{bar:30}] {pos}/{len} ({elapsed}, eta {eta})")
    {
        pb.set_style(style.progress_chars("=> "));
    }
    pb.set_message(what.to_string());
    pb
}

/// Parses `1,2,5` into table numbers.
pub fn parse_tables(s: &str) -> Result<Vec<u32>> {
    let mut out = Vec::new();
    for p in s.split(',').map(str::trim) {
        let t: u32 = p
            .parse()
            .with_context(|| format!("--table '{p}': expected numbers 1..=5"))?;
        if table_meta(t).is_none() {
            bail!("--table {t}: expected numbers 1..=5");
        }
        if !out.contains(&t) {
            out.push(t);
        }
    }
    Ok(out)
}

/// Measures the tables (every n and ρ of §6.1), each with whether its N_S counts
/// traversal steps ([`measure_cell`]).
pub fn measure_tables(
    tables: &[(u32, bool)],
    opts: &TableOptions,
    ns: &[usize],
) -> Result<Vec<Table>> {
    let mut out: Vec<Table> = tables
        .iter()
        .map(|&(t, _)| {
            let (quantity, scheme) = table_meta(t).unwrap_or((
                accelscope::engine::tables::Quantity::NI,
                accelscope::engine::tables::TableScheme::Grid,
            ));
            Table {
                table: t,
                setup: String::new(),
                quantity,
                scheme,
                cells: Vec::new(),
            }
        })
        .collect();
    let pb = progress((ns.len() * RHOS.len()) as u64, "tables");
    for &n in ns {
        for &rho in &RHOS {
            for (t, cell) in measure_cell(n, rho, tables, opts)? {
                if let Some(tab) = out.iter_mut().find(|x| x.table == t) {
                    tab.cells.push(cell);
                }
            }
            pb.inc(1);
        }
    }
    pb.finish_and_clear();
    Ok(out)
}

/// The octree's leaf rule in the tables.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum OctreeLeafArg {
    /// A node with at most one object is a leaf (Havran's MO = 1).
    Mo1,
    /// Every non-empty leaf is refined to the minimum cell (§4.2).
    Refined,
}

/// What `tables` was told about the set-up.
#[derive(Clone, Debug, Default)]
pub struct TableChoices {
    /// `--setup`, parsed.
    pub setup: Option<PartialSetup>,
    /// The single options (`--ray-kind`, `--mailbox`, `--kd-split`, `--octree-leaf`,
    /// `--all-steps`), each `None` where not given.
    pub single: PartialSetup,
    /// `--regime paper`.
    pub regime: bool,
}

impl TableChoices {
    /// Table `t`'s set-up: the regime over everything, then the single options, then
    /// `--setup`, then the table's default.
    pub fn setup_for(&self, t: u32) -> Setup {
        let mut s = default_setup(t);
        if let Some(p) = self.setup {
            s = p.over(s);
        }
        s = self.single.over(s);
        if self.regime {
            s.rays = SetupRays::Regime;
        }
        s
    }
}

/// `accelscope tables`.
pub fn tables(
    spec: &str,
    choices: &TableChoices,
    rays: usize,
    seed: u64,
    format: ReproFormat,
    quick: bool,
) -> Result<()> {
    let tables = parse_tables(spec)?;
    let ns: Vec<usize> = if quick {
        PRINTED_NS[..2].to_vec()
    } else {
        NS.to_vec()
    };
    // Tables whose set-ups come to the same options (leaves or steps aside, which one
    // trace gives both of) share their scenes and traces.
    let mut names = Vec::new();
    let groups = group_by_options(tables.iter().map(|&t| {
        let setup = choices.setup_for(t);
        names.push(setup.name(t));
        (setup.options(rays, seed), (t, setup.all_steps))
    }));
    let mut res = Vec::new();
    for (o, ts) in &groups {
        res.extend(measure_tables(ts, o, &ns)?);
    }
    // In the order asked for, which `names` has too.
    res.sort_by_key(|x| tables.iter().position(|&t| t == x.table));
    for (x, name) in res.iter_mut().zip(names) {
        x.setup = name;
    }
    match format {
        ReproFormat::Json => {
            #[derive(Serialize)]
            struct J<'a> {
                tables: &'a [Table],
            }
            println!("{}", serde_json::to_string_pretty(&J { tables: &res })?);
        }
        ReproFormat::Csv => {
            println!("table,setup,quantity,scheme,n,rho,measured,ci95,paper,theory_lower,theory_upper,predicted");
            for t in &res {
                for c in &t.cells {
                    println!(
                        "{},{},{},{},{},{},{:.4},{:.4},{},{:.4},{:.4},{}",
                        t.table,
                        t.setup,
                        quantity_name(t),
                        scheme_name(t),
                        c.n,
                        c.rho,
                        c.measured,
                        c.ci95,
                        c.paper.map(|p| p.to_string()).unwrap_or_default(),
                        c.theory_lower,
                        c.theory_upper,
                        c.predicted.map(|p| format!("{p:.4}")).unwrap_or_default()
                    );
                }
            }
        }
        ReproFormat::Md => {
            for t in &res {
                print!("{}", table_markdown(t));
            }
        }
    }
    Ok(())
}

/// `accelscope tables --fit`: every candidate set-up of each table against its printed
/// rows, best first.
pub fn tables_fit(
    spec: &str,
    rays: usize,
    seed: u64,
    quick: bool,
    format: ReproFormat,
) -> Result<()> {
    let tables = parse_tables(spec)?;
    let ns: Vec<usize> = if quick {
        PRINTED_NS[..1].to_vec()
    } else {
        PRINTED_NS.to_vec()
    };
    let total: usize = tables.iter().map(|&t| Setup::candidates(t).len()).sum();
    let pb = progress(total as u64, "fitting set-ups");
    let mut all: Vec<(u32, Vec<FitRow>)> = Vec::new();
    for &t in &tables {
        all.push((t, fit(t, rays, seed, &ns, || pb.inc(1))?));
    }
    pb.finish_and_clear();
    match format {
        ReproFormat::Json => {
            #[derive(Serialize)]
            struct J<'a> {
                table: u32,
                default: String,
                fits: &'a [FitRow],
            }
            let j: Vec<J> = all
                .iter()
                .map(|(t, f)| J {
                    table: *t,
                    default: default_setup(*t).name(*t),
                    fits: f,
                })
                .collect();
            println!("{}", serde_json::to_string_pretty(&j)?);
        }
        ReproFormat::Csv => {
            println!("table,setup,median_abs_dev,spearman,default");
            for (t, f) in &all {
                let d = default_setup(*t).name(*t);
                for r in f {
                    println!(
                        "{t},{},{:.4},{:.4},{}",
                        r.setup,
                        r.median_abs_dev,
                        r.spearman,
                        r.setup == d
                    );
                }
            }
        }
        ReproFormat::Md => {
            for (t, f) in &all {
                let d = default_setup(*t).name(*t);
                println!("\n### Table {t}: set-ups against the printed rows, best first\n");
                println!("| set-up | median \\|rel. dev.\\| | Spearman | |");
                println!("|---|---|---|---|");
                for r in f {
                    println!(
                        "| {} | {:.1}% | {:.3} | {} |",
                        r.setup,
                        100.0 * r.median_abs_dev,
                        r.spearman,
                        if r.setup == d { "default" } else { "" }
                    );
                }
            }
        }
    }
    Ok(())
}

fn quantity_name(t: &Table) -> &'static str {
    match t.quantity {
        accelscope::engine::tables::Quantity::NI => "n_i",
        accelscope::engine::tables::Quantity::NS => "n_s",
    }
}

fn scheme_name(t: &Table) -> &'static str {
    match t.scheme {
        accelscope::engine::tables::TableScheme::Grid => "grid",
        accelscope::engine::tables::TableScheme::Octree => "octree",
        accelscope::engine::tables::TableScheme::Kdtree => "kdtree",
    }
}

/// One table in Markdown: measured ± CI, the paper's value in brackets, theory below.
pub fn table_markdown(t: &Table) -> String {
    let mut s = format!(
        "\n### Table {}: {} for the {} (set-up {})\n\n| n |",
        t.table,
        quantity_name(t),
        scheme_name(t),
        t.setup
    );
    for r in RHOS {
        s += &format!(" ρ = {r} |");
    }
    s += "\n|---|";
    s += &"---|".repeat(RHOS.len());
    s += "\n";
    let mut ns: Vec<usize> = t.cells.iter().map(|c| c.n).collect();
    ns.dedup();
    for n in ns {
        s += &format!("| {n} |");
        for r in RHOS {
            match t.cells.iter().find(|c| c.n == n && c.rho == r) {
                Some(c) => s += &format!(" {} |", cell_md(c)),
                None => s += " |",
            }
        }
        s += "\n";
    }
    s += "\nEach cell: measured mean ± 95% CI [paper; withheld rows show —] (theory: the paper's bounds or value) {prediction for this set-up, docs/THEORY.md eq. P1–P5; none for traversal steps}.\n";
    s
}

fn cell_md(c: &TableCell) -> String {
    let paper = c
        .paper
        .map(|p| format!("{p}"))
        .unwrap_or_else(|| "—".into());
    let theory = if (c.theory_upper - c.theory_lower).abs() < 1e-9 {
        format!("{:.2}", c.theory_lower)
    } else {
        format!("{:.2}–{:.2}", c.theory_lower, c.theory_upper)
    };
    let predicted = c
        .predicted
        .map(|p| format!(" {{{p:.2}}}"))
        .unwrap_or_default();
    format!(
        "{:.2} ± {:.2} [{paper}] ({theory}){predicted}",
        c.measured, c.ci95
    )
}

/// The grid resolutions of the reference, where it lists them.
fn customary(scene: &str) -> Option<[u32; 3]> {
    match scene {
        "balls" => Some([152, 152, 9]),
        "tetra" => Some([40, 40, 40]),
        _ => None,
    }
}

/// The reference's explicit Woo resolutions, where it lists them.
fn listed_woo(scene: &str, d: u32) -> Option<[u32; 3]> {
    match (scene, d) {
        ("balls", 1) => Some([46, 46, 3]),
        ("balls", 10) => Some([103, 103, 7]),
        ("tetra", 1) => Some([16, 16, 16]),
        ("tetra", 10) => Some([35, 35, 35]),
        _ => None,
    }
}

/// One row of the SPD statistics.
#[derive(Serialize)]
pub struct SpdRow {
    /// Scene name.
    pub scene: String,
    /// "grid" or "octree".
    pub scheme: &'static str,
    /// Grid setting (woo1, woo10, customary, explicit) or octree max depth.
    pub setting: String,
    /// Grid resolution.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub resolution: Option<[u32; 3]>,
    /// Interior cells.
    pub n_in: u64,
    /// Leaves.
    pub n_v: u64,
    /// Empty leaves.
    pub n_ev: u64,
    /// Object references in leaves.
    pub n_oiv: u64,
    /// Tests per ray in the normalisation of Havran's table for the scheme: over all
    /// rays of the ray tree for the grid, over the rays that hit something (eye and
    /// secondary hits, blocked shadow rays) for the octree ([`havran_n_it`]).
    pub n_it: f64,
    /// Tests per ray over all rays of the ray tree, for both schemes.
    pub n_it_per_ray: f64,
    /// Traversal steps per ray (interior + leaves).
    pub n_ts: f64,
    /// Leaves per ray.
    pub n_ets: f64,
    /// Empty leaves per ray.
    pub n_eets: f64,
    /// The ray-tracing invariants.
    pub invariants: Invariants,
}

fn spd_row(
    scene_name: &str,
    scene: &accelscope::engine::scene::Scene,
    scheme: &'static str,
    setting: String,
    cfg: SchemeConfig,
    opts: &BuildOptions,
) -> Result<SpdRow> {
    let accel = Accel::build(scene, &cfg, opts)?;
    let r = spd_rays(scene, &accel, false)?;
    let outcomes: Vec<_> = r.rays.iter().map(|x| x.2).collect();
    let s = RaySummary::of(&outcomes);
    let st = accel.stats();
    Ok(SpdRow {
        scene: scene_name.to_string(),
        scheme,
        setting,
        resolution: st.resolution,
        n_in: st.interior,
        n_v: st.leaves,
        n_ev: st.empty_leaves,
        n_oiv: st.references,
        n_it: havran_n_it(scheme, s.n_i.mean, &r.invariants),
        n_it_per_ray: s.n_i.mean,
        n_ts: s.n_s.mean + s.n_inner.mean,
        n_ets: s.n_s.mean,
        n_eets: s.n_empty.mean,
        invariants: r.invariants,
    })
}

/// N_IT in the normalisation of Havran's table for `scheme`, from the mean over all
/// rays: his grid tables divide the tests by every ray of the ray tree, his octree
/// tables by the rays that hit something (eye and secondary hits and blocked shadow
/// rays). With shadow rays traced for occlusion, that fits his octree N_IT within 0.4%
/// for tetra and 2.5% for balls at every depth (docs/REPRODUCTION.md).
pub fn havran_n_it(scheme: &str, per_ray: f64, inv: &Invariants) -> f64 {
    if scheme != "octree" {
        return per_ray;
    }
    let rays = inv.eye_rays + inv.shadow_rays + inv.secondary_rays;
    let hits = inv.eye_hits + inv.shadow_blocked + inv.secondary_hits;
    if hits == 0 {
        return per_ray;
    }
    per_ray * rays as f64 / hits as f64
}

/// Parses a `--grid` value for scene `scene`, named `name`: Woo's resolutions are the
/// reference's where it lists them, else [`spd::woo_resolution`]'s.
pub fn grid_setting(
    name: &str,
    scene: &accelscope::engine::scene::Scene,
    g: &str,
) -> Result<(String, GridResolution)> {
    let listed = |d: u32| -> Result<GridResolution> {
        Ok(GridResolution::Explicit(match listed_woo(name, d) {
            Some(r) => r,
            None => spd::woo_resolution(scene, d as f64)?,
        }))
    };
    Ok(match g {
        "woo1" => ("Woo D=1".into(), listed(1)?),
        "woo10" => ("Woo D=10".into(), listed(10)?),
        "customary" => (
            "customary".into(),
            GridResolution::Explicit(customary(name).with_context(|| {
                format!("--grid customary: the reference lists no customary resolution for '{name}'; give nx,ny,nz")
            })?),
        ),
        other => {
            let p: Vec<u32> = other
                .split(',')
                .map(|x| x.trim().parse::<u32>())
                .collect::<Result<_, _>>()
                .ok()
                .filter(|v: &Vec<u32>| v.len() == 3)
                .with_context(|| format!("--grid '{other}': expected woo1, woo10, customary or nx,ny,nz"))?;
            ("explicit".into(), GridResolution::Explicit([p[0], p[1], p[2]]))
        }
    })
}

/// `accelscope spd`.
pub fn spd(
    scene_path: &Path,
    grids: &[String],
    depths: &[u32],
    polygon_slab: f32,
    format: ReproFormat,
) -> Result<()> {
    // Accel::build refuses a slab that is not a finite length ≥ 0.
    let opts = BuildOptions {
        polygon_slab,
        ..BuildOptions::default()
    };
    // The SPD procedure needs an NFF scene: its view, lights and surfaces.
    let is_nff = scene_path
        .extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("nff"));
    if !is_nff {
        bail!(
            "{}: spd needs an NFF scene (its view, lights and surfaces define the SPD ray tree); \
             for other scenes use `stats --ray-kind camera`",
            scene_path.display()
        );
    }
    let spec = SceneSpec::Nff(scene_path.to_path_buf());
    let scene = load_scene(&spec)?;
    let name = scene_path
        .file_stem()
        .map(|s| s.to_string_lossy().to_string())
        .unwrap_or_default();
    let mut rows = Vec::new();
    let pb = progress((grids.len() + depths.len()) as u64, "spd");
    for g in grids {
        let (setting, resolution) = grid_setting(&name, &scene, g)?;
        rows.push(spd_row(
            &name,
            &scene,
            "grid",
            setting,
            SchemeConfig::Grid(GridConfig { resolution }),
            &opts,
        )?);
        pb.inc(1);
    }
    for &d in depths {
        let cfg = SchemeConfig::Octree(OctreeConfig {
            max_depth: d,
            leaf_size: 1,
            refine_to_min: false,
            cubic_root: false,
        });
        rows.push(spd_row(&name, &scene, "octree", d.to_string(), cfg, &opts)?);
        pb.inc(1);
    }
    pb.finish_and_clear();
    match format {
        ReproFormat::Json => println!("{}", serde_json::to_string_pretty(&rows)?),
        ReproFormat::Csv => {
            println!("scene,scheme,setting,resolution,n_in,n_v,n_ev,n_oiv,n_it,n_it_per_ray,n_ts,n_ets,n_eets");
            for r in &rows {
                let res = r
                    .resolution
                    .map(|v| format!("{} {} {}", v[0], v[1], v[2]))
                    .unwrap_or_default();
                println!(
                    "{},{},{},{res},{},{},{},{},{:.2},{:.2},{:.2},{:.2},{:.2}",
                    r.scene,
                    r.scheme,
                    r.setting,
                    r.n_in,
                    r.n_v,
                    r.n_ev,
                    r.n_oiv,
                    r.n_it,
                    r.n_it_per_ray,
                    r.n_ts,
                    r.n_ets,
                    r.n_eets
                );
            }
        }
        ReproFormat::Md => print!("{}", spd_markdown(&rows)),
    }
    Ok(())
}

/// The rows in the reference's two layouts, plus the invariants.
pub fn spd_markdown(rows: &[SpdRow]) -> String {
    let mut s = String::new();
    let grid: Vec<&SpdRow> = rows.iter().filter(|r| r.scheme == "grid").collect();
    if !grid.is_empty() {
        s += "| scene | setting | resolution | N_V | N_EV | N_OIV | N_IT | N_TS = N_ETS | N_EETS |\n|---|---|---|---|---|---|---|---|---|\n";
        for r in grid {
            let res = r
                .resolution
                .map(|v| format!("{},{},{}", v[0], v[1], v[2]))
                .unwrap_or_default();
            s += &format!(
                "| {} | {} | {res} | {} | {} | {} | {:.2} | {:.2} | {:.2} |\n",
                r.scene, r.setting, r.n_v, r.n_ev, r.n_oiv, r.n_it, r.n_ets, r.n_eets
            );
        }
        s += "\n";
    }
    let oct: Vec<&SpdRow> = rows.iter().filter(|r| r.scheme == "octree").collect();
    if !oct.is_empty() {
        s += "| scene | max depth | N_IN | N_V | N_EV | N_OIV | N_IT | N_TS | N_ETS | N_EETS | N_IT per ray |\n|---|---|---|---|---|---|---|---|---|---|---|\n";
        for r in oct {
            s += &format!(
                "| {} | {} | {} | {} | {} | {} | {:.2} | {:.2} | {:.2} | {:.2} | {:.2} |\n",
                r.scene,
                r.setting,
                r.n_in,
                r.n_v,
                r.n_ev,
                r.n_oiv,
                r.n_it,
                r.n_ts,
                r.n_ets,
                r.n_eets,
                r.n_it_per_ray
            );
        }
        s += "\n";
    }
    if let Some(r) = rows.first() {
        let i = r.invariants;
        s += &format!(
            "| invariant | {} |\n|---|---|\n| eye rays | {} |\n| eye rays hitting an object | {} |\n| shadow rays | {} |\n| shadow rays blocked | {} |\n| secondary rays | {} |\n| secondary rays hitting | {} |\n",
            r.scene, i.eye_rays, i.eye_hits, i.shadow_rays, i.shadow_blocked, i.secondary_rays, i.secondary_hits
        );
    }
    s
}
