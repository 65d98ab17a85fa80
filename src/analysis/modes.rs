//! Slope modes: the indicator K(t) of eq. 6, the classification of a window of samples as a
//! left mode, right mode or competitive state (CS), and the before/after transition table of the
//! feed-stop experiment (the paper's mode-memory table); for slow feeding, the classification of
//! a window by its avalanche samples only ([`classify_active_window`]), the phases of a sequence
//! of window modes and the left/right switches among them; the correlation time of K.
//!
//! K(t) = +1 if k_l < k_r, else -1, where k_l and k_r (energy, m g d) are the kinetic energies
//! of the grains with x < -d and x > d: +1 means avalanches run on the right slope (x > 0).
//! A window of tau_m samples is a right (left) mode if K = +1 (-1) on at least a fraction
//! `threshold` (paper: 0.8) of its samples, and competitive otherwise.
//!
//! Two edge cases are decided here:
//! - **Exactly at the threshold counts as a mode.** A window of n samples is a mode when at
//!   least ceil(threshold n) samples have that sign; the product is computed with a 1e-9
//!   guard so that, e.g., 8 of 10 samples at threshold 0.8 is a mode despite floating-point
//!   rounding of 0.8 * 10.
//! - **A window at rest is [`Mode::Still`].** Literally, eq. 6 gives K = -1 when
//!   k_l = k_r = 0 (0 < 0 is false), which would make a pile at rest a "left mode". Instead, a
//!   window in which *every* sample has k_l <= rest_energy and k_r <= rest_energy
//!   (`rest_energy` defaults to 0, i.e. exactly zero energy) is classified as `Still`. A window
//!   that is only partly at rest is classified by the literal K of all its samples (at-rest
//!   samples count as K = -1), and [`k_series`] is always the literal eq. 6.

use serde::Serialize;

use super::{check_series, AnalysisError, Result};

/// The slope state of a window of samples.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Mode {
    /// Avalanches on the left slope (x < 0): K = -1 for at least `threshold` of the window.
    Left,
    /// Avalanches on the right slope (x > 0): K = +1 for at least `threshold` of the window.
    Right,
    /// Competitive state (CS): neither sign reaches `threshold`.
    Competitive,
    /// No avalanche anywhere: k_l and k_r at or below `rest_energy` for the whole window.
    Still,
}

impl Mode {
    /// True for [`Mode::Left`] and [`Mode::Right`] (a "mode" in the paper's sense).
    pub fn is_mode(self) -> bool {
        matches!(self, Mode::Left | Mode::Right)
    }
}

/// Parameters of the window classification.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct ModeParams {
    /// Fraction of the window one sign of K must reach to be a mode; 0.5 < threshold <= 1
    /// (paper: 0.8). Reaching it exactly counts.
    pub threshold: f64,
    /// Energy (m g d) at or below which both slopes count as at rest; >= 0 (default 0).
    pub rest_energy: f64,
}

impl Default for ModeParams {
    fn default() -> Self {
        Self {
            threshold: 0.8,
            rest_energy: 0.0,
        }
    }
}

/// K of eq. 6 for one sample: +1.0 if k_l < k_r, else -1.0 (energies in m g d).
pub fn k_value(k_l: f64, k_r: f64) -> f64 {
    if k_l < k_r {
        1.0
    } else {
        -1.0
    }
}

/// The literal K(t) series of eq. 6 from the slope energies (m g d), as +-1.0 values (so it can
/// be fed to the spectrum directly). Errors if the series are empty, non-finite or of unequal
/// length.
pub fn k_series(k_l: &[f64], k_r: &[f64]) -> Result<Vec<f64>> {
    check_pair(k_l, k_r)?;
    Ok(k_l.iter().zip(k_r).map(|(&l, &r)| k_value(l, r)).collect())
}

fn check_pair(k_l: &[f64], k_r: &[f64]) -> Result<()> {
    check_series("k_l", k_l, 1)?;
    check_series("k_r", k_r, 1)?;
    if k_l.len() != k_r.len() {
        return Err(AnalysisError::LengthMismatch {
            field_a: "k_l".into(),
            len_a: k_l.len(),
            field_b: "k_r".into(),
            len_b: k_r.len(),
        });
    }
    Ok(())
}

