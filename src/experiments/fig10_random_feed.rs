//! Fig. 10: the power spectrum of x_top when the feed point x_f is drawn uniformly over the table
//! outside the apex zone (-w_e, w_e), at T = 2 and T = 80 (w = 80, H = 100, w_e = 10), and the
//! comparison case of x_f uniform over the whole table. The paper finds S ~ 1/f^2 for both
//! excluded-zone runs (feeding away from the apex destroys the 1/f of fast feeding), and for the
//! whole table 1/f at T = 2 and near 1/f^2 at T = 80.
//!
//! Tasks: one pile run per (case, T, replica), its observables cached as raw data. Reduction:
//! replica-averaged spectra of x_top, a power-law fit over the profile's window, plots with the
//! fits and reference slopes -1 and -2, and the four alphas beside the paper's.

use super::common::{FittedSpectrum, PileRun};
use crate::dem::config::FeedPoint;
use crate::experiment::{
    plot, Comparison, Experiment, ExperimentError, ResultDoc, Rule, RunContext, Table, Task,
};
use serde::Deserialize;

/// The experiment.
pub struct Fig10;

/// Profile parameters (`experiments/fig10_random_feed.toml`).
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct Params {
    /// Table width w [d]. Paper: 80.
    width: f64,
    /// Release height H [d]. Paper: 100.
    release_height: f64,
    /// Half width w_e of the excluded apex zone [d]. Paper: 10.
    exclude_half_width: f64,
    /// Feed intervals T [sqrt(d/g)]. Paper: 2 and 80.
    intervals: Vec<f64>,
    /// Independent replicas per case [1]: one count for every T, or one per entry of
    /// `intervals` (quick spends its replicas on T = 80, where it can decide).
    replicas: Replicas,
    /// Feeding before sampling [sqrt(d/g)].
    warmup: f64,
    /// Sampled time per replica [sqrt(d/g)].
    duration: f64,
    /// Sample interval [sqrt(d/g)].
    sample_dt: f64,
    /// Fit window [f_lo, f_hi] [1/sqrt(d/g)]. Paper: [0.0005, 0.01].
    fit: [f64; 2],
    /// Time step [sqrt(d/g)]; absent: the default (shortest collision / 50).
    #[serde(default)]
    dt: Option<f64>,
    /// Feed intervals T [sqrt(d/g)] at and above which resting grains sleep (a speed-up for slow
    /// feeding that leaves the statistics unchanged, tests/sleep_2d.rs). Absent: never.
    #[serde(default)]
    sleep_from_interval: Option<f64>,
}

/// Replicas per case: one count for all feed intervals, or one per interval.
#[derive(Debug, Deserialize)]
#[serde(untagged)]
enum Replicas {
    All(u64),
    PerInterval(Vec<u64>),
}

impl Replicas {
    /// The count at `intervals[k]`, every count checked (>= 1, one per interval) first.
    fn per_interval(&self, intervals: &[f64]) -> Result<Vec<u64>, String> {
        let counts = match self {
            Replicas::All(n) => vec![*n; intervals.len()],
            Replicas::PerInterval(v) if v.len() == intervals.len() => v.clone(),
            Replicas::PerInterval(v) => {
                return Err(format!(
                    "{} counts for {} intervals: give one count, or one per entry of `intervals`",
                    v.len(),
                    intervals.len()
                ))
            }
        };
        if let Some(n) = counts.iter().find(|&&n| n == 0) {
            return Err(format!("{n}: every count must be >= 1"));
        }
        Ok(counts)
    }
}

/// The paper's verdict range for one case.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct PaperCase {
    /// "excluded" or "whole".
    feed: String,
    /// T [sqrt(d/g)].
    feed_interval: f64,
    /// The exponent a of the paper's "1/f^a" (decided by `Rule::exponent`: alpha within 0.5
    /// of -a).
    exponent: f64,
    /// The paper's words.
    text: String,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct PaperValues {
    /// The paper's table width [d]; cases are compared only for a profile at the paper's w and H.
    width: f64,
    /// The paper's release height [d].
    release_height: f64,
    cases: Vec<PaperCase>,
}

#[derive(Clone, Copy, Debug, PartialEq)]
enum Zone {
    Excluded,
    Whole,
}

impl Zone {
    fn name(self) -> &'static str {
        match self {
            Zone::Excluded => "excluded",
            Zone::Whole => "whole",
        }
    }
}

fn t_label(t: f64) -> String {
    format!("T={t}")
}

