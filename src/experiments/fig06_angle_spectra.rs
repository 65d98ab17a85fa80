//! Fig. 6: the power spectra of the apex azimuth phi = atan2(y_top, x_top) and of the avalanche
//! direction theta = atan2(p_2, p_1) (eq. 7) on the 3D pile, w = 30, H = 30, T = 2. The paper
//! finds both are power laws at low f, agreeing for f <= 0.01 (it shifts theta down to show
//! both).
//!
//! Tasks: one 3D pile run per replica ([`super::pile3d`]; raw observables). Reduction:
//! replica-averaged spectra of phi and theta (the raw angles in (-pi, pi], as the paper defines
//! them), power-law fits over the profile's window, one log-log plot (theta shifted down), and the
//! frequency below which the two spectra agree ([`agreement_frequency`]).

use super::pile3d::Pile3dRun;
use crate::analysis::{log_bin, Spectrum};
use crate::experiment::{
    plot, Comparison, Experiment, ExperimentError, ResultDoc, Rule, RunContext, Table, Task,
};
use serde::Deserialize;

use super::common::FittedSpectrum;

/// The experiment.
pub struct Fig06;

/// Profile parameters (`experiments/fig06_angle_spectra.toml`).
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct Params {
    /// Table diameter w [d]. Paper: 30.
    width: f64,
    /// Release height H above the table [d]. Paper: 30.
    release_height: f64,
    /// Feed interval T [sqrt(d/g)]. Paper: 2.
    feed_interval: f64,
    /// Independent replicas [1].
    replicas: u64,
    /// Feeding before sampling [sqrt(d/g)].
    warmup: f64,
    /// Sampled time per replica [sqrt(d/g)].
    duration: f64,
    /// Sample interval [sqrt(d/g)].
    sample_dt: f64,
    /// Fit window [f_lo, f_hi] [1/sqrt(d/g)]. Paper: [0.0005, 0.01].
    fit: [f64; 2],
    /// Longest settling time of the initial pile [sqrt(d/g)].
    settle_max_time: f64,
    /// Sleeping of resting grains (default thresholds).
    sleep: bool,
    /// Freezing of long-buried grains (default criterion; needs `sleep`).
    freeze: bool,
    /// Time step [sqrt(d/g)]; absent: the default.
    #[serde(default)]
    dt: Option<f64>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct PaperValues {
    /// The paper's w, H, T: comparisons are made only for a profile at these settings.
    width: f64,
    release_height: f64,
    feed_interval: f64,
    /// The paper's "phi and theta agree for f <= 0.01".
    f_agree: f64,
}

/// ln(S_phi / S_theta) averaged over the agreement bins at or below `f_max`, weighted by the
/// bins' periodogram scatter (`two_sigma` holds two of each bin's standard deviations), with its
/// standard error: (mean, error, bins used). NaN if no bin lies at or below `f_max`.
fn mean_log_ratio(f: &[f64], ln_ratio: &[f64], two_sigma: &[f64], f_max: f64) -> (f64, f64, usize) {
    let (mut sw, mut swx, mut n) = (0.0, 0.0, 0);
    for ((&f, &r), &t) in f.iter().zip(ln_ratio).zip(two_sigma) {
        if f <= f_max && r.is_finite() && t > 0.0 {
            let w = (2.0 / t).powi(2);
            sw += w;
            swx += w * r;
            n += 1;
        }
    }
    if n == 0 {
        return (f64::NAN, f64::NAN, 0);
    }
    (swx / sw, sw.sqrt().recip(), n)
}

impl Params {
    fn pile(&self) -> Pile3dRun {
        Pile3dRun {
            width: self.width,
            release_height: self.release_height,
            feed_interval: self.feed_interval,
            warmup: self.warmup,
            duration: self.duration,
            sample_dt: self.sample_dt,
            dt: self.dt,
            settle_max_time: self.settle_max_time,
            sleep: self.sleep,
            freeze: self.freeze,
        }
    }
}

/// Bins per decade of the agreement test.
pub const AGREE_BINS_PER_DECADE: usize = 10;

/// `(f_agree [1/sqrt(d/g)], bin frequencies, ln(S_a/S_b) per bin, 2 sigma per bin)`, the
/// answer of [`agreement_frequency`].
pub type Agreement = (f64, Vec<f64>, Vec<f64>, Vec<f64>);

/// The frequency below which two replica-averaged spectra `a` and `b` (same frequencies, each the
/// mean of `a.replicas` and `b.replicas` periodograms) agree: both are averaged in geometric bins
/// of [`AGREE_BINS_PER_DECADE`] per decade, and a bin agrees when |ln(S_a / S_b)| <= 2 sigma with
/// sigma = sqrt(1/M_a + 1/M_b), M the number of periodogram values averaged into the bin (the
/// bin's frequencies times the replicas): a periodogram value of a stationary series scatters as
/// an exponential variable about its mean, so the log of a mean of M of them has a standard
/// deviation of about 1/sqrt(M). The answer is the upper edge of the last bin of the run of agreeing
/// bins that starts at the lowest frequency (0 if the lowest bin disagrees). Returns (that
/// frequency, the log-binned frequencies, ln(S_a/S_b) per bin, 2 sigma per bin).
pub fn agreement_frequency(a: &Spectrum, b: &Spectrum) -> Result<Agreement, ExperimentError> {
    let wrap = |e| ExperimentError::wrap("agreement of spectra", e);
    if a.f != b.f {
        return Err(ExperimentError::wrap(
            "agreement of spectra",
            "the two spectra have different frequencies",
        ));
    }
    let la = log_bin(a, AGREE_BINS_PER_DECADE).map_err(wrap)?;
    let lb = log_bin(b, AGREE_BINS_PER_DECADE).map_err(wrap)?;
    let f_min = a.f[0];
    let mut f_agree = 0.0;
    let mut running = true;
    let (mut ln_ratio, mut two_sigma) = (Vec::new(), Vec::new());
    for k in 0..la.f.len() {
        let (ma, mb) = (
            (la.counts[k] * a.replicas) as f64,
            (lb.counts[k] * b.replicas) as f64,
        );
        let r = (la.s[k] / lb.s[k]).ln();
        let tol = 2.0 * (1.0 / ma + 1.0 / mb).sqrt();
        ln_ratio.push(r);
        two_sigma.push(tol);
        if running && r.abs() <= tol {
            // Upper edge of this bin: the edges are f_min 10^(i / bins), i counted from f_min.
            let i = ((la.f[k] / f_min).log10() * AGREE_BINS_PER_DECADE as f64 + 1e-9).floor();
            f_agree = f_min * 10f64.powf((i + 1.0) / AGREE_BINS_PER_DECADE as f64);
        } else {
            running = false;
        }
    }
    Ok((f_agree, la.f, ln_ratio, two_sigma))
}

impl Experiment for Fig06 {
    fn name(&self) -> &'static str {
        "fig06_angle_spectra"
    }
    fn target(&self) -> &'static str {
        "fig6"
    }
    fn title(&self) -> &'static str {
        "Fig. 6: spectra of the apex azimuth phi and the avalanche direction theta, 3D, w = 30, \
         H = 30, T = 2"
    }

    fn run(&self, ctx: &mut RunContext) -> Result<(), ExperimentError> {
        let p: Params = ctx.params()?;
        let paper: PaperValues = ctx.paper_values_as()?;
        let pile = p.pile();
        let size = pile.size()?;
        let point = format!("T={}", p.feed_interval);
        let tasks = (0..p.replicas)
            .map(|r| Task::with_data(point.clone(), r, pile.clone()).sized(size))
            .collect();
        let tables = ctx.run_tasks(tasks, |t| {
            t.data.run(t.seed, t.resume_dir).map(|(table, _)| table)
        })?;
        let column = |name: &str| -> Result<Vec<Vec<f64>>, ExperimentError> {
            tables
                .iter()
                .map(|t| t.values(name).map(<[f64]>::to_vec))
                .collect::<Result<_, _>>()
        };
        let (phi, theta) = (column("phi")?, column("theta")?);
        let sp = FittedSpectrum::of(&phi, p.sample_dt, p.fit)?;
        let st = FittedSpectrum::of(&theta, p.sample_dt, p.fit)?;
        let (f_agree, bins_f, ln_ratio, two_sigma) =
            agreement_frequency(&sp.spectrum, &st.spectrum)?;
        ctx.write_table(
            "spectra.csv",
            &Table::new()
                .with("f", "1/sqrt(d/g)", sp.spectrum.f.clone())
                .with("S_phi", "rad^2 per bin", sp.spectrum.s.clone())
                .with("S_theta", "rad^2 per bin", st.spectrum.s.clone()),
        )?;
        ctx.write_table(
            "agreement.csv",
            &Table::new()
                .with("f", "1/sqrt(d/g)", bins_f.clone())
                .with("ln_S_phi_over_S_theta", "1", ln_ratio.clone())
                .with("two_sigma", "1", two_sigma.clone()),
        )?;
        let title = format!(
            "3D, w = {}, H = {}, T = {}: S(f) of phi and of theta",
            p.width, p.release_height, p.feed_interval
        );
        let svg = plot::spectrum_svg(&plot::SpectrumPlot {
            y: plot::Axis::log("S(f) [rad² per frequency bin]"),
            title,
            curves: vec![sp.curve("phi", None), st.curve("theta", Some(1e-2))],
            references: vec![sp.reference("f^-1", -1.0)],
            ..Default::default()
        })?;
        ctx.write_svg("spectra.svg", svg)?;
        let n0 = tables[0].values("t")?.len().min(4096);
        let t0 = tables[0].values("t")?[..n0].to_vec();
        let svg = plot::time_series_svg(&plot::TimeSeriesPlot {
            title: format!("phi and theta, replica 0 (first {} samples)", n0),
            y: plot::Axis::linear("angle [rad]").with_range(-3.3, 3.3),
            series: vec![
                plot::Series {
                    label: "phi (apex)".into(),
                    x: t0.clone(),
                    y: phi[0][..n0].to_vec(),
                },
                plot::Series {
                    label: "theta (avalanche)".into(),
                    x: t0,
                    y: theta[0][..n0].to_vec(),
                },
            ],
            ..Default::default()
        })?;
        ctx.write_svg("phi_theta.svg", svg)?;

        let at_paper = p.width == paper.width
            && p.release_height == paper.release_height
            && p.feed_interval == paper.feed_interval;
        let note = format!(
            "{} replicas x {} samples, fit {}..{}",
            p.replicas,
            phi[0].len(),
            p.fit[0],
            p.fit[1]
        );
        let mut doc = ResultDoc::new();
        let c = if at_paper {
            Comparison::claim(
                "alpha of phi",
                "",
                sp.fit.alpha,
                Some(sp.alpha_err()),
                "power law at low f, 1/f-like at small T (text on Figs. 6, 7)",
                Rule::exponent(1.0),
            )
            .from_points([point.clone()])
            .with_note(note.clone())
        } else {
            Comparison::info("alpha of phi", "", sp.fit.alpha)
                .with_err(sp.alpha_err())
                .with_note(note.clone())
        };
        doc.compare(c);
        doc.compare(
            Comparison::info("alpha of theta", "", st.fit.alpha)
                .with_err(st.alpha_err())
                .with_paper_text("power law at low f")
                .with_note(note.clone()),
        );
        let (ratio, ratio_err, ratio_bins) =
            mean_log_ratio(&bins_f, &ln_ratio, &two_sigma, paper.f_agree);
        if at_paper {
            doc.compare(
                Comparison::claim(
                    format!("mean ln(S_phi / S_theta) for f <= {}", paper.f_agree),
                    "",
                    ratio,
                    Some(ratio_err),
                    format!("agree for f <= {}", paper.f_agree),
                    Rule::near(
                        0.0,
                        std::f64::consts::LN_2,
                        "the spectra agree: within a factor of 2 (|mean ln ratio| < ln 2)",
                    ),
                )
                .from_points([point.clone()])
                .with_note(format!(
                    "{ratio_bins} bins of 1/{AGREE_BINS_PER_DECADE} decade, weighted by their \
                     periodogram scatter (both spectra from the same runs, taken as independent)"
                )),
            );
        }
        doc.compare(
            Comparison::info(
                "frequency below which S_phi and S_theta agree",
                "1/sqrt(d/g)",
                f_agree,
            )
            .with_note(format!(
            "bins of 1/{AGREE_BINS_PER_DECADE} decade agree while |ln(S_phi/S_theta)| <= 2 sigma \
             of the bin's periodogram scatter; 0: the lowest bin disagrees"
        )),
        );
        let awake = tables
            .iter()
            .map(|t| {
                t.values("n_awake")
                    .map(|v| v.iter().sum::<f64>() / v.len() as f64)
            })
            .collect::<Result<Vec<_>, _>>()?;
        let grains = tables
            .iter()
            .map(|t| {
                t.values("n_grains")
                    .map(|v| v.iter().sum::<f64>() / v.len() as f64)
            })
            .collect::<Result<Vec<_>, _>>()?;
        let frozen = tables
            .iter()
            .map(|t| {
                t.values("n_frozen")
                    .map(|v| v.iter().sum::<f64>() / v.len() as f64)
            })
            .collect::<Result<Vec<_>, _>>()?;
        let mean = |v: &[f64]| v.iter().sum::<f64>() / v.len() as f64;
        doc.compare(Comparison::info(
            "mobile grains (mean over samples and replicas)",
            "",
            mean(&grains),
        ));
        doc.compare(
            Comparison::info(
                "fraction of mobile grains awake (integrated)",
                "",
                mean(&awake) / mean(&grains),
            )
            .with_note(format!(
                "sleep = {}, freeze = {}; frozen grains on average: {:.1}",
                p.sleep,
                p.freeze,
                mean(&frozen)
            )),
        );
        doc.number("alpha_phi", sp.fit.alpha);
        doc.number("alpha_stderr_phi", sp.alpha_err());
        doc.number("r2_phi", sp.fit.r2);
        doc.number("alpha_theta", st.fit.alpha);
        doc.number("alpha_stderr_theta", st.alpha_err());
        doc.number("r2_theta", st.fit.r2);
        // In thousandths of 1/sqrt(d/g), so that the goldens' two decimals resolve it.
        doc.number("f_agree_x1000", 1000.0 * f_agree);
        doc.number("mobile_grains", mean(&grains));
        doc.number("awake_fraction", mean(&awake) / mean(&grains));
        doc.number("frozen_mean", mean(&frozen));
        // The run's settings, which Fig. 7 checks before reading these runs as its T = 2 point.
        doc.number("width", p.width);
        doc.number("release_height", p.release_height);
        doc.number("feed_interval", p.feed_interval);
        doc.number("replicas", p.replicas as f64);
        doc.number("warmup", p.warmup);
        doc.number("duration", p.duration);
        doc.number("sample_dt", p.sample_dt);
        doc.number("sleep", if p.sleep { 1.0 } else { 0.0 });
        doc.number("freeze", if p.freeze { 1.0 } else { 0.0 });
        ctx.write_result(&doc)?;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn spectrum(s: Vec<f64>, replicas: usize) -> Spectrum {
        let n = s.len();
        Spectrum {
            f: (1..=n).map(|k| k as f64 / (2 * n) as f64).collect(),
            s,
            n_samples: 2 * n,
            dt: 1.0,
            replicas,
        }
    }

    /// Identical spectra agree up to the top bin's edge; spectra a factor e^3 apart from some
    /// frequency on agree only below it (with 64 replicas, 2 sigma is at most 0.36 in ln).
    #[test]
    fn agreement_stops_where_the_spectra_part() {
        let n = 512;
        let a = spectrum((1..=n).map(|k| 1.0 / k as f64).collect(), 64);
        let (f_all, ..) = agreement_frequency(&a, &a).unwrap();
        assert!(f_all >= a.f[n - 1], "{f_all} < {}", a.f[n - 1]);
        let b = spectrum(
            (1..=n)
                .map(|k| if k < 100 { 1.0 } else { 3f64.exp() } / k as f64)
                .collect(),
            64,
        );
        let (f_part, f, r, tol) = agreement_frequency(&a, &b).unwrap();
        let f_split = a.f[99];
        assert!(
            f_part <= f_split && f_part >= f_split / 10f64.powf(0.2),
            "{f_part} vs split at {f_split}"
        );
        assert_eq!(f.len(), r.len());
        assert!(tol.iter().all(|t| *t > 0.0 && *t <= 0.36));
        let c = spectrum((1..=n).map(|k| 10.0 / k as f64).collect(), 64);
        assert_eq!(agreement_frequency(&a, &c).unwrap().0, 0.0);
    }
}
