//! Analysis toolkit for the sandpile reproduction: plain `&[f64]` time series in, numbers out.
//!
//! Nothing here depends on the DEM engine. Every routine takes sampled series (apex position
//! `x_top`, slope energies `k_l`/`k_r`, grain counts `N_l`/`N_r`, momenta, ...) and returns the
//! observables of the paper ("Observables" in `docs/model.md`):
//!
//! - [`spectrum`]: one-sided power spectrum S(f) of a series, averaged over replicas, and a
//!   log-binned view for plotting;
//! - [`fit`]: the exponent alpha of S(f) ~ f^alpha by least squares in log-log space;
//! - [`modes`]: the slope indicator K(t) (eq. 6), left/right/competitive mode classification and
//!   the before/after transition table of the feed-stop experiment;
//! - [`avalanche`]: avalanche lifetimes T_a from an energy series;
//! - [`fluct`]: the grain-count fluctuation f(w) and the charging time T_s = T f(w) (eq. 8);
//! - [`collapse`]: the spread between curves at equal x, for the collapse of Fig. 14;
//! - [`angles`]: the 3D apex angle phi and avalanche direction theta (eq. 7);
//! - [`cli`]: the `spectrum` subcommand, for analysing any CSV series.
//!
//! Units follow the paper: length in d, time in sqrt(d/g), energy in m g d, frequency in
//! 1/sqrt(d/g). Every routine validates its input and reports problems as an [`AnalysisError`]
//! whose message names the offending field or window and the allowed range.

use std::path::PathBuf;

use thiserror::Error;

pub mod angles;
pub mod avalanche;
pub mod blocks;
pub mod cli;
pub mod collapse;
pub mod fit;
pub mod fluct;
pub mod modes;
pub mod spectrum;

pub use angles::{apex_angle, apex_angles, flow_angle, flow_angles};
pub use avalanche::{
    avalanche_runs, lifetime_stats, merge_runs, subsample_runs, AvalancheStats, CutRuns, Run,
};
pub use cli::{run_spectrum, spectrum_report, SpectrumArgs, SpectrumReport};
pub use collapse::{collapse_spread, CollapseSpread, CurvePoints};
pub use fit::{
    alpha_jackknife, alpha_noise_floor, fit_power_law, log_mean_exponential_variance, FitWindow,
    PowerLawFit,
};
pub use fluct::{fluctuation, Fluctuation};
pub use modes::{
    classify_active_window, classify_signs, classify_window, correlation_time, k_series, k_value,
    mode_before_after, mode_switches, phases, wilson_interval, FromCompetitiveRow, FromModeRow,
    Mode, ModeParams, Phase, Proportion, Share, TransitionTable, WILSON_Z95,
};
pub use spectrum::{
    log_bin, mean_power_spectrum, power_spectrum, LogBinnedSpectrum, Spectrum, SpectrumPlan,
};

/// Everything that can go wrong in the analysis toolkit.
///
/// Each message names the offending field, window or file and, where one exists, the range of
/// values that would have been accepted.
#[derive(Debug, Error)]
pub enum AnalysisError {
    /// A series is shorter than the routine needs (an empty series has `len` 0).
    #[error("series `{field}` has {len} samples; it needs at least {min}")]
    TooShort {
        /// Name of the series (e.g. `series`, `replica[2]`, `k_l`).
        field: String,
        /// Number of samples it has.
        len: usize,
        /// Minimum number of samples accepted.
        min: usize,
    },

    /// A sample is NaN or infinite.
    #[error("series `{field}` has a non-finite value {value} at index {index}; all samples must be finite")]
    NonFinite {
        /// Name of the series.
        field: String,
        /// Index of the first offending sample.
        index: usize,
        /// The offending value.
        value: f64,
    },

    /// A scalar parameter is outside its allowed range.
    #[error("parameter `{name}` = {value} is outside the allowed range {allowed}")]
    InvalidParameter {
        /// Parameter name (e.g. `dt`, `threshold`).
        name: String,
        /// The rejected value.
        value: f64,
        /// Human-readable allowed range, e.g. `0 < dt < inf`.
        allowed: String,
    },