fn check_threshold(threshold: f64) -> Result<()> {
    if threshold > 0.5 && threshold <= 1.0 {
        Ok(())
    } else {
        Err(AnalysisError::InvalidParameter {
            name: "threshold".into(),
            value: threshold,
            allowed: "0.5 < threshold <= 1".into(),
        })
    }
}

/// Minimum number of samples of one sign for a window of `len` samples to be a mode.
fn required_count(threshold: f64, len: usize) -> usize {
    ((threshold * len as f64 - 1e-9).ceil() as usize).max(1)
}

/// Classifies a window of K values (each exactly +1.0 or -1.0) as Right, Left or Competitive.
///
/// Errors if the window is empty, a value is not +-1 (the message names its index), or
/// `threshold` is outside 0.5 < threshold <= 1. Never returns [`Mode::Still`]: K alone cannot
/// tell a pile at rest; use [`classify_window`] for that.
pub fn classify_signs(k: &[f64], threshold: f64) -> Result<Mode> {
    check_threshold(threshold)?;
    check_series("K", k, 1)?;
    let mut plus = 0usize;
    for (index, &v) in k.iter().enumerate() {
        if v == 1.0 {
            plus += 1;
        } else if v != -1.0 {
            return Err(AnalysisError::InvalidValue {
                field: "K".into(),
                index,
                value: v.to_string(),
                allowed: "+1 or -1".into(),
            });
        }
    }
    let need = required_count(threshold, k.len());
    Ok(if plus >= need {
        Mode::Right
    } else if k.len() - plus >= need {
        Mode::Left
    } else {
        Mode::Competitive
    })
}

/// Classifies a window given its slope energies k_l, k_r (m g d): [`Mode::Still`] if every
/// sample is at rest (both <= `params.rest_energy`), else the classification of the literal
/// K series by [`classify_signs`].
pub fn classify_window(k_l: &[f64], k_r: &[f64], params: &ModeParams) -> Result<Mode> {
    check_threshold(params.threshold)?;
    if !(params.rest_energy >= 0.0 && params.rest_energy.is_finite()) {
        return Err(AnalysisError::InvalidParameter {
            name: "rest_energy".into(),
            value: params.rest_energy,
            allowed: "0 <= rest_energy < inf".into(),
        });
    }
    check_pair(k_l, k_r)?;
    let e = params.rest_energy;
    if k_l.iter().zip(k_r).all(|(&l, &r)| l <= e && r <= e) {
        return Ok(Mode::Still);
    }
    classify_signs(&k_series(k_l, k_r)?, params.threshold)
}

/// Modes before a feed stop and after the resume: the windows are samples
/// [stop - tau_m, stop) and [resume, resume + tau_m) of the k_l, k_r series (tau_m in samples,
/// i.e. tau_m time / sample dt). Errors if a window leaves the series (naming it) or
/// `stop > resume`.
pub fn mode_before_after(
    k_l: &[f64],
    k_r: &[f64],
    stop: usize,
    resume: usize,
    tau_m: usize,
    params: &ModeParams,
) -> Result<(Mode, Mode)> {
    check_pair(k_l, k_r)?;
    if tau_m == 0 {
        return Err(AnalysisError::InvalidParameter {
            name: "tau_m".into(),
            value: 0.0,
            allowed: "tau_m >= 1 samples".into(),
        });
    }
    if stop > resume {
        return Err(AnalysisError::InvalidParameter {
            name: "stop".into(),
            value: stop as f64,
            allowed: format!("stop <= resume = {resume}"),
        });
    }
    let len = k_l.len();
    let window = |name: &str, start: i64, end: i64| -> Result<std::ops::Range<usize>> {
        if start < 0 || end > len as i64 {
            Err(AnalysisError::WindowOutOfRange {
                window: name.into(),
                start,
                end,
                len,
            })
        } else {
            Ok(start as usize..end as usize)
        }
    };
    let before = window("before stop", stop as i64 - tau_m as i64, stop as i64)?;
    let after = window("after resume", resume as i64, (resume + tau_m) as i64)?;
    Ok((
        classify_window(&k_l[before.clone()], &k_r[before], params)?,
        classify_window(&k_l[after.clone()], &k_r[after], params)?,
    ))
}

