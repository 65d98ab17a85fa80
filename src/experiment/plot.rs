//! SVG plots: log-log spectra, time series, space-time heat maps, scatter plots with error bars.
//!
//! Data in, SVG text out; nothing here knows about experiments. Each function takes a plain
//! description struct (with a `Default` so callers set only what they need) and returns the SVG
//! document as a `String`, which `RunContext::write_svg` writes atomically. Drawing uses plotters'
//! SVG backend with plain `<text>` elements in the generic `sans-serif` family, so no font files
//! are needed and the text stays selectable.
//!
//! Conventions that make the plots read well:
//! - logarithmic axes are drawn in `log10` space with ticks at whole decades labelled `10⁻³`,
//!   faint minor grid lines at 2..9 times a decade, and sub-decade ticks when the range is narrow;
//!   linear axes get 1-2-5 ticks, with `×10ⁿ` labels for large or tiny magnitudes;
//! - values a log axis cannot show (zero, negative) and non-finite values are skipped, and a
//!   line is broken where they occur rather than drawn across the gap;
//! - long series are thinned to a min/max envelope per horizontal pixel (spikes survive), so a
//!   series of millions of samples gives an SVG of a few hundred kB at most;
//! - the legend goes into the corner of the plot holding the fewest data points.
//!
//! Heat maps draw one rectangle per cell: keep `nx * ny` below about 50 000 (bin coarser in time
//! for long runs).

use plotters::coord::ranged1d::{DefaultFormatting, KeyPointHint};
use plotters::coord::Shift;
use plotters::prelude::*;

use super::error::{ExperimentError, Result};
use super::result::{format_number, value_with_error};

/// The series colours, in order (colour-blind-friendly Tableau-like palette).
pub const PALETTE: [(u8, u8, u8); 8] = [
    (0x1f, 0x77, 0xb4),
    (0xd6, 0x27, 0x28),
    (0x2c, 0xa0, 0x2c),
    (0xff, 0x7f, 0x0e),
    (0x94, 0x67, 0xbd),
    (0x8c, 0x56, 0x4b),
    (0xe3, 0x77, 0xc2),
    (0x17, 0xbe, 0xcf),
];

/// The default size of a plot in SVG pixels.
pub const DEFAULT_SIZE: (u32, u32) = (820, 540);

const FONT: &str = "sans-serif";

fn colour(i: usize) -> RGBColor {
    let (r, g, b) = PALETTE[i % PALETTE.len()];
    RGBColor(r, g, b)
}

/// Linear or base-10 logarithmic axis.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Scale {
    /// Linear.
    #[default]
    Linear,
    /// Base-10 logarithmic; non-positive values are not drawn.
    Log,
}

/// One axis: its label (with unit), scale and optional fixed range.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Axis {
    /// The label including the unit, e.g. `f [1/sqrt(d/g)]`.
    pub label: String,
    /// Linear or log.
    pub scale: Scale,
    /// A fixed range in data units; `None` fits the data (with a small margin).
    pub range: Option<(f64, f64)>,
}

impl Axis {
    /// A linear axis with automatic range.
    pub fn linear(label: impl Into<String>) -> Self {
        Axis {
            label: label.into(),
            scale: Scale::Linear,
            range: None,
        }
    }

    /// A log axis with automatic range.
    pub fn log(label: impl Into<String>) -> Self {
        Axis {
            label: label.into(),
            scale: Scale::Log,
            range: None,
        }
    }

    /// Fixes the range (builder).
    pub fn with_range(mut self, lo: f64, hi: f64) -> Self {
        self.range = Some((lo, hi));
        self
    }
}

/// A horizontal reference line (e.g. `alpha = -1`).
#[derive(Debug, Clone, PartialEq)]
pub struct HLine {
    /// Its height in data units.
    pub y: f64,
    /// Its legend entry, if any.
    pub label: Option<String>,
}

// ---------------------------------------------------------------------------------------------
// Spectrum plot
// ---------------------------------------------------------------------------------------------

/// A fitted power law `S = 10^intercept * f^alpha`, drawn over `[f_lo, f_hi]`.
#[derive(Debug, Clone, PartialEq)]
pub struct PowerLawFit {
    /// The exponent.
    pub alpha: f64,
    /// Its uncertainty, shown in the legend if given.
    pub alpha_err: Option<f64>,
    /// `log10 S` at `f = 1` (the fit's intercept in log10 space), before any shift.
    pub intercept: f64,
    /// Lower end of the fit range.
    pub f_lo: f64,
    /// Upper end of the fit range.
    pub f_hi: f64,
}

/// One spectrum.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct SpectrumCurve {
    /// Legend label, e.g. `x_top`.
    pub label: String,
    /// Frequencies.
    pub f: Vec<f64>,
    /// Power at each frequency.
    pub s: Vec<f64>,
    /// The fitted power law, drawn as a thicker line of the same colour.
    pub fit: Option<PowerLawFit>,
    /// Multiply `s` (and the fit) by this for display, e.g. `0.01` to shift a curve down two
    /// decades as the paper does; `None` or `1.0` for no shift. Shown in the legend.
    pub shift: Option<f64>,
}

/// A dashed reference power law `S = s_anchor (f / f_anchor)^slope` over `[f_lo, f_hi]`.
#[derive(Debug, Clone, PartialEq)]
pub struct ReferenceSlope {
    /// Legend label, e.g. `f^-0.96 (paper)`.
    pub label: String,
    /// The exponent.
    pub slope: f64,
    /// A frequency the line passes through.
    pub f_anchor: f64,
    /// The power there.
    pub s_anchor: f64,
    /// Lower end.
    pub f_lo: f64,
    /// Upper end.
    pub f_hi: f64,
}

/// A log-log plot of spectra.
#[derive(Debug, Clone, PartialEq)]
pub struct SpectrumPlot {
    /// Title.
    pub title: String,
    /// x axis; default label `f [1/sqrt(d/g)]`, log scale.
    pub x: Axis,
    /// y axis; default label `S(f) [d² per frequency bin]` (a spectrum of x_top), log scale.
    pub y: Axis,
    /// The spectra.
    pub curves: Vec<SpectrumCurve>,
    /// Dashed reference slopes.
    pub references: Vec<ReferenceSlope>,
    /// Size in pixels; default [`DEFAULT_SIZE`].
    pub size: (u32, u32),
}

impl Default for SpectrumPlot {
    fn default() -> Self {
        SpectrumPlot {
            title: String::new(),
            x: Axis::log("f [1/sqrt(d/g)]"),
            y: Axis::log("S(f) [d² per frequency bin]"),
            curves: Vec::new(),
            references: Vec::new(),
            size: DEFAULT_SIZE,
        }
    }
}

/// Draws a [`SpectrumPlot`] (both axes are drawn logarithmic whatever their `scale`). The
/// legend sits to the right of the axes, never over the data; a shifted curve's entry says its
/// factor (`T = 2, S(f) × 10⁻¹`) and a fitted one its exponent with a two-digit error.
pub fn spectrum_svg(plot: &SpectrumPlot) -> Result<String> {
    let xs = Scale::Log;
    let ys = Scale::Log;
    let mut curves_disp = Vec::new();
    let mut all = Vec::new();
    for c in &plot.curves {
        let shift = c.shift.filter(|s| s.is_finite() && *s > 0.0).unwrap_or(1.0);
        let pts: Vec<(f64, f64)> =
            c.f.iter()
                .zip(&c.s)
                .map(|(&f, &s)| (f, s * shift))
                .collect();
        all.extend(pts.iter().copied());
        curves_disp.push((pts, shift));
    }
    let xr = axis_range(xs, all.iter().map(|p| p.0), plot.x.range);
    let yr = axis_range(ys, all.iter().map(|p| p.1), plot.y.range);
    let frame = Frame::new(xs, xr, ys, yr);
    let title = plot.title.clone();
    let perr = |e: String| ExperimentError::Plot {
        plot: title.clone(),
        message: e,
    };

    // The legend first: its width sets the canvas's.
    let mut legend = Legend::default();
    for (i, (c, (_, shift))) in plot.curves.iter().zip(&curves_disp).enumerate() {
        let mut label = c.label.clone();
        if (*shift - 1.0).abs() > 1e-12 {
            label.push_str(&format!(", S(f) × {}", format_factor(*shift)));
        }
        if let Some(fit) = &c.fit {
            label.push_str(&format!(
                " (α = {})",
                value_with_error(fit.alpha, fit.alpha_err)
            ));
        }
        legend.push(label, Glyph::Line(colour(i)));
    }
    let mut refs = Vec::new();
    for r in &plot.references {
        if !(r.f_anchor > 0.0 && r.s_anchor > 0.0) {
            continue;
        }
        let (la, ls) = (r.f_anchor.log10(), r.s_anchor.log10());
        if let Some(seg) = line_in_frame(&frame, r.f_lo, r.f_hi, |lf| ls + r.slope * (lf - la)) {
            legend.push(r.label.clone(), Glyph::Dashed(refs.len()));
            refs.push(seg);
        }
    }

    let mut buf = String::new();
    {
        let (root, side) = canvas(&mut buf, plot.size, &legend);
        root.fill(&WHITE).map_err(|e| perr(e.to_string()))?;
        let mut chart = build_chart(&root, &plot.title, &frame).map_err(&perr)?;
        draw_mesh(&mut chart, &frame, &plot.x.label, &plot.y.label).map_err(&perr)?;
        let width = plot_width(plot.size);
        for (i, (c, (pts, shift))) in plot.curves.iter().zip(&curves_disp).enumerate() {
            let col = colour(i);
            let runs = display_runs(&frame, pts, width);
            draw_runs(&mut chart, runs, col.stroke_width(1)).map_err(&perr)?;
            if let Some(fit) = &c.fit {
                let ls = shift.log10();
                let seg = line_in_frame(&frame, fit.f_lo, fit.f_hi, |lf| {
                    fit.intercept + fit.alpha * lf + ls
                });
                if let Some((a, b)) = seg {
                    let dark = darken(col);
                    chart
                        .draw_series(LineSeries::new(vec![a, b], dark.stroke_width(3)))
                        .map_err(|e| perr(e.to_string()))?;
                }
            }
        }
        for (k, &(a, b)) in refs.iter().enumerate() {
            draw_dashed(&mut chart, vec![a, b], k).map_err(&perr)?;
        }
        legend.draw(&side, &chart).map_err(&perr)?;
        root.present().map_err(|e| perr(e.to_string()))?;
    }
    Ok(buf)
}

