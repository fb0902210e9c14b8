//! `accelscope`: the desktop laboratory (no subcommand) and the headless commands.

mod cli;
#[cfg(feature = "app")]
#[path = "cli/render.rs"]
mod render_cmd;

use clap::{Parser, Subcommand};
use cli::args::{RayArgs, SchemeArgs};
use cli::Format;
use std::path::PathBuf;
use std::process::ExitCode;

/// A laboratory for ray-shooting acceleration schemes: uniform grids, octrees,
/// kd-trees and BVHs with exact traversal counters, checked against the closed forms
/// of Szirmay-Kalos, Havran et al., "On the Efficiency of Ray-shooting Acceleration
/// Schemes". Without a subcommand, opens the interactive view.
#[derive(Parser, Debug)]
#[command(name = "accelscope", version, about, long_about = None)]
struct Cli {
    #[command(subcommand)]
    command: Option<Command>,
    /// Open the app on this preset (a unique prefix of its name will do).
    #[cfg(feature = "app")]
    #[arg(long, long_help = preset_help())]
    preset: Option<String>,
    /// Save a screenshot of the window after the first complete frame, then exit.
    #[cfg(feature = "app")]
    #[arg(long)]
    screenshot: Option<PathBuf>,
}

#[derive(Subcommand, Debug)]
enum Command {
    /// Render the 3D view (scene, cells, a ray, or a heatmap) offscreen to a PNG.
    #[cfg(feature = "app")]
    Render(Box<render_cmd::RenderArgs>),
    /// The paper's closed forms (§4–5) for ρ, r and d = a/r.
    Theory {
        /// Intensity ρ of the Poisson process (centres per unit volume).
        #[arg(long, allow_negative_numbers = true)]
        rho: f64,
        /// Sphere radius r.
        #[arg(long, allow_negative_numbers = true)]
        radius: f64,
        /// Refinement level d = a/r.
        #[arg(long, allow_negative_numbers = true)]
        d: f64,
        /// Output format.
        #[arg(long, value_enum, default_value_t = Format::Table)]
        format: Format,
    },
    /// Trace rays and export per-ray counters, the leaf cells and the objects as CSV.
    Trace {
        #[command(flatten)]
        scheme: SchemeArgs,
        #[command(flatten)]
        rays: RayArgs,
        /// Per-ray CSV: ray,ox,oy,oz,dx,dy,dz,hit,object,t,n_i,n_s,n_empty,n_inner.
        #[arg(long)]
        out: Option<PathBuf>,
        /// Leaf cells CSV: cell,min_x,min_y,min_z,max_x,max_y,max_z,objects.
        #[arg(long)]
        cells: Option<PathBuf>,
        /// Objects CSV: object,kind,data.
        #[arg(long)]
        objects: Option<PathBuf>,
    },
    /// Reproduce the paper's Tables 1–5 (Poisson spheres, §6.1): measured mean with
    /// 95% CI, the paper's value (null where withheld), the theory and the prediction of
    /// docs/THEORY.md for the cell's set-up (`predicted`; null for traversal steps).
    ///
    /// Each table is measured with a set-up of the choices the paper leaves open (rays,
    /// mailbox, leaves or steps, the octree's leaf rule, the kd-tree's construction):
    /// by default its best fit to the printed rows (`--fit` reruns the fit). Precedence:
    /// --regime paper over everything; then --ray-kind, --mailbox, --all-steps,
    /// --octree-leaf and --kd-split, each over the choice it names; then --setup, over
    /// the choices it names; then the table's default set-up.
    Tables {
        /// Which tables, e.g. `1,2,3,4,5`.
        #[arg(long, default_value = "1,2,3,4,5")]
        table: String,
        /// Rays per (n, ρ) cell.
        #[arg(long, default_value_t = 50_000)]
        rays: usize,
        /// Seed for scenes and rays.
        #[arg(long, default_value_t = 1)]
        seed: u64,
        /// A set-up by name: words joined by `+`, each fixing one choice: rays
        /// (random, camera, surface, regime), mailbox or no-mailbox, leaves or steps
        /// (Tables 4–5), mo1 or refined (the octree's leaves), sah or extrema (the
        /// kd-tree); for example `camera+mailbox+extrema`. The choices it leaves out
        /// keep the table's default.
        #[arg(long)]
        setup: Option<String>,
        /// Measure every candidate set-up on the printed rows (n = 1000, 10000,
        /// 100000) and print, per table, each one's median |relative deviation| from
        /// the paper and Spearman's rank correlation, best first. It runs every set-up,
        /// so it takes none of the set-up options.
        #[arg(long, conflicts_with_all = ["setup", "ray_kind", "mailbox", "kd_split", "octree_leaf", "all_steps", "regime"])]
        fit: bool,
        /// Ray distribution (the paper does not say which it used).
        #[arg(long, value_enum)]
        ray_kind: Option<cli::repro::TableRaysArg>,
        /// Only the rows n = 1000 and 10000 (a quick check; with --fit, n = 1000 only).
        #[arg(long)]
        quick: bool,
        /// Mailboxing (the paper does not say).
        #[arg(long, value_enum)]
        mailbox: Option<cli::args::OnOff>,
        /// The kd-tree's split strategy.
        #[arg(long, value_enum)]
        kd_split: Option<cli::args::SplitArg>,
        /// The octree's leaves: stop at one object (mo1, Havran's MO = 1) or refine every
        /// non-empty leaf to the minimum cell (refined, §4.2).
        #[arg(long, value_enum)]
        octree_leaf: Option<cli::repro::OctreeLeafArg>,
        /// Tables 4–5 count interior nodes too (traversal steps, Havran's N_TS).
        #[arg(long)]
        all_steps: bool,
        /// Measure in the paper's regime (exact inclusion, mailbox on, octree refined
        /// to the minimum cell, kd-tree by extrema planes, deep sphere-free origins,
        /// isotropic rays for N_I and axis-parallel ones for N_S). Overrides every
        /// other choice.
        #[arg(long, value_enum, default_value_t = cli::args::RegimeArg::AsSet)]
        regime: cli::args::RegimeArg,
        /// Output format.
        #[arg(long, value_enum, default_value_t = cli::repro::ReproFormat::Md)]
        format: cli::repro::ReproFormat,
    },
    /// Havran's SPD statistics for an NFF scene: grids and Octree84-C with the SPD
    /// ray set (eye, shadow, reflection and refraction rays), in the reference's layout.
    /// Shadow rays are traced for occlusion (the first blocker found ends them). N_IT is
    /// in the normalisation of Havran's table for each scheme: tests over all rays of the
    /// ray tree for the grid, over the rays that hit something (eye and secondary hits,
    /// blocked shadow rays) for the octree; `n_it_per_ray` (JSON, CSV, and the octree
    /// table's last column) is the mean over all rays for both. Objects go into cells
    /// by bounding box, and a polygon of more than three vertices is boxed as a slab
    /// 0.02 thick on each side of its plane, the rule fitted to Havran's balls counts
    /// (docs/REPRODUCTION.md).
    Spd {
        /// The NFF file.
        #[arg(long)]
        scene: PathBuf,
        /// Grid settings: woo1, woo10, customary, or nx,ny,nz (repeatable). Woo's
        /// resolutions are the reference's where it lists them, else Woo's formula on
        /// the objects' tight boxes.
        #[arg(long)]
        grid: Vec<String>,
        /// Octree maximum depths, MO = 1 (repeatable).
        #[arg(long)]
        octree_depth: Vec<u32>,
        /// How thick, on each side of its plane, a polygon of more than three vertices
        /// is boxed: 0.02 fits Havran's balls counts; 0 keeps its tight box.
        #[arg(long, default_value_t = accelscope::engine::spd::POLYGON_SLAB)]
        polygon_slab: f32,
        /// Output format.
        #[arg(long, value_enum, default_value_t = cli::repro::ReproFormat::Md)]
        format: cli::repro::ReproFormat,
    },
    /// Benchmark every scheme against obvhs's own BVH traversals (and Intel Embree,
    /// in a build with `--features embree`) in one process: build time (on one thread,
    /// fastest of three), rays/s on one and all threads, n_i, n_s, bytes per object, the
    /// fitted cost model T = T_o + N_I·T_I + N_S·T_S, the ratios to the peers timed in
    /// alternating rounds over several scene seeds, and the app's live update time per
    /// scheme.
    Bench {
        /// Scene spec.
        #[arg(long, default_value = "poisson:n=100000,rho=0.05,r=1,seed=1")]
        scene: String,
        /// Random rays (at least 1).
        #[arg(long, default_value_t = 100_000)]
        rays: usize,
        /// Seed for the rays.
        #[arg(long, default_value_t = 1)]
        seed: u64,
        /// Grid refinement levels to try; the fastest is reported as `grid`.
        #[arg(long, value_delimiter = ',', default_value = "1,2,3,4,5,6,7,8")]
        grid_d: Vec<f64>,
        /// kd-tree SAH intersection costs to try (traversal cost 1); the fastest is
        /// reported as `kdtree`. 1.5 is the default tree; smaller costs give larger
        /// leaves and shallower trees, which a CPU that screens 16 spheres at once
        /// traces faster.
        #[arg(
            long,
            value_delimiter = ',',
            default_value = "1.5,0.5,0.3,0.2,0.15,0.1,0.07,0.05"
        )]
        kd_ci: Vec<f32>,
        /// Only these schemes, comma-separated. `embree` is Intel Embree 3 as a peer,
        /// one ray at a time (row `embree`, the ratios' reference) and in packets of 8
        /// (row `embree-packet8`), in a build with `--features embree` (such a build
        /// includes it by default).
        #[arg(long, value_enum, value_delimiter = ',')]
        schemes: Vec<cli::args::BenchSchemeArg>,
        /// Scene seeds, comma-separated: the interleaved ratios are measured on the
        /// scene made with each and reported as median, min and max; the table is
        /// measured on the first. Default: the spec's seed and the next two. Generated
        /// scenes only (`poisson:`, `triangles:`).
        #[arg(long, value_delimiter = ',')]
        scene_seeds: Vec<u64>,
        /// Output format.
        #[arg(long, value_enum, default_value_t = Format::Table)]
        format: Format,
    },
    /// Draw the paper's Figure 7 (E[N_I] against d = a/r) or Figure 8 (E[N_S] against
    /// ρa³ at a/r = 2) as a PNG: theory curves with points measured on Poisson scenes,
    /// in the paper's regime and with the set-up --inclusion and --mailbox name.
    Figure(cli::figure::FigureArgs),
    /// Structure counters and per-ray means with 95% confidence intervals.
    Stats {
        #[command(flatten)]
        scheme: SchemeArgs,
        #[command(flatten)]
        rays: RayArgs,
        /// Output format.
        #[arg(long, value_enum, default_value_t = Format::Table)]
        format: Format,
    },
}

