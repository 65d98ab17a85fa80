//! Power-law exponent of a spectrum: the least-squares straight line of log10 S against
//! log10 f over a frequency window, solved as an n x 2 least-squares problem with faer's QR.
//!
//! The paper fits over 0.0005 < f < 0.01 ([`FitWindow::PAPER`]). Both window edges are
//! exclusive. Every spectrum point in the window is used with equal weight (no log-binning: the
//! log-binned view of [`super::spectrum::log_bin`] is for plots only). A zero or negative S in
//! the window is an error ([`AnalysisError::NonPositivePower`]) rather than skipped: after
//! averaging replicas it can only mean a degenerate series (e.g. constant), and silently
//! dropping points would bias the slope.

use std::fmt;
use std::str::FromStr;

use faer::prelude::*;
use serde::Serialize;

use super::spectrum::Spectrum;
use super::{AnalysisError, Result};

/// A frequency window f_lo < f < f_hi (both exclusive), in 1/time (time in sqrt(d/g)).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct FitWindow {
    /// Lower edge (exclusive), 1/time; 0 <= f_lo.
    pub f_lo: f64,
    /// Upper edge (exclusive), 1/time; f_lo < f_hi < inf.
    pub f_hi: f64,
}

impl FitWindow {
    /// The paper's window, 0.0005 < f < 0.01 (1/time).
    pub const PAPER: FitWindow = FitWindow {
        f_lo: 0.0005,
        f_hi: 0.01,
    };

    /// A window f_lo < f < f_hi; errors unless 0 <= f_lo < f_hi < inf.
    pub fn new(f_lo: f64, f_hi: f64) -> Result<Self> {
        if !(f_lo.is_finite() && f_lo >= 0.0) {
            return Err(AnalysisError::InvalidParameter {
                name: "f_lo".into(),
                value: f_lo,
                allowed: "0 <= f_lo < f_hi".into(),
            });
        }
        if !(f_hi.is_finite() && f_hi > f_lo) {
            return Err(AnalysisError::InvalidParameter {
                name: "f_hi".into(),
                value: f_hi,
                allowed: format!("{f_lo} = f_lo < f_hi < inf"),
            });
        }
        Ok(Self { f_lo, f_hi })
    }

    /// Whether f lies strictly inside the window.
    pub fn contains(&self, f: f64) -> bool {
        self.f_lo < f && f < self.f_hi
    }
}

impl Default for FitWindow {
    fn default() -> Self {
        Self::PAPER
    }
}

impl fmt::Display for FitWindow {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}:{}", self.f_lo, self.f_hi)
    }
}

impl FromStr for FitWindow {
    type Err = AnalysisError;

    /// Parses `LO:HI`, e.g. `0.0005:0.01`.
    fn from_str(text: &str) -> Result<Self> {
        let bad = || AnalysisError::BadWindowSyntax { text: text.into() };
        let (lo, hi) = text.split_once(':').ok_or_else(bad)?;
        let lo: f64 = lo.trim().parse().map_err(|_| bad())?;
        let hi: f64 = hi.trim().parse().map_err(|_| bad())?;
        FitWindow::new(lo, hi)
    }
}

/// Result of fitting log10 S = intercept + alpha log10 f.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct PowerLawFit {
    /// Exponent alpha of S ~ f^alpha (the slope; negative for red spectra), dimensionless.
    pub alpha: f64,
    /// log10 S extrapolated to f = 1 (1/time); S(f) = 10^intercept f^alpha.
    pub intercept: f64,
    /// Standard error of alpha from the residuals, with n_points - 2 degrees of freedom:
    /// sqrt(RSS / (n - 2) / sum (log10 f_i - mean)^2).
    pub alpha_stderr: f64,
    /// Coefficient of determination 1 - RSS/TSS of the log-log line (1 when TSS = 0, i.e. a
    /// perfectly flat spectrum, which the line fits exactly).
    pub r2: f64,
    /// Number of spectrum points inside the window (>= 3).
    pub n_points: usize,
    /// Lower window edge used (exclusive), 1/time.
    pub f_lo: f64,
    /// Upper window edge used (exclusive), 1/time.
    pub f_hi: f64,
}

