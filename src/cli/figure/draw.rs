//! Drawing Figures 7 and 8: curves, bands, measured points with error bars, legends
//! and notes.

use super::text::TextBackend;
use super::*;

/// Font sizes scaled to the image height, so `--height` keeps the layout.
pub(super) struct Sizes {
    pub(super) caption: f64,
    pub(super) label: f64,
    pub(super) tick: f64,
    pub(super) legend: f64,
    pub(super) note: f64,
    pub(super) marker: i32,
    pub(super) line: u32,
}

impl Sizes {
    pub(super) fn for_height(h: u32) -> Self {
        let h = f64::from(h);
        Self {
            caption: (h * 0.034).max(12.0),
            label: (h * 0.026).max(10.0),
            tick: (h * 0.022).max(9.0),
            legend: (h * 0.021).max(9.0),
            note: (h * 0.019).max(8.0),
            marker: ((h * 0.0065).round() as i32).max(2),
            line: ((h / 400.0).round() as u32).max(1),
        }
    }
}

/// Evenly spaced samples of `[lo, hi]` (linear) for the theory curves.
pub(super) fn linspace(lo: f64, hi: f64, n: usize) -> impl Iterator<Item = f64> + Clone {
    (0..n).map(move |i| lo + (hi - lo) * i as f64 / (n - 1) as f64)
}

/// Evenly spaced samples of `[lo, hi]` on a log scale.
pub(super) fn logspace(lo: f64, hi: f64, n: usize) -> impl Iterator<Item = f64> + Clone {
    let (l, h) = (lo.ln(), hi.ln());
    (0..n).map(move |i| (l + (h - l) * i as f64 / (n - 1) as f64).exp())
}

/// The shape of a measured series' markers.
#[derive(Clone, Copy)]
pub(super) enum Marker {
    Circle,
    Triangle,
    Square,
}

/// The drawing area every figure is drawn on.
pub(super) type Area<'a> = DrawingArea<TextBackend<'a>, Shift>;

/// The plotters chart every figure draws on, whatever its axes' scales.
pub(super) type Chart<'a, 'b, X, Y> = ChartContext<'a, TextBackend<'b>, Cartesian2d<X, Y>>;

/// A measured series as it is drawn and listed in the legend.
pub(super) struct Series<'p> {
    pub(super) points: &'p [Point],
    /// Which of a point's per-ray means is plotted.
    pub(super) value: fn(&Point) -> MeanCi,
    pub(super) colour: RGBColor,
    pub(super) marker: Marker,
    /// Filled markers, or open ones (white inside).
    pub(super) filled: bool,
    pub(super) label: String,
}

