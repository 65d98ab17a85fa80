//! One-sided power spectrum of a uniformly sampled series, its average over replicas, and a
//! log-binned view for plotting.
//!
//! # Normalisation (variance per bin)
//!
//! For a series x_0 .. x_{n-1} sampled every `dt`, let y_j = x_j - mean(x) and
//! Y_k = sum_j y_j exp(-2 pi i j k / n) (the unnormalised DFT). The spectrum is reported at the
//! frequencies f_k = k / (n dt), k = 1 ..= floor(n/2), with
//!
//! - S_k = 2 |Y_k|^2 / n^2 for 0 < k < n/2 (each positive bin also carries its negative twin),
//! - S_{n/2} = |Y_{n/2}|^2 / n^2 for even n (the Nyquist bin has no twin, so it is not doubled).
//!
//! The f = 0 bin is omitted: after mean removal Y_0 = 0 (to rounding), and log f is undefined
//! there. With this choice Parseval's theorem reads
//!
//! sum_k S_k = (1/n) sum_j (x_j - mean)^2,
//!
//! i.e. the spectrum is the *population variance per frequency bin*, in units of the series'
//! unit squared. It does not depend on `dt`; only the frequency axis does. (A density per unit
//! frequency would be S_k / df with df = 1/(n dt).) The slope of log S against log f, which is
//! all the paper uses, is the same in either convention.
//!
//! No window function is applied (a rectangular window, as in a plain periodogram), so a
//! sinusoid with an integer number of periods in the record falls entirely in its own bin.

use std::sync::Arc;

use rustfft::num_complex::Complex;
use rustfft::{Fft, FftPlanner};
use serde::Serialize;

use super::{check_positive, check_series, AnalysisError, Result};

/// A one-sided power spectrum (see the module docs for the normalisation).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Spectrum {
    /// Frequencies f_k = k / (n dt), k = 1 ..= floor(n/2), in 1/time (time in sqrt(d/g)).
    pub f: Vec<f64>,
    /// Variance per bin at each `f`, in (unit of the series)^2; sums to the population variance.
    pub s: Vec<f64>,
    /// Number of samples n of each series the spectrum was computed from.
    pub n_samples: usize,
    /// Sample interval dt of the series, in time units sqrt(d/g).
    pub dt: f64,
    /// Number of replicas averaged (1 for a single series).
    pub replicas: usize,
}

impl Spectrum {
    /// Frequency resolution df = 1/(n dt) of the spectrum, in 1/time.
    pub fn resolution(&self) -> f64 {
        1.0 / (self.n_samples as f64 * self.dt)
    }

    /// Nyquist frequency 1/(2 dt), in 1/time (the last bin equals it when n is even).
    pub fn nyquist(&self) -> f64 {
        0.5 / self.dt
    }

    /// Sum of S over all bins: the (replica-averaged) population variance, in (unit)^2.
    pub fn total_power(&self) -> f64 {
        self.s.iter().sum()
    }
}

/// A reusable FFT plan for series of one fixed length `n` and sample interval `dt`.
///
/// Planning happens once in [`SpectrumPlan::new`]; every later call reuses the plan and the
/// internal buffers, so averaging many replicas costs one FFT each and no replanning.
pub struct SpectrumPlan {
    n: usize,
    dt: f64,
    fft: Arc<dyn Fft<f64>>,
    buffer: Vec<Complex<f64>>,
    scratch: Vec<Complex<f64>>,
}

impl std::fmt::Debug for SpectrumPlan {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("SpectrumPlan")
            .field("n", &self.n)
            .field("dt", &self.dt)
            .finish_non_exhaustive()
    }
}