// ---------------------------------------------------------------------------------------------
// Time series
// ---------------------------------------------------------------------------------------------

/// One line of a time-series plot.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Series {
    /// Legend label.
    pub label: String,
    /// Times (or any horizontal coordinate).
    pub x: Vec<f64>,
    /// Values.
    pub y: Vec<f64>,
}

/// A shaded span of the horizontal axis, e.g. a left-mode phase. Spans with the same label share
/// a colour and one legend entry.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Interval {
    /// Start.
    pub start: f64,
    /// End.
    pub end: f64,
    /// Label, e.g. `left mode`, `competitive`.
    pub label: String,
}

/// A time-series line plot.
#[derive(Debug, Clone, PartialEq)]
pub struct TimeSeriesPlot {
    /// Title.
    pub title: String,
    /// Horizontal axis; default label `t [sqrt(d/g)]`.
    pub x: Axis,
    /// Vertical axis (set `scale: Scale::Log` for a log y axis).
    pub y: Axis,
    /// The lines.
    pub series: Vec<Series>,
    /// Shaded spans drawn under the lines.
    pub intervals: Vec<Interval>,
    /// Horizontal reference lines (e.g. `y = 0`).
    pub h_lines: Vec<HLine>,
    /// Size in pixels; default [`DEFAULT_SIZE`].
    pub size: (u32, u32),
}

impl Default for TimeSeriesPlot {
    fn default() -> Self {
        TimeSeriesPlot {
            title: String::new(),
            x: Axis::linear("t [sqrt(d/g)]"),
            y: Axis::linear(""),
            series: Vec::new(),
            intervals: Vec::new(),
            h_lines: Vec::new(),
            size: DEFAULT_SIZE,
        }
    }
}

/// Shading colours for intervals (light, distinct from the line palette).
const SHADES: [(u8, u8, u8); 5] = [
    (0x4c, 0x9b, 0xe8),
    (0xe8, 0x6a, 0x4c),
    (0x9a, 0x9a, 0x9a),
    (0x7c, 0xc8, 0x6b),
    (0xc8, 0x9b, 0xe0),
];

/// Draws a [`TimeSeriesPlot`].
pub fn time_series_svg(plot: &TimeSeriesPlot) -> Result<String> {
    let xs = plot.x.scale;
    let ys = plot.y.scale;
    let xr = axis_range(
        xs,
        plot.series
            .iter()
            .flat_map(|s| s.x.iter().copied())
            .chain(plot.intervals.iter().flat_map(|i| [i.start, i.end])),
        plot.x.range,
    );
    let yr = axis_range(
        ys,
        plot.series
            .iter()
            .flat_map(|s| s.y.iter().copied())
            .chain(plot.h_lines.iter().map(|h| h.y)),
        plot.y.range,
    );
    let frame = Frame::new(xs, xr, ys, yr);
    let title = plot.title.clone();
    let perr = |e: String| ExperimentError::Plot {
        plot: title.clone(),
        message: e,
    };

    // The legend first (its width sets the canvas's): shaded intervals, one colour per distinct
    // label; reference lines; the series.
    let mut legend = Legend::default();
    let mut labels: Vec<&str> = Vec::new();
    for iv in &plot.intervals {
        if !labels.contains(&iv.label.as_str()) {
            labels.push(&iv.label);
        }
    }
    for (li, label) in labels.iter().enumerate() {
        let (r, g, b) = SHADES[li % SHADES.len()];
        legend.push(label.to_string(), Glyph::Fill(RGBColor(r, g, b)));
    }
    let h_lines = legend.h_lines(&plot.h_lines, &frame);
    for (i, s) in plot.series.iter().enumerate() {
        legend.push(s.label.clone(), Glyph::Line(colour(i)));
    }

    let mut buf = String::new();
    {
        let (root, side) = canvas(&mut buf, plot.size, &legend);
        let mut chart = build_chart(&root, &plot.title, &frame).map_err(&perr)?;
        draw_mesh(&mut chart, &frame, &plot.x.label, &plot.y.label).map_err(&perr)?;
        for (li, label) in labels.iter().enumerate() {
            let (r, g, b) = SHADES[li % SHADES.len()];
            let fill = RGBColor(r, g, b).mix(0.2).filled();
            let rects: Vec<Rectangle<(f64, f64)>> = plot
                .intervals
                .iter()
                .filter(|iv| iv.label == *label)
                .filter_map(|iv| {
                    let a = frame.x.fwd(iv.start.min(iv.end))?.max(frame.x.lo);
                    let b = frame.x.fwd(iv.start.max(iv.end))?.min(frame.x.hi);
                    (b > a).then(|| Rectangle::new([(a, frame.y.lo), (b, frame.y.hi)], fill))
                })
                .collect();
            chart.draw_series(rects).map_err(|e| perr(e.to_string()))?;
        }
        for &(y, k) in &h_lines {
            draw_dashed(&mut chart, vec![(frame.x.lo, y), (frame.x.hi, y)], k).map_err(&perr)?;
        }
        let width = plot_width(plot.size);
        for (i, s) in plot.series.iter().enumerate() {
            let pts: Vec<(f64, f64)> = s.x.iter().copied().zip(s.y.iter().copied()).collect();
            let runs = display_runs(&frame, &pts, width);
            draw_runs(&mut chart, runs, colour(i).stroke_width(1)).map_err(&perr)?;
        }
        legend.draw(&side, &chart).map_err(&perr)?;
        root.present().map_err(|e| perr(e.to_string()))?;
    }
    Ok(buf)
}

// ---------------------------------------------------------------------------------------------
// Heat map
// ---------------------------------------------------------------------------------------------

/// A space-time map: cells of `values[iy * nx + ix]` over x bins (horizontal) and y bins
/// (vertical, usually time), with a colour bar.
#[derive(Debug, Clone, PartialEq)]
pub struct HeatMap {
    /// Title.
    pub title: String,
    /// Horizontal axis label (its scale and range are ignored: the edges define them).
    pub x: Axis,
    /// Vertical axis label (likewise).
    pub y: Axis,
    /// The colour bar's label, e.g. `kinetic energy [m g d]`.
    pub colour_label: String,
    /// `nx + 1` increasing bin edges in x.
    pub x_edges: Vec<f64>,
    /// `ny + 1` increasing bin edges in y.
    pub y_edges: Vec<f64>,
    /// `nx * ny` values, row-major with x fastest.
    pub values: Vec<f64>,
    /// Logarithmic colour scale (default `true`); cells `<= 0` get the lowest colour.
    pub log_colour: bool,
    /// Colour range in data units; `None`: from the smallest positive (log) or smallest
    /// (linear) value to the largest.
    pub colour_range: Option<(f64, f64)>,
    /// Size in pixels; default [`DEFAULT_SIZE`].
    pub size: (u32, u32),
}

impl Default for HeatMap {
    fn default() -> Self {
        HeatMap {
            title: String::new(),
            x: Axis::linear("x [d]"),
            y: Axis::linear("t [sqrt(d/g)]"),
            colour_label: String::new(),
            x_edges: Vec::new(),
            y_edges: Vec::new(),
            values: Vec::new(),
            log_colour: true,
            colour_range: None,
            size: DEFAULT_SIZE,
        }
    }
}

