//! Drawing primitives shared by the charts: markers, thinned polylines broken at gaps,
//! dashed reference lines, the legend column and the canvas.

use super::*;

/// Draws scatter group `group`'s markers at `centres`: circles, triangles, squares, diamonds,
/// then again ([`legend_marker`] draws the same shape in the legend).
pub(super) fn draw_markers<'a, 'b: 'a>(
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
pub(super) fn diamond(fill: ShapeStyle) -> Polygon<(i32, i32)> {
    Polygon::new(vec![(0, -6), (6, 0), (0, 6), (-6, 0)], fill)
}

/// Group `group`'s marker in the legend, centred at pixel `at`.
pub(super) fn legend_marker(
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

/// Maps data points to display space, splits them into runs of drawable points, and thins each
/// run to a min/max envelope per horizontal pixel.
pub(super) fn display_runs(
    frame: &Frame,
    pts: &[(f64, f64)],
    width: usize,
) -> Vec<Vec<(f64, f64)>> {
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
pub(super) fn decimate(pts: &[(f64, f64)], lo: f64, hi: f64, buckets: usize) -> Vec<(f64, f64)> {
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

pub(super) fn draw_runs<'a, 'b: 'a>(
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
pub(super) fn line_in_frame(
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
pub(super) fn clip_segment(
    frame: &Frame,
    p: (f64, f64),
    q: (f64, f64),
) -> Option<((f64, f64), (f64, f64))> {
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

pub(super) fn darken(c: RGBColor) -> RGBColor {
    RGBColor(
        (c.0 as f64 * 0.62) as u8,
        (c.1 as f64 * 0.62) as u8,
        (c.2 as f64 * 0.62) as u8,
    )
}

/// The dash pattern of reference line `k` (dash and gap in pixels, colour): long grey dashes,
/// then black dots, then long light dashes, so that `f^-1` and `f^-2` (or `1/f` and `1/f^2`)
/// never look alike.
pub(super) fn dash(k: usize) -> (u32, u32, RGBColor) {
    match k % 3 {
        0 => (9, 5, RGBColor(80, 80, 80)),
        1 => (2, 4, RGBColor(15, 15, 15)),
        _ => (16, 5, RGBColor(150, 150, 150)),
    }
}

/// Draws reference line `k` through `pts` (data coordinates) in its [`dash`] pattern.
pub(super) fn draw_dashed<'a, 'b: 'a>(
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
pub(super) enum Glyph {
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
pub(super) struct Legend {
    pub(super) entries: Vec<(String, Glyph)>,
}

/// Legend text size [px] and the space per entry.
pub(super) const LEGEND_FONT: u32 = 15;
pub(super) const LEGEND_ROW: i32 = 21;
pub(super) const LEGEND_GLYPH: i32 = 26;

impl Legend {
    pub(super) fn push(&mut self, label: String, glyph: Glyph) {
        if !label.is_empty() {
            self.entries.push((label, glyph));
        }
    }

    /// The drawable horizontal lines of `lines` (display height, dash style), each labelled one
    /// entered in the legend with its style.
    pub(super) fn h_lines(&mut self, lines: &[HLine], frame: &Frame) -> Vec<(f64, usize)> {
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
    pub(super) fn width(&self) -> u32 {
        let longest = self.entries.iter().map(|(l, _)| l.chars().count()).max();
        longest.map_or(0, |n| (n as f64 * 7.0) as u32 + LEGEND_GLYPH as u32 + 40)
    }

    /// Draws the entries in `side`, from the height of the chart's plotting area's top.
    pub(super) fn draw<'a, 'b: 'a>(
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
pub(super) fn canvas<'b>(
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