impl SpectrumPlan {
    /// Plans the FFT for series of `n_samples` samples taken every `dt` (time units).
    ///
    /// Errors if `n_samples < 2` (no non-zero frequency) or `dt` is not finite and positive.
    pub fn new(n_samples: usize, dt: f64) -> Result<Self> {
        if n_samples < 2 {
            return Err(AnalysisError::TooShort {
                field: "series".into(),
                len: n_samples,
                min: 2,
            });
        }
        check_positive("dt", dt)?;
        let fft = FftPlanner::new().plan_fft_forward(n_samples);
        let scratch = vec![Complex::new(0.0, 0.0); fft.get_inplace_scratch_len()];
        Ok(Self {
            n: n_samples,
            dt,
            fft,
            buffer: vec![Complex::new(0.0, 0.0); n_samples],
            scratch,
        })
    }

    /// Length n of the series this plan accepts.
    pub fn n_samples(&self) -> usize {
        self.n
    }

    /// Sample interval dt in time units.
    pub fn dt(&self) -> f64 {
        self.dt
    }

    /// The frequencies f_k = k/(n dt), k = 1 ..= floor(n/2), in 1/time.
    pub fn frequencies(&self) -> Vec<f64> {
        let span = self.n as f64 * self.dt;
        (1..=self.n / 2).map(|k| k as f64 / span).collect()
    }

    /// Adds the one-sided spectrum of `series` (named `field` in errors) to `acc`, which has
    /// floor(n/2) entries.
    fn accumulate(&mut self, field: &str, series: &[f64], acc: &mut [f64]) -> Result<()> {
        if series.len() != self.n {
            return Err(AnalysisError::LengthMismatch {
                field_a: "plan".into(),
                len_a: self.n,
                field_b: field.to_owned(),
                len_b: series.len(),
            });
        }
        check_series(field, series, 2)?;
        let mean = series.iter().sum::<f64>() / self.n as f64;
        for (b, &x) in self.buffer.iter_mut().zip(series) {
            *b = Complex::new(x - mean, 0.0);
        }
        self.fft
            .process_with_scratch(&mut self.buffer, &mut self.scratch);
        let n2 = (self.n as f64) * (self.n as f64);
        let half = self.n / 2;
        for (k, a) in (1..=half).zip(acc.iter_mut()) {
            let twin = if 2 * k == self.n { 1.0 } else { 2.0 };
            *a += twin * self.buffer[k].norm_sqr() / n2;
        }
        Ok(())
    }

    /// One-sided spectrum of a single series of length n (see the module docs).
    pub fn spectrum(&mut self, series: &[f64]) -> Result<Spectrum> {
        self.mean_spectrum(&[series])
    }

    /// Average of the one-sided spectra of several replicas, each of length n.
    ///
    /// Errors if there are no replicas, if a replica's length differs from the plan's (the error
    /// names the replica as `replica[i]`), or if a sample is not finite.
    pub fn mean_spectrum<S: AsRef<[f64]>>(&mut self, replicas: &[S]) -> Result<Spectrum> {
        if replicas.is_empty() {
            return Err(AnalysisError::TooShort {
                field: "replicas".into(),
                len: 0,
                min: 1,
            });
        }
        let mut acc = vec![0.0; self.n / 2];
        for (i, r) in replicas.iter().enumerate() {
            let name = if replicas.len() == 1 {
                "series".to_owned()
            } else {
                format!("replica[{i}]")
            };
            self.accumulate(&name, r.as_ref(), &mut acc)?;
        }
        let m = replicas.len() as f64;
        acc.iter_mut().for_each(|a| *a /= m);
        Ok(Spectrum {
            f: self.frequencies(),
            s: acc,
            n_samples: self.n,
            dt: self.dt,
            replicas: replicas.len(),
        })
    }
}

/// One-sided power spectrum of `series` sampled every `dt` (time units); see the module docs.
///
/// Errors if the series has fewer than 2 samples or a non-finite sample, or `dt <= 0`.
pub fn power_spectrum(series: &[f64], dt: f64) -> Result<Spectrum> {
    SpectrumPlan::new(series.len(), dt)?.spectrum(series)
}

