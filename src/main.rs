//! `accelscope`: the desktop laboratory (no subcommand) and the headless commands.

mod cli;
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
    /// Open the app on this preset.
    #[arg(long)]
    preset: Option<String>,
    /// Save a screenshot of the window after the first complete frame, then exit.
    #[arg(long)]
    screenshot: Option<PathBuf>,
}

#[derive(Subcommand, Debug)]
enum Command {
    /// Render the 3D view (scene, cells, a ray, or a heatmap) offscreen to a PNG.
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

fn run(cli: Cli) -> anyhow::Result<()> {
    match cli.command {
        None => accelscope::app::run(accelscope::app::AppOptions {
            preset: cli.preset,
            screenshot: cli.screenshot,
        }),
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
    }
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    match run(cli) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            // One line: the outermost context and its causes.
            let msg: Vec<String> = e.chain().map(|c| c.to_string()).collect();
            eprintln!("error: {}", msg.join(": "));
            ExitCode::from(2)
        }
    }
}
