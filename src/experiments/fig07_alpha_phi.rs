//! Fig. 7: the exponent alpha_phi of the spectrum of the apex azimuth phi against the feed
//! interval T on the 3D pile, w = 30, H = 30. The paper finds alpha_phi falls as T grows, the
//! spectrum being 1/f-like at small T, and alpha_phi above the 2D alpha of Fig. 5 (a finite-size
//! and dimension effect, it says).
//!
//! Tasks: one 3D pile run ([`super::pile3d`]) per (T, replica) for the profile's `intervals`;
//! the point at Fig. 6's T (2) is Fig. 6's own runs, read from its hashed task outputs (the same
//! w, H, run length and sampling are required), not recomputed. Reduction: per T the
//! replica-averaged spectrum of phi and its power-law fit over the profile's window; a plot of
//! alpha_phi against T with the fits' standard errors.
//!
//! Fig. 5's 2D alphas are not drawn beside ours: the framework reads another experiment's
//! outputs only as a declared dependency, which would make `make fig7` run the whole of Fig. 5;
//! compare with `reports/<profile>/fig05*/result.toml` by eye.

use super::common::FittedSpectrum;
use super::pile3d::Pile3dRun;
use crate::experiment::{
    plot, Comparison, Experiment, ExperimentError, ResultDoc, RunContext, Table, Task,
};
use serde::Deserialize;

/// The experiment.
pub struct Fig07;

/// Profile parameters (`experiments/fig07_alpha_phi.toml`).
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct Params {
    /// Table diameter w [d]. Paper: 30.
    width: f64,
    /// Release height H above the table [d]. Paper: 30.
    release_height: f64,
    /// Feed intervals T [sqrt(d/g)] run here, besides Fig. 6's T. Paper: T <= 70.
    intervals: Vec<f64>,
    /// Independent replicas per T [1].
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
    /// The paper's w and H: comparisons are made only for a profile at these settings.
    width: f64,
    release_height: f64,
    /// Range of alpha_phi at the smallest T read as the paper's "1/f-like at small T".
    alpha_small_t: [f64; 2],
}

const FIG06: &str = "fig06_angle_spectra";

fn replicas_text(n: u64) -> String {
    format!("{n} replica{}", if n == 1 { "" } else { "s" })
}

