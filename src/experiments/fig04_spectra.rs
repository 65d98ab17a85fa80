//! Fig. 4: the power spectra of x_top and of the mode indicator K(t) (eq. 6), w = 80, H = 20,
//! T = 2. The paper finds both are power laws, S ~ f^-0.96, with the same slope at low f (the
//! apex's long-time motion follows the switching of the avalanches between the slopes).
//!
//! Tasks: one pile run per replica (raw observables). Reduction: replica-averaged spectra of
//! x_top and K, fits over the profile's window, one log-log plot (K shifted down), alphas beside
//! -0.96.

use super::common::{k_of, FittedSpectrum, PileRun};
use crate::dem::config::FeedPoint;
use crate::experiment::{
    plot, Comparison, Experiment, ExperimentError, ResultDoc, Rule, RunContext, Task,
    EXPONENT_TOLERANCE,
};
use serde::Deserialize;

/// The experiment.
pub struct Fig04;

/// Profile parameters (`experiments/fig04_spectra.toml`).
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct Params {
    /// Table width w [d]. Paper: 80.
    pub width: f64,
    /// Release height H [d]. Paper: 20.
    pub release_height: f64,
    /// Feed interval T [sqrt(d/g)]. Paper: 2.
    pub feed_interval: f64,
    /// Independent replicas [1].
    pub replicas: u64,
    /// Feeding before sampling [sqrt(d/g)].
    pub warmup: f64,
    /// Sampled time per replica [sqrt(d/g)].
    pub duration: f64,
    /// Sample interval [sqrt(d/g)].
    pub sample_dt: f64,
    /// Fit window [f_lo, f_hi] [1/sqrt(d/g)]. Paper: [0.0005, 0.01].
    pub fit: [f64; 2],
    /// Time step [sqrt(d/g)]; absent: the default.
    #[serde(default)]
    pub dt: Option<f64>,
    /// Grow the pile once for this long and branch the replicas from it, the warm-up being
    /// their decorrelation time ([`PileRun::observables_grown`]) [sqrt(d/g)]. Default: none.
    #[serde(default)]
    pub grow: Option<f64>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct PaperValues {
    /// The paper's w, H, T: comparisons are made only for a profile at these settings.
    width: f64,
    release_height: f64,
    feed_interval: f64,
    /// The paper's exponent for both spectra (its claim: 1/f, decided by `Rule::exponent(1)`).
    alpha: f64,
}

impl Params {
    pub(crate) fn pile(&self) -> PileRun {
        PileRun {
            width: self.width,
            release_height: self.release_height,
            feed_interval: self.feed_interval,
            feed: FeedPoint::Point { x: 0.0 },
            warmup: self.warmup,
            duration: self.duration,
            sample_dt: self.sample_dt,
            dt: self.dt,
            sleep: false,
        }
    }
}

/// The task point name (Fig. 3 reads replica 0's cache by it).
pub(crate) const POINT: &str = "central";

impl Experiment for Fig04 {
    fn name(&self) -> &'static str {
        "fig04_spectra"
    }
    fn target(&self) -> &'static str {
        "fig4"
    }
    fn title(&self) -> &'static str {
        "Fig. 4: spectra of x_top and of the mode indicator K, w = 80, H = 20, T = 2"
    }

    fn run(&self, ctx: &mut RunContext) -> Result<(), ExperimentError> {
        let p: Params = ctx.params()?;
        let paper: PaperValues = ctx.paper_values_as()?;
        let pile = p.pile();
        let size = pile.size()?;
        let tasks = (0..p.replicas)
            .map(|r| {
                ctx.seed(POINT, r);
                Task::with_data(POINT, r, pile.clone()).sized(size)
            })
            .collect();
        let tables = ctx.run_tasks(tasks, |t| {
            t.data.observables_grown(t.seed, t.resume_dir, p.grow)
        })?;
        let x_top: Vec<Vec<f64>> = tables
            .iter()
            .map(|t| t.values("x_top").map(<[f64]>::to_vec))
            .collect::<Result<_, _>>()?;
        let k: Vec<Vec<f64>> = tables.iter().map(k_of).collect::<Result<_, _>>()?;
        let sx = FittedSpectrum::of(&x_top, p.sample_dt, p.fit)?;
        let sk = FittedSpectrum::of(&k, p.sample_dt, p.fit)?;
        ctx.write_table("spectrum_x_top.csv", &sx.table("d^2 per bin"))?;
        ctx.write_table("spectrum_K.csv", &sk.table("1 per bin"))?;
        let svg = plot::spectrum_svg(&plot::SpectrumPlot {
            title: format!(
                "w = {}, H = {}, T = {}: S(f) of x_top and of K",
                p.width, p.release_height, p.feed_interval
            ),
            curves: vec![sx.curve("x_top", None), sk.curve("K", Some(1e-2))],
            references: vec![sx.reference("f^-0.96 (paper)", paper.alpha)],
            y: plot::Axis::log("S(f) [x_top: d², K: 1; per frequency bin]"),
            ..Default::default()
        })?;
        ctx.write_svg("spectra.svg", svg)?;

        let mut doc = ResultDoc::new();
        let at_paper = p.width == paper.width
            && p.release_height == paper.release_height
            && p.feed_interval == paper.feed_interval;
        let note = format!(
            "{} replicas x {} samples, fit {}..{}",
            p.replicas,
            x_top[0].len(),
            p.fit[0],
            p.fit[1]
        );
        for (name, fs) in [("x_top", &sx), ("K", &sk)] {
            let quantity = format!("alpha of {name}");
            let c = if at_paper {
                Comparison::claim(
                    quantity,
                    "",
                    fs.fit.alpha,
                    Some(fs.alpha_err()),
                    format!("{} (1/f)", paper.alpha),
                    Rule::exponent(1.0),
                )
                .from_points([POINT])
            } else {
                Comparison::info(quantity, "", fs.fit.alpha).with_err(fs.alpha_err())
            };
            doc.compare(c.with_note(note.clone()));
            doc.number(format!("alpha_{name}"), fs.fit.alpha);
            doc.number(format!("alpha_stderr_{name}"), fs.alpha_err());
            doc.number(format!("r2_{name}"), fs.fit.r2);
        }
        let diff = sx.fit.alpha - sk.fit.alpha;
        let err = sx.alpha_err().hypot(sk.alpha_err());
        let same = if at_paper {
            Comparison::claim(
                "alpha(x_top) - alpha(K)",
                "",
                diff,
                Some(err),
                "same slope at low f",
                Rule::near(
                    0.0,
                    EXPONENT_TOLERANCE,
                    "same slope: |difference| < 0.5 (half the step from 1/f to 1/f^2)",
                ),
            )
            .from_points([POINT])
            .with_note("errors combined as independent (both from the same runs)")
        } else {
            Comparison::info("alpha(x_top) - alpha(K)", "", diff)
        };
        doc.compare(same);
        let label = format!("w = {}, T = {}", p.width, p.feed_interval);
        if let Some(c) = super::common::steady_state(&label, Some(POINT), &tables) {
            doc.compare(c);
        }
        ctx.write_result(&doc)?;
        Ok(())
    }
}