/// Draws a measured series: markers with vertical 95% error bars, labelled for the legend.
pub(super) fn draw_points<'a, 'b: 'a, X, Y>(
    chart: &mut Chart<'a, 'b, X, Y>,
    series: &Series<'_>,
    sz: &Sizes,
) -> Result<()>
where
    X: Ranged<ValueType = f64>,
    Y: Ranged<ValueType = f64>,
{
    let Series {
        colour,
        marker,
        filled,
        ref label,
        ..
    } = *series;
    let points: Vec<(f64, MeanCi)> = series
        .points
        .iter()
        .map(|p| (p.x, (series.value)(p)))
        .collect();
    let m = sz.marker;
    let style = if filled {
        colour.filled()
    } else {
        colour.stroke_width(sz.line.max(2))
    };
    let bar = colour.stroke_width(sz.line);
    chart
        .draw_series(points.iter().map(|&(x, v)| {
            ErrorBar::new_vertical(
                x,
                v.mean - v.ci95,
                v.mean,
                v.mean + v.ci95,
                bar,
                m as u32 * 2,
            )
        }))
        .map_err(plot_error)?;
    let centres = points.iter().map(|&(x, v)| (x, v.mean));
    if !filled {
        // Open markers are white inside, so the error bar does not fill them in.
        let white = WHITE.filled();
        match marker {
            Marker::Circle => chart
                .draw_series(centres.clone().map(|c| Circle::new(c, m, white)))
                .map(|_| ()),
            Marker::Triangle => chart
                .draw_series(
                    centres
                        .clone()
                        .map(|c| TriangleMarker::new(c, m + 2, white)),
                )
                .map(|_| ()),
            Marker::Square => chart
                .draw_series(
                    centres
                        .clone()
                        .map(|c| EmptyElement::at(c) + Rectangle::new([(-m, -m), (m, m)], white)),
                )
                .map(|_| ()),
        }
        .map_err(plot_error)?;
    }
    match marker {
        Marker::Circle => {
            chart
                .draw_series(centres.map(|c| Circle::new(c, m, style)))
                .map_err(plot_error)?
                .label(label)
                .legend(move |(x, y)| Circle::new((x + 10, y), m, style));
        }
        Marker::Triangle if filled => {
            chart
                .draw_series(centres.map(|c| TriangleMarker::new(c, m + 2, style)))
                .map_err(plot_error)?
                .label(label)
                .legend(move |(x, y)| TriangleMarker::new((x + 10, y), m + 2, style));
        }
        Marker::Triangle => {
            // plotters fills its triangle whatever the style, so an open one is a path.
            let t = m + 2;
            let (hx, hy) = ((f64::from(t) * 0.866).round() as i32, t / 2);
            let outline = vec![(0, -t), (hx, hy), (-hx, hy), (0, -t)];
            let legend_outline = outline.clone();
            chart
                .draw_series(
                    centres.map(move |c| {
                        EmptyElement::at(c) + PathElement::new(outline.clone(), style)
                    }),
                )
                .map_err(plot_error)?
                .label(label)
                .legend(move |(x, y)| {
                    EmptyElement::at((x + 10, y)) + PathElement::new(legend_outline.clone(), style)
                });
        }
        Marker::Square => {
            chart
                .draw_series(
                    centres
                        .map(|c| EmptyElement::at(c) + Rectangle::new([(-m, -m), (m, m)], style)),
                )
                .map_err(plot_error)?
                .label(label)
                .legend(move |(x, y)| {
                    Rectangle::new([(x + 10 - m, y - m), (x + 10 + m, y + m)], style)
                });
        }
    }
    Ok(())
}

/// How a theory curve is stroked.
#[derive(Clone, Copy)]
pub(super) enum Stroke {
    Solid,
    /// Dashes of 8 px with gaps of 5 px, for the lower of two bounds.
    Dashed,
}

/// A theory curve as it is drawn and listed in the legend.
pub(super) struct Curve {
    pub(super) points: Vec<(f64, f64)>,
    pub(super) style: ShapeStyle,
    pub(super) stroke: Stroke,
    pub(super) label: &'static str,
}

/// `f` sampled at every x of `xs`.
pub(super) fn sample(xs: &[f64], f: impl Fn(f64) -> f64) -> Vec<(f64, f64)> {
    xs.iter().map(|&x| (x, f(x))).collect()
}

/// Draws a theory curve with a legend entry stroked like it.
pub(super) fn draw_curve<'a, 'b: 'a, X, Y>(
    chart: &mut Chart<'a, 'b, X, Y>,
    curve: Curve,
) -> Result<()>
where
    X: Ranged<ValueType = f64>,
    Y: Ranged<ValueType = f64>,
{
    let style = curve.style;
    match curve.stroke {
        Stroke::Solid => {
            chart
                .draw_series(LineSeries::new(curve.points, style))
                .map_err(plot_error)?
                .label(curve.label)
                .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], style));
        }
        Stroke::Dashed => {
            chart
                .draw_series(DashedLineSeries::new(curve.points, 8, 5, style))
                .map_err(plot_error)?
                .label(curve.label)
                .legend(move |(x, y)| {
                    EmptyElement::at((x, y))
                        + PathElement::new(vec![(0, 0), (8, 0)], style)
                        + PathElement::new(vec![(13, 0), (20, 0)], style)
                });
        }
    }
    Ok(())
}

