//! Fig. 13: f(w), the standard deviation of the numbers of grains on the left and right slopes
//! (N_l: x < -1.5 d, N_r: x > 1.5 d), for w = 20, 40, 80, 160 at H = 20, T = 80 (paper: 2.0e6
//! time units per w). The paper finds f grows with w; T_s = T f(w) (eq. 8) is the time to charge
//! an avalanche, used by Fig. 14.

use super::common::{increasing, mean_sem};
use super::width_interval_sweep::{config_error, run_sweep, WidthSweep};
use crate::analysis::fluctuation;
use crate::experiment::{
    plot, Comparison, Experiment, ExperimentError, ResultDoc, Rule, RunContext, Table,
};
use serde::Deserialize;

/// The experiment.
pub struct Fig13;

/// Profile parameters (`experiments/fig13_fluctuation.toml`): the width sweep at T only.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct Params {
    /// Widths, H, T, replicas per width, warm-up, duration (paper: 2.0e6 per w), sample
    /// interval, sleeping.
    #[serde(flatten)]
    sweep: WidthSweep,
}

impl Experiment for Fig13 {
    fn name(&self) -> &'static str {
        "fig13_fluctuation"
    }
    fn target(&self) -> &'static str {
        "fig13"
    }
    fn title(&self) -> &'static str {
        "Fig. 13: f(w), the fluctuation of the grain numbers on the slopes, H = 20, T = 80"
    }

    fn run(&self, ctx: &mut RunContext) -> Result<(), ExperimentError> {
        let p: Params = ctx.params()?;
        let sweep = &p.sweep;
        let (runs, points) = sweep
            .split()
            .map_err(|m| config_error(ctx, "replicas", m))?;
        let tables = run_sweep(ctx, &runs, &points, |run, seed, resume, grow| {
            run.observables_grown(seed, resume, grow)
        })?;
        let f_of = |t: &Table, half: bool| -> Result<_, ExperimentError> {
            let (n_l, n_r) = (t.values("n_l")?, t.values("n_r")?);
            let n = if half {
                n_l.len().div_ceil(2)
            } else {
                n_l.len()
            };
            fluctuation(&n_l[..n], &n_r[..n]).map_err(|e| ExperimentError::wrap("f(w)", e))
        };
        let (mut f, mut f_err, mut f_half) = (vec![], vec![], vec![]);
        let (mut sl, mut sr, mut ml, mut mr) = (vec![], vec![], vec![], vec![]);
        for reps in &tables {
            let mut per = Vec::new();
            let mut per_half = Vec::new();
            let mut sums = [0.0; 4];
            for t in reps {
                let fl = f_of(t, false)?;
                per.push(fl.f_w);
                per_half.push(f_of(t, true)?.f_w);
                for (s, v) in sums
                    .iter_mut()
                    .zip([fl.std_l, fl.std_r, fl.mean_l, fl.mean_r])
                {
                    *s += v;
                }
            }
            let n = reps.len() as f64;
            let (m, e) = mean_sem(&per);
            f.push(m);
            f_err.push(e);
            f_half.push(mean_sem(&per_half).0);
            sl.push(sums[0] / n);
            sr.push(sums[1] / n);
            ml.push(sums[2] / n);
            mr.push(sums[3] / n);
        }
        let table = Table::new()
            .with("w", "d", sweep.widths.clone())
            .with("f_w", "1", f.clone())
            .with("f_w_err", "1", super::common::finite_or_zero(&f_err))
            .with("f_w_first_half", "1", f_half.clone())
            .with(
                "replicas",
                "1",
                sweep.replicas.iter().map(|&r| r as f64).collect(),
            )
            .with("std_n_l", "1", sl)
            .with("std_n_r", "1", sr)
            .with("mean_n_l", "1", ml)
            .with("mean_n_r", "1", mr);
        ctx.write_table("f_w.csv", &table)?;
        let svg = plot::scatter_svg(&plot::ScatterPlot {
            title: format!(
                "f(w) at H = {}, T = {} ({} time units per replica)",
                sweep.release_height, sweep.feed_interval, sweep.duration
            ),
            x: plot::Axis::linear("w [d]"),
            y: plot::Axis::linear("f(w) [grains] = std of N_l, N_r (mean of the two)"),
            groups: vec![
                plot::Group {
                    label: "f(w), whole series".into(),
                    x: sweep.widths.clone(),
                    y: f.clone(),
                    y_err: Some(f_err.clone()),
                },
                plot::Group {
                    label: "first half of each series".into(),
                    x: sweep.widths.clone(),
                    y: f_half.clone(),
                    y_err: None,
                },
            ],
            ..Default::default()
        })?;
        ctx.write_svg("f_w.svg", svg)?;
        let mut doc = ResultDoc::new();
        for (k, &w) in sweep.widths.iter().enumerate() {
            let reps = sweep.replicas[k];
            doc.compare(
                Comparison::info(format!("f(w), w = {w}"), "", f[k])
                    .with_err(f_err[k])
                    .with_note(format!(
                        "{reps} replica(s){}; first half of each series: {:.3}",
                        if reps == 1 {
                            " (no spread: error not known)"
                        } else {
                            ", error: standard error over replicas"
                        },
                        f_half[k]
                    )),
            );
            doc.number(format!("f_w{w}"), f[k]);
            doc.number(format!("f_w{w}_first_half"), f_half[k]);
        }
        if let Some(c) = sweep.largest_minus_smallest(
            "f(w) increasing with w",
            "",
            &f,
            &f_err,
            "grows with w",
            Rule::above(0.0, "f grows with w: f(largest w) - f(smallest w) > 0"),
        ) {
            doc.compare(c.with_note(format!(
                "ours: f at the largest w minus f at the smallest, errors over replicas; f rises \
                 at every step in w: {}; {}",
                increasing(&f),
                sweep.note()
            )));
        }
        for (k, reps) in tables.iter().enumerate() {
            let w = sweep.widths[k];
            if let Some(c) =
                super::common::steady_state(&format!("w = {w}"), Some(&format!("w={w}")), reps)
            {
                doc.compare(c);
            }
        }
        if f.len() >= 2 && sweep.duration < PAPER_DURATION {
            doc.notes.push(format!(
                "f(w) depends on the length of the record (slow fluctuations of N_l, N_r add \
                 variance as the record grows): {} time units here against the paper's {:e}; \
                 compare f_w with f_w_first_half in f_w.csv for the trend with length",
                sweep.duration, PAPER_DURATION
            ));
        }
        ctx.write_result(&doc)?;
        Ok(())
    }
}

/// The paper's record length per w [sqrt(d/g)].
const PAPER_DURATION: f64 = 2.0e6;