/// Classifies a window by its avalanche samples only, for slow feeding (the paper's Fig. 9, T = 80,
/// where the slopes are at rest most of the time and eq. 6 alone would call every quiet sample
/// K = -1): the samples with max(k_l, k_r) > `active_energy` (m g d) are the active ones; a
/// window with fewer than `min_active` of them is [`Mode::Still`]; otherwise the K of its active
/// samples is classified by [`classify_signs`] at `threshold`.
///
/// Errors as [`classify_signs`], for unequal or empty series, for `active_energy` < 0 or not
/// finite, and for `min_active` = 0.
pub fn classify_active_window(
    k_l: &[f64],
    k_r: &[f64],
    active_energy: f64,
    min_active: usize,
    threshold: f64,
) -> Result<Mode> {
    check_threshold(threshold)?;
    check_pair(k_l, k_r)?;
    if !(active_energy >= 0.0 && active_energy.is_finite()) {
        return Err(AnalysisError::InvalidParameter {
            name: "active_energy".into(),
            value: active_energy,
            allowed: "0 <= active_energy < inf".into(),
        });
    }
    if min_active == 0 {
        return Err(AnalysisError::InvalidParameter {
            name: "min_active".into(),
            value: 0.0,
            allowed: "min_active >= 1 samples".into(),
        });
    }
    let k: Vec<f64> = k_l
        .iter()
        .zip(k_r)
        .filter(|(&l, &r)| l.max(r) > active_energy)
        .map(|(&l, &r)| k_value(l, r))
        .collect();
    if k.len() < min_active {
        return Ok(Mode::Still);
    }
    classify_signs(&k, threshold)
}

/// A run of consecutive windows of the same mode: windows `start..end` (window indices).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub struct Phase {
    /// First window of the run.
    pub start: usize,
    /// One past its last window.
    pub end: usize,
    /// The mode of every window in it.
    pub mode: Mode,
}

impl Phase {
    /// Number of windows in the phase.
    pub fn len(&self) -> usize {
        self.end - self.start
    }

    /// True for a phase of no windows (never produced by [`phases`]).
    pub fn is_empty(&self) -> bool {
        self.end == self.start
    }
}

/// The phases of a sequence of window modes: maximal runs of equal modes, in order.
pub fn phases(modes: &[Mode]) -> Vec<Phase> {
    let mut out: Vec<Phase> = Vec::new();
    for (i, &m) in modes.iter().enumerate() {
        match out.last_mut() {
            Some(p) if p.mode == m => p.end = i + 1,
            _ => out.push(Phase {
                start: i,
                end: i + 1,
                mode: m,
            }),
        }
    }
    out
}

/// Mode switches in a sequence of window modes: the number of times a left mode is followed by
/// a right mode or the reverse, with any competitive or still windows in between (a direct
/// switch and one through a competitive spell both count once).
pub fn mode_switches(modes: &[Mode]) -> usize {
    let mut last: Option<Mode> = None;
    let mut n = 0;
    for &m in modes.iter().filter(|m| m.is_mode()) {
        if last.is_some_and(|l| l != m) {
            n += 1;
        }
        last = Some(m);
    }
    n
}