/// Fills the region between two theory curves sampled at `xs`, without a legend entry.
pub(super) fn draw_band<'a, 'b: 'a, X, Y>(
    chart: &mut Chart<'a, 'b, X, Y>,
    xs: &[f64],
    upper: impl Fn(f64) -> f64,
    lower: impl Fn(f64) -> f64,
    fill: RGBAColor,
) -> Result<()>
where
    X: Ranged<ValueType = f64>,
    Y: Ranged<ValueType = f64>,
{
    let band: Vec<(f64, f64)> = xs
        .iter()
        .map(|&x| (x, upper(x)))
        .chain(xs.iter().rev().map(|&x| (x, lower(x))))
        .collect();
    chart
        .draw_series(std::iter::once(Polygon::new(band, fill)))
        .map_err(plot_error)?;
    Ok(())
}

/// Starts a figure's chart on `plot`: the caption, the margin and the label areas.
pub(super) fn chart_builder<'a, 'b>(
    plot: &'a Area<'b>,
    caption: &str,
    sz: &Sizes,
    h: f64,
) -> ChartBuilder<'a, 'static, TextBackend<'b>> {
    let mut builder = ChartBuilder::on(plot);
    builder
        .caption(caption, (FONT, sz.caption))
        .margin((h * 0.02) as u32)
        .x_label_area_size((h * 0.08) as u32)
        .y_label_area_size((h * 0.085) as u32);
    builder
}

/// The mesh's look both figures share; the caller adds its own labels and draws it.
pub(super) fn mesh<'a, 'c, 'b, X, Y>(
    chart: &'c mut Chart<'a, 'b, X, Y>,
    x_desc: &str,
    y_desc: &str,
    sz: &Sizes,
) -> MeshStyle<'a, 'c, X, Y, TextBackend<'b>>
where
    X: Ranged<ValueType = f64> + ValueFormatter<f64>,
    Y: Ranged<ValueType = f64> + ValueFormatter<f64>,
{
    let mut mesh = chart.configure_mesh();
    mesh.x_desc(x_desc)
        .y_desc(y_desc)
        .axis_desc_style((FONT, sz.label))
        .label_style((FONT, sz.tick))
        .light_line_style(RGBColor(235, 235, 235))
        .bold_line_style(RGBColor(215, 215, 215));
    mesh
}

/// Draws the legend box of every labelled series at `position`.
pub(super) fn draw_legend<'a, 'b: 'a, X, Y>(
    chart: &mut Chart<'a, 'b, X, Y>,
    position: SeriesLabelPosition,
    sz: &Sizes,
    h: f64,
) -> Result<()>
where
    X: Ranged<ValueType = f64>,
    Y: Ranged<ValueType = f64>,
{
    chart
        .configure_series_labels()
        .position(position)
        .margin((h * 0.015) as u32)
        .label_font((FONT, sz.legend))
        .background_style(WHITE.mix(0.9))
        .border_style(RGBColor(180, 180, 180))
        .draw()
        .map_err(plot_error)
}

/// Draws lines of small text under a figure, one below the other from its left margin.
pub(super) fn draw_notes(foot: &Area<'_>, lines: &[&str], sz: &Sizes, h: f64) -> Result<()> {
    let x0 = (h * 0.02) as i32;
    for (i, text) in lines.iter().enumerate() {
        let y = (sz.note * (1.35 * i as f64)) as i32;
        foot.draw(&Text::new(
            text.to_string(),
            (x0, y),
            (FONT, sz.note).into_font().color(&RGBColor(70, 70, 70)),
        ))
        .map_err(plot_error)?;
    }
    Ok(())
}

