//! T_a: the mean avalanche lifetime, an avalanche lasting while k_l (or k_r) > 1 m g d, for
//! several w at H = 20, T = 80. The paper finds T_a about 3 to 4, independent of w. Runs cut by
//! the ends of a series are left out of the mean (as [`crate::analysis::lifetime_stats`] does).
//!
//! Tasks: one pile run per (w, replica), sampled every 0.1 time units; a task keeps only the
//! avalanche runs of k_l and k_r ([`crate::analysis::avalanche_runs`]: side, first sample,
//! length, whether an end of the series cuts it), not the series itself (the paper profile's
//! series would be a million rows per replica, while T_a needs only the runs).
//!
//! One rule for an avalanche: a maximal interval with k > 1 m g d on one slope, gaps shorter
//! than [`MERGE_GAP`] closed (an avalanche whose energy dips below the threshold for less than a
//! time unit is one avalanche, whatever the sampling). Reduction: per replica the mean lifetime of
//! its uncut avalanches, then T_a and its error over the replicas (avalanches of one run cluster
//! in time: their spread is not an error). The report shows T_a against the gap closed
//! (`t_a_vs_gap.csv`) and against the sampling interval (`t_a_vs_sampling.csv`: the runs
//! resampled at multiples of the task's interval, exactly as a coarser sampling would have
//! found them), so a reader sees whether T_a converges and how it depends on the rule.

use super::common::mean_sem;
use super::width_interval_sweep::{config_error, run_sweep, WidthSweep};
use crate::analysis::{avalanche_runs, merge_runs, subsample_runs, Run};
use crate::experiment::{
    plot, Comparison, Experiment, ExperimentError, ResultDoc, Rule, RunContext, Table,
};
use serde::Deserialize;

/// The experiment.
pub struct Lifetime;

/// Gaps shorter than this between two runs above the threshold on one slope are closed: one
/// avalanche [sqrt(d/g)]. One time unit is the time scale of a grain's own motion (it falls half
/// a diameter from rest in it), far below the feed interval T = 80.
pub const MERGE_GAP: f64 = 1.0;

/// The gaps closed in the sensitivity table [sqrt(d/g)].
const GAPS: [f64; 5] = [0.0, 0.3, 1.0, 3.0, 10.0];

/// The sampling intervals of the sensitivity table, in multiples of the task's.
const STEPS: [usize; 5] = [1, 2, 5, 10, 20];

/// The lifetimes [sqrt(d/g)] of the uncut avalanches of one task's runs table (`n` samples at
/// `dt`), sampled every `step`-th sample, gaps shorter than `gap` closed.
fn lifetimes(
    table: &Table,
    n: usize,
    dt: f64,
    gap: f64,
    step: usize,
) -> Result<Vec<f64>, ExperimentError> {
    let (side, start, len) = (
        table.values("side")?,
        table.values("start")?,
        table.values("samples")?,
    );
    let coarse_dt = dt * step as f64;
    // Closed when the gap, gap_samples x coarse_dt, is shorter than `gap`.
    let max_gap = ((gap / coarse_dt) - 1e-9).ceil().max(0.0) as usize;
    let mut out = Vec::new();
    for s in [0.0, 1.0] {
        let runs: Vec<Run> = (0..side.len())
            .filter(|&i| side[i] == s)
            .map(|i| {
                let (a, l) = (start[i] as usize, len[i] as usize);
                Run {
                    start: a,
                    len: l,
                    touches_start: a == 0,
                    touches_end: a + l >= n,
                }
            })
            .collect();
        let coarse = subsample_runs(&runs, n, step);
        for r in merge_runs(&coarse, max_gap) {
            if !r.is_cut() {
                out.push(r.lifetime(coarse_dt));
            }
        }
    }
    Ok(out)
}

/// Each replica's own mean lifetime in `reps` under `gap`, `step` (replicas without an
/// uncut avalanche: NaN), and the avalanches counted.
fn per_replica(
    reps: &[Table],
    n: usize,
    dt: f64,
    gap: f64,
    step: usize,
) -> Result<(Vec<f64>, usize), ExperimentError> {
    let mut means = Vec::new();
    let mut count = 0;
    for t in reps {
        let l = lifetimes(t, n, dt, gap, step)?;
        count += l.len();
        means.push(if l.is_empty() {
            f64::NAN
        } else {
            mean_sem(&l).0
        });
    }
    Ok((means, count))
}