/// The correlation time of a K series (or any series) sampled every `dt`: the first lag at which
/// its normalised autocorrelation C(lag) = <(K_i - m)(K_{i+lag} - m)> / var falls below 1/e,
/// interpolated linearly between samples, in the unit of `dt`. For an exponentially correlated
/// series C(lag) = exp(-lag dt / tau) it is tau. `None` if the series is constant or C stays above
/// 1/e up to lag n/2. Errors for a series shorter than 4 samples, non-finite values or dt <= 0.
pub fn correlation_time(k: &[f64], dt: f64) -> Result<Option<f64>> {
    check_series("K", k, 4)?;
    if !(dt > 0.0 && dt.is_finite()) {
        return Err(AnalysisError::InvalidParameter {
            name: "dt".into(),
            value: dt,
            allowed: "0 < dt < inf".into(),
        });
    }
    let n = k.len();
    let m = k.iter().sum::<f64>() / n as f64;
    let var = k.iter().map(|v| (v - m) * (v - m)).sum::<f64>() / n as f64;
    if var <= 0.0 {
        return Ok(None);
    }
    let target = (-1.0f64).exp();
    let mut prev = 1.0;
    for lag in 1..=n / 2 {
        let c = k[..n - lag]
            .iter()
            .zip(&k[lag..])
            .map(|(a, b)| (a - m) * (b - m))
            .sum::<f64>()
            / ((n - lag) as f64 * var);
        if c < target {
            let frac = (prev - target) / (prev - c);
            return Ok(Some((lag as f64 - 1.0 + frac) * dt));
        }
        prev = c;
    }
    Ok(None)
}

/// z for a two-sided 95% interval: the 0.975 quantile of the standard normal law.
pub const WILSON_Z95: f64 = 1.959_963_984_540_054;

/// Wilson score interval (as fractions in [0, 1]) for `successes` out of `trials` at normal
/// quantile `z`; `None` when `trials` is 0.
///
/// The bounds are the two roots p of (p_hat - p)^2 = z^2 p (1 - p) / n, p_hat = successes/n.
pub fn wilson_interval(successes: usize, trials: usize, z: f64) -> Option<(f64, f64)> {
    if trials == 0 {
        return None;
    }
    let n = trials as f64;
    let p = successes as f64 / n;
    let z2 = z * z;
    let denom = 1.0 + z2 / n;
    let centre = (p + z2 / (2.0 * n)) / denom;
    let half = z / denom * (p * (1.0 - p) / n + z2 / (4.0 * n * n)).sqrt();
    // At p_hat = 0 (or 1) one root is exactly 0 (or 1); pin it rather than trust rounding.
    let lo = if successes == 0 {
        0.0
    } else {
        (centre - half).max(0.0)
    };
    let hi = if successes >= trials {
        1.0
    } else {
        (centre + half).min(1.0)
    };
    Some((lo, hi))
}

/// A percentage with its 95% Wilson score interval, all in percent.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Proportion {
    /// 100 count / total, percent.
    pub percent: f64,
    /// Lower end of the 95% Wilson score interval, percent.
    pub ci95_low: f64,
    /// Upper end of the 95% Wilson score interval, percent.
    pub ci95_high: f64,
}

/// One cell of the transition table: a count and, when its row is non-empty, its share.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Share {
    /// Number of stops in this cell.
    pub count: usize,
    /// Share of the row's total with its confidence interval; `None` (omitted in JSON) when the
    /// row is empty.
    #[serde(flatten)]
    pub proportion: Option<Proportion>,
}

impl Share {
    fn new(count: usize, total: usize) -> Self {
        let proportion = wilson_interval(count, total, WILSON_Z95).map(|(lo, hi)| Proportion {
            percent: 100.0 * count as f64 / total as f64,
            ci95_low: 100.0 * lo,
            ci95_high: 100.0 * hi,
        });
        Self { count, proportion }
    }
}

/// Stops whose window before the stop was a (left or right) mode.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct FromModeRow {
    /// Number of such stops (the denominator of the row's percentages).
    pub total: usize,
    /// The same mode after the resume.
    pub same: Share,
    /// The opposite mode after the resume.
    pub other: Share,
    /// Competitive after the resume.
    pub competitive: Share,
    /// At rest after the resume (not expected while feeding; counted so nothing is lost).
    pub still: Share,
}