const VIRIDIS: [(f64, (u8, u8, u8)); 9] = [
    (0.0, (0x44, 0x01, 0x54)),
    (0.125, (0x47, 0x2d, 0x7b)),
    (0.25, (0x3b, 0x52, 0x8b)),
    (0.375, (0x2c, 0x72, 0x8e)),
    (0.5, (0x21, 0x91, 0x8c)),
    (0.625, (0x28, 0xae, 0x80)),
    (0.75, (0x5e, 0xc9, 0x62)),
    (0.875, (0xad, 0xdc, 0x30)),
    (1.0, (0xfd, 0xe7, 0x25)),
];

/// The viridis colour at `t` in [0, 1] (clamped; NaN gives the lowest colour).
pub fn viridis(t: f64) -> (u8, u8, u8) {
    let t = if t.is_nan() { 0.0 } else { t.clamp(0.0, 1.0) };
    for w in VIRIDIS.windows(2) {
        let (t0, c0) = w[0];
        let (t1, c1) = w[1];
        if t <= t1 {
            let u = (t - t0) / (t1 - t0);
            let mix = |a: u8, b: u8| (a as f64 + (b as f64 - a as f64) * u).round() as u8;
            return (mix(c0.0, c1.0), mix(c0.1, c1.1), mix(c0.2, c1.2));
        }
    }
    VIRIDIS[8].1
}

/// Draws a [`HeatMap`].
pub fn heat_map_svg(map: &HeatMap) -> Result<String> {
    let title = map.title.clone();
    let perr = |e: String| ExperimentError::Plot {
        plot: title.clone(),
        message: e,
    };
    let nx = map.x_edges.len().saturating_sub(1);
    let ny = map.y_edges.len().saturating_sub(1);
    if nx == 0 || ny == 0 || map.values.len() != nx * ny {
        return Err(perr(format!(
            "need nx + 1 x edges, ny + 1 y edges and nx * ny values; got {} x edges, {} y edges, \
             {} values",
            map.x_edges.len(),
            map.y_edges.len(),
            map.values.len()
        )));
    }
    let increasing =
        |e: &[f64]| e.windows(2).all(|w| w[1] > w[0]) && e.iter().all(|v| v.is_finite());
    if !increasing(&map.x_edges) || !increasing(&map.y_edges) {
        return Err(perr(
            "bin edges must be finite and strictly increasing".into(),
        ));
    }
    // Colour scale in "colour space" (log10 or linear).
    let cs = if map.log_colour {
        Scale::Log
    } else {
        Scale::Linear
    };
    let (c_lo, c_hi) = match map
        .colour_range
        .and_then(|(a, b)| Some((fwd(cs, a.min(b))?, fwd(cs, a.max(b))?)))
    {
        Some(r) => r,
        None => {
            let vals: Vec<f64> = map.values.iter().filter_map(|&v| fwd(cs, v)).collect();
            let lo = vals.iter().copied().fold(f64::INFINITY, f64::min);
            let hi = vals.iter().copied().fold(f64::NEG_INFINITY, f64::max);
            if lo.is_finite() {
                (lo, hi)
            } else {
                (0.0, 1.0)
            }
        }
    };
    let c_hi = if c_hi > c_lo { c_hi } else { c_lo + 1.0 };
    let cell_colour = |v: f64| -> RGBColor {
        let t = fwd(cs, v).map_or(0.0, |c| (c - c_lo) / (c_hi - c_lo));
        let (r, g, b) = viridis(t);
        RGBColor(r, g, b)
    };

    let frame = Frame::new(
        Scale::Linear,
        (map.x_edges[0], map.x_edges[nx]),
        Scale::Linear,
        (map.y_edges[0], map.y_edges[ny]),
    );
    let mut buf = String::new();
    {
        let root = SVGBackend::with_string(&mut buf, map.size).into_drawing_area();
        root.fill(&WHITE).map_err(|e| perr(e.to_string()))?;
        let bar_w = 130u32.min(map.size.0 / 3);
        let (left, right) = root.split_horizontally(map.size.0 - bar_w);
        let mut chart = build_chart(&left, &map.title, &frame).map_err(&perr)?;
        let mut cells = Vec::with_capacity(nx * ny);
        for iy in 0..ny {
            for ix in 0..nx {
                let v = map.values[iy * nx + ix];
                cells.push(Rectangle::new(
                    [
                        (map.x_edges[ix], map.y_edges[iy]),
                        (map.x_edges[ix + 1], map.y_edges[iy + 1]),
                    ],
                    cell_colour(v).filled(),
                ));
            }
        }
        chart.draw_series(cells).map_err(|e| perr(e.to_string()))?;
        // Mesh on top of the cells, without grid lines (they would hide the data).
        let fx = |v: &f64| frame.x.label(*v);
        let fy = |v: &f64| frame.y.label(*v);
        chart
            .configure_mesh()
            .disable_mesh()
            .x_desc(map.x.label.as_str())
            .y_desc(map.y.label.as_str())
            .x_label_formatter(&fx)
            .y_label_formatter(&fy)
            .label_style((FONT, 15))
            .axis_desc_style((FONT, 17))
            .draw()
            .map_err(|e| perr(e.to_string()))?;

        // Colour bar.
        let bar_y = Mapped {
            scale: cs,
            lo: c_lo,
            hi: c_hi,
        };
        let mut bar = ChartBuilder::on(&right)
            .caption(" ", (FONT, 24))
            .margin_top(12)
            .margin_bottom(12)
            .margin_left(8)
            .margin_right(8)
            .x_label_area_size(48)
            .right_y_label_area_size(62)
            .build_cartesian_2d(
                Ticked {
                    lo: 0.0,
                    hi: 1.0,
                    bold: vec![],
                    light: vec![],
                },
                bar_y.coord(),
            )
            .map_err(|e| perr(e.to_string()))?;
        let steps = 120;
        let strips: Vec<Rectangle<(f64, f64)>> = (0..steps)
            .map(|k| {
                let a = c_lo + (c_hi - c_lo) * k as f64 / steps as f64;
                let b = c_lo + (c_hi - c_lo) * (k + 1) as f64 / steps as f64;
                let (r, g, bl) = viridis((k as f64 + 0.5) / steps as f64);
                Rectangle::new([(0.0, a), (1.0, b)], RGBColor(r, g, bl).filled())
            })
            .collect();
        bar.draw_series(strips).map_err(|e| perr(e.to_string()))?;
        let fb = |v: &f64| bar_y.label(*v);
        bar.configure_mesh()
            .disable_mesh()
            .disable_x_axis()
            .y_desc(map.colour_label.as_str())
            .y_label_formatter(&fb)
            .label_style((FONT, 12))
            .axis_desc_style((FONT, 14))
            .draw()
            .map_err(|e| perr(e.to_string()))?;
        root.present().map_err(|e| perr(e.to_string()))?;
    }
    Ok(buf)
}

// ---------------------------------------------------------------------------------------------
// Scatter with error bars
// ---------------------------------------------------------------------------------------------

/// One group of points, e.g. one table width `w`.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Group {
    /// Legend label, e.g. `w = 80`.
    pub label: String,
    /// Horizontal positions.
    pub x: Vec<f64>,
    /// Values.
    pub y: Vec<f64>,
    /// One-sigma errors of `y` (same length), drawn as vertical bars.
    pub y_err: Option<Vec<f64>>,
}

/// A scatter plot with error bars, one marker shape and colour per group.
#[derive(Debug, Clone, PartialEq)]
pub struct ScatterPlot {
    /// Title.
    pub title: String,
    /// Horizontal axis (set `scale: Scale::Log` for a log x axis).
    pub x: Axis,
    /// Vertical axis.
    pub y: Axis,
    /// The groups.
    pub groups: Vec<Group>,
    /// Join each group's points (sorted by x) with a line. Default `true`.
    pub connect: bool,
    /// Horizontal reference lines, e.g. `alpha = -1` and `-2`.
    pub h_lines: Vec<HLine>,
    /// Size in pixels; default [`DEFAULT_SIZE`].
    pub size: (u32, u32),
}

impl Default for ScatterPlot {
    fn default() -> Self {
        ScatterPlot {
            title: String::new(),
            x: Axis::linear(""),
            y: Axis::linear(""),
            groups: Vec::new(),
            connect: true,
            h_lines: Vec::new(),
            size: DEFAULT_SIZE,
        }
    }
}

