//! Space-time heat maps on the viridis scale, with a colour bar.

use super::*;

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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::experiment::plot::test_util::count;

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
}
