//! `accelscope figure`: the paper's Figures 7 and 8 (§6) as PNGs drawn with plotters.
//! The closed forms of `engine::theory` are the curves; means with 95% intervals
//! measured on Poisson sphere scenes are the points.
//!
//! The text is set in egui's bundled Ubuntu Light (`epaint_default_fonts`), so no
//! system font is needed. The font is registered with plotters' `ab_glyph` renderer,
//! but [`TextBackend`] lays the glyphs out itself: plotters 0.3.7 drops each glyph's
//! left side bearing, which opens gaps inside words ("ob ject").

//!
//! Here: the arguments, the command and the measurement plan (the points themselves
//! come from `engine::figures`). The text backend is in `text.rs`, the drawing of
//! both figures in `draw.rs`.
use ab_glyph::{Font as _, FontRef, PxScale, ScaleFont as _};
use accelscope::engine::batch::MeanCi;
use accelscope::engine::figures::{
    self, Figure7, Figure8, Measured, Plan, Point, Setup, FIG7_RHO, FIG8_D, FIG8_RHO_A3,
    REGIME_MAX_SPHERES, SPHERES,
};
use accelscope::engine::output::Outputs;
use accelscope::engine::rays::{check_ray_count, BYTES_PER_RAY};
use accelscope::engine::scene::poisson::generate;
use accelscope::engine::schemes::BuildOptions;
use accelscope::engine::theory;
use anyhow::{bail, Context, Result};
use clap::Args;
use plotters::chart::MeshStyle;
use plotters::coord::ranged1d::ValueFormatter;
use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::{register_font, FontStyle};
use plotters_backend::text_anchor::{HPos, VPos};
use plotters_backend::{BackendColor, BackendCoord, BackendTextStyle, DrawingErrorKind};
use std::io::Write;
use std::sync::OnceLock;
use std::time::Instant;

mod draw;
mod text;

use draw::{figure7, figure8};
use text::TextBackend;

/// Arguments of `accelscope figure`.
#[derive(Args, Debug, Clone)]
pub struct FigureArgs {
    /// Which figure: 7 (E[N_I] against d = a/r) or 8 (E[N_S] against ρa³ at a/r = 2).
    #[arg(value_parser = clap::value_parser!(u8).range(7..=8))]
    pub number: u8,
    /// The PNG to write.
    #[arg(long)]
    pub out: std::path::PathBuf,
    /// Random rays traced for every measured point.
    #[arg(long, default_value_t = 5000)]
    pub rays: usize,
    /// Seed of the Poisson scenes and of the rays.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Image width in pixels.
    #[arg(long, default_value_t = 1200, value_parser = clap::value_parser!(u32).range(320..=8192))]
    pub width: u32,
    /// Image height in pixels.
    #[arg(long, default_value_t = 800, value_parser = clap::value_parser!(u32).range(240..=8192))]
    pub height: u32,
    /// The set-up measured beside the paper's regime: its inclusion rule.
    #[arg(long, value_enum, default_value_t = super::args::InclusionArg::Bbox)]
    pub inclusion: super::args::InclusionArg,
    /// The set-up measured beside the paper's regime: mailboxing.
    #[arg(long, value_enum, default_value_t = super::args::OnOff::Off)]
    pub mailbox: super::args::OnOff,
}

impl FigureArgs {
    /// The set-up's build options and mailbox.
    fn setup(&self) -> (BuildOptions, bool) {
        (
            BuildOptions {
                inclusion: self.inclusion.into(),
                ..BuildOptions::default()
            },
            self.mailbox.into(),
        )
    }

    /// The set-up in words, for legends and notes.
    fn setup_label(&self) -> String {
        format!(
            "{} inclusion, mailbox {}, random rays",
            match self.inclusion {
                super::args::InclusionArg::Bbox => "bbox",
                super::args::InclusionArg::Exact => "exact",
            },
            if self.mailbox.into() { "on" } else { "off" }
        )
    }
}

/// Sphere radius r of every measured scene.
const RADIUS: f64 = 1.0;
/// Figure 7's x range (d).
const FIG7_D_RANGE: (f64, f64) = (0.25, 6.0);
/// Figure 8's smallest and largest measured intensity ρ (ρa³ from 0.01 to 2 at a = 2r).
const FIG8_RHO_RANGE: (f64, f64) = (
    FIG8_RHO_A3[0] / (FIG8_D * FIG8_D * FIG8_D),
    FIG8_RHO_A3[FIG8_RHO_A3.len() - 1] / (FIG8_D * FIG8_D * FIG8_D),
);

/// The family name the figures' text uses, registered once from egui's bundled font.
const FONT: &str = "sans-serif";

// Colours per scheme, shared by the curves and the points.
const GRID_RGB: RGBColor = RGBColor(31, 100, 180);
const EXACT_RGB: RGBColor = RGBColor(120, 170, 225);
const OCTREE_RGB: RGBColor = RGBColor(30, 140, 60);
const KD_RGB: RGBColor = RGBColor(200, 40, 40);