/// Draws a [`ScatterPlot`].
pub fn scatter_svg(plot: &ScatterPlot) -> Result<String> {
    let title = plot.title.clone();
    let perr = |e: String| ExperimentError::Plot {
        plot: title.clone(),
        message: e,
    };
    for g in &plot.groups {
        let n_err = g.y_err.as_ref().map_or(g.y.len(), Vec::len);
        if g.x.len() != g.y.len() || n_err != g.y.len() {
            return Err(perr(format!(
                "group `{}` has {} x, {} y and {} error values",
                g.label,
                g.x.len(),
                g.y.len(),
                n_err
            )));
        }
    }
    let xs = plot.x.scale;
    let ys = plot.y.scale;
    let xr = axis_range(
        xs,
        plot.groups.iter().flat_map(|g| g.x.iter().copied()),
        plot.x.range,
    );
    let y_vals = plot.groups.iter().flat_map(|g| {
        g.y.iter().enumerate().flat_map(move |(i, &y)| {
            let e = g.y_err.as_ref().map_or(0.0, |e| e[i].abs());
            let e = if e.is_finite() { e } else { 0.0 };
            [y - e, y, y + e]
        })
    });
    let yr = axis_range(
        ys,
        y_vals.chain(plot.h_lines.iter().map(|h| h.y)),
        plot.y.range,
    );
    let frame = Frame::new(xs, xr, ys, yr);
    let mut legend = Legend::default();
    for (gi, g) in plot.groups.iter().enumerate() {
        legend.push(g.label.clone(), Glyph::Marker(gi, colour(gi)));
    }
    let h_lines = legend.h_lines(&plot.h_lines, &frame);
    let mut buf = String::new();
    {
        let (root, side) = canvas(&mut buf, plot.size, &legend);
        let mut chart = build_chart(&root, &plot.title, &frame).map_err(&perr)?;
        draw_mesh(&mut chart, &frame, &plot.x.label, &plot.y.label).map_err(&perr)?;
        for (gi, g) in plot.groups.iter().enumerate() {
            let col = colour(gi);
            let mut pts: Vec<Marker> = Vec::new();
            for i in 0..g.x.len() {
                let (Some(x), Some(y)) = (frame.x.fwd(g.x[i]), frame.y.fwd(g.y[i])) else {
                    continue;
                };
                let bar = g.y_err.as_ref().and_then(|e| {
                    let e = e[i].abs();
                    if !e.is_finite() || e == 0.0 {
                        return None;
                    }
                    let lo = frame.y.fwd(g.y[i] - e).unwrap_or(frame.y.lo);
                    let hi = frame.y.fwd(g.y[i] + e).unwrap_or(frame.y.hi);
                    Some((lo, hi))
                });
                pts.push((x, y, bar));
            }
            pts.sort_by(|a, b| a.0.total_cmp(&b.0));
            let bars: Vec<_> = pts
                .iter()
                .filter_map(|&(x, y, bar)| {
                    bar.map(|(lo, hi)| ErrorBar::new_vertical(x, lo, y, hi, col.stroke_width(1), 8))
                })
                .collect();
            chart.draw_series(bars).map_err(|e| perr(e.to_string()))?;
            if plot.connect && pts.len() > 1 {
                chart
                    .draw_series(LineSeries::new(
                        pts.iter().map(|p| (p.0, p.1)),
                        col.mix(0.8).stroke_width(1),
                    ))
                    .map_err(|e| perr(e.to_string()))?;
            }
            let centres: Vec<(f64, f64)> = pts.iter().map(|p| (p.0, p.1)).collect();
            draw_markers(&mut chart, gi, col, &centres).map_err(&perr)?;
        }
        for &(y, k) in &h_lines {
            draw_dashed(&mut chart, vec![(frame.x.lo, y), (frame.x.hi, y)], k).map_err(&perr)?;
        }
        legend.draw(&side, &chart).map_err(&perr)?;
        root.present().map_err(|e| perr(e.to_string()))?;
    }
    Ok(buf)
}

/// A scatter point in display space with its error bar's ends.
type Marker = (f64, f64, Option<(f64, f64)>);

type Chart<'a, 'b> = ChartContext<'a, SVGBackend<'b>, Cartesian2d<Ticked, Ticked>>;

/// A display-space axis with our own tick positions (plotters' `WithKeyPoints` over `f64`
/// cannot be given a label formatter).
#[derive(Debug, Clone)]
struct Ticked {
    lo: f64,
    hi: f64,
    bold: Vec<f64>,
    light: Vec<f64>,
}

impl Ranged for Ticked {
    type FormatOption = DefaultFormatting;
    type ValueType = f64;

    fn map(&self, value: &f64, limit: (i32, i32)) -> i32 {
        let logic = (*value - self.lo) / (self.hi - self.lo);
        let actual = limit.1 - limit.0;
        if actual == 0 || !logic.is_finite() {
            return limit.1;
        }
        limit.0 + (actual as f64 * logic + 1e-3).floor() as i32
    }

    fn key_points<Hint: KeyPointHint>(&self, hint: Hint) -> Vec<f64> {
        if hint.weight().allow_light_points() {
            self.light.clone()
        } else {
            self.bold.clone()
        }
    }

    fn range(&self) -> std::ops::Range<f64> {
        self.lo..self.hi
    }
}

/// Draws scatter group `group`'s markers at `centres`: circles, triangles, squares, diamonds,
/// then again ([`legend_marker`] draws the same shape in the legend).
fn draw_markers<'a, 'b: 'a>(
    chart: &mut Chart<'a, 'b>,
    group: usize,
    col: RGBColor,
    centres: &[(f64, f64)],
) -> std::result::Result<(), String> {
    let fill = col.filled();
    let e = |e: DrawingAreaErrorKind<_>| e.to_string();
    let xy = centres.iter().copied();
    match group % 4 {
        0 => chart
            .draw_series(xy.map(|c| Circle::new(c, 5, fill)))
            .map(drop),
        1 => chart
            .draw_series(xy.map(|c| TriangleMarker::new(c, 6, fill)))
            .map(drop),
        2 => chart
            .draw_series(xy.map(|c| EmptyElement::at(c) + Rectangle::new([(-4, -4), (4, 4)], fill)))
            .map(drop),
        _ => chart
            .draw_series(xy.map(|c| EmptyElement::at(c) + diamond(fill)))
            .map(drop),
    }
    .map_err(e)
}

/// The diamond marker, in pixels about its centre.
fn diamond(fill: ShapeStyle) -> Polygon<(i32, i32)> {
    Polygon::new(vec![(0, -6), (6, 0), (0, 6), (-6, 0)], fill)
}

/// Group `group`'s marker in the legend, centred at pixel `at`.
fn legend_marker(
    area: &DrawingArea<SVGBackend<'_>, Shift>,
    group: usize,
    col: RGBColor,
    at: (i32, i32),
) -> std::result::Result<(), String> {
    let fill = col.filled();
    let (x, y) = at;
    match group % 4 {
        0 => area.draw(&Circle::new(at, 5, fill)),
        1 => area.draw(&TriangleMarker::new(at, 6, fill)),
        2 => area.draw(&Rectangle::new([(x - 4, y - 4), (x + 4, y + 4)], fill)),
        _ => area.draw(&(EmptyElement::at(at) + diamond(fill))),
    }
    .map_err(|e| e.to_string())
}

// ---------------------------------------------------------------------------------------------
// Shared machinery
// ---------------------------------------------------------------------------------------------

fn fwd(scale: Scale, v: f64) -> Option<f64> {
    if !v.is_finite() {
        return None;
    }
    match scale {
        Scale::Linear => Some(v),
        Scale::Log => (v > 0.0).then(|| v.log10()),
    }
}

/// One axis in display space (log10 for log axes).
#[derive(Debug, Clone, Copy)]
struct Mapped {
    scale: Scale,
    lo: f64,
    hi: f64,
}

impl Mapped {
    fn fwd(&self, v: f64) -> Option<f64> {
        fwd(self.scale, v)
    }

    fn ticks(&self) -> (Vec<f64>, Vec<f64>, f64) {
        ticks(self.scale, self.lo, self.hi)
    }

    fn label(&self, v: f64) -> String {
        let (_, _, step) = self.ticks();
        tick_label(self.scale, v, step, self.lo.abs().max(self.hi.abs()))
    }

    fn coord(&self) -> Ticked {
        let (bold, light, _) = self.ticks();
        Ticked {
            lo: self.lo,
            hi: self.hi,
            bold,
            light,
        }
    }
}

#[derive(Debug, Clone, Copy)]
struct Frame {
    x: Mapped,
    y: Mapped,
}

impl Frame {
    fn new(xs: Scale, xr: (f64, f64), ys: Scale, yr: (f64, f64)) -> Self {
        Frame {
            x: Mapped {
                scale: xs,
                lo: xr.0,
                hi: xr.1,
            },
            y: Mapped {
                scale: ys,
                lo: yr.0,
                hi: yr.1,
            },
        }
    }
}