impl PowerLawFit {
    /// The fitted S at frequency f (1/time): 10^intercept f^alpha.
    pub fn predict(&self, f: f64) -> f64 {
        10f64.powf(self.intercept + self.alpha * f.log10())
    }
}

/// Fits S(f) ~ f^alpha to the points of `spectrum` with window.f_lo < f < window.f_hi.
///
/// Errors with [`AnalysisError::TooFewPoints`] (naming the window and the resolution
/// 1/(n dt)) if fewer than 3 points fall inside, and with [`AnalysisError::NonPositivePower`] if
/// any S in the window is zero or negative.
pub fn fit_power_law(spectrum: &Spectrum, window: FitWindow) -> Result<PowerLawFit> {
    let mut xs = Vec::new();
    let mut ys = Vec::new();
    for (index, (&f, &s)) in spectrum.f.iter().zip(&spectrum.s).enumerate() {
        if !window.contains(f) {
            continue;
        }
        if !(s > 0.0 && s.is_finite()) {
            return Err(AnalysisError::NonPositivePower {
                f,
                s,
                index,
                f_lo: window.f_lo,
                f_hi: window.f_hi,
            });
        }
        xs.push(f.log10());
        ys.push(s.log10());
    }
    let m = xs.len();
    if m < 3 {
        return Err(AnalysisError::TooFewPoints {
            f_lo: window.f_lo,
            f_hi: window.f_hi,
            n_points: m,
            resolution: spectrum.resolution(),
            f_min: spectrum.f.first().copied().unwrap_or(f64::NAN),
            f_max: spectrum.f.last().copied().unwrap_or(f64::NAN),
        });
    }

    // Design matrix [log10 f, 1]; least squares by Householder QR.
    let a = Mat::<f64>::from_fn(m, 2, |i, j| if j == 0 { xs[i] } else { 1.0 });
    let b = Mat::<f64>::from_fn(m, 1, |i, _| ys[i]);
    let sol = a.qr().solve_lstsq(&b);
    let (alpha, intercept) = (sol[(0, 0)], sol[(1, 0)]);

    let mean_x = xs.iter().sum::<f64>() / m as f64;
    let mean_y = ys.iter().sum::<f64>() / m as f64;
    let sxx: f64 = xs.iter().map(|x| (x - mean_x).powi(2)).sum();
    let tss: f64 = ys.iter().map(|y| (y - mean_y).powi(2)).sum();
    let rss: f64 = xs
        .iter()
        .zip(&ys)
        .map(|(x, y)| (y - intercept - alpha * x).powi(2))
        .sum();
    let alpha_stderr = (rss / (m - 2) as f64 / sxx).sqrt();
    let r2 = if tss > 0.0 { 1.0 - rss / tss } else { 1.0 };

    Ok(PowerLawFit {
        alpha,
        intercept,
        alpha_stderr,
        r2,
        n_points: m,
        f_lo: window.f_lo,
        f_hi: window.f_hi,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::analysis::spectrum::tests::normal;
    use crate::analysis::spectrum::{mean_power_spectrum, SpectrumPlan};
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;
    use rustfft::num_complex::Complex;
    use rustfft::FftPlanner;

    fn exact(n: usize, dt: f64, c: f64, a: f64) -> Spectrum {
        let f: Vec<f64> = (1..=n / 2).map(|k| k as f64 / (n as f64 * dt)).collect();
        let s = f.iter().map(|&f| c * f.powf(a)).collect();
        Spectrum {
            f,
            s,
            n_samples: n,
            dt,
            replicas: 1,
        }
    }

    /// On an exact power law S = c f^a the fit returns alpha = a and intercept = log10 c to
    /// 1e-10, with zero residuals (stderr ~ 0, r2 = 1).
    #[test]
    fn exact_power_law() {
        for &(c, a) in &[
            (3.0, -1.0),
            (0.02, -2.0),
            (7.5, -0.37),
            (1.0, 0.0),
            (1e-4, 1.5),
        ] {
            let sp = exact(100_000, 1.0, c, a);
            let fit = fit_power_law(&sp, FitWindow::PAPER).unwrap();
            assert!((fit.alpha - a).abs() < 1e-10, "a={a}: {}", fit.alpha);
            assert!(
                (fit.intercept - c.log10()).abs() < 1e-10,
                "c={c}: {}",
                fit.intercept
            );
            assert!(fit.alpha_stderr < 1e-10);
            assert!((fit.r2 - 1.0).abs() < 1e-10);
            // Points strictly inside 0.0005 < k/1e5 < 0.01: k = 51 ..= 999.
            assert_eq!(fit.n_points, 949);
            assert!(
                (fit.predict(0.003) - c * 0.003f64.powf(a)).abs() < 1e-9 * c * 0.003f64.powf(a)
            );
        }
    }

    /// The slope's standard error equals the textbook sqrt(RSS/(n-2)/Sxx): for the three points
    /// log f = (0, 1, 2), log S = (0, 2, 1) the line is y = 0.5 + 0.5 x, RSS = 1.5, Sxx = 2, so
    /// stderr = sqrt(1.5/1/2) and r2 = 1 - 1.5/2.
    #[test]
    fn stderr_textbook() {
        let sp = Spectrum {
            f: vec![1.0, 10.0, 100.0],
            s: vec![1.0, 100.0, 10.0],
            n_samples: 6,
            dt: 1.0 / 6.0,
            replicas: 1,
        };
        let fit = fit_power_law(&sp, FitWindow::new(0.5, 200.0).unwrap()).unwrap();
        assert!((fit.alpha - 0.5).abs() < 1e-14);
        assert!((fit.intercept - 0.5).abs() < 1e-14);
        assert!((fit.alpha_stderr - 0.75f64.sqrt()).abs() < 1e-14);
        assert!((fit.r2 - 0.25).abs() < 1e-14);
    }

    /// Fewer than 3 points in the window: the message names the window and the resolution
    /// 1/(n dt) = 1/(1000 * 1) = 0.001. Zero power in the window is refused.
    #[test]
    fn window_errors() {
        // n = 1000: f_k = k/1000, k = 1..=9 lie inside, enough for a fit.
        assert_eq!(
            fit_power_law(&exact(1000, 1.0, 1.0, -1.0), FitWindow::PAPER)
                .unwrap()
                .n_points,
            9
        );
        let sp2 = exact(100, 1.0, 1.0, -1.0);
        let e = fit_power_law(&sp2, FitWindow::PAPER)
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("0.0005 < f < 0.01") && e.contains("holds 0 spectrum points"),
            "{e}"
        );
        assert!(e.contains("1/(n dt) = 0.01 "), "{e}");
        let sp3 = exact(250, 1.0, 1.0, -1.0); // f_k = k * 0.004: only 0.004 and 0.008
        let e = fit_power_law(&sp3, FitWindow::PAPER)
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("holds 2 spectrum points") && e.contains("1/(n dt) = 0.004"),
            "{e}"
        );

        let mut sp4 = exact(10_000, 1.0, 1.0, -1.0);
        sp4.s[20] = 0.0;
        let e = fit_power_law(&sp4, FitWindow::PAPER)
            .unwrap_err()
            .to_string();
        assert!(e.contains("bin 20") && e.contains("not positive"), "{e}");
    }

    /// Window parsing: `LO:HI` with 0 <= LO < HI; anything else is refused.
    #[test]
    fn window_parsing() {
        assert_eq!(
            "0.0005:0.01".parse::<FitWindow>().unwrap(),
            FitWindow::PAPER
        );
        assert_eq!(FitWindow::PAPER.to_string(), "0.0005:0.01");
        for bad in ["0.01", "0.01:0.0005", "a:b", "-1:2", "0:inf", "1:1"] {
            assert!(bad.parse::<FitWindow>().is_err(), "{bad}");
        }
    }

    const REPLICAS: usize = 16;
    const N: usize = 1 << 14;
    /// Fit window of the synthetic-noise tests (dt = 1, Nyquist 0.5): 0.005 < f < 0.05, one
    /// decade wide, from two decades below Nyquist up to one decade below it.
    const NOISE_WINDOW: FitWindow = FitWindow {
        f_lo: 0.005,
        f_hi: 0.05,
    };

    fn fit_replicas(reps: &[Vec<f64>]) -> PowerLawFit {
        let sp = mean_power_spectrum(reps, 1.0).unwrap();
        fit_power_law(&sp, NOISE_WINDOW).unwrap()
    }

    /// White noise has a flat expected periodogram: alpha = 0 +- 0.05 (16 replicas of 2^14).
    #[test]
    fn white_noise_alpha_zero() {
        let mut rng = ChaCha8Rng::seed_from_u64(10);
        let reps: Vec<Vec<f64>> = (0..REPLICAS)
            .map(|_| (0..N).map(|_| normal(&mut rng)).collect())
            .collect();
        let fit = fit_replicas(&reps);
        eprintln!("white noise: {fit:?}");
        assert!(fit.alpha.abs() < 0.05, "{fit:?}");
        // Expected level: variance 1 spread over n/2 bins, log10(2/n).
        assert!(
            (fit.intercept - (2.0 / N as f64).log10()).abs() < 0.1,
            "{fit:?}"
        );
    }

    /// A random walk (cumulative sum of white noise) has S ~ 1/(4 sin^2(pi f)) ~ f^-2 at low
    /// f: alpha = -2 +- 0.1.
    #[test]
    fn random_walk_alpha_minus_two() {
        let mut rng = ChaCha8Rng::seed_from_u64(11);
        let reps: Vec<Vec<f64>> = (0..REPLICAS)
            .map(|_| {
                let mut acc = 0.0;
                (0..N)
                    .map(|_| {
                        acc += normal(&mut rng);
                        acc
                    })
                    .collect()
            })
            .collect();
        let fit = fit_replicas(&reps);
        eprintln!("random walk: {fit:?}");
        assert!((fit.alpha + 2.0).abs() < 0.1, "{fit:?}");
    }

    /// Gaussian noise shaped in Fourier space to |X_k|^2 ~ 1/f_k (complex normal coefficients:
    /// uniformly random phases, Rayleigh amplitudes of scale f^-1/2; Hermitian symmetric, real
    /// Nyquist bin; inverse FFT) has S ~ f^-1: alpha = -1 +- 0.05.
    #[test]
    fn pink_noise_alpha_minus_one() {
        let mut rng = ChaCha8Rng::seed_from_u64(12);
        let ifft = FftPlanner::<f64>::new().plan_fft_inverse(N);
        let reps: Vec<Vec<f64>> = (0..REPLICAS)
            .map(|_| {
                let mut buf = vec![Complex::new(0.0, 0.0); N];
                for k in 1..=N / 2 {
                    let scale = (k as f64 / N as f64).powf(-0.5);
                    let c = if k == N / 2 {
                        Complex::new(scale * normal(&mut rng), 0.0)
                    } else {
                        let phase = 2.0 * std::f64::consts::PI * rng.random::<f64>();
                        let amp = scale * (-(1.0 - rng.random::<f64>()).ln()).sqrt();
                        Complex::from_polar(amp, phase)
                    };
                    buf[k] = c;
                    buf[N - k] = c.conj();
                }
                ifft.process(&mut buf);
                // Hermitian input: the imaginary part is rounding only.
                assert!(buf.iter().all(|z| z.im.abs() < 1e-9 * (1.0 + z.re.abs())));
                buf.iter().map(|z| z.re).collect()
            })
            .collect();
        let fit = fit_replicas(&reps);
        eprintln!("1/f noise: {fit:?}");
        assert!((fit.alpha + 1.0).abs() < 0.05, "{fit:?}");
        // Same spectrum through an explicitly reused plan.
        let mut plan = SpectrumPlan::new(N, 1.0).unwrap();
        let sp = plan.mean_spectrum(&reps).unwrap();
        assert_eq!(fit_power_law(&sp, NOISE_WINDOW).unwrap(), fit);
    }
}
