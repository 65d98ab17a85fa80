//! Fig. 13: f(w), the standard deviation of the numbers of grains on the left and right slopes
//! (N_l: x < -1.5 d, N_r: x > 1.5 d), for w = 20, 40, 80, 160 at H = 20, T = 80 (paper: 2.0e6
//! time units per w). The paper finds f grows with w; T_s = T f(w) (eq. 8) is the time to charge
//! an avalanche, used by Fig. 14.

use super::common::{increasing, mean_sem, width_sweep};
use crate::analysis::fluctuation;
use crate::experiment::{
    plot, Comparison, Experiment, ExperimentError, ResultDoc, RunContext, Table,
};
use serde::Deserialize;

/// The experiment.
pub struct Fig13;

/// Profile parameters (`experiments/fig13_fluctuation.toml`).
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
    /// Sampled time per replica [sqrt(d/g)]. Paper: 2.0e6 in all.
    duration: f64,
    /// Put resting grains to sleep (speed-up for slow feeding). Default false.
    #[serde(default)]
    sleep: bool,
    /// Sample interval [sqrt(d/g)].
    sample_dt: f64,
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
        let (mut f, mut f_err, mut sl, mut sr, mut ml, mut mr) =
            (vec![], vec![], vec![], vec![], vec![], vec![]);
        for reps in &runs {
            let mut per = Vec::new();
            let (mut a, mut b, mut c, mut d) = (0.0, 0.0, 0.0, 0.0);
            for t in reps {
                let fl = fluctuation(t.values("n_l")?, t.values("n_r")?)
                    .map_err(|e| ExperimentError::wrap("f(w)", e))?;
                per.push(fl.f_w);
                a += fl.std_l;
                b += fl.std_r;
                c += fl.mean_l;
                d += fl.mean_r;
            }
            let n = reps.len() as f64;
            let (m, e) = mean_sem(&per);
            f.push(m);
            f_err.push(e);
            sl.push(a / n);
            sr.push(b / n);
            ml.push(c / n);
            mr.push(d / n);
        }
        let table = Table::new()
            .with("w", "d", p.widths.clone())
            .with("f_w", "1", f.clone())
            .with("f_w_err", "1", f_err.clone())
            .with("std_n_l", "1", sl)
            .with("std_n_r", "1", sr)
            .with("mean_n_l", "1", ml)
            .with("mean_n_r", "1", mr);
        ctx.write_table("f_w.csv", &table)?;
        let svg = plot::scatter_svg(&plot::ScatterPlot {
            title: format!("f(w) at H = {}, T = {}", p.release_height, p.feed_interval),
            x: plot::Axis::linear("w [d]"),
            y: plot::Axis::linear("f(w) = std of N_l, N_r (mean of the two)"),
            groups: vec![plot::Group {
                label: "f(w)".into(),
                x: p.widths.clone(),
                y: f.clone(),
                y_err: Some(f_err.clone()),
            }],
            ..Default::default()
        })?;
        ctx.write_svg("f_w.svg", svg)?;
        let mut doc = ResultDoc::new();
        for (k, &w) in p.widths.iter().enumerate() {
            doc.compare(Comparison::info(format!("f(w), w = {w}"), "", f[k]).with_err(f_err[k]));
            doc.number(format!("f_w{w}"), f[k]);
        }
        doc.compare(
            Comparison::trend(
                "f(w) increasing with w",
                "",
                f.last().copied().unwrap_or(0.0) - f[0],
                "grows with w",
                increasing(&f),
            )
            .with_note(format!(
                "{} replicas x {} time units per w",
                p.replicas, p.duration
            )),
        );
        ctx.write_result(&doc)?;
        Ok(())
    }
}
