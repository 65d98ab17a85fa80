//! How well several curves y(x) collapse onto one (Fig. 14: alpha against T_s/T_a for several w).
//!
//! Each curve is a list of points (x > 0, strictly increasing; y; a one-sigma error of y). For
//! every point of one curve and every *other* curve whose x range [x_first, x_last] contains the
//! point's x (ends included; a one-point curve's range is its point), the difference between the
//! point's y and the other curve's y at that x is taken, the other curve interpolated linearly in
//! log x between its two neighbouring points. The spread is the root mean square of these
//! differences; the noise floor is the root mean square the errors alone would give,
//! sqrt(mean(e_point^2 + e_interp^2)) with e_interp^2 = (1 - u)^2 e_a^2 + u^2 e_b^2 for the
//! interpolation weight u. Curves that collapse have a spread near the noise floor; rescaling x
//! (e.g. T -> T f(w) / T_a) improves a collapse when it lowers the spread. Every pair of curves
//! is compared both ways, so each overlapping pair of curves counts from both sides.

use serde::Serialize;

use super::{AnalysisError, Result};

/// One curve: points x (> 0, strictly increasing), y and one-sigma errors of y (>= 0), equal
/// lengths, at least one point.
#[derive(Debug, Clone, Copy)]
pub struct CurvePoints<'a> {
    /// Positions, > 0, strictly increasing.
    pub x: &'a [f64],
    /// Values.
    pub y: &'a [f64],
    /// One-sigma errors of `y`, >= 0.
    pub y_err: &'a [f64],
}

/// The spread between curves at equal x. See the module documentation.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct CollapseSpread {
    /// Root mean square of the differences, in the unit of y; `None` if no point lies inside
    /// another curve's x range.
    pub rms: Option<f64>,
    /// The root mean square the errors alone would give, in the unit of y; `None` as `rms`.
    pub noise_rms: Option<f64>,
    /// Number of differences taken.
    pub n_pairs: usize,
}

fn check(index: usize, c: &CurvePoints) -> Result<()> {
    let name = |what: &str| format!("curve[{index}].{what}");
    if c.y.len() != c.x.len() || c.y_err.len() != c.x.len() {
        let (field, len) = if c.y.len() != c.x.len() {
            ("y", c.y.len())
        } else {
            ("y_err", c.y_err.len())
        };
        return Err(AnalysisError::LengthMismatch {
            field_a: name("x"),
            len_a: c.x.len(),
            field_b: name(field),
            len_b: len,
        });
    }
    if c.x.is_empty() {
        return Err(AnalysisError::TooShort {
            field: name("x"),
            len: 0,
            min: 1,
        });
    }
    for (k, &x) in c.x.iter().enumerate() {
        let after = if k > 0 { c.x[k - 1] } else { 0.0 };
        if !(x.is_finite() && x > after) {
            return Err(AnalysisError::InvalidParameter {
                name: name(&format!("x[{k}]")),
                value: x,
                allowed: format!("finite, > 0 and > the previous x ({after})"),
            });
        }
    }
    for (field, v) in [("y", c.y), ("y_err", c.y_err)] {
        if let Some((k, &bad)) = v
            .iter()
            .enumerate()
            .find(|(_, v)| !v.is_finite() || (field == "y_err" && **v < 0.0))
        {
            return Err(AnalysisError::InvalidParameter {
                name: name(&format!("{field}[{k}]")),
                value: bad,
                allowed: if field == "y" {
                    "finite".into()
                } else {
                    "finite and >= 0".into()
                },
            });
        }
    }
    Ok(())
}

/// The value and one-sigma error of curve `c` at `x` (interpolated linearly in log x), if x lies
/// in its range.
fn at(c: &CurvePoints, x: f64) -> Option<(f64, f64)> {
    let n = c.x.len();
    if x < c.x[0] || x > c.x[n - 1] {
        return None;
    }
    if let Some(k) = c.x.iter().position(|&xi| xi == x) {
        return Some((c.y[k], c.y_err[k]));
    }
    let b = c.x.iter().position(|&xi| xi > x)?;
    let a = b - 1;
    let u = (x.ln() - c.x[a].ln()) / (c.x[b].ln() - c.x[a].ln());
    let y = (1.0 - u) * c.y[a] + u * c.y[b];
    let e = ((1.0 - u).powi(2) * c.y_err[a].powi(2) + u.powi(2) * c.y_err[b].powi(2)).sqrt();
    Some((y, e))
}

