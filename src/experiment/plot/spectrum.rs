//! Log-log spectra: S(f) curves with optional power-law fits and dashed reference slopes.

use super::*;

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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::experiment::plot::test_util::{count, svg_width, text_x};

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
}
