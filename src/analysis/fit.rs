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

/// The variance of the natural log of the mean of `m` independent unit exponential variables,
/// which is the trigamma function psi'(m) = pi^2/6 - sum_{k=1}^{m-1} 1/k^2 (for m = 1, pi^2/6 =
/// 1.645; for large m about 1/m). A periodogram ordinate of a Gaussian series is S(f) times a
/// unit exponential, so this is the scatter of ln S for an average of m replicas' periodograms.
pub fn log_mean_exponential_variance(m: usize) -> f64 {
    let m = m.max(1);
    let tail: f64 = (1..m).map(|k| 1.0 / (k as f64 * k as f64)).sum();
    std::f64::consts::PI.powi(2) / 6.0 - tail
}

/// The periodogram's noise floor on the fitted alpha of `spectrum` (an average of
/// `spectrum.replicas` periodograms) over `window`: the standard deviation of log10 S at each
/// frequency, sqrt(psi'(M)) / ln 10 ([`log_mean_exponential_variance`]), over the spread of the
/// fitted log10 f, sqrt(sum (log10 f_i - mean)^2). This is the least error an ordinary least-squares
/// slope through independent ordinates can have, whatever its residuals happen to be; for one
/// replica of 1024 samples in the paper's window (k = 1..10) it is 0.58. Errors as
/// [`fit_power_law`] does if the window holds fewer than 3 frequencies.
pub fn alpha_noise_floor(spectrum: &Spectrum, window: FitWindow) -> Result<f64> {
    let xs: Vec<f64> = spectrum
        .f
        .iter()
        .copied()
        .filter(|&f| window.contains(f))
        .map(f64::log10)
        .collect();
    if xs.len() < 3 {
        return Err(AnalysisError::TooFewPoints {
            f_lo: window.f_lo,
            f_hi: window.f_hi,
            n_points: xs.len(),
            resolution: spectrum.resolution(),
            f_min: spectrum.f.first().copied().unwrap_or(f64::NAN),
            f_max: spectrum.f.last().copied().unwrap_or(f64::NAN),
        });
    }
    let mean = xs.iter().sum::<f64>() / xs.len() as f64;
    let sxx: f64 = xs.iter().map(|x| (x - mean).powi(2)).sum();
    let sd_log10 =
        log_mean_exponential_variance(spectrum.replicas).sqrt() / std::f64::consts::LN_10;
    Ok(sd_log10 / sxx.sqrt())
}