/// The display-space range of an axis: the fixed range if valid, else the data's with a margin.
fn axis_range(
    scale: Scale,
    values: impl Iterator<Item = f64>,
    fixed: Option<(f64, f64)>,
) -> (f64, f64) {
    if let Some((a, b)) = fixed {
        if let (Some(a), Some(b)) = (fwd(scale, a), fwd(scale, b)) {
            if b > a {
                return (a, b);
            }
        }
    }
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for v in values.filter_map(|v| fwd(scale, v)) {
        lo = lo.min(v);
        hi = hi.max(v);
    }
    if !lo.is_finite() {
        return (0.0, 1.0);
    }
    if hi - lo <= f64::EPSILON * lo.abs().max(1.0) * 8.0 {
        let pad = match scale {
            Scale::Log => 0.5,
            Scale::Linear => (lo.abs() * 0.1).max(0.5),
        };
        return (lo - pad, hi + pad);
    }
    let pad = (hi - lo) * 0.04;
    (lo - pad, hi + pad)
}

/// Bold ticks, light (minor) ticks and the bold step, all in display space.
fn ticks(scale: Scale, lo: f64, hi: f64) -> (Vec<f64>, Vec<f64>, f64) {
    match scale {
        Scale::Linear => {
            let step = nice_step((hi - lo) / 6.0);
            let mut bold = Vec::new();
            let mut k = (lo / step).ceil();
            while k * step <= hi + step * 1e-9 {
                let v = k * step;
                bold.push(if v.abs() < step * 1e-9 { 0.0 } else { v });
                k += 1.0;
            }
            (bold, Vec::new(), step)
        }
        Scale::Log => {
            let span = hi - lo;
            if span > 2.5 {
                let first = lo.ceil() as i64;
                let last = hi.floor() as i64;
                let n = (last - first + 1).max(1);
                let stride = ((n + 7) / 8).max(1);
                let bold: Vec<f64> = (first..=last)
                    .filter(|k| (k - first) % stride == 0)
                    .map(|k| k as f64)
                    .collect();
                let mut light = Vec::new();
                if span <= 7.0 {
                    for k in (lo.floor() as i64)..=(hi.floor() as i64) {
                        for m in 2..=9 {
                            let v = k as f64 + (m as f64).log10();
                            if v > lo && v < hi {
                                light.push(v);
                            }
                        }
                    }
                }
                (bold, light, stride as f64)
            } else if span >= 0.7 {
                // A few decades: 1-2-5 ticks, labelled as plain numbers.
                let mut bold = Vec::new();
                let mut light = Vec::new();
                for k in (lo.floor() as i64)..=(hi.floor() as i64) {
                    for m in 1..=9 {
                        let v = k as f64 + (m as f64).log10();
                        if v >= lo && v <= hi {
                            if m == 1 || m == 2 || m == 5 {
                                bold.push(v);
                            } else {
                                light.push(v);
                            }
                        }
                    }
                }
                (bold, light, 0.0)
            } else {
                // Less than a decade: linear ticks in data space, placed in log space.
                let (a, b) = (10f64.powf(lo), 10f64.powf(hi));
                let step = nice_step((b - a) / 5.0);
                let mut bold = Vec::new();
                let mut k = (a / step).ceil();
                while k * step <= b {
                    if k * step > 0.0 {
                        bold.push((k * step).log10());
                    }
                    k += 1.0;
                }
                (bold, Vec::new(), 0.0)
            }
        }
    }
}

fn nice_step(raw: f64) -> f64 {
    if !(raw.is_finite() && raw > 0.0) {
        return 1.0;
    }
    let mag = 10f64.powf(raw.log10().floor());
    let norm = raw / mag;
    let m = if norm < 1.5 {
        1.0
    } else if norm < 3.0 {
        2.0
    } else if norm < 7.0 {
        5.0
    } else {
        10.0
    };
    m * mag
}

fn superscript(s: &str) -> String {
    s.chars()
        .map(|c| match c {
            '-' => '⁻',
            '0' => '⁰',
            '1' => '¹',
            '2' => '²',
            '3' => '³',
            '4' => '⁴',
            '5' => '⁵',
            '6' => '⁶',
            '7' => '⁷',
            '8' => '⁸',
            '9' => '⁹',
            other => other,
        })
        .collect()
}

/// A tick label: `10⁻³` on log axes at decades (plain numbers when `step` is 0, i.e. when
/// the axis spans few decades and has 1-2-5 ticks); 1-2-5 decimals on linear axes, with `×10ⁿ` for
/// large (>= 1e5) or tiny (< 1e-3) magnitudes.
fn tick_label(scale: Scale, v: f64, step: f64, max_abs: f64) -> String {
    match scale {
        Scale::Log => {
            let r = v.round();
            if step > 0.0 && (v - r).abs() < 1e-9 {
                format!("10{}", superscript(&format!("{}", r as i64)))
            } else {
                format_number(10f64.powf(v))
            }
        }
        Scale::Linear => {
            if v == 0.0 {
                return "0".into();
            }
            if !(1e-3..1e5).contains(&max_abs) {
                let e = v.abs().log10().floor() as i32;
                let m = v / 10f64.powi(e);
                let m_txt = format_number((m * 100.0).round() / 100.0);
                if m_txt == "1" {
                    format!("10{}", superscript(&e.to_string()))
                } else if m_txt == "-1" {
                    format!("-10{}", superscript(&e.to_string()))
                } else {
                    format!("{m_txt}×10{}", superscript(&e.to_string()))
                }
            } else {
                let decimals = if step > 0.0 {
                    (-(step.log10().floor())).max(0.0) as usize
                } else {
                    3
                };
                format!("{v:.decimals$}")
            }
        }
    }
}

/// `10⁻²` for powers of ten, else a plain number.
fn format_factor(f: f64) -> String {
    let l = f.log10();
    if (l - l.round()).abs() < 1e-9 {
        format!("10{}", superscript(&format!("{}", l.round() as i64)))
    } else {
        format_number(f)
    }
}

fn plot_width(size: (u32, u32)) -> usize {
    (size.0.saturating_sub(110)).max(50) as usize
}

fn build_chart<'a, 'b>(
    area: &'a DrawingArea<SVGBackend<'b>, Shift>,
    title: &str,
    frame: &Frame,
) -> std::result::Result<Chart<'a, 'b>, String> {
    ChartBuilder::on(area)
        .caption(title, (FONT, 24))
        .margin(12)
        .margin_right(26)
        .x_label_area_size(48)
        .y_label_area_size(78)
        .build_cartesian_2d(frame.x.coord(), frame.y.coord())
        .map_err(|e| e.to_string())
}

fn draw_mesh<'a, 'b: 'a>(
    chart: &mut Chart<'a, 'b>,
    frame: &Frame,
    x_label: &str,
    y_label: &str,
) -> std::result::Result<(), String> {
    let fx = |v: &f64| frame.x.label(*v);
    let fy = |v: &f64| frame.y.label(*v);
    chart
        .configure_mesh()
        .x_desc(x_label)
        .y_desc(y_label)
        .x_label_formatter(&fx)
        .y_label_formatter(&fy)
        .label_style((FONT, 15))
        .axis_desc_style((FONT, 17))
        .bold_line_style(RGBColor(222, 222, 222))
        .light_line_style(RGBColor(243, 243, 243))
        .axis_style(RGBColor(90, 90, 90))
        .draw()
        .map_err(|e| e.to_string())
}

/// Maps data points to display space, splits them into runs of drawable points, and thins each
/// run to a min/max envelope per horizontal pixel.
fn display_runs(frame: &Frame, pts: &[(f64, f64)], width: usize) -> Vec<Vec<(f64, f64)>> {
    let mut runs = Vec::new();
    let mut cur = Vec::new();
    for &(x, y) in pts {
        match (frame.x.fwd(x), frame.y.fwd(y)) {
            (Some(x), Some(y)) => cur.push((x, y)),
            _ => {
                if !cur.is_empty() {
                    runs.push(std::mem::take(&mut cur));
                }
            }
        }
    }
    if !cur.is_empty() {
        runs.push(cur);
    }
    runs.into_iter()
        .map(|r| decimate(&r, frame.x.lo, frame.x.hi, width))
        .collect()
}

/// Keeps, for each of `buckets` horizontal slices, the first, lowest, highest and last point in
/// their original order; untouched if the run is short.
fn decimate(pts: &[(f64, f64)], lo: f64, hi: f64, buckets: usize) -> Vec<(f64, f64)> {
    if pts.len() <= 4 * buckets || hi <= lo {
        return pts.to_vec();
    }
    let bucket = |x: f64| (((x - lo) / (hi - lo)) * buckets as f64).floor() as i64;
    let mut out = Vec::with_capacity(4 * buckets + 4);
    let mut i = 0;
    while i < pts.len() {
        let b = bucket(pts[i].0);
        let (first, mut min, mut max, mut last) = (i, i, i, i);
        let mut j = i + 1;
        while j < pts.len() && bucket(pts[j].0) == b {
            if pts[j].1 < pts[min].1 {
                min = j;
            }
            if pts[j].1 > pts[max].1 {
                max = j;
            }
            last = j;
            j += 1;
        }
        let mut idx = [first, min, max, last];
        idx.sort_unstable();
        let mut prev = usize::MAX;
        for k in idx {
            if k != prev {
                out.push(pts[k]);
                prev = k;
            }
        }
        i = j;
    }
    out
}