/// Stops whose window before the stop was competitive.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct FromCompetitiveRow {
    /// Number of such stops (the denominator of the row's percentages).
    pub total: usize,
    /// Competitive after the resume.
    pub competitive: Share,
    /// A (left or right) mode after the resume.
    pub mode: Share,
    /// At rest after the resume.
    pub still: Share,
}

/// The before/after transition table of the feed-stop experiment.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct TransitionTable {
    /// Rows for stops that began in a mode (paper: 139 stops; 56% same, 42% CS, 2% other).
    pub from_mode: FromModeRow,
    /// Rows for stops that began competitive (paper: 211 stops; 73% CS, 27% mode).
    pub from_competitive: FromCompetitiveRow,
    /// Stops whose window before the stop was [`Mode::Still`]; in neither row.
    pub from_still: usize,
}

impl TransitionTable {
    /// Counts (mode before stop, mode after resume) pairs into the table.
    pub fn from_pairs(pairs: &[(Mode, Mode)]) -> Self {
        let (mut same, mut other, mut m_cs, mut m_still) = (0, 0, 0, 0);
        let (mut cs_cs, mut cs_mode, mut cs_still) = (0, 0, 0);
        let mut from_still = 0;
        for &(before, after) in pairs {
            match before {
                Mode::Left | Mode::Right => match after {
                    a if a == before => same += 1,
                    Mode::Left | Mode::Right => other += 1,
                    Mode::Competitive => m_cs += 1,
                    Mode::Still => m_still += 1,
                },
                Mode::Competitive => match after {
                    Mode::Competitive => cs_cs += 1,
                    Mode::Left | Mode::Right => cs_mode += 1,
                    Mode::Still => cs_still += 1,
                },
                Mode::Still => from_still += 1,
            }
        }
        let m_total = same + other + m_cs + m_still;
        let c_total = cs_cs + cs_mode + cs_still;
        Self {
            from_mode: FromModeRow {
                total: m_total,
                same: Share::new(same, m_total),
                other: Share::new(other, m_total),
                competitive: Share::new(m_cs, m_total),
                still: Share::new(m_still, m_total),
            },
            from_competitive: FromCompetitiveRow {
                total: c_total,
                competitive: Share::new(cs_cs, c_total),
                mode: Share::new(cs_mode, c_total),
                still: Share::new(cs_still, c_total),
            },
            from_still,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use Mode::*;

    fn signs(plus: usize, minus: usize) -> Vec<f64> {
        // Interleave so the result does not depend on order.
        let mut v = vec![1.0; plus];
        v.extend(std::iter::repeat_n(-1.0, minus));
        v.rotate_left(plus / 2);
        v
    }

    /// Eq. 6: K = +1 iff k_l < k_r; equal energies (including 0 = 0) give -1.
    #[test]
    fn k_is_eq6() {
        assert_eq!(k_value(0.5, 2.0), 1.0);
        assert_eq!(k_value(2.0, 0.5), -1.0);
        assert_eq!(k_value(1.0, 1.0), -1.0);
        assert_eq!(k_value(0.0, 0.0), -1.0);
        assert_eq!(
            k_series(&[0.0, 3.0, 1.0], &[1.0, 2.0, 1.0]).unwrap(),
            vec![1.0, -1.0, -1.0]
        );
        assert!(k_series(&[0.0], &[0.0, 1.0])
            .unwrap_err()
            .to_string()
            .contains("`k_r` has 2"));
        assert!(k_series(&[], &[]).is_err());
    }

    /// A mode needs >= ceil(0.8 n) samples of one sign: exactly 80% (8/10, 400/500) is a mode,
    /// one sample fewer is competitive; likewise for the left sign.
    #[test]
    fn threshold_edge() {
        assert_eq!(classify_signs(&signs(8, 2), 0.8).unwrap(), Right);
        assert_eq!(classify_signs(&signs(7, 3), 0.8).unwrap(), Competitive);
        assert_eq!(classify_signs(&signs(2, 8), 0.8).unwrap(), Left);
        assert_eq!(classify_signs(&signs(400, 100), 0.8).unwrap(), Right);
        assert_eq!(classify_signs(&signs(399, 101), 0.8).unwrap(), Competitive);
        assert_eq!(classify_signs(&signs(100, 400), 0.8).unwrap(), Left);
        // 0.7 * 10 = 7.000000000000001 in floating point: 7 of 10 must still count.
        assert_eq!(classify_signs(&signs(7, 3), 0.7).unwrap(), Right);
        // A non-integer threshold count: 0.8 * 7 = 5.6, so 6 of 7 is needed.
        assert_eq!(classify_signs(&signs(6, 1), 0.8).unwrap(), Right);
        assert_eq!(classify_signs(&signs(5, 2), 0.8).unwrap(), Competitive);
        assert_eq!(classify_signs(&signs(10, 0), 1.0).unwrap(), Right);
        assert_eq!(classify_signs(&signs(9, 1), 1.0).unwrap(), Competitive);
    }

    /// Invalid input: thresholds outside (0.5, 1], K values other than +-1, empty windows.
    #[test]
    fn classify_errors() {
        for t in [0.5, 0.3, 1.01, f64::NAN] {
            let e = classify_signs(&[1.0], t).unwrap_err().to_string();
            assert!(
                e.contains("`threshold`") && e.contains("0.5 < threshold <= 1"),
                "{e}"
            );
        }
        let e = classify_signs(&[1.0, 0.0], 0.8).unwrap_err().to_string();
        assert!(e.contains("index 1") && e.contains("+1 or -1"), "{e}");
        assert!(classify_signs(&[], 0.8).is_err());
    }

    /// All-zero energy is Still (not the literal Left of eq. 6); partly at rest follows the
    /// literal K; a nonzero rest_energy widens "at rest".
    #[test]
    fn still_windows() {
        let p = ModeParams::default();
        let z = vec![0.0; 10];
        assert_eq!(classify_window(&z, &z, &p).unwrap(), Still);
        // Literal K of the same window is Left.
        assert_eq!(
            classify_signs(&k_series(&z, &z).unwrap(), 0.8).unwrap(),
            Left
        );
        // 3 of 10 samples at rest (K = -1 literally), 7 with k_r > k_l: competitive.
        let kl = vec![0.0; 10];
        let mut kr = vec![2.0; 10];
        kr[..3].fill(0.0);
        assert_eq!(classify_window(&kl, &kr, &p).unwrap(), Competitive);
        // 2 at rest, 8 right: right mode.
        kr[2] = 2.0;
        assert_eq!(classify_window(&kl, &kr, &p).unwrap(), Right);
        // Tiny residual energies count as rest with rest_energy = 1e-6.
        let tiny = vec![1e-7; 10];
        assert_eq!(classify_window(&tiny, &z, &p).unwrap(), Left);
        let p6 = ModeParams {
            rest_energy: 1e-6,
            ..p
        };
        assert_eq!(classify_window(&tiny, &z, &p6).unwrap(), Still);
        let bad = ModeParams {
            rest_energy: -1.0,
            ..p
        };
        assert!(classify_window(&z, &z, &bad)
            .unwrap_err()
            .to_string()
            .contains("rest_energy"));
    }

    /// Before/after windows are [stop - tau_m, stop) and [resume, resume + tau_m).
    #[test]
    fn before_after_windows() {
        // 0..10 right mode, 10..20 rest, 20..30 left mode.
        let mut kl = vec![0.0; 30];
        let mut kr = vec![0.0; 30];
        kr[..10].fill(3.0);
        kl[20..].fill(3.0);
        let p = ModeParams::default();
        assert_eq!(
            mode_before_after(&kl, &kr, 10, 20, 10, &p).unwrap(),
            (Right, Left)
        );
        assert_eq!(
            mode_before_after(&kl, &kr, 15, 15, 5, &p).unwrap(),
            (Still, Still)
        );
        // [8, 13): 2 right, 3 at rest (literal -1): competitive.
        assert_eq!(
            mode_before_after(&kl, &kr, 13, 25, 5, &p).unwrap(),
            (Competitive, Left)
        );
        let e = mode_before_after(&kl, &kr, 5, 25, 10, &p)
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("`before stop`") && e.contains("[-5, 5)") && e.contains("[0, 30)"),
            "{e}"
        );
        let e = mode_before_after(&kl, &kr, 10, 25, 10, &p)
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("`after resume`") && e.contains("[25, 35)"),
            "{e}"
        );
        assert!(mode_before_after(&kl, &kr, 20, 10, 5, &p).is_err());
    }

