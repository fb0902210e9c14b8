//! `accelscope render`: the 3D view rendered offscreen to a PNG, with no window and no
//! display, by the same renderer the app uses.

use crate::cli::args::SchemeArgs;
use accelscope::app::camera::OrbitCamera;
use accelscope::app::headless::{render_png, RenderRequest};
use accelscope::app::heatmap::HeatMetric;
use accelscope::app::render::{CellColour, CellFilter, ColourMap, Layers};
use accelscope::engine::scene::View;
use anyhow::{bail, Context, Result};
use clap::{Args, ValueEnum};
use glam::Vec3;
use std::path::PathBuf;

/// Which leaves to outline.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum CellsArg {
    /// None.
    Off,
    /// Every leaf.
    All,
    /// Leaves holding objects.
    NonEmpty,
    /// Only the leaves the ray visits.
    Visited,
}

/// Cell colouring.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum CellColourArg {
    /// By depth.
    Depth,
    /// By object count.
    Occupancy,
    /// By the ray's visit order.
    VisitOrder,
}

/// Heatmap colour map.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum ColourMapArg {
    /// Turbo.
    Turbo,
    /// Viridis.
    Viridis,
}

/// Arguments of `accelscope render`.
#[derive(Args, Debug, Clone)]
pub struct RenderArgs {
    #[command(flatten)]
    scheme: SchemeArgs,
    /// The selected ray: `ox,oy,oz,dx,dy,dz` (negative numbers included: `-15,0,0,1,0,0`).
    #[arg(long, allow_hyphen_values = true)]
    ray: Option<String>,
    /// Per-pixel counters of the camera rays instead of shaded objects: n_i, n_s or n_inner.
    #[arg(long)]
    heatmap: Option<String>,
    /// Heatmap value that saturates the colour map, finite and > 0 (default: the image's
    /// largest).
    #[arg(long, allow_negative_numbers = true)]
    heat_max: Option<f32>,
    /// Heatmap colour map.
    #[arg(long, value_enum, default_value_t = ColourMapArg::Turbo)]
    colour_map: ColourMapArg,
    /// Camera: `ex,ey,ez,tx,ty,tz[,fovy_deg]` (eye and look-at point). Default: with
    /// `--ray` and no heatmap, the ray's part inside the scene seen from the side; else
    /// fitted to the scene (or an NFF file's view).
    #[arg(long, allow_hyphen_values = true)]
    camera: Option<String>,
    /// Which leaves to outline.
    #[arg(long, value_enum, default_value_t = CellsArg::NonEmpty)]
    cells: CellsArg,
    /// Cell colouring.
    #[arg(long, value_enum, default_value_t = CellColourArg::Depth)]
    cell_colour: CellColourArg,
    /// With a ray, draw every object, not only the tested ones.
    #[arg(long)]
    all_objects: bool,
    /// Leave out the legend, the heatmap's colour bar and the caption (scheme, scene and
    /// the ray's counters) that are drawn at the lower left, scaled to the image.
    #[arg(long)]
    no_legend: bool,
    /// Image size `WxH` (each side 1..=8192).
    #[arg(long, default_value = "1280x800")]
    size: String,
    /// Output PNG.
    #[arg(long)]
    out: PathBuf,
}

fn floats(s: &str, what: &str, n: &[usize]) -> Result<Vec<f32>> {
    let v: Vec<f32> = s
        .split(',')
        .map(|p| {
            p.trim()
                .parse::<f32>()
                .with_context(|| format!("{what} '{s}': '{p}' is not a number"))
        })
        .collect::<Result<_>>()?;
    if !n.contains(&v.len()) {
        bail!(
            "{what} '{s}': expected {n:?} comma-separated numbers, got {}",
            v.len()
        );
    }
    if v.iter().any(|x| !x.is_finite()) {
        bail!("{what} '{s}': every number must be finite");
    }
    Ok(v)
}

fn parse_size(s: &str) -> Result<[u32; 2]> {
    let (w, h) = s
        .split_once(['x', 'X'])
        .with_context(|| format!("--size '{s}': expected WxH, for example 1920x1080"))?;
    let p = |t: &str| {
        t.trim()
            .parse::<u32>()
            .ok()
            .filter(|v| (1..=8192).contains(v))
            .with_context(|| format!("--size '{s}': '{t}' must be a whole number in 1..=8192"))
    };
    Ok([p(w)?, p(h)?])
}

/// Runs `accelscope render`.
pub fn render(a: &RenderArgs) -> Result<()> {
    let size_px = parse_size(&a.size)?;
    if let Some(m) = a.heat_max {
        if !(m.is_finite() && m > 0.0) {
            bail!("--heat-max {m}: expected a finite number > 0 (or leave it out for the image's largest value)");
        }
    }
    let ray = match &a.ray {
        Some(s) => {
            let v = floats(s, "--ray", &[6])?;
            let d = Vec3::new(v[3], v[4], v[5]);
            if d.length_squared() == 0.0 {
                bail!("--ray '{s}': the direction must be non-zero");
            }
            Some((Vec3::new(v[0], v[1], v[2]), d))
        }
        None => None,
    };
    let heatmap = match &a.heatmap {
        Some(m) => Some(
            HeatMetric::parse(m)
                .with_context(|| format!("--heatmap '{m}': expected n_i, n_s or n_inner"))?,
        ),
        None => None,
    };
    let camera = match &a.camera {
        Some(s) => {
            let v = floats(s, "--camera", &[6, 7])?;
            let from = Vec3::new(v[0], v[1], v[2]);
            let at = Vec3::new(v[3], v[4], v[5]);
            if (from - at).length_squared() == 0.0 {
                bail!("--camera '{s}': the eye and the look-at point must differ");
            }
            let fov = v.get(6).copied().unwrap_or(45.0);
            if !(fov > 0.0 && fov < 180.0) {
                bail!("--camera '{s}': field of view {fov}: expected degrees in (0, 180)");
            }
            Some(OrbitCamera::from_view(&View {
                from,
                at,
                up: Vec3::Y,
                angle_deg: fov,
                hither: 0.0,
                resolution: size_px,
            }))
        }
        None => None,
    };
    let scene = crate::cli::scene_from(&a.scheme.scene)?;
    let accel = crate::cli::build(&scene, &a.scheme)?;
    let req = RenderRequest {
        camera,
        ray,
        heatmap,
        heat_max: a.heat_max,
        colour_map: match a.colour_map {
            ColourMapArg::Turbo => ColourMap::Turbo,
            ColourMapArg::Viridis => ColourMap::Viridis,
        },
        layers: Layers {
            cells: match a.cells {
                CellsArg::Off => CellFilter::Off,
                CellsArg::All => CellFilter::All,
                CellsArg::NonEmpty => CellFilter::NonEmpty,
                CellsArg::Visited => CellFilter::Visited,
            },
            tested_only: !a.all_objects,
            ..Default::default()
        },
        cell_colour: match a.cell_colour {
            CellColourArg::Depth => CellColour::Depth,
            CellColourArg::Occupancy => CellColour::Occupancy,
            CellColourArg::VisitOrder => CellColour::VisitOrder,
        },
        size_px,
        mailbox: a.scheme.mailbox(),
        legend: !a.no_legend,
        ..Default::default()
    };
    render_png(&scene, &accel, &req, &a.out)?;
    eprintln!("wrote {}", a.out.display());
    Ok(())
}
