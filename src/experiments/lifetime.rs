//! T_a: the mean avalanche lifetime, an avalanche lasting while k_l (or k_r) > 1 m g d, for
//! several w at H = 20, T = 80. The paper finds T_a about 3 to 4, independent of w. Runs cut by
//! the ends of a series are left out of the mean (see [`crate::analysis::lifetime_stats`]).

use super::common::{mean_sem, width_sweep};
use crate::analysis::{lifetime_stats, CutRuns};
use crate::experiment::{
    plot, Comparison, Experiment, ExperimentError, ResultDoc, RunContext, Table,
};
use serde::Deserialize;

/// The experiment.
pub struct Lifetime;

/// Profile parameters (`experiments/lifetime.toml`).
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct Params {
    /// Table widths w [d]. Paper: 20, 40, 80, 160.
    widths: Vec<f64>,
    /// Release height H [d]. Paper: 20.
    release_height: f64,
    /// Feed interval T [sqrt(d/g)]. Paper: 80.
    feed_interval: f64,
    /// Independent replicas per width [1].
    replicas: u64,
    /// Feeding before sampling [sqrt(d/g)].
    warmup: f64,
    /// Sampled time per replica [sqrt(d/g)].
    duration: f64,
    /// Put resting grains to sleep (speed-up for slow feeding). Default false.
    #[serde(default)]
    sleep: bool,
    /// Sample interval [sqrt(d/g)]; must resolve lifetimes of a few time units.
    sample_dt: f64,
    /// Energy threshold of an avalanche [m g d]. Paper: 1.
    threshold: f64,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct PaperValues {
    /// "about 3 to 4".
    t_a: [f64; 2],
}

impl Experiment for Lifetime {
    fn name(&self) -> &'static str {
        "lifetime"
    }
    fn target(&self) -> &'static str {
        "lifetime"
    }
    fn title(&self) -> &'static str {
        "T_a: mean avalanche lifetime against w, H = 20, T = 80"
    }

    fn run(&self, ctx: &mut RunContext) -> Result<(), ExperimentError> {
        let p: Params = ctx.params()?;
        let paper: PaperValues = ctx.paper_values_as()?;
        let runs = width_sweep(
            ctx,
            &p.widths,
            p.release_height,
            p.feed_interval,
            p.replicas,
            p.warmup,
            p.duration,
            p.sample_dt,
            p.sleep,
        )?;
        let (mut ta, mut ta_err, mut n_runs) = (vec![], vec![], vec![]);
        let mut doc = ResultDoc::new();
        for (k, reps) in runs.iter().enumerate() {
            let mut series = Vec::new();
            for t in reps {
                series.push(t.values("k_l")?.to_vec());
                series.push(t.values("k_r")?.to_vec());
            }
            let st = lifetime_stats(&series, p.sample_dt, p.threshold, CutRuns::Exclude)
                .map_err(|e| ExperimentError::wrap("lifetimes", e))?;
            let mean = st.mean_lifetime.unwrap_or(f64::NAN);
            ta.push(mean);
            ta_err.push(st.stderr.unwrap_or(0.0));
            n_runs.push(st.n_runs as f64);
            let w = p.widths[k];
            let cmp = if mean.is_finite() {
                Comparison::range(
                    format!("T_a, w = {w}"),
                    "sqrt(d/g)",
                    mean,
                    st.stderr,
                    (paper.t_a[0], paper.t_a[1]),
                    "about 3 to 4",
                )
            } else {
                Comparison::info(format!("T_a, w = {w}"), "sqrt(d/g)", mean)
            };
            doc.compare(cmp.with_note(format!(
                "{} avalanches ({} cut by the series ends, left out)",
                st.n_runs, st.n_cut
            )));
            doc.number(format!("T_a_w{w}"), mean);
        }
        let (m, _) = mean_sem(&ta);
        let spread = ta.iter().cloned().fold(f64::MIN, f64::max)
            - ta.iter().cloned().fold(f64::MAX, f64::min);
        let err = ta_err.iter().cloned().fold(0.0, f64::max);
        doc.compare(
            Comparison::trend(
                "max - min of T_a over w",
                "sqrt(d/g)",
                spread,
                "independent of w",
                spread <= (3.0 * err).max(0.1 * m),
            )
            .with_note("reproduced if the spread is within 3 standard errors or 10% of the mean"),
        );
        ctx.write_table(
            "lifetime.csv",
            &Table::new()
                .with("w", "d", p.widths.clone())
                .with("T_a", "sqrt(d/g)", ta.clone())
                .with("T_a_err", "sqrt(d/g)", ta_err.clone())
                .with("avalanches", "1", n_runs),
        )?;
        let svg = plot::scatter_svg(&plot::ScatterPlot {
            title: format!(
                "mean avalanche lifetime T_a (k > {} m g d), H = {}, T = {}",
                p.threshold, p.release_height, p.feed_interval
            ),
            x: plot::Axis::linear("w [d]"),
            y: plot::Axis::linear("T_a [sqrt(d/g)]"),
            groups: vec![plot::Group {
                label: "T_a".into(),
                x: p.widths.clone(),
                y: ta,
                y_err: Some(ta_err),
            }],
            ..Default::default()
        })?;
        ctx.write_svg("lifetime.svg", svg)?;
        ctx.write_result(&doc)?;
        Ok(())
    }
}