impl Experiment for Fig10 {
    fn name(&self) -> &'static str {
        "fig10_random_feed"
    }
    fn target(&self) -> &'static str {
        "fig10"
    }
    fn title(&self) -> &'static str {
        "Fig. 10: spectrum of x_top with feed points uniform outside the apex zone"
    }

    fn run(&self, ctx: &mut RunContext) -> Result<(), ExperimentError> {
        let p: Params = ctx.params()?;
        let paper: PaperValues = ctx.paper_values_as()?;
        let counts = p
            .replicas
            .per_interval(&p.intervals)
            .map_err(|m| super::width_interval_sweep::config_error(ctx, "replicas", m))?;
        // (zone, T, replicas, index of its first table)
        let mut cases = Vec::new();
        let mut first = 0;
        for zone in [Zone::Excluded, Zone::Whole] {
            for (&t, &n) in p.intervals.iter().zip(&counts) {
                cases.push((zone, t, n, first));
                first += n as usize;
            }
        }
        let mut tasks = Vec::new();
        for &(zone, t, replicas, _) in &cases {
            let run = PileRun {
                width: p.width,
                release_height: p.release_height,
                feed_interval: t,
                feed: FeedPoint::Uniform {
                    exclude_half_width: if zone == Zone::Excluded {
                        p.exclude_half_width
                    } else {
                        0.0
                    },
                },
                warmup: p.warmup,
                duration: p.duration,
                sample_dt: p.sample_dt,
                dt: p.dt,
                sleep: p.sleep_from_interval.is_some_and(|t0| t >= t0),
            };
            let size = run.size()?; // a bad profile fails before any task runs
            for r in 0..replicas {
                let point = format!("{}/{}", zone.name(), t_label(t));
                ctx.seed(&point, r);
                tasks.push(Task::with_data(point, r, run.clone()).sized(size));
            }
        }
        let tables = ctx.run_tasks(tasks, |t| t.data.observables(t.seed, t.resume_dir))?;

        let mut spectra_table = Table::new();
        let mut doc = ResultDoc::new();
        let mut fitted = Vec::new();
        for &(zone, t, replicas, first) in &cases {
            let reps = &tables[first..first + replicas as usize];
            let series: Vec<Vec<f64>> = reps
                .iter()
                .map(|tb| tb.values("x_top").map(<[f64]>::to_vec))
                .collect::<Result<_, _>>()?;
            let fs = FittedSpectrum::of(&series, p.sample_dt, p.fit)?;
            let key = format!("{}_T{}", zone.name(), t);
            if spectra_table.columns.is_empty() {
                spectra_table = spectra_table.with("f", "1/sqrt(d/g)", fs.spectrum.f.clone());
            }
            spectra_table =
                spectra_table.with(format!("S_{key}"), "d^2 per bin", fs.spectrum.s.clone());
            doc.number(format!("alpha_{key}"), fs.fit.alpha);
            doc.number(format!("alpha_stderr_{key}"), fs.alpha_err());
            doc.number(format!("r2_{key}"), fs.fit.r2);
            doc.number(format!("fit_points_{key}"), fs.fit.n_points as f64);
            let quantity = format!(
                "alpha of x_top, x_f {} (w_e = {}), T = {t}",
                if zone == Zone::Excluded {
                    "outside the apex zone"
                } else {
                    "over the whole table"
                },
                if zone == Zone::Excluded {
                    p.exclude_half_width
                } else {
                    0.0
                }
            );
            let at_paper_settings =
                p.width == paper.width && p.release_height == paper.release_height;
            let paper_case = paper
                .cases
                .iter()
                .find(|pc| at_paper_settings && pc.feed == zone.name() && pc.feed_interval == t);
            let cmp = match paper_case {
                Some(pc) => Comparison::claim(
                    quantity,
                    "",
                    fs.fit.alpha,
                    Some(fs.alpha_err()),
                    pc.text.clone(),
                    Rule::exponent(pc.exponent),
                )
                .from_points([format!("{}/{}", zone.name(), t_label(t))])
                .with_note(format!(
                    "{} replicas x {} samples, fit {}..{}",
                    replicas,
                    series[0].len(),
                    p.fit[0],
                    p.fit[1]
                )),
                None => Comparison::info(quantity, "", fs.fit.alpha)
                    .with_err(fs.alpha_err())
                    .with_note(format!(
                        "w = {}, H = {}, T = {t}: not a setting the paper reports",
                        p.width, p.release_height
                    )),
            };
            doc.compare(cmp);
            let point = format!("{}/{}", zone.name(), t_label(t));
            if let Some(c) = super::common::steady_state(
                &format!("x_f {}, T = {t}", zone.name()),
                Some(&point),
                reps,
            ) {
                doc.compare(c);
            }
            doc.number(format!("replicas_{key}"), replicas as f64);
            fitted.push((zone, t, fs));
        }
        ctx.write_table("spectra.csv", &spectra_table)?;
        for zone in [Zone::Excluded, Zone::Whole] {
            let mine: Vec<_> = fitted.iter().filter(|(z, _, _)| *z == zone).collect();
            let Some((_, _, first)) = mine.first() else {
                continue;
            };
            let curves = mine
                .iter()
                .enumerate()
                .map(|(k, (_, t, fs))| {
                    fs.curve(&format!("x_top, T = {t}"), Some(10f64.powi(-2 * k as i32)))
                })
                .collect();
            let title = match zone {
                Zone::Excluded => format!(
                    "x_f uniform outside (-{0}, {0}), w = {1}, H = {2}",
                    p.exclude_half_width, p.width, p.release_height
                ),
                Zone::Whole => format!(
                    "x_f uniform over the whole table, w = {}, H = {}",
                    p.width, p.release_height
                ),
            };
            let svg = plot::spectrum_svg(&plot::SpectrumPlot {
                title,
                curves,
                references: vec![first.reference("f^-1", -1.0), first.reference("f^-2", -2.0)],
                ..Default::default()
            })?;
            ctx.write_svg(&format!("spectrum_{}.svg", zone.name()), svg)?;
        }
        doc.number("samples_per_replica", p.duration / p.sample_dt);
        ctx.write_result(&doc)?;
        Ok(())
    }
}