impl Experiment for Fig07 {
    fn name(&self) -> &'static str {
        "fig07_alpha_phi"
    }
    fn target(&self) -> &'static str {
        "fig7"
    }
    fn title(&self) -> &'static str {
        "Fig. 7: alpha_phi against T, 3D, w = 30, H = 30"
    }
    fn depends_on(&self) -> &'static [&'static str] {
        &[FIG06]
    }

    fn run(&self, ctx: &mut RunContext) -> Result<(), ExperimentError> {
        let p: Params = ctx.params()?;
        let paper: PaperValues = ctx.paper_values_as()?;
        // Fig. 6's runs, at its T, if they are the same kind of run as ours.
        let r6 = ctx.read_dependency_result(FIG06)?;
        let num = |k: &str| {
            r6.numbers.get(k).copied().ok_or_else(|| {
                ExperimentError::wrap(
                    "fig07 reads fig06",
                    format!("fig06's result.toml has no number `{k}` (rerun fig6)"),
                )
            })
        };
        let (t6, replicas6) = (num("feed_interval")?, num("replicas")? as u64);
        let ours = [
            ("width", p.width),
            ("release_height", p.release_height),
            ("warmup", p.warmup),
            ("duration", p.duration),
            ("sample_dt", p.sample_dt),
            ("sleep", if p.sleep { 1.0 } else { 0.0 }),
            ("freeze", if p.freeze { 1.0 } else { 0.0 }),
        ];
        for (k, v) in ours {
            let theirs = num(k)?;
            if theirs != v {
                return Err(ExperimentError::wrap(
                    "fig07 reads fig06",
                    format!(
                        "fig06 at this profile ran {k} = {theirs}, fig07's profile has {v}: its \
                         T = {t6} runs are fig07's T = {t6} point only if w, H, warmup, duration, \
                         sample_dt, sleep and freeze agree (make the profiles agree)"
                    ),
                ));
            }
        }
        if p.intervals.contains(&t6) {
            return Err(ExperimentError::wrap(
                "fig07 profile",
                format!(
                    "`intervals` must not hold fig06's T = {t6} (its runs are read from fig06)"
                ),
            ));
        }
        let mut f6_tables = Vec::new();
        for r in 0..replicas6 {
            f6_tables
                .push(ctx.read_dependency_table(FIG06, &format!("tasks/T={t6}__rep={r}.csv"))?);
        }

        let mut tasks = Vec::new();
        for &t in &p.intervals {
            let run = Pile3dRun {
                width: p.width,
                release_height: p.release_height,
                feed_interval: t,
                warmup: p.warmup,
                duration: p.duration,
                sample_dt: p.sample_dt,
                dt: p.dt,
                settle_max_time: p.settle_max_time,
                sleep: p.sleep,
                freeze: p.freeze,
            };
            let size = run.size()?;
            for r in 0..p.replicas {
                tasks.push(Task::with_data(format!("T={t}"), r, run.clone()).sized(size));
            }
        }
        let tables = ctx.run_tasks(tasks, |t| t.data.run(t.seed).map(|(table, _)| table))?;

        // Points in ascending T.
        let mut points: Vec<(f64, Vec<Table>, String)> = vec![(
            t6,
            f6_tables,
            format!("{} from fig06", replicas_text(replicas6)),
        )];
        for (k, &t) in p.intervals.iter().enumerate() {
            let reps = tables[k * p.replicas as usize..(k + 1) * p.replicas as usize].to_vec();
            points.push((t, reps, replicas_text(p.replicas)));
        }
        points.sort_by(|a, b| a.0.total_cmp(&b.0));

        let mut doc = ResultDoc::new();
        let (mut ts, mut alphas, mut errs) = (vec![], vec![], vec![]);
        let mut spectra = Table::new();
        let mut curves = Vec::new();
        for (k, (t, reps, source)) in points.iter().enumerate() {
            let phi: Vec<Vec<f64>> = reps
                .iter()
                .map(|tb| tb.values("phi").map(<[f64]>::to_vec))
                .collect::<Result<_, _>>()?;
            let fs = FittedSpectrum::of(&phi, p.sample_dt, p.fit)?;
            if spectra.columns.is_empty() {
                spectra = spectra.with("f", "1/sqrt(d/g)", fs.spectrum.f.clone());
            }
            spectra = spectra.with(
                format!("S_phi_T{t}"),
                "rad^2 per bin",
                fs.spectrum.s.clone(),
            );
            doc.compare(
                Comparison::info(format!("alpha of phi, T = {t}"), "", fs.fit.alpha)
                    .with_err(fs.fit.alpha_stderr)
                    .with_note(format!(
                        "{source} x {} samples, fit {}..{}",
                        phi[0].len(),
                        p.fit[0],
                        p.fit[1]
                    )),
            );
            doc.number(format!("alpha_phi_T{t}"), fs.fit.alpha);
            doc.number(format!("alpha_stderr_phi_T{t}"), fs.fit.alpha_stderr);
            curves.push(fs.curve(&format!("phi, T = {t}"), Some(10f64.powi(-(k as i32)))));
            ts.push(*t);
            alphas.push(fs.fit.alpha);
            errs.push(fs.fit.alpha_stderr);
        }
        ctx.write_table("spectra.csv", &spectra)?;
        ctx.write_table(
            "alpha_phi.csv",
            &Table::new()
                .with("T", "sqrt(d/g)", ts.clone())
                .with("alpha_phi", "1", alphas.clone())
                .with("alpha_stderr", "1", errs.clone()),
        )?;
        let svg = plot::scatter_svg(&plot::ScatterPlot {
            title: format!(
                "3D, w = {}, H = {}: alpha_phi against T",
                p.width, p.release_height
            ),
            x: plot::Axis {
                scale: plot::Scale::Log,
                ..plot::Axis::linear("T [sqrt(d/g)]")
            },
            y: plot::Axis::linear("alpha_phi"),
            groups: vec![plot::Group {
                label: format!("3D, w = {}", p.width),
                x: ts.clone(),
                y: alphas.clone(),
                y_err: Some(errs.clone()),
            }],
            h_lines: vec![
                plot::HLine {
                    y: -1.0,
                    label: Some("1/f".into()),
                },
                plot::HLine {
                    y: -2.0,
                    label: Some("1/f^2".into()),
                },
            ],
            ..Default::default()
        })?;
        ctx.write_svg("alpha_phi.svg", svg)?;
        let svg = plot::spectrum_svg(&plot::SpectrumPlot {
            title: format!(
                "3D, w = {}, H = {}: S(f) of phi (shifted down a decade per T)",
                p.width, p.release_height
            ),
            curves,
            ..Default::default()
        })?;
        ctx.write_svg("spectra.svg", svg)?;

        let at_paper = p.width == paper.width && p.release_height == paper.release_height;
        let n = ts.len();
        let drop = alphas[0] - alphas[n - 1];
        let drop_err = errs[0].hypot(errs[n - 1]);
        let falls = Comparison::trend(
            format!("alpha_phi(T = {}) - alpha_phi(T = {})", ts[0], ts[n - 1]),
            "",
            drop,
            "alpha_phi falls as T grows",
            drop > 2.0 * drop_err,
        )
        .with_err(drop_err)
        .with_note(
            "reproduced if the difference is positive by more than 2 combined standard errors",
        );
        doc.compare(if at_paper {
            falls
        } else {
            Comparison::info(falls.quantity.clone(), "", drop).with_err(drop_err)
        });
        let small = if at_paper {
            Comparison::range(
                format!("alpha_phi at the smallest T = {}", ts[0]),
                "",
                alphas[0],
                Some(errs[0]),
                (paper.alpha_small_t[0], paper.alpha_small_t[1]),
                "1/f-like at small T",
            )
            .with_note(format!(
                "agreement read as alpha in [{}, {}]",
                paper.alpha_small_t[0], paper.alpha_small_t[1]
            ))
        } else {
            Comparison::info(
                format!("alpha_phi at the smallest T = {}", ts[0]),
                "",
                alphas[0],
            )
            .with_err(errs[0])
        };
        doc.compare(small);
        doc.notes.push(
            "The paper's \"alpha_phi > alpha of Fig. 5\" is not checked here: Fig. 5 is not a \
             dependency of Fig. 7 (that would make `make fig7` run all of Fig. 5); compare with \
             fig05's result.toml at the same profile."
                .into(),
        );
        ctx.write_result(&doc)?;
        Ok(())
    }
}
