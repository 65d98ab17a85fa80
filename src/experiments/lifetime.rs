//! T_a: the mean avalanche lifetime, an avalanche lasting while k_l (or k_r) > 1 m g d, for
//! several w at H = 20, T = 80. The paper finds T_a about 3 to 4, independent of w. Runs cut by
//! the ends of a series are left out of the mean (as [`crate::analysis::lifetime_stats`] does).
//!
//! Tasks: one pile run per (w, replica), sampled every 0.1 time units; a task keeps only the
//! avalanche runs of k_l and k_r ([`crate::analysis::avalanche_runs`]: side, first sample,
//! length, whether an end of the series cuts it), not the series itself (the paper profile's
//! series would be a million rows per replica, while T_a needs only the runs). Reduction: the
//! lifetimes of the uncut runs pooled over sides and replicas, their mean and standard error.

use super::common::mean_sem;
use super::width_interval_sweep::{config_error, run_sweep, WidthSweep};
use crate::analysis::avalanche_runs;
use crate::experiment::{
    plot, Comparison, Experiment, ExperimentError, ResultDoc, Rule, RunContext, Table,
};
use serde::Deserialize;

/// The experiment.
pub struct Lifetime;

/// Profile parameters (`experiments/lifetime.toml`).
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct Params {
    /// Widths, H, T, replicas per width, warm-up, duration, sample interval (must resolve
    /// lifetimes of a few time units), sleeping.
    #[serde(flatten)]
    sweep: WidthSweep,
    /// Energy threshold of an avalanche [m g d]. Required. Paper: 1.
    threshold: f64,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct PaperValues {
    /// "about 3 to 4" [sqrt(d/g)].
    t_a: [f64; 2],
    /// "T_a independent of w": the largest |T_a(w_max) - T_a(w_min)| that counts [sqrt(d/g)].
    independent_within: f64,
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
    /// 2: tasks keep the avalanche runs instead of the observables.
    fn cache_version(&self) -> u32 {
        2
    }

    fn run(&self, ctx: &mut RunContext) -> Result<(), ExperimentError> {
        let p: Params = ctx.params()?;
        let paper: PaperValues = ctx.paper_values_as()?;
        let sweep = &p.sweep;
        if !(p.threshold.is_finite() && p.threshold >= 0.0) {
            return Err(config_error(
                ctx,
                "threshold",
                format!("{} is not an energy >= 0 [m g d]", p.threshold),
            ));
        }
        let (runs, points) = sweep
            .split()
            .map_err(|m| config_error(ctx, "replicas", m))?;
        let tables = run_sweep(ctx, &runs, &points, |run, seed, resume, grow| {
            avalanche_table(&run.observables_grown(seed, resume, grow)?, p.threshold)
        })?;
        let (mut ta, mut ta_err, mut n_runs, mut n_cut) = (vec![], vec![], vec![], vec![]);
        let mut doc = ResultDoc::new();
        for (k, reps) in tables.iter().enumerate() {
            let mut lifetimes = Vec::new();
            // Each replica's own mean lifetime: the error comes from the replicas, not from the
            // avalanches of one run, which cluster in time.
            let mut per_replica = Vec::new();
            let mut cut = 0;
            for t in reps {
                let first = lifetimes.len();
                for (&len, &c) in t.values("samples")?.iter().zip(t.values("cut")?) {
                    if c != 0.0 {
                        cut += 1;
                    } else {
                        lifetimes.push(len * sweep.sample_dt);
                    }
                }
                if lifetimes.len() > first {
                    per_replica.push(mean_sem(&lifetimes[first..]).0);
                }
            }
            let w = sweep.widths[k];
            let (mean, err) = if per_replica.is_empty() {
                (f64::NAN, f64::NAN)
            } else {
                mean_sem(&per_replica)
            };
            ta.push(mean);
            ta_err.push(err);
            n_runs.push(lifetimes.len() as f64);
            n_cut.push(cut as f64);
            let cmp = if mean.is_finite() {
                Comparison::range(
                    format!("T_a, w = {w}"),
                    "sqrt(d/g)",
                    mean,
                    Some(err),
                    (paper.t_a[0], paper.t_a[1]),
                    "about 3 to 4",
                )
                .from_points([format!("w={w}")])
            } else {
                Comparison::info(format!("T_a, w = {w}"), "sqrt(d/g)", mean)
            };
            doc.compare(cmp.with_note(format!(
                "{} avalanches ({cut} cut by the series ends, left out); mean and error over {} \
                 replica(s)' own mean lifetimes",
                lifetimes.len(),
                per_replica.len()
            )));
            doc.number(format!("T_a_w{w}"), mean);
        }
        let found: Vec<f64> = ta.iter().copied().filter(|t| t.is_finite()).collect();
        let (m, _) = mean_sem(&found);
        let last = ta.len() - 1;
        doc.compare(
            Comparison::claim(
                format!(
                    "T_a(w = {}) - T_a(w = {})",
                    sweep.widths[last], sweep.widths[0]
                ),
                "sqrt(d/g)",
                ta[last] - ta[0],
                Some(ta_err[last].hypot(ta_err[0])),
                "independent of w",
                Rule::near(
                    0.0,
                    paper.independent_within,
                    format!(
                        "T_a independent of w: |T_a(largest w) - T_a(smallest w)| < {}",
                        paper.independent_within
                    ),
                ),
            )
            .from_points([
                format!("w={}", sweep.widths[last]),
                format!("w={}", sweep.widths[0]),
            ])
            .with_note(sweep.note()),
        );
        doc.number("T_a_mean_over_w", m);
        if ta.iter().any(|t| !t.is_finite()) {
            doc.notes
                .push("a width without any complete avalanche has no T_a (NaN)".to_string());
        }
        // NaN cannot go into a table: a width without avalanches shows T_a = 0 there, with 0
        // avalanches beside it.
        let ta_col: Vec<f64> = ta
            .iter()
            .map(|t| if t.is_finite() { *t } else { 0.0 })
            .collect();
        ctx.write_table(
            "lifetime.csv",
            &Table::new()
                .with("w", "d", sweep.widths.clone())
                .with("T_a", "sqrt(d/g)", ta_col.clone())
                .with(
                    "T_a_err",
                    "sqrt(d/g)",
                    super::common::finite_or_zero(&ta_err),
                )
                .with("avalanches", "1", n_runs)
                .with("cut", "1", n_cut),
        )?;
        let svg = plot::scatter_svg(&plot::ScatterPlot {
            title: format!(
                "mean avalanche lifetime T_a (k > {} m g d), H = {}, T = {}",
                p.threshold, sweep.release_height, sweep.feed_interval
            ),
            x: plot::Axis::linear("w [d]"),
            y: plot::Axis::linear("T_a [sqrt(d/g)]"),
            groups: vec![plot::Group {
                label: "T_a".into(),
                x: sweep.widths.clone(),
                y: ta_col,
                y_err: Some(ta_err),
            }],
            h_lines: vec![
                plot::HLine {
                    y: paper.t_a[0],
                    label: Some("paper: about 3 to 4".into()),
                },
                plot::HLine {
                    y: paper.t_a[1],
                    label: None,
                },
            ],
            ..Default::default()
        })?;
        ctx.write_svg("lifetime.svg", svg)?;
        ctx.write_result(&doc)?;
        Ok(())
    }
}

/// The avalanche runs of k_l (side 0) and k_r (side 1) above `threshold` in an observables
/// table: per run its side, first sample index, length in samples and whether an end of the
/// series cuts it (1) or not (0).
fn avalanche_table(series: &Table, threshold: f64) -> Result<Table, ExperimentError> {
    let mut cols: [Vec<f64>; 4] = Default::default();
    for (side, name) in ["k_l", "k_r"].into_iter().enumerate() {
        let runs = avalanche_runs(series.values(name)?, threshold)
            .map_err(|e| ExperimentError::wrap(format!("avalanche runs of {name}"), e))?;
        for r in runs {
            cols[0].push(side as f64);
            cols[1].push(r.start as f64);
            cols[2].push(r.len as f64);
            cols[3].push(if r.is_cut() { 1.0 } else { 0.0 });
        }
    }
    let [side, start, samples, cut] = cols;
    Ok(Table::new()
        .with("side", "", side)
        .with("start", "", start)
        .with("samples", "", samples)
        .with("cut", "", cut))
}