/// The `--preset` help with every preset's name.
#[cfg(feature = "app")]
fn preset_help() -> String {
    let names: Vec<String> = accelscope::app::state::PRESETS
        .iter()
        .map(|p| format!("  \"{}\"", p.name))
        .collect();
    format!(
        "Open the app on this preset; a unique prefix of its name will do, in any case. The presets:\n{}",
        names.join("\n")
    )
}

fn run(cli: Cli) -> anyhow::Result<()> {
    match cli.command {
        #[cfg(feature = "app")]
        None => accelscope::app::run(accelscope::app::AppOptions {
            preset: cli.preset,
            screenshot: cli.screenshot,
        }),
        #[cfg(not(feature = "app"))]
        None => anyhow::bail!(
            "this accelscope was built without the app (cargo feature `app`); \
             name a subcommand, see --help"
        ),
        #[cfg(feature = "app")]
        Some(Command::Render(a)) => render_cmd::render(&a),
        Some(Command::Theory {
            rho,
            radius,
            d,
            format,
        }) => cli::theory(rho, radius, d, format),
        Some(Command::Trace {
            scheme,
            rays,
            out,
            cells,
            objects,
        }) => cli::trace(&scheme, &rays, out, cells, objects),
        Some(Command::Stats {
            scheme,
            rays,
            format,
        }) => cli::stats(&scheme, &rays, format),
        Some(Command::Bench {
            scene,
            rays,
            seed,
            grid_d,
            kd_ci,
            schemes,
            scene_seeds,
            format,
        }) => cli::bench::bench(&cli::bench::BenchRequest {
            scene_spec: &scene,
            n_rays: rays,
            seed,
            grid_ds: &grid_d,
            kd_cis: &kd_ci,
            schemes: &schemes,
            scene_seeds: &scene_seeds,
            format,
        }),
        Some(Command::Figure(args)) => cli::figure::figure(&args),
        Some(Command::Tables {
            table,
            rays,
            seed,
            setup,
            fit,
            ray_kind,
            quick,
            mailbox,
            kd_split,
            octree_leaf,
            all_steps,
            regime,
            format,
        }) => {
            let regime = regime == cli::args::RegimeArg::Paper;
            if regime
                && (ray_kind.is_some()
                    || mailbox.is_some()
                    || kd_split.is_some()
                    || octree_leaf.is_some()
                    || setup.is_some())
            {
                eprintln!("note: --regime paper overrides --setup, --ray-kind, --mailbox, --octree-leaf and --kd-split");
            }
            let choices = cli::repro::TableChoices {
                setup: setup
                    .map(|s| accelscope::engine::setups::PartialSetup::parse(&s))
                    .transpose()
                    .map_err(anyhow::Error::msg)?,
                single: accelscope::engine::setups::PartialSetup {
                    rays: ray_kind.map(Into::into),
                    mailbox: mailbox.map(Into::into),
                    kd_split: kd_split.map(Into::into),
                    octree_refined: octree_leaf.map(|l| l == cli::repro::OctreeLeafArg::Refined),
                    all_steps: all_steps.then_some(true),
                },
                regime,
            };
            if fit {
                cli::repro::tables_fit(&table, rays, seed, quick, format)
            } else {
                cli::repro::tables(&table, &choices, rays, seed, format, quick)
            }
        }
        Some(Command::Spd {
            scene,
            grid,
            octree_depth,
            polygon_slab,
            format,
        }) => {
            let (grid, depths) = if grid.is_empty() && octree_depth.is_empty() {
                (
                    vec!["woo1".into(), "woo10".into(), "customary".into()],
                    vec![4, 5, 6, 7],
                )
            } else {
                (grid, octree_depth)
            };
            cli::repro::spd(&scene, &grid, &depths, polygon_slab, format)
        }
    }
}

