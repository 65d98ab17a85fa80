//! Grains drawn as circles at equal aspect ratio, coloured by a value, with a colour bar.

use super::*;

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
