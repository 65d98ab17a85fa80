//! Time series: lines over time, shaded intervals (e.g. the two modes) and horizontal
//! reference lines, thinned to a min/max envelope per pixel for long series.

use super::*;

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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::experiment::plot::test_util::count;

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
}