/// Average of the spectra of `replicas` (independent series of equal length, sampled every
/// `dt` time units), planned once and reused for every replica.
///
/// Errors if the list is empty, or a replica's length differs from that of `replica[0]` (both
/// are named in the message).
pub fn mean_power_spectrum<S: AsRef<[f64]>>(replicas: &[S], dt: f64) -> Result<Spectrum> {
    let first = replicas.first().ok_or_else(|| AnalysisError::TooShort {
        field: "replicas".into(),
        len: 0,
        min: 1,
    })?;
    let n = first.as_ref().len();
    if let Some((i, r)) = replicas
        .iter()
        .enumerate()
        .find(|(_, r)| r.as_ref().len() != n)
    {
        return Err(AnalysisError::LengthMismatch {
            field_a: "replica[0]".into(),
            len_a: n,
            field_b: format!("replica[{i}]"),
            len_b: r.as_ref().len(),
        });
    }
    if n < 2 {
        let field = if replicas.len() == 1 {
            "series"
        } else {
            "replica[0]"
        };
        return Err(AnalysisError::TooShort {
            field: field.into(),
            len: n,
            min: 2,
        });
    }
    SpectrumPlan::new(n, dt)?.mean_spectrum(replicas)
}

/// A spectrum averaged in geometric frequency bins, for plotting only (never fitted).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct LogBinnedSpectrum {
    /// Geometric mean of the frequencies in each bin, in 1/time.
    pub f: Vec<f64>,
    /// Arithmetic mean of S over the bin's frequencies, in the spectrum's units (variance per
    /// original bin).
    pub s: Vec<f64>,
    /// Number of original frequency bins averaged into each bin.
    pub counts: Vec<usize>,
}

