//! Axes: log and linear scales, tick positions and labels, the data-to-display mapping and
//! clipping frame, and the chart with its mesh.

use super::*;

pub(super) type Chart<'a, 'b> = ChartContext<'a, SVGBackend<'b>, Cartesian2d<Ticked, Ticked>>;

/// A display-space axis with our own tick positions (plotters' `WithKeyPoints` over `f64`
/// cannot be given a label formatter).
#[derive(Debug, Clone)]
pub(super) struct Ticked {
    pub(super) lo: f64,
    pub(super) hi: f64,
    pub(super) bold: Vec<f64>,
    pub(super) light: Vec<f64>,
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

pub(super) fn fwd(scale: Scale, v: f64) -> Option<f64> {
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
pub(super) struct Mapped {
    pub(super) scale: Scale,
    pub(super) lo: f64,
    pub(super) hi: f64,
}

impl Mapped {
    pub(super) fn fwd(&self, v: f64) -> Option<f64> {
        fwd(self.scale, v)
    }

    pub(super) fn ticks(&self) -> (Vec<f64>, Vec<f64>, f64) {
        ticks(self.scale, self.lo, self.hi)
    }

    pub(super) fn label(&self, v: f64) -> String {
        let (_, _, step) = self.ticks();
        tick_label(self.scale, v, step, self.lo.abs().max(self.hi.abs()))
    }

    pub(super) fn coord(&self) -> Ticked {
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
pub(super) struct Frame {
    pub(super) x: Mapped,
    pub(super) y: Mapped,
}

impl Frame {
    pub(super) fn new(xs: Scale, xr: (f64, f64), ys: Scale, yr: (f64, f64)) -> Self {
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
pub(super) fn axis_range(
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
pub(super) fn ticks(scale: Scale, lo: f64, hi: f64) -> (Vec<f64>, Vec<f64>, f64) {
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

pub(super) fn nice_step(raw: f64) -> f64 {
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

pub(super) fn superscript(s: &str) -> String {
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
pub(super) fn tick_label(scale: Scale, v: f64, step: f64, max_abs: f64) -> String {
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
pub(super) fn format_factor(f: f64) -> String {
    let l = f.log10();
    if (l - l.round()).abs() < 1e-9 {
        format!("10{}", superscript(&format!("{}", l.round() as i64)))
    } else {
        format_number(f)
    }
}

pub(super) fn plot_width(size: (u32, u32)) -> usize {
    (size.0.saturating_sub(110)).max(50) as usize
}

pub(super) fn build_chart<'a, 'b>(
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

pub(super) fn draw_mesh<'a, 'b: 'a>(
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

#[cfg(test)]
mod tests {
    use super::*;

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