    /// Only samples with max(k_l, k_r) above the activity energy count: a window that is quiet
    /// except for 9 right-slope avalanche samples and 1 left one is a right mode (9/10 >= 0.8),
    /// though literally (eq. 6 on every sample) it would be a left mode; fewer active samples
    /// than `min_active` is Still.
    #[test]
    fn active_window_ignores_quiet_samples() {
        let mut kl = vec![0.0; 100];
        let mut kr = vec![0.0; 100];
        for i in 0..9 {
            kr[10 * i] = 5.0;
        }
        kl[95] = 2.0;
        assert_eq!(
            classify_active_window(&kl, &kr, 1.0, 5, 0.8).unwrap(),
            Right
        );
        assert_eq!(
            classify_window(&kl, &kr, &ModeParams::default()).unwrap(),
            Left
        );
        // Three more left avalanches: 9 of 13 active samples right (0.69): competitive.
        kl[91] = 2.0;
        kl[92] = 2.0;
        kl[93] = 2.0;
        assert_eq!(
            classify_active_window(&kl, &kr, 1.0, 5, 0.8).unwrap(),
            Competitive
        );
        // Below the activity energy nothing counts: 0 active samples of 5 needed.
        assert_eq!(
            classify_active_window(&kl, &kr, 10.0, 5, 0.8).unwrap(),
            Still
        );
        for (e, m) in [(-1.0, 1), (f64::NAN, 1), (1.0, 0)] {
            let err = classify_active_window(&kl, &kr, e, m, 0.8)
                .unwrap_err()
                .to_string();
            assert!(
                err.contains("active_energy") || err.contains("min_active"),
                "{err}"
            );
        }
    }