/// Averages `spectrum` in geometric bins with `bins_per_decade` bins per factor of ten.
///
/// The bin edges are f_1 10^(i / bins_per_decade), i = 0, 1, ..., starting at the lowest
/// frequency f_1 of the spectrum; bin i holds the frequencies with edge_i <= f < edge_{i+1}
/// (with a 1e-9 guard in log space so a frequency landing on an edge by arithmetic goes to the
/// upper bin). Each output point is the geometric mean of its bin's frequencies and the
/// arithmetic mean of their S; bins holding no frequency are dropped. Errors if
/// `bins_per_decade` is 0 or the spectrum is empty.
pub fn log_bin(spectrum: &Spectrum, bins_per_decade: usize) -> Result<LogBinnedSpectrum> {
    if bins_per_decade == 0 {
        return Err(AnalysisError::InvalidParameter {
            name: "bins_per_decade".into(),
            value: 0.0,
            allowed: "integer >= 1".into(),
        });
    }
    let f_min = match spectrum.f.first() {
        Some(&f) if f > 0.0 => f,
        _ => {
            return Err(AnalysisError::TooShort {
                field: "spectrum".into(),
                len: spectrum.f.len(),
                min: 1,
            })
        }
    };
    let mut out = LogBinnedSpectrum {
        f: Vec::new(),
        s: Vec::new(),
        counts: Vec::new(),
    };
    // Running sums for the current bin: (bin index, sum log10 f, sum S, count).
    let mut current: Option<(i64, f64, f64, usize)> = None;
    let flush = |c: (i64, f64, f64, usize), out: &mut LogBinnedSpectrum| {
        let (_, sum_log_f, sum_s, count) = c;
        out.f.push(10f64.powf(sum_log_f / count as f64));
        out.s.push(sum_s / count as f64);
        out.counts.push(count);
    };
    for (&f, &s) in spectrum.f.iter().zip(&spectrum.s) {
        let lf = f.log10();
        let bin = ((lf - f_min.log10()) * bins_per_decade as f64 + 1e-9).floor() as i64;
        current = match current {
            Some(c) if c.0 == bin => Some((bin, c.1 + lf, c.2 + s, c.3 + 1)),
            Some(c) => {
                flush(c, &mut out);
                Some((bin, lf, s, 1))
            }
            None => Some((bin, lf, s, 1)),
        };
    }
    if let Some(c) = current {
        flush(c, &mut out);
    }
    Ok(out)
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use crate::analysis::mean_and_population_variance;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    /// A standard normal sample by the Box-Muller transform (rand 0.9 has no normal law).
    pub(crate) fn normal(rng: &mut impl Rng) -> f64 {
        let u1: f64 = 1.0 - rng.random::<f64>(); // in (0, 1]
        let u2: f64 = rng.random();
        (-2.0 * u1.ln()).sqrt() * (2.0 * std::f64::consts::PI * u2).cos()
    }

    /// Parseval: sum_k S_k = population variance, to 1e-9 relative, for odd and even n (with a
    /// large mean to check its removal) and for a non-unit dt (S must not depend on dt).
    #[test]
    fn parseval_odd_and_even() {
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        for &n in &[2usize, 3, 7, 64, 1000, 1001, 4097] {
            let x: Vec<f64> = (0..n).map(|_| 50.0 + 3.0 * normal(&mut rng)).collect();
            let (_, var) = mean_and_population_variance(&x);
            for &dt in &[1.0, 0.25] {
                let sp = power_spectrum(&x, dt).unwrap();
                assert_eq!(sp.f.len(), n / 2);
                let rel = (sp.total_power() - var).abs() / var;
                assert!(
                    rel < 1e-9,
                    "n={n} dt={dt}: sum S={} var={var}",
                    sp.total_power()
                );
            }
        }
    }

    /// Frequencies are f_k = k/(n dt): the first equals the resolution, the last the Nyquist
    /// frequency 1/(2 dt) for even n and (n-1)/(2 n dt) for odd n.
    #[test]
    fn frequency_axis() {
        let sp = power_spectrum(&[1.0, 2.0, 0.0, 5.0, 1.0, 3.0], 0.5).unwrap();
        assert_eq!(sp.f.len(), 3);
        for (k, &f) in sp.f.iter().enumerate() {
            assert!((f - (k + 1) as f64 / 3.0).abs() < 1e-15);
        }
        assert!((sp.f[2] - sp.nyquist()).abs() < 1e-15);
        assert!((sp.f[0] - sp.resolution()).abs() < 1e-15);
        let sp = power_spectrum(&[1.0, 2.0, 0.0, 5.0, 1.0], 1.0).unwrap();
        assert!((sp.f.last().unwrap() - 2.0 / 5.0).abs() < 1e-15);
    }

    /// A sinusoid A cos(2 pi m j / n + p) with m whole periods has variance A^2/2, all of it in
    /// bin m (or A^2 cos^2 p at the Nyquist bin m = n/2); every other bin is zero to rounding.
    #[test]
    fn sinusoid_in_its_own_bin() {
        let amp = 2.5;
        for &(n, m) in &[(256usize, 17usize), (255, 40), (100, 1), (128, 63)] {
            let x: Vec<f64> = (0..n)
                .map(|j| {
                    let ph = 2.0 * std::f64::consts::PI * (m * j) as f64 / n as f64;
                    amp * (ph + 0.3).cos() + 1.0
                })
                .collect();
            let sp = power_spectrum(&x, 1.0).unwrap();
            let expect = amp * amp / 2.0;
            assert!((sp.s[m - 1] - expect).abs() < 1e-12 * expect, "n={n} m={m}");
            let other: f64 =
                sp.s.iter()
                    .enumerate()
                    .filter(|&(k, _)| k != m - 1)
                    .map(|(_, s)| s)
                    .sum();
            assert!(other < 1e-24 * n as f64, "n={n} m={m}: leakage {other}");
        }
        // Nyquist: x_j = A cos(pi j + p) = A cos p (-1)^j, variance A^2 cos^2 p, not doubled.
        let n = 64;
        let x: Vec<f64> = (0..n)
            .map(|j| amp * (std::f64::consts::PI * j as f64 + 0.3).cos())
            .collect();
        let sp = power_spectrum(&x, 1.0).unwrap();
        let expect = amp * amp * 0.3f64.cos().powi(2);
        assert!((sp.s[n / 2 - 1] - expect).abs() < 1e-12 * expect);
    }

    /// The replica mean is the arithmetic mean of the single spectra, and a reused plan gives
    /// the same result as a fresh one.
    #[test]
    fn replica_mean_is_mean_of_spectra() {
        let mut rng = ChaCha8Rng::seed_from_u64(2);
        let reps: Vec<Vec<f64>> = (0..3)
            .map(|_| (0..101).map(|_| normal(&mut rng)).collect())
            .collect();
        let avg = mean_power_spectrum(&reps, 2.0).unwrap();
        assert_eq!(avg.replicas, 3);
        let singles: Vec<Spectrum> = reps
            .iter()
            .map(|r| power_spectrum(r, 2.0).unwrap())
            .collect();
        let mut plan = SpectrumPlan::new(101, 2.0).unwrap();
        for (k, &s) in avg.s.iter().enumerate() {
            let mean = singles.iter().map(|sp| sp.s[k]).sum::<f64>() / 3.0;
            assert!((s - mean).abs() <= 1e-14 * mean.max(1e-300));
        }
        for (r, single) in reps.iter().zip(&singles) {
            assert_eq!(&plan.spectrum(r).unwrap(), single);
        }
    }

    /// Replicas of unequal length, an empty series and an empty replica list are rejected, and
    /// the messages name the offending replicas.
    #[test]
    fn errors_unequal_and_empty() {
        let a = vec![0.0, 1.0, 2.0, 3.0];
        let b = vec![0.0, 1.0, 2.0];
        let e = mean_power_spectrum(&[a.clone(), a.clone(), b], 1.0)
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("replica[0]") && e.contains("`replica[2]` has 3"),
            "{e}"
        );
        let e = power_spectrum(&[], 1.0).unwrap_err().to_string();
        assert!(
            e.contains("`series` has 0 samples") && e.contains("at least 2"),
            "{e}"
        );
        let none: [Vec<f64>; 0] = [];
        assert!(mean_power_spectrum(&none, 1.0).is_err());
        let e = power_spectrum(&a, 0.0).unwrap_err().to_string();
        assert!(e.contains("`dt`"), "{e}");
        let e = power_spectrum(&[1.0, f64::INFINITY, 2.0], 1.0)
            .unwrap_err()
            .to_string();
        assert!(e.contains("index 1"), "{e}");
    }

    /// Log-binning: with S = f^-1 on f_k = k, the bin [10^(i/b), 10^((i+1)/b)) averages exactly
    /// the frequencies in it; counts add up to the number of bins and no bin is empty.
    #[test]
    fn log_binning_means() {
        let n = 2000;
        let sp = Spectrum {
            f: (1..=n / 2).map(|k| k as f64).collect(),
            s: (1..=n / 2).map(|k| 1.0 / k as f64).collect(),
            n_samples: n,
            dt: 1.0 / n as f64,
            replicas: 1,
        };
        let lb = log_bin(&sp, 4).unwrap();
        assert_eq!(lb.counts.iter().sum::<usize>(), n / 2);
        assert!(lb.counts.iter().all(|&c| c > 0));
        // Bins 0..3 (edges 1, 1.78, 3.16, 5.62, 10) hold {1}, {2,3}, {4,5}, {6..9}.
        assert_eq!(&lb.counts[..4], &[1, 2, 2, 4]);
        assert!((lb.s[1] - (1.0 / 2.0 + 1.0 / 3.0) / 2.0).abs() < 1e-15);
        assert!((lb.f[1] - 6f64.sqrt()).abs() < 1e-12);
        // f = 10 lands exactly on an edge and opens bin 4.
        assert_eq!(lb.counts[4], 8);
        let geo = ((10..=17).map(|k| (k as f64).ln()).sum::<f64>() / 8.0).exp();
        assert!((lb.f[4] - geo).abs() < 1e-12 * geo);
        assert!(log_bin(&sp, 0).is_err());
    }
}