/// T_a over replicas (mean and error of the replicas' own means) of `reps` under `gap`, `step`;
/// and the avalanches counted.
fn t_a(
    reps: &[Table],
    n: usize,
    dt: f64,
    gap: f64,
    step: usize,
) -> Result<(f64, f64, usize), ExperimentError> {
    let (means, count) = per_replica(reps, n, dt, gap, step)?;
    let found: Vec<f64> = means.into_iter().filter(|m| m.is_finite()).collect();
    if found.is_empty() {
        return Ok((f64::NAN, f64::NAN, 0));
    }
    let (m, e) = mean_sem(&found);
    Ok((m, e, count))
}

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
        let n = (sweep.duration / sweep.sample_dt).round() as usize;
        let dt = sweep.sample_dt;
        let (mut gap_rows, mut step_rows): (Vec<[f64; 4]>, Vec<[f64; 4]>) = (vec![], vec![]);
        for (k, reps) in tables.iter().enumerate() {
            let w = sweep.widths[k];
            let (mean, err, count) = t_a(reps, n, dt, MERGE_GAP, 1)?;
            let cut: usize = reps
                .iter()
                .map(|t| {
                    t.values("cut")
                        .map(|c| c.iter().filter(|&&c| c != 0.0).count())
                })
                .sum::<Result<usize, _>>()?;
            ta.push(mean);
            ta_err.push(err);
            n_runs.push(count as f64);
            n_cut.push(cut as f64);
            for gap in GAPS {
                let (m, e, _) = t_a(reps, n, dt, gap, 1)?;
                gap_rows.push([w, gap, m, e]);
            }
            for step in STEPS {
                let (m, e, _) = t_a(reps, n, dt, MERGE_GAP, step)?;
                step_rows.push([w, dt * step as f64, m, e]);
            }
            let per_replica_n = reps.len();
            let lifetimes_len = count;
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
                .with_dof(per_replica_n.saturating_sub(1))
            } else {
                Comparison::info(format!("T_a, w = {w}"), "sqrt(d/g)", mean)
            };
            doc.compare(cmp.with_note(format!(
                "{lifetimes_len} avalanches (k > {} m g d, gaps shorter than {MERGE_GAP} closed; \
                 runs cut by the series ends left out); mean and error over {per_replica_n} \
                 replica(s)' own mean lifetimes",
                p.threshold
            )));
            doc.number(format!("T_a_w{w}"), mean);
        }
        let found: Vec<f64> = ta.iter().copied().filter(|t| t.is_finite()).collect();
        let (m, _) = mean_sem(&found);
        let rule = Rule::near(
            0.0,
            paper.independent_within,
            format!(
                "T_a independent of w: |T_a(largest w) - T_a(smallest w)| < {}",
                paper.independent_within
            ),
        );
        let (first, last) = (sweep.widths[0], sweep.widths[sweep.widths.len() - 1]);
        // One width (an artefact check, say) has no width dependence to compare.
        if let Some(c) = sweep.largest_minus_smallest(
            format!("T_a(w = {last}) - T_a(w = {first})"),
            "sqrt(d/g)",
            &ta,
            &ta_err,
            "independent of w",
            rule,
        ) {
            doc.compare(c.with_note(sweep.note()));
        }
        doc.number("T_a_mean_over_w", m);
        doc.notes.push(
            if sweep.sleep {
                "sleeping on: resting grains are put to sleep between feeds, which shortens the \
             avalanches (docs/model.md, I18), so this profile's T_a is not a measurement of the \
             paper's"
            } else {
                "sleeping off: no grain is ever put to sleep (sleeping shortens the avalanches: \
             docs/model.md, I18)"
            }
            .to_string(),
        );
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
        // The paper's "about 3 to 4", drawn on every T_a plot.
        let paper_band: Vec<plot::HLine> = [
            (paper.t_a[0], Some("paper: about 3 to 4")),
            (paper.t_a[1], None),
        ]
        .into_iter()
        .map(|(y, label)| plot::HLine {
            y,
            label: label.map(Into::into),
        })
        .collect();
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
            h_lines: paper_band.clone(),
            ..Default::default()
        })?;
        ctx.write_svg("lifetime.svg", svg)?;
        for (file, rows, x_name, x_label) in [
            ("t_a_vs_gap", &gap_rows, "gap", "gap closed [sqrt(d/g)]"),
            (
                "t_a_vs_sampling",
                &step_rows,
                "sample_dt",
                "sampling interval [sqrt(d/g)]",
            ),
        ] {
            let col = |j: usize| -> Vec<f64> { rows.iter().map(|r| r[j]).collect() };
            ctx.write_table(
                &format!("{file}.csv"),
                &Table::new()
                    .with("w", "d", col(0))
                    .with(x_name, "sqrt(d/g)", col(1))
                    .with("T_a", "sqrt(d/g)", super::common::finite_or_zero(&col(2)))
                    .with(
                        "T_a_err",
                        "sqrt(d/g) (0: not known)",
                        super::common::finite_or_zero(&col(3)),
                    ),
            )?;
            let groups = sweep
                .widths
                .iter()
                .map(|&w| {
                    let mine: Vec<&[f64; 4]> = rows.iter().filter(|r| r[0] == w).collect();
                    plot::Group {
                        label: format!("w = {w}"),
                        x: mine.iter().map(|r| r[1]).collect(),
                        y: mine.iter().map(|r| r[2]).collect(),
                        y_err: Some(mine.iter().map(|r| r[3]).collect()),
                    }
                })
                .collect();
            let svg = plot::scatter_svg(&plot::ScatterPlot {
                title: format!(
                    "T_a against the {} (k > {} m g d; {})",
                    if x_name == "gap" {
                        "gap closed, sampled every task interval"
                    } else {
                        "sampling interval"
                    },
                    p.threshold,
                    if x_name == "gap" {
                        format!("sampled every {dt}")
                    } else {
                        format!("gaps < {MERGE_GAP} closed")
                    }
                ),
                x: plot::Axis::linear(x_label),
                y: plot::Axis::linear("T_a [sqrt(d/g)]"),
                groups,
                connect: true,
                h_lines: paper_band.clone(),
                ..Default::default()
            })?;
            ctx.write_svg(&format!("{file}.svg"), svg)?;
        }
        // Convergence in the sampling interval: T_a at 5x the task's interval against T_a at it,
        // replica by replica (the same avalanches resampled), the error from the replicas'
        // differences.
        for (k, (&w, reps)) in sweep.widths.iter().zip(&tables).enumerate() {
            let (fine, _) = per_replica(reps, n, dt, MERGE_GAP, 1)?;
            let (coarse, _) = per_replica(reps, n, dt, MERGE_GAP, 5)?;
            let diffs: Vec<f64> = fine
                .iter()
                .zip(&coarse)
                .map(|(a, b)| b - a)
                .filter(|d| d.is_finite())
                .collect();
            if diffs.is_empty() {
                continue;
            }
            let (d, e) = mean_sem(&diffs);
            let tol = 0.1 * ta[k].abs();
            doc.compare(
                Comparison::claim(
                    format!("T_a sampled every {} minus every {dt}, w = {w}", 5.0 * dt),
                    "sqrt(d/g)",
                    d,
                    Some(e),
                    "T_a converged in the sampling interval (our rule)",
                    Rule::near(
                        0.0,
                        tol,
                        format!(
                            "converged: |difference| < 10% of T_a ({})",
                            crate::experiment::result::format_number(tol)
                        ),
                    ),
                )
                .as_check()
                .from_points([format!("w={w}")])
                .with_note(format!(
                    "gaps shorter than {MERGE_GAP} closed; T_a = {:.2} at {dt}; error from the \
                     {} replicas' own differences",
                    ta[k],
                    diffs.len()
                )),
            );
        }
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