/// `accelscope figure`: measures, draws and writes the PNG; prints where it wrote.
pub fn figure(args: &FigureArgs) -> Result<()> {
    // A regime point traces two sets of this many rays.
    check_ray_count(
        &format!("--rays {}", args.rays),
        args.rays as u64,
        2 * BYTES_PER_RAY,
    )?;
    let started = Instant::now();
    // Open the output first, so that a bad path fails before the measurements run; it
    // appears, whole, only once the PNG is written.
    let mut output = Outputs::open([args.out.as_path()])?;
    let rgb = render(args)?;
    output.write(0, |w| write_png(w, args, &rgb))?;
    output.commit()?;
    println!(
        "wrote figure {} to {} ({} x {} px, {:.1} s)",
        args.number,
        args.out.display(),
        args.width,
        args.height,
        started.elapsed().as_secs_f64()
    );
    Ok(())
}

/// Measures and draws the figure into an RGB buffer of `width × height` pixels.
fn render(args: &FigureArgs) -> Result<Vec<u8>> {
    register_fonts()?;
    let font = FontRef::try_from_slice(epaint_default_fonts::UBUNTU_LIGHT)
        .map_err(|e| anyhow::anyhow!("the bundled Ubuntu Light font: {e}"))?;
    let mut rgb = vec![0u8; args.width as usize * args.height as usize * 3];
    {
        let root = TextBackend {
            inner: BitMapBackend::with_buffer(&mut rgb, (args.width, args.height)),
            font,
        }
        .into_drawing_area();
        root.fill(&WHITE).map_err(plot_error)?;
        match args.number {
            7 => figure7(&root, &measure_figure7(args)?, args)?,
            8 => figure8(&root, &measure_figure8(args)?, args)?,
            n => bail!("figure {n}: expected 7 or 8"),
        }
        root.present().map_err(plot_error)?;
    }
    Ok(rgb)
}

/// Registers the bundled font for the family plotters' defaults ask for.
fn register_fonts() -> Result<()> {
    static REGISTERED: OnceLock<bool> = OnceLock::new();
    let ok = *REGISTERED.get_or_init(|| {
        register_font(FONT, FontStyle::Normal, epaint_default_fonts::UBUNTU_LIGHT).is_ok()
    });
    if !ok {
        bail!("the bundled Ubuntu Light font could not be loaded");
    }
    Ok(())
}

/// Plotters' drawing errors carry the backend's error type; one message is enough.
fn plot_error<E: std::error::Error + Send + Sync>(e: DrawingAreaErrorKind<E>) -> anyhow::Error {
    anyhow::anyhow!("drawing the figure failed: {e}")
}

/// Encodes the buffer as an 8-bit RGB PNG.
fn write_png(w: &mut dyn Write, args: &FigureArgs, rgb: &[u8]) -> std::io::Result<()> {
    let mut enc = png::Encoder::new(w, args.width, args.height);
    enc.set_color(png::ColorType::Rgb);
    enc.set_depth(png::BitDepth::Eight);
    let mut png = enc.write_header().map_err(std::io::Error::other)?;
    png.write_image_data(rgb)
        .and_then(|_| png.finish())
        .map_err(std::io::Error::other)
}

// ---------------------------------------------------------------- measurement

/// The engine's plan for `args`: its set-up beside the regime, its rays and seed, and
/// every series.
fn plan(args: &FigureArgs) -> Plan {
    let (options, mailbox) = args.setup();
    Plan {
        setup: Setup { options, mailbox },
        rays: args.rays,
        seed: args.seed,
        regime: true,
        octree: true,
    }
}

/// Prints each scene and point as it is measured, so a run leaves its numbers in the
/// terminal too.
fn report(m: Measured<'_>) {
    match m {
        Measured::Scene { params, x } => println!("  {params}: ρa³ = {x:.4}"),
        Measured::Point { series, point: p } => println!(
            "  {series:<22} x {:>7.4}  a {:>6.3}  n_i {:>7.3} ± {:<6.3}  n_s {:>8.3} ± {:<6.3}  n_s+n_inner {:>8.3} ± {:.3}",
            p.x, p.a, p.n_i.mean, p.n_i.ci95, p.n_s.mean, p.n_s.ci95, p.steps.mean, p.steps.ci95
        ),
    }
}

/// Figure 7 measured on its Poisson scene (`figures::figure7_params`).
fn measure_figure7(args: &FigureArgs) -> Result<Figure7> {
    let params = figures::figure7_params(args.seed);
    let scene = generate(&params).with_context(|| format!("generating {params}"))?;
    println!(
        "figure 7: {} random rays on {params} ({}), and the paper's regime",
        args.rays,
        args.setup_label()
    );
    figures::figure7(&scene, RADIUS, &plan(args), true, None, report)?
        .context("the measurement was cancelled")
}

/// Figure 8 measured on its Poisson scenes.
fn measure_figure8(args: &FigureArgs) -> Result<Figure8> {
    println!(
        "figure 8: {} random rays per scene, n = {SPHERES}, r = {RADIUS}, a = {FIG8_D}r, {}; and the paper's regime",
        args.rays,
        args.setup_label()
    );
    figures::figure8(SPHERES, RADIUS, &plan(args), None, report)?
        .context("the measurement was cancelled")
}
