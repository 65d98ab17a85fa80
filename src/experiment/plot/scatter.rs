//! Scatter plots of groups of points with error bars, e.g. a value against w or T.

use super::*;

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

#[cfg(test)]
mod tests {
    use super::*;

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
}