    /// Phases are maximal runs; switches count left <-> right changes through anything else.
    #[test]
    fn phases_and_switches() {
        let m = [Right, Right, Competitive, Left, Left, Still, Left, Right];
        let p = phases(&m);
        let got: Vec<(usize, usize, Mode)> = p.iter().map(|p| (p.start, p.end, p.mode)).collect();
        assert_eq!(
            got,
            vec![
                (0, 2, Right),
                (2, 3, Competitive),
                (3, 5, Left),
                (5, 6, Still),
                (6, 7, Left),
                (7, 8, Right)
            ]
        );
        assert_eq!(p.iter().map(Phase::len).sum::<usize>(), m.len());
        assert_eq!(mode_switches(&m), 2);
        assert_eq!(mode_switches(&[Right, Competitive, Right]), 0);
        assert_eq!(mode_switches(&[]), 0);
        assert!(phases(&[]).is_empty());
    }

    /// An AR(1) series x_{i+1} = a x_i + noise has C(lag) = a^lag, so its correlation time is
    /// -dt / ln a (here a = 0.95, dt = 2: 38.99); a constant series has none.
    #[test]
    fn correlation_time_of_ar1() {
        use rand::{Rng, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
        let a: f64 = 0.95;
        let mut x = 0.0;
        let v: Vec<f64> = (0..200_000)
            .map(|_| {
                x = a * x + rng.random_range(-1.0..1.0);
                x
            })
            .collect();
        let tau = correlation_time(&v, 2.0).unwrap().unwrap();
        let exact = -2.0 / a.ln();
        assert!((tau - exact).abs() < 0.05 * exact, "{tau} vs {exact}");
        assert_eq!(correlation_time(&[1.0; 10], 1.0).unwrap(), None);
        assert!(correlation_time(&[1.0, 2.0], 1.0).is_err());
        assert!(correlation_time(&v[..10], 0.0).is_err());
    }

    /// Both Wilson bounds solve (p_hat - p)^2 = z^2 p(1-p)/n; known values 0/10 -> [0, 0.2775],
    /// 5/10 -> [0.2366, 0.7634] (Wilson 1927, z = 1.96); n = 0 has no interval.
    #[test]
    fn wilson_defining_equation() {
        for &(k, n) in &[
            (0usize, 10usize),
            (5, 10),
            (78, 139),
            (3, 139),
            (211, 211),
            (1, 1),
        ] {
            let (lo, hi) = wilson_interval(k, n, WILSON_Z95).unwrap();
            let ph = k as f64 / n as f64;
            for p in [lo, hi] {
                let lhs = (ph - p).powi(2);
                let rhs = WILSON_Z95.powi(2) * p * (1.0 - p) / n as f64;
                assert!((lhs - rhs).abs() < 1e-12, "k={k} n={n} p={p}");
            }
            assert!(lo <= ph && ph <= hi);
        }
        let (lo, hi) = wilson_interval(0, 10, WILSON_Z95).unwrap();
        assert!(lo == 0.0 && (hi - 0.2775).abs() < 5e-5, "{hi}");
        let (lo, hi) = wilson_interval(5, 10, WILSON_Z95).unwrap();
        assert!((lo - 0.2366).abs() < 5e-5 && (hi - 0.7634).abs() < 5e-5);
        assert!(wilson_interval(0, 0, WILSON_Z95).is_none());
    }

    /// The paper's table rebuilt from counts: from a mode 139 stops (78 same, 58 CS, 3 other:
    /// 56%, 42%, 2%), from CS 211 (154 CS, 57 mode: 73%, 27%); Still pairs go elsewhere.
    #[test]
    fn transition_table_counts() {
        let mut pairs = Vec::new();
        pairs.extend(std::iter::repeat_n((Right, Right), 40));
        pairs.extend(std::iter::repeat_n((Left, Left), 38));
        pairs.extend(std::iter::repeat_n((Right, Competitive), 30));
        pairs.extend(std::iter::repeat_n((Left, Competitive), 28));
        pairs.extend(std::iter::repeat_n((Left, Right), 2));
        pairs.push((Right, Left));
        pairs.extend(std::iter::repeat_n((Competitive, Competitive), 154));
        pairs.extend(std::iter::repeat_n((Competitive, Right), 30));
        pairs.extend(std::iter::repeat_n((Competitive, Left), 27));
        pairs.push((Still, Right));
        let t = TransitionTable::from_pairs(&pairs);
        let m = t.from_mode;
        assert_eq!(
            (
                m.total,
                m.same.count,
                m.competitive.count,
                m.other.count,
                m.still.count
            ),
            (139, 78, 58, 3, 0)
        );
        let pct = |s: Share| s.proportion.unwrap().percent.round();
        assert_eq!(
            (pct(m.same), pct(m.competitive), pct(m.other)),
            (56.0, 42.0, 2.0)
        );
        let c = t.from_competitive;
        assert_eq!((c.total, c.competitive.count, c.mode.count), (211, 154, 57));
        assert_eq!((pct(c.competitive), pct(c.mode)), (73.0, 27.0));
        assert_eq!(t.from_still, 1);
        let p = m.same.proportion.unwrap();
        let (lo, hi) = wilson_interval(78, 139, WILSON_Z95).unwrap();
        assert!(
            (p.ci95_low - 100.0 * lo).abs() < 1e-12 && (p.ci95_high - 100.0 * hi).abs() < 1e-12
        );
        // Serialises with flattened shares; an empty row has counts but no percentages.
        let v = serde_json::to_value(t).unwrap();
        assert_eq!(v["from_mode"]["same"]["count"], 78);
        assert!(v["from_mode"]["same"]["percent"].as_f64().is_some());
        let empty = serde_json::to_value(TransitionTable::from_pairs(&[])).unwrap();
        assert_eq!(
            empty["from_competitive"]["mode"],
            serde_json::json!({"count": 0})
        );
    }
}
