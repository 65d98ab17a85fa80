//! Fig. 3: the x_top time series, w = 80, H = 20, T = 2: the paper shows frequent apex jumps
//! (avalanches at small T). The series is replica 0 of Fig. 4's runs (the same setting), read
//! from that experiment's hashed outputs rather than recomputed.

use super::fig04_spectra::POINT;
use crate::experiment::{
    plot, Comparison, Experiment, ExperimentError, ResultDoc, RunContext, Table,
};
use serde::Deserialize;

/// The experiment.
pub struct Fig03;

/// Profile parameters (`experiments/fig03_apex_series.toml`).
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct Params {
    /// Length of the plotted stretch from the start of the series [sqrt(d/g)].
    window: f64,
    /// A jump is a change of x_top between consecutive samples larger than this [d].
    jump: f64,
}

impl Experiment for Fig03 {
    fn name(&self) -> &'static str {
        "fig03_apex_series"
    }
    fn target(&self) -> &'static str {
        "fig3"
    }
    fn title(&self) -> &'static str {
        "Fig. 3: apex position x_top against time, w = 80, H = 20, T = 2"
    }
    fn depends_on(&self) -> &'static [&'static str] {
        &["fig04_spectra"]
    }

    fn run(&self, ctx: &mut RunContext) -> Result<(), ExperimentError> {
        let p: Params = ctx.params()?;
        let source =
            ctx.read_dependency_table("fig04_spectra", &format!("tasks/{POINT}__rep=0.csv"))?;
        let t = source.values("t")?;
        let x = source.values("x_top")?;
        let n = t
            .iter()
            .take_while(|&&ti| ti <= p.window)
            .count()
            .max(2)
            .min(t.len());
        let series = Table::new().with("t", "sqrt(d/g)", t[..n].to_vec()).with(
            "x_top",
            "d",
            x[..n].to_vec(),
        );
        ctx.write_table("x_top.csv", &series)?;
        let svg = plot::time_series_svg(&plot::TimeSeriesPlot {
            title: "x_top, w = 80, H = 20, T = 2 (replica 0 of Fig. 4)".into(),
            y: plot::Axis::linear("x_top [d]"),
            series: vec![plot::Series {
                label: "x_top".into(),
                x: t[..n].to_vec(),
                y: x[..n].to_vec(),
            }],
            h_lines: vec![plot::HLine {
                y: 0.0,
                label: None,
            }],
            ..Default::default()
        })?;
        ctx.write_svg("x_top.svg", svg)?;

        let jumps = x
            .windows(2)
            .filter(|w| (w[1] - w[0]).abs() > p.jump)
            .count();
        let span = t[t.len() - 1] - t[0];
        let rate = 1000.0 * jumps as f64 / span;
        let (mean, var) = crate::analysis::mean_and_population_variance(x);
        let std = var.sqrt();
        let mut doc = ResultDoc::new();
        doc.compare(
            Comparison::info(
                format!(
                    "apex jumps (|dx_top| > {} d between samples) per 1000 time units",
                    p.jump
                ),
                "1/(1000 sqrt(d/g))",
                rate,
            )
            .with_paper_text("frequent apex jumps")
            .with_note(format!(
                "{jumps} jumps in {span:.0} time units; the paper gives no number"
            )),
        );
        doc.compare(Comparison::info("std of x_top", "d", std));
        doc.number("jumps_per_1000", rate);
        doc.number("x_top_mean", mean);
        doc.number("x_top_std", std);
        ctx.write_result(&doc)?;
        Ok(())
    }
}
