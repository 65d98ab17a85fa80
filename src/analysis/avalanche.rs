//! Avalanche lifetimes: the runs during which a slope's kinetic energy (k_l or k_r, in m g d)
//! exceeds a threshold (paper: 1 m g d), and their mean lifetime T_a (time, sqrt(d/g)).
//!
//! Conventions:
//! - A sample is *inside* an avalanche when its energy is strictly greater than the threshold
//!   ("an avalanche lasts while k > 1").
//! - A run is a maximal interval of consecutive inside samples. Its lifetime is its sample
//!   count times the sample interval dt: each sample stands for the interval dt around it. This
//!   is the simplest convention with no free choice; it differs from interpolated crossing
//!   times by less than dt per run, and is exact in the limit dt -> 0.
//! - A run that contains the first or the last sample of the series is *cut*: its true
//!   lifetime is unknown (it began before or ended after the record). Cut runs are excluded
//!   from the mean by default ([`CutRuns::Exclude`]) and always counted in
//!   [`AvalancheStats::n_cut`]; [`CutRuns::Include`] counts them at their observed length.

use serde::Serialize;

use super::{check_positive, check_series, AnalysisError, Result};

/// One run of consecutive samples above the threshold.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub struct Run {
    /// Index of its first sample.
    pub start: usize,
    /// Number of samples in it (>= 1).
    pub len: usize,
    /// True if the run contains the first sample of the series.
    pub touches_start: bool,
    /// True if the run contains the last sample of the series.
    pub touches_end: bool,
}

impl Run {
    /// True if the run is cut by the start or the end of the series.
    pub fn is_cut(&self) -> bool {
        self.touches_start || self.touches_end
    }

    /// Lifetime len x dt, in the time unit of dt (sqrt(d/g)).
    pub fn lifetime(&self, dt: f64) -> f64 {
        self.len as f64 * dt
    }
}

/// Whether runs cut by the ends of a series enter the mean lifetime.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum CutRuns {
    /// Leave cut runs out of the mean (default): their length is only a lower bound.
    #[default]
    Exclude,
    /// Count cut runs at their observed length.
    Include,
}

/// Mean avalanche lifetime over one or several energy series.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct AvalancheStats {
    /// Mean lifetime T_a of the runs entering the mean, time (sqrt(d/g)); `None` if there are
    /// none.
    pub mean_lifetime: Option<f64>,
    /// Standard error of the mean: sample standard deviation (n - 1) / sqrt(n), time; `None`
    /// for fewer than 2 runs.
    pub stderr: Option<f64>,
    /// Number of runs entering the mean (complete runs, plus cut runs when included).
    pub n_runs: usize,
    /// Number of runs cut by the start or end of a series (whether or not included).
    pub n_cut: usize,
    /// Whether the cut runs are in `n_runs` and the mean.
    pub cut_runs: CutRuns,
    /// Energy threshold used, m g d.
    pub threshold: f64,
    /// Sample interval, time.
    pub dt: f64,
}

/// The runs of `energy` (m g d) strictly above `threshold` (m g d), in order.
///
/// Errors if the series is empty or non-finite, or the threshold is not finite.
pub fn avalanche_runs(energy: &[f64], threshold: f64) -> Result<Vec<Run>> {
    runs_named("energy", energy, threshold)
}

fn runs_named(field: &str, energy: &[f64], threshold: f64) -> Result<Vec<Run>> {
    if !threshold.is_finite() {
        return Err(AnalysisError::InvalidParameter {
            name: "threshold".into(),
            value: threshold,
            allowed: "finite energy (m g d)".into(),
        });
    }
    check_series(field, energy, 1)?;
    let n = energy.len();
    let mut runs = Vec::new();
    let mut start = None;
    for (i, &e) in energy.iter().enumerate() {
        match (e > threshold, start) {
            (true, None) => start = Some(i),
            (false, Some(s)) => {
                runs.push(Run {
                    start: s,
                    len: i - s,
                    touches_start: s == 0,
                    touches_end: false,
                });
                start = None;
            }
            _ => {}
        }
    }
    if let Some(s) = start {
        runs.push(Run {
            start: s,
            len: n - s,
            touches_start: s == 0,
            touches_end: true,
        });
    }
    Ok(runs)
}

/// The runs of `runs` (one series, in order) with every gap of fewer than `max_gap` samples
/// between two runs closed: one avalanche whose energy dips below the threshold for less than
/// the gap is counted once. A merged run is cut if any of its parts is. `max_gap` = 0 returns
/// the runs unchanged.
pub fn merge_runs(runs: &[Run], max_gap: usize) -> Vec<Run> {
    let mut out: Vec<Run> = Vec::with_capacity(runs.len());
    for &r in runs {
        match out.last_mut() {
            Some(last) if r.start - (last.start + last.len) < max_gap => {
                last.len = r.start + r.len - last.start;
                last.touches_end |= r.touches_end;
            }
            _ => out.push(r),
        }
    }
    out
}