fn draw_runs<'a, 'b: 'a>(
    chart: &mut Chart<'a, 'b>,
    runs: Vec<Vec<(f64, f64)>>,
    style: ShapeStyle,
) -> std::result::Result<(), String> {
    for run in runs {
        if run.len() == 1 {
            chart
                .draw_series(std::iter::once(Circle::new(run[0], 1, style.filled())))
                .map_err(|e| e.to_string())?;
        } else {
            chart
                .draw_series(LineSeries::new(run, style))
                .map_err(|e| e.to_string())?;
        }
    }
    Ok(())
}

/// The segment of `log10 S = g(log10 f)` over `[f_lo, f_hi]` clipped to the frame.
fn line_in_frame(
    frame: &Frame,
    f_lo: f64,
    f_hi: f64,
    g: impl Fn(f64) -> f64,
) -> Option<((f64, f64), (f64, f64))> {
    let (a, b) = (fwd(Scale::Log, f_lo)?, fwd(Scale::Log, f_hi)?);
    let (a, b) = (a.min(b), a.max(b));
    clip_segment(frame, (a, g(a)), (b, g(b)))
}

/// Liang-Barsky clipping of a segment to the frame.
fn clip_segment(frame: &Frame, p: (f64, f64), q: (f64, f64)) -> Option<((f64, f64), (f64, f64))> {
    let (dx, dy) = (q.0 - p.0, q.1 - p.1);
    let mut t0: f64 = 0.0;
    let mut t1: f64 = 1.0;
    for (pk, qk) in [
        (-dx, p.0 - frame.x.lo),
        (dx, frame.x.hi - p.0),
        (-dy, p.1 - frame.y.lo),
        (dy, frame.y.hi - p.1),
    ] {
        if pk == 0.0 {
            if qk < 0.0 {
                return None;
            }
        } else {
            let r = qk / pk;
            if pk < 0.0 {
                t0 = t0.max(r);
            } else {
                t1 = t1.min(r);
            }
        }
    }
    if t0 > t1 || !t0.is_finite() || !t1.is_finite() {
        return None;
    }
    Some((
        (p.0 + t0 * dx, p.1 + t0 * dy),
        (p.0 + t1 * dx, p.1 + t1 * dy),
    ))
}

fn darken(c: RGBColor) -> RGBColor {
    RGBColor(
        (c.0 as f64 * 0.62) as u8,
        (c.1 as f64 * 0.62) as u8,
        (c.2 as f64 * 0.62) as u8,
    )
}

/// The dash pattern of reference line `k` (dash and gap in pixels, colour): long grey dashes,
/// then black dots, then long light dashes, so that `f^-1` and `f^-2` (or `1/f` and `1/f^2`)
/// never look alike.
fn dash(k: usize) -> (u32, u32, RGBColor) {
    match k % 3 {
        0 => (9, 5, RGBColor(80, 80, 80)),
        1 => (2, 4, RGBColor(15, 15, 15)),
        _ => (16, 5, RGBColor(150, 150, 150)),
    }
}

/// Draws reference line `k` through `pts` (data coordinates) in its [`dash`] pattern.
fn draw_dashed<'a, 'b: 'a>(
    chart: &mut Chart<'a, 'b>,
    pts: Vec<(f64, f64)>,
    k: usize,
) -> std::result::Result<(), String> {
    let (size, gap, col) = dash(k);
    chart
        .draw_series(DashedLineSeries::new(pts, size, gap, col.stroke_width(2)))
        .map(drop)
        .map_err(|e| e.to_string())
}

/// What a legend entry shows before its label.
#[derive(Debug, Clone, Copy)]
enum Glyph {
    /// A solid line of this colour (a curve or series).
    Line(RGBColor),
    /// Reference line `k` ([`dash`]).
    Dashed(usize),
    /// A shaded box of this colour (an interval).
    Fill(RGBColor),
    /// Scatter group `k`'s marker in this colour.
    Marker(usize, RGBColor),
}

/// The legend of a plot, drawn in its own column to the right of the axes so that it never
/// covers data.
#[derive(Debug, Default)]
struct Legend {
    entries: Vec<(String, Glyph)>,
}

/// Legend text size [px] and the space per entry.
const LEGEND_FONT: u32 = 15;
const LEGEND_ROW: i32 = 21;
const LEGEND_GLYPH: i32 = 26;

impl Legend {
    fn push(&mut self, label: String, glyph: Glyph) {
        if !label.is_empty() {
            self.entries.push((label, glyph));
        }
    }

    /// The drawable horizontal lines of `lines` (display height, dash style), each labelled one
    /// entered in the legend with its style.
    fn h_lines(&mut self, lines: &[HLine], frame: &Frame) -> Vec<(f64, usize)> {
        let drawable = lines
            .iter()
            .filter_map(|h| frame.y.fwd(h.y).map(|y| (y, h)));
        drawable
            .enumerate()
            .map(|(k, (y, h))| {
                if let Some(l) = &h.label {
                    self.push(l.clone(), Glyph::Dashed(k));
                }
                (y, k)
            })
            .collect()
    }

    /// The width of the legend's column [px] (0 without entries), from the longest label at
    /// ~7 px per character of the 15 px sans-serif (no font metrics in the SVG backend).
    fn width(&self) -> u32 {
        let longest = self.entries.iter().map(|(l, _)| l.chars().count()).max();
        longest.map_or(0, |n| (n as f64 * 7.0) as u32 + LEGEND_GLYPH as u32 + 40)
    }

    /// Draws the entries in `side`, from the height of the chart's plotting area's top.
    fn draw<'a, 'b: 'a>(
        &self,
        side: &DrawingArea<SVGBackend<'b>, Shift>,
        chart: &Chart<'a, 'b>,
    ) -> std::result::Result<(), String> {
        if self.entries.is_empty() {
            return Ok(());
        }
        let e = |e: DrawingAreaErrorKind<_>| e.to_string();
        let top = chart.plotting_area().get_base_pixel().1 - side.get_base_pixel().1;
        let (w, _) = side.dim_in_pixel();
        let (x0, x1) = (8, w as i32 - 8);
        let bottom = top + 10 + LEGEND_ROW * self.entries.len() as i32;
        side.draw(&Rectangle::new(
            [(x0, top), (x1, bottom)],
            RGBColor(190, 190, 190).stroke_width(1),
        ))
        .map_err(e)?;
        let font = (FONT, LEGEND_FONT).into_font().color(&BLACK).pos(
            plotters::style::text_anchor::Pos::new(
                plotters::style::text_anchor::HPos::Left,
                plotters::style::text_anchor::VPos::Center,
            ),
        );
        for (i, (label, glyph)) in self.entries.iter().enumerate() {
            let y = top + 5 + LEGEND_ROW / 2 + LEGEND_ROW * i as i32;
            let gx = x0 + 8;
            match *glyph {
                Glyph::Line(col) => side
                    .draw(&PathElement::new(
                        vec![(gx, y), (gx + LEGEND_GLYPH - 4, y)],
                        col.stroke_width(2),
                    ))
                    .map_err(e)?,
                Glyph::Dashed(k) => {
                    let (size, gap, col) = dash(k);
                    let mut x = gx;
                    while x < gx + LEGEND_GLYPH - 4 {
                        let end = (x + size as i32).min(gx + LEGEND_GLYPH - 4);
                        side.draw(&PathElement::new(
                            vec![(x, y), (end, y)],
                            col.stroke_width(2),
                        ))
                        .map_err(e)?;
                        x = end + gap as i32;
                    }
                }
                Glyph::Fill(col) => side
                    .draw(&Rectangle::new(
                        [(gx, y - 6), (gx + LEGEND_GLYPH - 4, y + 6)],
                        col.mix(0.35).filled(),
                    ))
                    .map_err(e)?,
                Glyph::Marker(k, col) => legend_marker(side, k, col, (gx + 11, y))?,
            }
            side.draw(&Text::new(
                label.clone(),
                (gx + LEGEND_GLYPH + 4, y),
                font.clone(),
            ))
            .map_err(e)?;
        }
        Ok(())
    }
}