/// The spread between `curves` at equal x, and its noise floor. Errors if a curve is empty, its
/// lengths differ, an x is not positive and increasing, or a value is not finite.
pub fn collapse_spread(curves: &[CurvePoints]) -> Result<CollapseSpread> {
    for (i, c) in curves.iter().enumerate() {
        check(i, c)?;
    }
    let (mut sq, mut noise, mut n) = (0.0, 0.0, 0usize);
    for (i, c) in curves.iter().enumerate() {
        for k in 0..c.x.len() {
            for (j, other) in curves.iter().enumerate() {
                if j == i {
                    continue;
                }
                if let Some((y, e)) = at(other, c.x[k]) {
                    sq += (c.y[k] - y).powi(2);
                    noise += c.y_err[k].powi(2) + e.powi(2);
                    n += 1;
                }
            }
        }
    }
    let rms = |s: f64| (n > 0).then(|| (s / n as f64).sqrt());
    Ok(CollapseSpread {
        rms: rms(sq),
        noise_rms: rms(noise),
        n_pairs: n,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn curve<'a>(x: &'a [f64], y: &'a [f64], e: &'a [f64]) -> CurvePoints<'a> {
        CurvePoints { x, y, y_err: e }
    }

    /// Two samples of the same line y = log10 x at different x collapse exactly (the
    /// interpolation is linear in log x, so it is exact for y linear in log x); their noise floor
    /// is the errors' root mean square.
    #[test]
    fn samples_of_one_curve_collapse_exactly() {
        let x1 = [1.0, 10.0, 100.0];
        let y1: Vec<f64> = x1.iter().map(|x: &f64| x.log10()).collect();
        let x2 = [3.0, 30.0];
        let y2: Vec<f64> = x2.iter().map(|x: &f64| x.log10()).collect();
        let s = collapse_spread(&[curve(&x1, &y1, &[0.1; 3]), curve(&x2, &y2, &[0.1; 2])]).unwrap();
        // Both points of curve 2 lie inside curve 1's range; curve 1's 10.0 inside curve 2's.
        assert_eq!(s.n_pairs, 3);
        assert!(s.rms.unwrap() < 1e-12, "{s:?}");
        // Point errors 0.1. Every one of the three points sits between two points of the other
        // curve at interpolation weight u = log10 3 or 1 - log10 3, so each difference has
        // variance 0.01 + ((1 - u)^2 + u^2) 0.01.
        let u = 3f64.log10();
        let want = (0.01 + ((1.0 - u).powi(2) + u * u) * 0.01).sqrt();
        assert!((s.noise_rms.unwrap() - want).abs() < 1e-12);
    }

    /// Two parallel lines 0.5 apart have spread 0.5; shifting one along log x onto the other
    /// (the rescaling Fig. 14 makes) brings it to 0.
    #[test]
    fn a_shift_in_log_x_collapses_shifted_copies() {
        // y = -log10 x and y = -log10 (x / 3) (the second is the first shifted right by 3x).
        let x = [1.0, 2.0, 4.0, 8.0];
        let y1: Vec<f64> = x.iter().map(|x: &f64| -x.log10()).collect();
        let y2: Vec<f64> = x.iter().map(|x: &f64| -(x / 3.0).log10()).collect();
        let e = [0.0; 4];
        let before = collapse_spread(&[curve(&x, &y1, &e), curve(&x, &y2, &e)]).unwrap();
        assert_eq!(before.n_pairs, 8);
        assert!((before.rms.unwrap() - 3f64.log10()).abs() < 1e-12);
        let x2: Vec<f64> = x.iter().map(|x| x / 3.0).collect();
        let after = collapse_spread(&[curve(&x, &y1, &e), curve(&x2, &y2, &e)]).unwrap();
        assert!(after.rms.unwrap() < 1e-12, "{after:?}");
        assert_eq!(after.noise_rms, Some(0.0));
    }

    /// Curves that do not overlap give no differences; a one-point curve overlaps only at its x.
    #[test]
    fn no_overlap_and_single_points() {
        let s = collapse_spread(&[
            curve(&[1.0, 2.0], &[0.0, 0.0], &[0.0, 0.0]),
            curve(&[3.0, 4.0], &[1.0, 1.0], &[0.0, 0.0]),
        ])
        .unwrap();
        assert_eq!((s.rms, s.noise_rms, s.n_pairs), (None, None, 0));
        let s = collapse_spread(&[
            curve(&[1.0, 2.0], &[0.0, 1.0], &[0.0, 0.0]),
            curve(&[2.0], &[0.5], &[0.0]),
        ])
        .unwrap();
        assert_eq!(s.n_pairs, 2);
        assert!((s.rms.unwrap() - 0.5).abs() < 1e-15);
    }

    /// Bad curves are refused, naming the curve and the field.
    #[test]
    fn bad_input_is_named() {
        let e = collapse_spread(&[curve(&[1.0, 1.0], &[0.0, 0.0], &[0.0, 0.0])]).unwrap_err();
        assert!(e.to_string().contains("curve[0].x[1]"), "{e}");
        let e = collapse_spread(&[curve(&[0.0], &[0.0], &[0.0])]).unwrap_err();
        assert!(e.to_string().contains("curve[0].x[0]"), "{e}");
        let e = collapse_spread(&[curve(&[1.0], &[0.0, 1.0], &[0.0])]).unwrap_err();
        assert!(e.to_string().contains("curve[0].y"), "{e}");
        let e = collapse_spread(&[curve(&[1.0], &[0.0], &[-1.0])]).unwrap_err();
        assert!(e.to_string().contains("curve[0].y_err[0]"), "{e}");
        let e = collapse_spread(&[curve(&[], &[], &[])]).unwrap_err();
        assert!(e.to_string().contains("curve[0].x"), "{e}");
    }
}