    /// Two series that must have equal length do not.
    #[error("series `{field_a}` has {len_a} samples but `{field_b}` has {len_b}; they must have equal length")]
    LengthMismatch {
        /// Name of the reference series.
        field_a: String,
        /// Its length.
        len_a: usize,
        /// Name of the mismatching series.
        field_b: String,
        /// Its length.
        len_b: usize,
    },

    /// A requested sample window does not lie inside the series.
    #[error("window `{window}` = samples [{start}, {end}) is outside the series range [0, {len})")]
    WindowOutOfRange {
        /// Name of the window (e.g. `before stop`).
        window: String,
        /// First sample index requested (may be negative when the window starts before t = 0).
        start: i64,
        /// One past the last sample index requested.
        end: i64,
        /// Length of the series.
        len: usize,
    },

    /// A fit window holds too few spectrum points for a line with a residual error.
    #[error(
        "fit window {f_lo} < f < {f_hi} holds {n_points} spectrum points but at least 3 are needed; \
         the frequency resolution is 1/(n dt) = {resolution} and the spectrum covers {f_min} <= f <= {f_max}"
    )]
    TooFewPoints {
        /// Lower edge of the window (exclusive), 1/time.
        f_lo: f64,
        /// Upper edge of the window (exclusive), 1/time.
        f_hi: f64,
        /// Points found inside the window.
        n_points: usize,
        /// Frequency resolution 1/(n dt) of the spectrum, 1/time.
        resolution: f64,
        /// Lowest frequency of the spectrum, 1/time.
        f_min: f64,
        /// Highest frequency of the spectrum, 1/time.
        f_max: f64,
    },

    /// A spectrum value inside the fit window is zero or negative, so its logarithm is undefined.
    #[error(
        "spectrum value S = {s} at f = {f} (bin {index}) inside the fit window {f_lo} < f < {f_hi} \
         is not positive; log S needs S > 0"
    )]
    NonPositivePower {
        /// Frequency of the offending bin, 1/time.
        f: f64,
        /// Its spectrum value.
        s: f64,
        /// Bin index in the spectrum.
        index: usize,
        /// Lower edge of the window.
        f_lo: f64,
        /// Upper edge of the window.
        f_hi: f64,
    },

    /// A fit window string is not of the form `LO:HI`.
    #[error("fit window `{text}` is not of the form LO:HI with 0 <= LO < HI (e.g. 0.0005:0.01)")]
    BadWindowSyntax {
        /// The text that failed to parse.
        text: String,
    },

    /// A transition pair or K value is not valid input.
    #[error("`{field}` at index {index} is {value}; allowed values are {allowed}")]
    InvalidValue {
        /// Name of the series or list.
        field: String,
        /// Index of the offending entry.
        index: usize,
        /// Text rendering of the entry.
        value: String,
        /// The allowed values.
        allowed: String,
    },

    /// A file could not be read, written or renamed.
    #[error("{action} `{path}`: {source}")]
    Io {
        /// What was being done (e.g. `cannot read`).
        action: &'static str,
        /// The file concerned.
        path: PathBuf,
        /// The underlying error.
        #[source]
        source: std::io::Error,
    },

    /// The CSV reader or writer failed.
    #[error("CSV error in `{path}`: {source}")]
    Csv {
        /// The file concerned.
        path: PathBuf,
        /// The underlying error.
        #[source]
        source: csv::Error,
    },

    /// A requested column is not in a CSV file's header.
    #[error("file `{path}` has no column `{name}`; available columns: {}", available.join(", "))]
    UnknownColumn {
        /// The file concerned.
        path: PathBuf,
        /// The requested column name.
        name: String,
        /// The file's header fields.
        available: Vec<String>,
    },

    /// A requested column name matches several header fields once units are stripped.
    #[error("column name `{name}` is ambiguous in `{path}`: it matches {}; give the full header", matches.join(", "))]
    AmbiguousColumn {
        /// The file concerned.
        path: PathBuf,
        /// The requested column name.
        name: String,
        /// All header fields that match.
        matches: Vec<String>,
    },

    /// A CSV cell is not a number.
    #[error("file `{path}`, line {line}, column `{column}`: `{value}` is not a number")]
    BadNumber {
        /// The file concerned.
        path: PathBuf,
        /// 1-based line number in the file (the header is line 1).
        line: u64,
        /// Column header.
        column: String,
        /// The cell's text.
        value: String,
    },

    /// No sample interval could be determined.
    #[error("file `{path}` has no `t` column and no --dt was given; pass --dt SAMPLE_DT (> 0)")]
    MissingTime {
        /// The file concerned.
        path: PathBuf,
    },

    /// The `t` column is not uniformly spaced.
    #[error(
        "file `{path}`: the `t` column is not uniformly spaced: step {step} at line {line} differs from \
         the mean step {dt} by more than 1e-9 relative; resample the series or pass --dt"
    )]
    NonUniformTime {
        /// The file concerned.
        path: PathBuf,
        /// 1-based line of the later sample of the offending step.
        line: u64,
        /// The offending step, time units.
        step: f64,
        /// The mean step (t_last - t_first)/(n - 1), time units.
        dt: f64,
    },

    /// Two files have different sample intervals.
    #[error(
        "sample interval of `{path_b}` (dt = {dt_b}) differs from that of `{path_a}` (dt = {dt_a}) \
         by more than 1e-9 relative; all replicas must share one dt"
    )]
    DtMismatch {
        /// Reference file.
        path_a: PathBuf,
        /// Its sample interval.
        dt_a: f64,
        /// Mismatching file.
        path_b: PathBuf,
        /// Its sample interval.
        dt_b: f64,
    },
}