/// A reader that goes away (`accelscope stats | head -1`) ends the program quietly,
/// as a closed pipe ends any Unix filter, instead of `println!`'s panic.
fn exit_quietly_on_broken_pipe() {
    let default = std::panic::take_hook();
    std::panic::set_hook(Box::new(move |info| {
        let msg = info
            .payload()
            .downcast_ref::<String>()
            .map(String::as_str)
            .or_else(|| info.payload().downcast_ref::<&str>().copied())
            .unwrap_or("");
        if msg.contains("Broken pipe") {
            std::process::exit(141);
        }
        default(info);
    }));
}

/// Mesa's Vulkan drivers print two errors on every run when `XDG_RUNTIME_DIR` is
/// unset (a shell without a login session, CI): give them a private one, made before
/// any thread starts.
#[cfg(all(feature = "app", unix))]
fn ensure_runtime_dir() {
    use std::os::unix::fs::{MetadataExt, PermissionsExt};
    if std::env::var_os("XDG_RUNTIME_DIR").is_some() {
        return;
    }
    // One per user, as a login session's is.
    let user = std::fs::metadata("/proc/self").map_or(std::process::id(), |m| m.uid());
    let dir = std::env::temp_dir().join(format!("accelscope-runtime-{user}"));
    if std::fs::create_dir_all(&dir).is_ok()
        && std::fs::set_permissions(&dir, std::fs::Permissions::from_mode(0o700)).is_ok()
    {
        std::env::set_var("XDG_RUNTIME_DIR", &dir);
    }
}