/// The canvas of a plot of `size` with `legend` to its right: the whole SVG is `size` plus the
/// legend's column, white; returns the plot's area and the legend's.
fn canvas<'b>(
    buf: &'b mut String,
    size: (u32, u32),
    legend: &Legend,
) -> (
    DrawingArea<SVGBackend<'b>, Shift>,
    DrawingArea<SVGBackend<'b>, Shift>,
) {
    let extra = legend.width();
    let root = SVGBackend::with_string(buf, (size.0 + extra, size.1)).into_drawing_area();
    // Filling a fresh SVG canvas cannot fail.
    let _ = root.fill(&WHITE);
    root.split_horizontally(size.0)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn count(svg: &str, needle: &str) -> usize {
        svg.matches(needle).count()
    }

    /// The x of the `<text>` element whose content starts with `label`.
    fn text_x(svg: &str, label: &str) -> f64 {
        let at = svg.find(label).expect("label in the SVG");
        let open = svg[..at].rfind("<text").expect("inside a <text>");
        let attrs = &svg[open..at];
        let x = attrs.split("x=\"").nth(1).expect("an x attribute");
        x[..x.find('"').unwrap()].parse().unwrap()
    }

    /// The SVG's width attribute.
    fn svg_width(svg: &str) -> f64 {
        let w = svg.split("width=\"").nth(1).expect("a width");
        w[..w.find('"').unwrap()].parse().unwrap()
    }

    /// Reference lines are told apart by their dashes: `f^-1` and `f^-2` never share a style.
    #[test]
    fn reference_lines_have_distinct_dashes() {
        assert_ne!(dash(0), dash(1));
        assert_ne!(dash(1), dash(2));
        assert_ne!(dash(0), dash(2));
        let plot = ScatterPlot {
            title: "alpha".into(),
            groups: vec![Group {
                label: "w = 20".into(),
                x: vec![1.0, 2.0],
                y: vec![-1.0, -1.5],
                y_err: None,
            }],
            h_lines: vec![
                HLine {
                    y: -1.0,
                    label: Some("1/f".into()),
                },
                HLine {
                    y: -2.0,
                    label: Some("1/f^2".into()),
                },
            ],
            ..Default::default()
        };
        let svg = scatter_svg(&plot).unwrap();
        for l in ["w = 20", "1/f", "1/f^2"] {
            assert!(
                text_x(&svg, l) > DEFAULT_SIZE.0 as f64,
                "{l} in the legend column"
            );
        }
    }

    #[test]
    fn spectrum_plot_has_curves_fit_legend_and_reference() {
        let f: Vec<f64> = (1..2000).map(|i| i as f64 * 1e-4).collect();
        let s1: Vec<f64> = f.iter().map(|f| 0.01 * f.powf(-0.96)).collect();
        let s2: Vec<f64> = f.iter().map(|f| 0.001 * f.powf(-2.0)).collect();
        let plot = SpectrumPlot {
            title: "Fig. 4: spectra of x_top and K".into(),
            curves: vec![
                SpectrumCurve {
                    label: "x_top".into(),
                    f: f.clone(),
                    s: s1,
                    fit: Some(PowerLawFit {
                        alpha: -0.96,
                        alpha_err: Some(0.02),
                        intercept: -2.0,
                        f_lo: 5e-4,
                        f_hi: 1e-2,
                    }),
                    shift: None,
                },
                SpectrumCurve {
                    label: "K".into(),
                    f,
                    s: s2,
                    fit: None,
                    shift: Some(0.01),
                },
            ],
            references: vec![ReferenceSlope {
                label: "f^-2 (reference)".into(),
                slope: -2.0,
                f_anchor: 1e-3,
                s_anchor: 1e3,
                f_lo: 1e-4,
                f_hi: 1e-1,
            }],
            ..Default::default()
        };
        let svg = spectrum_svg(&plot).unwrap();
        assert!(svg.starts_with("<svg"), "{}", &svg[..100]);
        assert!(svg.contains("Fig. 4: spectra of x_top and K"));
        assert!(
            svg.contains("x_top (α = -0.960 ± 0.020)"),
            "legend shows alpha, its error to two digits"
        );
        assert!(svg.contains("K, S(f) × 10⁻²"), "legend says the shift");
        assert!(svg.contains("f^-2 (reference)"));
        assert!(svg.contains("f [1/sqrt(d/g)]") && svg.contains("S(f) [d² per frequency bin]"));
        assert!(svg.contains("10⁻³"), "decade tick labels");
        // The legend lies right of the 820 px plot, never over the data.
        let legend_x = text_x(&svg, "x_top (α");
        assert!(legend_x > DEFAULT_SIZE.0 as f64, "legend at x = {legend_x}");
        assert!(svg_width(&svg) > DEFAULT_SIZE.0 as f64 + 150.0);
        assert!(count(&svg, "<polyline") >= 3, "two curves and a fit line");
        // Deterministic output.
        assert_eq!(svg, spectrum_svg(&plot).unwrap());
    }

    #[test]
    fn time_series_thins_long_series_and_shades_intervals() {
        let n = 200_000;
        let x: Vec<f64> = (0..n).map(|i| i as f64).collect();
        let y: Vec<f64> = (0..n)
            .map(|i| ((i as f64) * 0.001).sin() + if i == 123_456 { 50.0 } else { 0.0 })
            .collect();
        let plot = TimeSeriesPlot {
            title: "k_r".into(),
            y: Axis::linear("k_r [m g d]"),
            series: vec![Series {
                label: "k_r".into(),
                x,
                y,
            }],
            intervals: vec![
                Interval {
                    start: 0.0,
                    end: 5e4,
                    label: "left mode".into(),
                },
                Interval {
                    start: 1e5,
                    end: 1.5e5,
                    label: "left mode".into(),
                },
                Interval {
                    start: 5e4,
                    end: 1e5,
                    label: "competitive".into(),
                },
            ],
            h_lines: vec![HLine {
                y: 0.0,
                label: None,
            }],
            ..Default::default()
        };
        let svg = time_series_svg(&plot).unwrap();
        assert!(svg.len() < 400_000, "thinned: {} bytes", svg.len());
        assert!(svg.contains("left mode") && svg.contains("competitive"));
        assert_eq!(count(&svg, "left mode"), 1, "one legend entry per label");
        // The spike at 50 must survive the thinning: the y range reaches 50.
        assert!(svg.contains("\n50\n"), "spike kept in range");
        assert!(
            svg.contains("×10⁵") || svg.contains("10⁵"),
            "large ticks as powers"
        );
    }

    #[test]
    fn log_y_breaks_lines_at_zero() {
        let plot = TimeSeriesPlot {
            title: "k_l".into(),
            y: Axis::log("k_l [m g d]"),
            series: vec![Series {
                label: "k_l".into(),
                x: vec![0.0, 1.0, 2.0, 3.0, 4.0, 5.0],
                y: vec![1.0, 2.0, 0.0, 0.0, 3.0, 10.0],
            }],
            ..Default::default()
        };
        let svg = time_series_svg(&plot).unwrap();
        let series_lines = svg
            .lines()
            .filter(|l| {
                l.starts_with("<polyline") && l.contains("stroke=\"#1F77B4\" stroke-width=\"1\"")
            })
            .count();
        assert_eq!(series_lines, 2, "the line breaks at the zeros");
    }

    #[test]
    fn heat_map_with_colour_bar() {
        let (nx, ny) = (20, 30);
        let values: Vec<f64> = (0..nx * ny)
            .map(|i| if i % 7 == 0 { 0.0 } else { (i as f64).powi(2) })
            .collect();
        let map = HeatMap {
            title: "Fig. 8: kinetic energy".into(),
            colour_label: "KE [m g d]".into(),
            x_edges: (0..=nx).map(|i| -40.0 + 4.0 * i as f64).collect(),
            y_edges: (0..=ny).map(|i| 10.0 * i as f64).collect(),
            values,
            ..Default::default()
        };
        let svg = heat_map_svg(&map).unwrap();
        assert!(svg.contains("KE [m g d]") && svg.contains("x [d]"));
        let (r, g, b) = viridis(0.0);
        let lowest = format!("#{r:02X}{g:02X}{b:02X}");
        assert!(svg.contains(&lowest), "zero cells in the lowest colour");
        assert!(count(&svg, "<rect") >= nx * ny + 120);
        let bad = HeatMap {
            values: vec![1.0; 3],
            ..map.clone()
        };
        assert!(heat_map_svg(&bad)
            .unwrap_err()
            .to_string()
            .contains("edges"));
    }

    #[test]
    fn scatter_with_error_bars_and_log_x() {
        let groups: Vec<Group> = [20.0, 40.0, 80.0, 160.0]
            .iter()
            .map(|w| Group {
                label: format!("w = {w}"),
                x: vec![2.0, 5.0, 10.0, 20.0, 70.0],
                y: [-1.0, -1.2, -1.5, -1.7, -1.9]
                    .iter()
                    .map(|a| a - w / 1000.0)
                    .collect(),
                y_err: Some(vec![0.05; 5]),
            })
            .collect();
        let plot = ScatterPlot {
            title: "Fig. 5: alpha against T".into(),
            x: Axis::log("T [sqrt(d/g)]"),
            y: Axis::linear("alpha"),
            groups,
            h_lines: vec![HLine {
                y: -1.0,
                label: Some("alpha = -1".into()),
            }],
            ..Default::default()
        };
        let svg = scatter_svg(&plot).unwrap();
        for w in ["w = 20", "w = 40", "w = 80", "w = 160", "alpha = -1"] {
            assert!(svg.contains(w), "{w}");
        }
        let bad = ScatterPlot {
            groups: vec![Group {
                label: "x".into(),
                x: vec![1.0],
                y: vec![1.0, 2.0],
                y_err: None,
            }],
            ..plot
        };
        assert!(scatter_svg(&bad).is_err());
    }

    #[test]
    fn empty_plots_do_not_fail() {
        assert!(spectrum_svg(&SpectrumPlot::default()).is_ok());
        assert!(time_series_svg(&TimeSeriesPlot::default()).is_ok());
        assert!(scatter_svg(&ScatterPlot::default()).is_ok());
    }

    #[test]
    fn tick_helpers() {
        assert_eq!(tick_label(Scale::Log, -3.0, 1.0, 3.0), "10⁻³");
        assert_eq!(tick_label(Scale::Linear, 0.5, 0.5, 2.0), "0.5");
        assert_eq!(tick_label(Scale::Linear, 20.0, 10.0, 80.0), "20");
        assert_eq!(tick_label(Scale::Linear, 5e5, 5e5, 2e6), "5×10⁵");
        assert_eq!(tick_label(Scale::Linear, 1e6, 5e5, 2e6), "10⁶");
        let (bold, light, _) = ticks(Scale::Log, -4.2, -0.8);
        assert_eq!(bold, vec![-4.0, -3.0, -2.0, -1.0]);
        assert!(!light.is_empty());
        let (bold, _, step) = ticks(Scale::Linear, -0.1, 2.1);
        assert_eq!(step, 0.5);
        assert_eq!(bold, vec![0.0, 0.5, 1.0, 1.5, 2.0]);
        assert_eq!(format_factor(0.01), "10⁻²");
        assert_eq!(format_factor(0.3), "0.3");
        let f = Frame::new(Scale::Linear, (0.0, 1.0), Scale::Linear, (0.0, 1.0));
        let seg = clip_segment(&f, (-1.0, 0.5), (2.0, 0.5)).unwrap();
        assert_eq!(seg, ((0.0, 0.5), (1.0, 0.5)));
        assert!(clip_segment(&f, (-1.0, 2.0), (2.0, 2.0)).is_none());
        let pts: Vec<(f64, f64)> = (0..10_000).map(|i| (i as f64, (i % 17) as f64)).collect();
        let d = decimate(&pts, 0.0, 10_000.0, 100);
        assert!(d.len() <= 400 && d.iter().any(|p| p.1 == 16.0) && d.iter().any(|p| p.1 == 0.0));
    }
}