/// Result alias for the analysis toolkit.
pub type Result<T, E = AnalysisError> = std::result::Result<T, E>;

/// Checks that `series` (named `field`) has at least `min` samples, all finite.
pub(crate) fn check_series(field: &str, series: &[f64], min: usize) -> Result<()> {
    if series.len() < min {
        return Err(AnalysisError::TooShort {
            field: field.to_owned(),
            len: series.len(),
            min,
        });
    }
    if let Some((index, &value)) = series.iter().enumerate().find(|(_, v)| !v.is_finite()) {
        return Err(AnalysisError::NonFinite {
            field: field.to_owned(),
            index,
            value,
        });
    }
    Ok(())
}

/// Checks that a time step or interval `value` (named `name`) is finite and positive.
pub(crate) fn check_positive(name: &str, value: f64) -> Result<()> {
    if value.is_finite() && value > 0.0 {
        Ok(())
    } else {
        Err(AnalysisError::InvalidParameter {
            name: name.to_owned(),
            value,
            allowed: format!("0 < {name} < inf"),
        })
    }
}

/// Population mean and variance (two-pass; divides by n). `x` must be non-empty.
pub(crate) fn mean_and_population_variance(x: &[f64]) -> (f64, f64) {
    let n = x.len() as f64;
    let mean = x.iter().sum::<f64>() / n;
    let var = x.iter().map(|v| (v - mean) * (v - mean)).sum::<f64>() / n;
    (mean, var)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Error messages name the field and the allowed range (the contract of [`AnalysisError`]).
    #[test]
    fn messages_name_field_and_range() {
        let e = check_series("k_l", &[], 1).unwrap_err().to_string();
        assert!(
            e.contains("`k_l`") && e.contains("0 samples") && e.contains("at least 1"),
            "{e}"
        );
        let e = check_series("x_top", &[1.0, f64::NAN], 1)
            .unwrap_err()
            .to_string();
        assert!(e.contains("`x_top`") && e.contains("index 1"), "{e}");
        let e = check_positive("dt", -1.0).unwrap_err().to_string();
        assert!(e.contains("`dt` = -1") && e.contains("0 < dt < inf"), "{e}");
    }

    /// Two-pass population variance of {1, 2, 3, 4} is 5/4 and its mean 5/2.
    #[test]
    fn population_variance_of_small_set() {
        let (m, v) = mean_and_population_variance(&[1.0, 2.0, 3.0, 4.0]);
        assert_eq!(m, 2.5);
        assert!((v - 1.25).abs() < 1e-15);
    }
}