/// The jackknife standard error over replicas of the alpha fitted to their averaged spectrum:
/// with alpha_(i) the fit of the average without replica i, sqrt((M-1)/M sum (alpha_(i) -
/// mean)^2). `spectra` are the replicas' own spectra (equal frequencies). `None` for fewer than 4
/// replicas, where the jackknife says little.
pub fn alpha_jackknife(spectra: &[Spectrum], window: FitWindow) -> Result<Option<f64>> {
    let m = spectra.len();
    if m < 4 {
        return Ok(None);
    }
    let bins = spectra[0].s.len();
    let mut total = vec![0.0; bins];
    for sp in spectra {
        for (t, s) in total.iter_mut().zip(&sp.s) {
            *t += s;
        }
    }
    let mut alphas = Vec::with_capacity(m);
    for sp in spectra {
        let s = total
            .iter()
            .zip(&sp.s)
            .map(|(t, s)| (t - s) / (m - 1) as f64)
            .collect();
        let without = Spectrum {
            s,
            replicas: m - 1,
            ..sp.clone()
        };
        alphas.push(fit_power_law(&without, window)?.alpha);
    }
    let mean = alphas.iter().sum::<f64>() / m as f64;
    let ss: f64 = alphas.iter().map(|a| (a - mean).powi(2)).sum();
    Ok(Some(((m - 1) as f64 / m as f64 * ss).sqrt()))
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

    /// Gaussian series of `n` samples whose expected periodogram is f^a at every Fourier
    /// frequency (complex normal coefficients, Hermitian, inverse FFT): each ordinate is exactly
    /// f^a times a unit exponential, the model the error floor assumes.
    fn power_law_series(
        rng: &mut ChaCha8Rng,
        n: usize,
        a: f64,
        ifft: &dyn rustfft::Fft<f64>,
    ) -> Vec<f64> {
        let mut buf = vec![Complex::new(0.0, 0.0); n];
        for k in 1..=n / 2 {
            let scale = (k as f64 / n as f64).powf(0.5 * a);
            let c = if k == n / 2 {
                Complex::new(scale * normal(rng), 0.0)
            } else {
                Complex::new(scale * normal(rng), scale * normal(rng))
            };
            buf[k] = c;
            buf[n - k] = c.conj();
        }
        ifft.process(&mut buf);
        buf.iter().map(|z| z.re).collect()
    }

    /// The error the experiments report for a fitted alpha (the largest of the residuals' standard
    /// error, the periodogram's floor and, from 4 replicas, the jackknife over replicas) gives
    /// +- 2 sigma intervals that hold the true exponent in 90-99% of trials, for 1, 4 and 16
    /// replicas and 9 to 40 fitted frequencies (the honest-verdicts issue's test). The floor alone
    /// is below the truth's spread by nothing: its coverage is checked to be near 95% too, and the
    /// residual standard error alone (what was reported before) is shown to under-cover with 9
    /// points and one replica.
    #[test]
    fn two_sigma_intervals_cover_the_true_exponent() {
        let n = 1024;
        let ifft = FftPlanner::<f64>::new().plan_fft_inverse(n);
        let mut plan = SpectrumPlan::new(n, 1.0).unwrap();
        let mut rng = ChaCha8Rng::seed_from_u64(31);
        let trials = 400;
        for &replicas in &[1usize, 4, 16] {
            for &k_max in &[9usize, 20, 40] {
                // k = 1 ..= k_max inside the window.
                let window =
                    FitWindow::new(0.5 / n as f64, (k_max as f64 + 0.5) / n as f64).unwrap();
                let truth = -1.0 - 0.5 * ((replicas + k_max) % 3) as f64; // -1, -1.5, -2
                let (mut covered, mut floor_covered, mut resid_covered) = (0, 0, 0);
                for _ in 0..trials {
                    let reps: Vec<Vec<f64>> = (0..replicas)
                        .map(|_| power_law_series(&mut rng, n, truth, ifft.as_ref()))
                        .collect();
                    let mean = plan.mean_spectrum(&reps).unwrap();
                    let fit = fit_power_law(&mean, window).unwrap();
                    assert_eq!(fit.n_points, k_max);
                    let floor = alpha_noise_floor(&mean, window).unwrap();
                    let own: Vec<Spectrum> =
                        reps.iter().map(|r| plan.spectrum(r).unwrap()).collect();
                    let jk = alpha_jackknife(&own, window).unwrap();
                    assert_eq!(jk.is_some(), replicas >= 4);
                    let err = fit.alpha_stderr.max(floor).max(jk.unwrap_or(0.0));
                    let miss = (fit.alpha - truth).abs();
                    covered += usize::from(miss <= 2.0 * err);
                    floor_covered += usize::from(miss <= 2.0 * floor);
                    resid_covered += usize::from(miss <= 2.0 * fit.alpha_stderr);
                }
                let share = covered as f64 / trials as f64;
                let floor_share = floor_covered as f64 / trials as f64;
                let resid_share = resid_covered as f64 / trials as f64;
                eprintln!(
                    "M = {replicas}, {k_max} frequencies, alpha = {truth}: reported {share:.3}, \
                     floor {floor_share:.3}, residuals {resid_share:.3}"
                );
                assert!(
                    (0.90..=0.99).contains(&share),
                    "M = {replicas}, k = {k_max}: {share}"
                );
                assert!((0.91..=0.98).contains(&floor_share), "floor: {floor_share}");
                if replicas == 1 && k_max == 9 {
                    assert!(resid_share < share, "residuals {resid_share} vs {share}");
                }
            }
        }
    }

    /// The floor's defining numbers: psi'(1) = pi^2/6, psi'(2) = pi^2/6 - 1, ~1/m for large m;
    /// one replica of 1024 samples with k = 1..10 in the window gives 0.58 (the figure the
    /// honest-verdicts issue quotes for Fig. 6).
    #[test]
    fn noise_floor_numbers() {
        let p = std::f64::consts::PI.powi(2) / 6.0;
        assert!((log_mean_exponential_variance(1) - p).abs() < 1e-15);
        assert!((log_mean_exponential_variance(2) - (p - 1.0)).abs() < 1e-15);
        let v = log_mean_exponential_variance(1000);
        assert!((v * 1000.0 - 1.0).abs() < 2e-3, "{v}");
        let sp = exact(1024, 1.0, 1.0, -1.0);
        let floor = alpha_noise_floor(&sp, FitWindow::PAPER).unwrap();
        assert!((floor - 0.584).abs() < 0.002, "{floor}");
        let four = Spectrum { replicas: 4, ..sp };
        let f4 = alpha_noise_floor(&four, FitWindow::PAPER).unwrap();
        assert!((f4 / floor - (log_mean_exponential_variance(4) / p).sqrt()).abs() < 1e-12);
    }
}