// ---------------------------------------------------------------------------------------------
// Grains
// ---------------------------------------------------------------------------------------------

/// Grains drawn as circles at equal aspect ratio, coloured by a value (e.g. speed) on the viridis
/// scale with a colour bar; fixed grains (the table) in grey. Circles are drawn in the given
/// order, so a projected 3D view passes them sorted far to near.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct GrainsPlot {
    /// Title.
    pub title: String,
    /// Horizontal centre coordinates [d].
    pub x: Vec<f64>,
    /// Vertical centre coordinates [d].
    pub y: Vec<f64>,
    /// Radii [d].
    pub r: Vec<f64>,
    /// The colouring value per grain.
    pub value: Vec<f64>,
    /// Fixed grains, drawn grey.
    pub fixed: Vec<bool>,
    /// The colour bar's label, e.g. `speed [sqrt(g d)]`.
    pub colour_label: String,
    /// Logarithmic colour scale; values `<= 0` get the lowest colour.
    pub log_colour: bool,
    /// Colour range in data units; `None`: from the data (smallest positive value if log).
    pub colour_range: Option<(f64, f64)>,
    /// Width in pixels (the height follows from the aspect ratio); 0 means 1000.
    pub width_px: u32,
}

/// Draws a [`GrainsPlot`] as SVG.
pub fn grains_svg(p: &GrainsPlot) -> Result<String> {
    let n = p.x.len();
    if p.y.len() != n || p.r.len() != n || p.value.len() != n || p.fixed.len() != n || n == 0 {
        return Err(ExperimentError::Plot {
            plot: p.title.clone(),
            message: format!(
                "need equal, non-zero numbers of x, y, r, value, fixed; got {}, {}, {}, {}, {}",
                n,
                p.y.len(),
                p.r.len(),
                p.value.len(),
                p.fixed.len()
            ),
        });
    }
    let (mut x0, mut x1, mut y0, mut y1) = (f64::MAX, f64::MIN, f64::MAX, f64::MIN);
    for i in 0..n {
        x0 = x0.min(p.x[i] - p.r[i]);
        x1 = x1.max(p.x[i] + p.r[i]);
        y0 = y0.min(p.y[i] - p.r[i]);
        y1 = y1.max(p.y[i] + p.r[i]);
    }
    let width = if p.width_px == 0 { 1000 } else { p.width_px } as f64;
    let (left, right, top, bottom) = (20.0, 110.0, 40.0, 20.0);
    let scale = (width - left - right) / (x1 - x0).max(1e-9);
    let height = top + bottom + scale * (y1 - y0);
    let mobile: Vec<f64> = (0..n)
        .filter(|&i| !p.fixed[i])
        .map(|i| p.value[i])
        .collect();
    let (lo, hi) = p.colour_range.unwrap_or_else(|| {
        let pos = mobile.iter().cloned().filter(|v| !p.log_colour || *v > 0.0);
        let lo = pos.clone().fold(f64::INFINITY, f64::min);
        let hi = pos.fold(f64::NEG_INFINITY, f64::max);
        if lo.is_finite() && hi.is_finite() && hi > lo {
            (lo, hi)
        } else {
            (1e-6, 1.0)
        }
    });
    let to_t = |v: f64| -> f64 {
        if p.log_colour {
            if v <= 0.0 {
                0.0
            } else {
                (v.log10() - lo.log10()) / (hi.log10() - lo.log10())
            }
        } else {
            (v - lo) / (hi - lo)
        }
    };
    let mut s = String::new();
    s.push_str(&format!(
        "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"{width:.0}\" height=\"{height:.0}\" viewBox=\"0 0 {width:.0} {height:.0}\">\n<rect width=\"100%\" height=\"100%\" fill=\"white\"/>\n"
    ));
    s.push_str(&format!(
        "<text x=\"{:.1}\" y=\"24\" font-family=\"{FONT}\" font-size=\"18\" text-anchor=\"middle\">{}</text>\n",
        0.5 * (width - right + left),
        xml_escape(&p.title)
    ));
    for i in 0..n {
        let cx = left + (p.x[i] - x0) * scale;
        let cy = top + (y1 - p.y[i]) * scale;
        let (r, g, b) = if p.fixed[i] {
            (0x90, 0x90, 0x90)
        } else {
            viridis(to_t(p.value[i]))
        };
        s.push_str(&format!(
            "<circle cx=\"{cx:.2}\" cy=\"{cy:.2}\" r=\"{:.2}\" fill=\"#{r:02x}{g:02x}{b:02x}\" stroke=\"#333\" stroke-width=\"0.3\"/>\n",
            p.r[i] * scale
        ));
    }
    // Colour bar.
    let (bx, bw) = (width - right + 25.0, 16.0);
    let (by, bh) = (top, (height - top - bottom).clamp(60.0, 300.0));
    let steps = 32;
    for k in 0..steps {
        let t = 1.0 - (k as f64 + 0.5) / steps as f64;
        let (r, g, b) = viridis(t);
        s.push_str(&format!(
            "<rect x=\"{bx:.1}\" y=\"{:.2}\" width=\"{bw}\" height=\"{:.2}\" fill=\"#{r:02x}{g:02x}{b:02x}\"/>\n",
            by + bh * k as f64 / steps as f64,
            bh / steps as f64 + 0.5
        ));
    }
    for (frac, v) in [(0.0, hi), (1.0, lo)] {
        s.push_str(&format!(
            "<text x=\"{:.1}\" y=\"{:.1}\" font-family=\"{FONT}\" font-size=\"11\">{}</text>\n",
            bx + bw + 4.0,
            by + bh * frac + 4.0,
            xml_escape(&format_number(v))
        ));
    }
    s.push_str(&format!(
        "<text x=\"{:.1}\" y=\"{:.1}\" font-family=\"{FONT}\" font-size=\"11\" text-anchor=\"middle\">{}</text>\n</svg>\n",
        bx + 0.5 * bw,
        by + bh + 16.0,
        xml_escape(&p.colour_label)
    ));
    Ok(s)
}

fn xml_escape(text: &str) -> String {
    text.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
        .replace('"', "&quot;")
}