fn main() -> ExitCode {
    // Before any thread allocates: rebuilds reuse the memory the last one freed.
    accelscope::engine::mem::retain_freed_memory();
    #[cfg(all(feature = "app", unix))]
    ensure_runtime_dir();
    exit_quietly_on_broken_pipe();
    let cli = match Cli::try_parse() {
        Ok(cli) => cli,
        // --help and --version print to stdout and exit 0, as clap does.
        Err(e) if !e.use_stderr() => e.exit(),
        // Usage errors, like every other error, are one line on stderr and exit 2.
        Err(e) => {
            eprintln!("{}", one_line_usage_error(&e.to_string()));
            return ExitCode::from(2);
        }
    };
    match run(cli) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            // One line: the outermost context and its causes, each cause once (an
            // error that prints its source, as `#[error("…: {0}")]` does, would
            // otherwise repeat it).
            let mut msg: Vec<String> = Vec::new();
            for c in e.chain().map(|c| c.to_string()) {
                if !msg.last().is_some_and(|m| m.contains(&c)) {
                    msg.push(c);
                }
            }
            eprintln!("error: {}", msg.join(": "));
            ExitCode::from(2)
        }
    }
}

/// Clap's usage error on one line: its message and tips, without the blank lines, the
/// usage block and the pointer to --help.
fn one_line_usage_error(rendered: &str) -> String {
    rendered
        .lines()
        .map(str::trim)
        .filter(|l| !l.is_empty() && !l.starts_with("Usage:") && !l.starts_with("For more"))
        .collect::<Vec<_>>()
        .join("; ")
}