/// Figure 7: E[N_I] against d = a/r.
pub(super) fn figure7(root: &Area<'_>, data: &Figure7, args: &FigureArgs) -> Result<()> {
    let sz = Sizes::for_height(args.height);
    let (lo, hi) = FIG7_D_RANGE;
    let measured_top = data
        .grid_setup
        .iter()
        .chain(&data.grid_regime)
        .chain(&data.octree)
        .chain(&data.kdtree)
        .chain(&data.kd_regime)
        .map(|p| p.n_i.mean + p.n_i.ci95)
        .fold(theory::grid_n_i_upper(hi), f64::max);
    let y_top = (measured_top * 1.08 / 5.0).ceil() * 5.0;
    let h = f64::from(args.height);
    let (plot, foot) = root.split_vertically((h * 0.93) as u32);
    let mut chart = chart_builder(
        &plot,
        "Figure 7: expected ray–object tests E[N_I] against the refinement level d = a/r",
        &sz,
        h,
    )
    .build_cartesian_2d(0.0..hi + 0.25, 0.0..y_top)
    .map_err(plot_error)?;
    mesh(
        &mut chart,
        "refinement level d = a / r  (cell edge over sphere radius)",
        "ray–object tests per ray, N_I",
        &sz,
    )
    .x_labels(14)
    .y_labels(12)
    .y_label_formatter(&|y| format!("{y:.0}"))
    .draw()
    .map_err(plot_error)?;

    // The grid's (and the fully refined octree's) band between the §4.1 bounds.
    let ds: Vec<f64> = linspace(lo, hi, 200).collect();
    draw_band(
        &mut chart,
        &ds,
        theory::grid_n_i_upper,
        theory::grid_n_i_lower,
        GRID_RGB.mix(0.12),
    )?;
    let curves = [
        Curve {
            points: sample(&ds, theory::grid_n_i_upper),
            style: GRID_RGB.stroke_width(sz.line + 1),
            stroke: Stroke::Solid,
            label: "grid = octree upper bound (§4.1–4.2): (√3/π)d² + (6/π)d + 1",
        },
        Curve {
            points: sample(&ds, theory::grid_n_i_lower),
            style: GRID_RGB.stroke_width(sz.line),
            stroke: Stroke::Dashed,
            label: "grid = octree lower bound (§4.1–4.2): (1/π)d² + (4/π)d + 1",
        },
        Curve {
            points: vec![(lo, theory::kdtree_n_i()), (hi, theory::kdtree_n_i())],
            style: KD_RGB.stroke_width(sz.line + 1),
            stroke: Stroke::Solid,
            label: "kd-tree (§4.3): 6/π ≈ 1.91",
        },
    ];
    for curve in curves {
        draw_curve(&mut chart, curve)?;
    }

    let n_i = |p: &Point| p.n_i;
    let setup = args.setup_label();
    let measured = [
        Series {
            points: &data.grid_regime,
            value: n_i,
            colour: GRID_RGB,
            marker: Marker::Circle,
            filled: true,
            label: "measured grid, paper's regime".into(),
        },
        Series {
            points: &data.grid_setup,
            value: n_i,
            colour: EXACT_RGB,
            marker: Marker::Circle,
            filled: false,
            label: format!("measured grid, {setup}"),
        },
        Series {
            points: &data.octree,
            value: n_i,
            colour: OCTREE_RGB,
            marker: Marker::Triangle,
            filled: false,
            label: format!("measured octree refined to minimum cells (depths 4–8), {setup}"),
        },
        Series {
            points: data.kd_regime.as_slice(),
            value: n_i,
            colour: KD_RGB,
            marker: Marker::Square,
            filled: true,
            label: "measured kd-tree (§4.3), paper's regime, at a = 2r".into(),
        },
        Series {
            points: data.kdtree.as_slice(),
            value: n_i,
            colour: KD_RGB,
            marker: Marker::Square,
            filled: false,
            label: format!("measured kd-tree (SAH), {setup}"),
        },
    ];
    for series in &measured {
        draw_points(&mut chart, series, &sz)?;
    }
    draw_legend(&mut chart, SeriesLabelPosition::UpperLeft, &sz, h)?;

    draw_notes(
        &foot,
        &[
            &format!(
                "Series: Poisson spheres n = {SPHERES}, ρ = {FIG7_RHO}, r = {RADIUS}, seed {}; {} rays per point; bars: 95% CI. \
                 Paper's regime (filled): exact inclusion, mailbox, deep isotropic rays ({:.1}% left the field).",
                args.seed, args.rays, 100.0 * data.left
            ),
            &format!(
                "Open markers: {}; the gap to the filled ones is the effects (docs/THEORY.md). \
                 Above the bounds: crowded cells, start and hit cells tested whole.",
                args.setup_label()
            ),
        ],
        &sz,
        h,
    )
}