/// The runs that sampling every `step`-th sample (indices 0, step, 2 step, ...) of a series of
/// `n` samples would have found, from its runs at the full rate: a sample is inside exactly when
/// it lies inside a run. Their `start` and `len` count the coarse samples.
pub fn subsample_runs(runs: &[Run], n: usize, step: usize) -> Vec<Run> {
    let step = step.max(1);
    let coarse = n.div_ceil(step);
    let mut out: Vec<Run> = Vec::new();
    for r in runs {
        // Coarse indices j with r.start <= j step < r.start + r.len.
        let first = r.start.div_ceil(step);
        let end = (r.start + r.len).div_ceil(step);
        if end <= first {
            continue;
        }
        let run = Run {
            start: first,
            len: end - first,
            touches_start: first == 0,
            touches_end: end == coarse,
        };
        match out.last_mut() {
            // Runs a fine gap apart may touch once coarse.
            Some(last) if last.start + last.len == run.start => {
                last.len += run.len;
                last.touches_end = run.touches_end;
            }
            _ => out.push(run),
        }
    }
    out
}

/// Lifetime statistics of the runs above `threshold` (m g d) pooled over `series` (e.g. k_l
/// and k_r of several replicas), all sampled every `dt` (time).
///
/// Each series is scanned separately, so a run never spans two series and the ends of every
/// series cut runs. Errors if the list or a series is empty, a value is non-finite, or dt <= 0.
pub fn lifetime_stats<S: AsRef<[f64]>>(
    series: &[S],
    dt: f64,
    threshold: f64,
    cut_runs: CutRuns,
) -> Result<AvalancheStats> {
    check_positive("dt", dt)?;
    if series.is_empty() {
        return Err(AnalysisError::TooShort {
            field: "series list".into(),
            len: 0,
            min: 1,
        });
    }
    let mut lifetimes = Vec::new();
    let mut n_cut = 0;
    for (i, s) in series.iter().enumerate() {
        let name = if series.len() == 1 {
            "energy".to_owned()
        } else {
            format!("energy[{i}]")
        };
        for run in runs_named(&name, s.as_ref(), threshold)? {
            if run.is_cut() {
                n_cut += 1;
                if cut_runs == CutRuns::Exclude {
                    continue;
                }
            }
            lifetimes.push(run.lifetime(dt));
        }
    }
    let n = lifetimes.len();
    let mean = (n > 0).then(|| lifetimes.iter().sum::<f64>() / n as f64);
    let stderr = mean.filter(|_| n >= 2).map(|m| {
        let var = lifetimes.iter().map(|t| (t - m).powi(2)).sum::<f64>() / (n - 1) as f64;
        (var / n as f64).sqrt()
    });
    Ok(AvalancheStats {
        mean_lifetime: mean,
        stderr,
        n_runs: n,
        n_cut,
        cut_runs,
        threshold,
        dt,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn run(start: usize, len: usize, touches_start: bool, touches_end: bool) -> Run {
        Run {
            start,
            len,
            touches_start,
            touches_end,
        }
    }

    /// One avalanche of 3 samples above 1 (the threshold itself is not above): lifetime 3 dt.
    #[test]
    fn single_avalanche() {
        let e = [0.0, 1.0, 1.5, 2.0, 1.01, 1.0, 0.2];
        assert_eq!(
            avalanche_runs(&e, 1.0).unwrap(),
            vec![run(2, 3, false, false)]
        );
        let st = lifetime_stats(&[e], 0.5, 1.0, CutRuns::Exclude).unwrap();
        assert_eq!(st.mean_lifetime, Some(1.5));
        assert_eq!(st.stderr, None);
        assert_eq!((st.n_runs, st.n_cut), (1, 0));
    }

    /// Several avalanches of 1, 2 and 4 samples at dt = 0.1: mean 7/30, sample std
    /// sqrt(((1-7/3)^2 + (2-7/3)^2 + (4-7/3)^2)/2) x 0.1, stderr = std/sqrt(3).
    #[test]
    fn several_avalanches() {
        let e = [0.0, 5.0, 0.0, 5.0, 5.0, 0.0, 0.0, 5.0, 5.0, 5.0, 5.0, 0.0];
        let runs = avalanche_runs(&e, 1.0).unwrap();
        assert_eq!(
            runs.iter().map(|r| r.len).collect::<Vec<_>>(),
            vec![1, 2, 4]
        );
        let st = lifetime_stats(&[e], 0.1, 1.0, CutRuns::Exclude).unwrap();
        let m = 7.0 / 3.0;
        assert!((st.mean_lifetime.unwrap() - 0.1 * m).abs() < 1e-15);
        let sd = (((1.0 - m).powi(2) + (2.0 - m).powi(2) + (4.0 - m).powi(2)) / 2.0).sqrt() * 0.1;
        assert!((st.stderr.unwrap() - sd / 3f64.sqrt()).abs() < 1e-15);
        assert_eq!((st.n_runs, st.n_cut), (3, 0));
    }

    /// Runs touching the end or the start are cut: excluded from the mean by default but
    /// counted; with `CutRuns::Include` they enter at their observed length.
    #[test]
    fn cut_runs_at_ends() {
        let end = [0.0, 2.0, 2.0, 0.0, 2.0, 2.0, 2.0];
        let runs = avalanche_runs(&end, 1.0).unwrap();
        assert_eq!(runs, vec![run(1, 2, false, false), run(4, 3, false, true)]);
        let st = lifetime_stats(&[end], 1.0, 1.0, CutRuns::Exclude).unwrap();
        assert_eq!((st.mean_lifetime, st.n_runs, st.n_cut), (Some(2.0), 1, 1));
        let st = lifetime_stats(&[end], 1.0, 1.0, CutRuns::Include).unwrap();
        assert_eq!((st.mean_lifetime, st.n_runs, st.n_cut), (Some(2.5), 2, 1));

        let start = [3.0, 3.0, 3.0, 3.0, 0.0, 3.0, 0.0];
        let runs = avalanche_runs(&start, 1.0).unwrap();
        assert_eq!(runs, vec![run(0, 4, true, false), run(5, 1, false, false)]);
        let st = lifetime_stats(&[start], 2.0, 1.0, CutRuns::Exclude).unwrap();
        assert_eq!((st.mean_lifetime, st.n_runs, st.n_cut), (Some(2.0), 1, 1));

        // A series above threshold throughout is one run cut at both ends.
        let all = [2.0; 5];
        assert_eq!(
            avalanche_runs(&all, 1.0).unwrap(),
            vec![run(0, 5, true, true)]
        );
        let st = lifetime_stats(&[all], 1.0, 1.0, CutRuns::Exclude).unwrap();
        assert_eq!(
            (st.mean_lifetime, st.stderr, st.n_runs, st.n_cut),
            (None, None, 0, 1)
        );
    }

    /// Pooling: runs of k_l and k_r are found separately (a run cannot span the two series)
    /// and averaged together.
    #[test]
    fn pooled_series() {
        let kl = vec![0.0, 2.0, 0.0, 0.0];
        let kr = vec![2.0, 0.0, 2.0, 2.0, 2.0, 0.0];
        let st = lifetime_stats(&[kl, kr], 1.0, 1.0, CutRuns::Exclude).unwrap();
        assert_eq!((st.mean_lifetime, st.n_runs, st.n_cut), (Some(2.0), 2, 1));
    }

    /// Empty series, empty list, non-finite values and dt <= 0 are refused, naming the field.
    #[test]
    fn errors() {
        let e = avalanche_runs(&[], 1.0).unwrap_err().to_string();
        assert!(e.contains("`energy` has 0 samples"), "{e}");
        let none: [Vec<f64>; 0] = [];
        assert!(lifetime_stats(&none, 1.0, 1.0, CutRuns::Exclude).is_err());
        let e = lifetime_stats(&[vec![1.0], vec![f64::NAN]], 1.0, 1.0, CutRuns::Exclude)
            .unwrap_err()
            .to_string();
        assert!(e.contains("`energy[1]`"), "{e}");
        assert!(lifetime_stats(&[vec![1.0]], 0.0, 1.0, CutRuns::Exclude).is_err());
        assert!(avalanche_runs(&[1.0], f64::NAN).is_err());
    }

    /// Merging closes gaps shorter than the limit only; subsampling keeps a sample exactly when
    /// it is inside a run, and equals the runs of the subsampled series itself.
    #[test]
    fn merged_and_subsampled_runs() {
        let e = [0.0, 2.0, 2.0, 0.0, 2.0, 0.0, 0.0, 0.0, 2.0, 2.0, 2.0, 0.0];
        let runs = avalanche_runs(&e, 1.0).unwrap();
        assert_eq!(runs.len(), 3);
        let m1 = merge_runs(&runs, 1);
        assert_eq!(m1, runs, "gaps of 1 and 3 samples are not shorter than 1");
        let m2 = merge_runs(&runs, 2);
        assert_eq!(m2.len(), 2);
        assert_eq!((m2[0].start, m2[0].len), (1, 4));
        let m4 = merge_runs(&runs, 4);
        assert_eq!((m4.len(), m4[0].start, m4[0].len), (1, 1, 10));
        for step in 1..=5 {
            let coarse: Vec<f64> = e.iter().step_by(step).copied().collect();
            assert_eq!(
                subsample_runs(&runs, e.len(), step),
                avalanche_runs(&coarse, 1.0).unwrap(),
                "step {step}"
            );
        }
    }
}