/// Figure 8: E[N_S] against ρa³ at a/r = 2, log–log.
pub(super) fn figure8(root: &Area<'_>, data: &Figure8, args: &FigureArgs) -> Result<()> {
    let sz = Sizes::for_height(args.height);
    let a = FIG8_D * RADIUS;
    let x_of = |rho: f64| rho * a.powi(3);
    let (x_lo, x_hi) = (0.008, 2.5);
    let rho_of = |x: f64| x / a.powi(3);
    let all = data
        .grid
        .iter()
        .chain(&data.octree)
        .chain(&data.kdtree)
        .chain(&data.grid_regime)
        .chain(&data.kd_regime);
    let y_hi = all
        .clone()
        .flat_map(|p| [p.n_s.mean + p.n_s.ci95, p.steps.mean + p.steps.ci95])
        .fold(theory::grid_n_s(rho_of(x_lo), a, RADIUS), f64::max)
        // Headroom above the data for the legend.
        * 10.0;
    let y_lo = all
        .map(|p| p.n_s.mean - p.n_s.ci95)
        .fold(theory::octree_n_s_lower(rho_of(x_hi), a, RADIUS), f64::min)
        .max(0.05)
        / 1.6;
    let h = f64::from(args.height);
    let (plot, foot) = root.split_vertically((h * 0.9) as u32);
    let mut chart = chart_builder(
        &plot,
        "Figure 8: expected visited cells E[N_S] against ρa³ at normal refinement a/r = 2",
        &sz,
        h,
    )
    .build_cartesian_2d((x_lo..x_hi).log_scale(), (y_lo..y_hi).log_scale())
    .map_err(plot_error)?;
    mesh(
        &mut chart,
        "ρa³  (expected sphere centres per grid cell), a = 2r, r = 1",
        "cells visited per ray, N_S",
        &sz,
    )
    .x_label_formatter(&|x| format!("{x}"))
    .y_label_formatter(&|y| format!("{y}"))
    .draw()
    .map_err(plot_error)?;

    let xs: Vec<f64> = logspace(x_lo, x_hi, 200).collect();
    let grid = |x: f64| theory::grid_n_s(rho_of(x), a, RADIUS);
    let octree_upper = |x: f64| theory::octree_n_s_upper(rho_of(x), a, RADIUS);
    let octree_lower = |x: f64| theory::octree_n_s_lower(rho_of(x), a, RADIUS);
    draw_curve(
        &mut chart,
        Curve {
            points: sample(&xs, grid),
            style: GRID_RGB.stroke_width(sz.line + 1),
            stroke: Stroke::Solid,
            label: "grid (§5.1): 1 / (aρπr²)",
        },
    )?;
    draw_band(
        &mut chart,
        &xs,
        octree_upper,
        octree_lower,
        OCTREE_RGB.mix(0.15),
    )?;
    let curves = [
        Curve {
            points: sample(&xs, octree_upper),
            style: OCTREE_RGB.stroke_width(sz.line + 1),
            stroke: Stroke::Solid,
            label: "octree upper bound (§5.2): (1 − e^(−ρV₁)/2) / (aρπr²)",
        },
        Curve {
            points: sample(&xs, octree_lower),
            style: OCTREE_RGB.stroke_width(sz.line),
            stroke: Stroke::Dashed,
            label: "octree lower bound (§5.2): (1 − e^(−ρV₁)) / (aρπr²)",
        },
        Curve {
            points: sample(&xs, |x| theory::kdtree_n_s(rho_of(x), RADIUS)),
            style: KD_RGB.stroke_width(sz.line + 1),
            stroke: Stroke::Solid,
            label: "kd-tree (§5.3, approximate): (6ρ)^(1/3) / (ρπr²)",
        },
    ];
    for curve in curves {
        draw_curve(&mut chart, curve)?;
    }
    // The grid's curve again, thinner, on top of the octree's upper bound it meets.
    chart
        .draw_series(LineSeries::new(
            sample(&xs, grid),
            GRID_RGB.stroke_width(sz.line),
        ))
        .map_err(plot_error)?;

    let leaves = |p: &Point| p.n_s;
    let steps = |p: &Point| p.steps;
    let setup = args.setup_label();
    let measured = [
        Series {
            points: &data.grid_regime,
            value: leaves,
            colour: GRID_RGB,
            marker: Marker::Circle,
            filled: true,
            label: "measured grid, paper's regime, steps (leaves − 1)".into(),
        },
        Series {
            points: &data.kd_regime,
            value: leaves,
            colour: KD_RGB,
            marker: Marker::Square,
            filled: true,
            label: "measured kd-tree (§4.3), paper's regime, steps (leaves − 1)".into(),
        },
        Series {
            points: &data.grid,
            value: leaves,
            colour: GRID_RGB,
            marker: Marker::Circle,
            filled: false,
            label: format!("measured grid, leaves n_s, {setup}"),
        },
        Series {
            points: &data.octree,
            value: leaves,
            colour: OCTREE_RGB,
            marker: Marker::Triangle,
            filled: false,
            label: format!("measured octree (refined to a = 2r), leaves n_s, {setup}"),
        },
        Series {
            points: &data.octree,
            value: steps,
            colour: OCTREE_RGB,
            marker: Marker::Square,
            filled: false,
            label: "measured octree, traversal steps n_s + n_inner".into(),
        },
        Series {
            points: &data.kdtree,
            value: leaves,
            colour: KD_RGB,
            marker: Marker::Square,
            filled: false,
            label: format!("measured kd-tree (SAH), leaves n_s, {setup}"),
        },
    ];
    for series in &measured {
        draw_points(&mut chart, series, &sz)?;
    }
    draw_legend(&mut chart, SeriesLabelPosition::UpperRight, &sz, h)?;

    draw_notes(
        &foot,
        &[
            &format!(
                "Series: Poisson spheres n = {SPHERES}, r = {RADIUS}, ρ from {} to {}, seed {}; {} rays per scene; bars: 95% CI. \
                 Open markers: {}.",
                FIG8_RHO_RANGE.0,
                FIG8_RHO_RANGE.1,
                args.seed,
                args.rays,
                args.setup_label()
            ),
            &format!(
                "Filled: the paper's regime on fields of up to {REGIME_MAX_SPHERES} spheres (exact inclusion, mailbox, deep axis-parallel rays); \
                 {:.0}% of its rays left the field at the smallest ρ, {:.1}% at the largest.",
                100.0 * data.left.first().copied().unwrap_or(0.0),
                100.0 * data.left.last().copied().unwrap_or(0.0)
            ),
            "Theory: rays parallel to an axis; random directions cross about 3/2 as many cells per unit length. \
             It also assumes an unbounded scene,",
            &format!(
                "but at small ρa³ the box of n spheres is only a few mean free paths 1/(ρπr²) wide ({:.1} at ρa³ = {:.2}), \
                 so rays leave it early.",
                scene_width_in_free_paths(FIG8_RHO_RANGE.0),
                x_of(FIG8_RHO_RANGE.0)
            ),
        ],
        &sz,
        h,
    )
}

/// The edge of the cube of `SPHERES` centres at intensity ρ, in mean free paths
/// `E[t*] = 1 / (ρπr²)` (eq. 1).
pub(super) fn scene_width_in_free_paths(rho: f64) -> f64 {
    (SPHERES as f64 / rho).cbrt() / theory::mean_free_path(rho, RADIUS)
}
