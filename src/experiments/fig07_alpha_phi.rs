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
//! Fig. 5's 2D alphas (its `alpha.csv` at the same profile, a declared dependency: `make fig7`
//! runs Fig. 5 first if its outputs are missing or stale) are drawn beside ours, and the paper's
//! "alpha_phi > alpha of Fig. 5" is checked at the T both have: per such T, alpha_phi minus the
//! mean of Fig. 5's alphas over its widths, averaged over those T.

use super::common::FittedSpectrum;
use super::pile3d::Pile3dRun;
use crate::experiment::{
    plot, Comparison, Experiment, ExperimentError, ResultDoc, Rule, RunContext, Table, Task,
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
    /// The least fall of alpha_phi from the smallest T to the largest that counts as "alpha_phi
    /// falls as T grows" (as Fig. 5's rise); "1/f-like at small T" is `Rule::exponent(1)`.
    least_fall: f64,
}

const FIG06: &str = "fig06_angle_spectra";
const FIG05: &str = "fig05_alpha_vs_interval";

/// alpha_phi against Fig. 5's 2D alphas at the T both have.
struct Against2d {
    /// The common T [sqrt(d/g)].
    t: Vec<f64>,
    /// alpha_phi at those T.
    alpha_3d: Vec<f64>,
    /// Fig. 5's alphas at those T, averaged over its widths.
    alpha_2d: Vec<f64>,
    /// Fig. 5's widths at those T [1].
    widths: Vec<f64>,
    /// alpha_phi - alpha_2d.
    diff: Vec<f64>,
    /// Standard error of `diff` (the fits' errors combined; the 2D mean's as sqrt(sum e^2) / n).
    diff_err: Vec<f64>,
}

/// Pairs our (T, alpha_phi, stderr) with Fig. 5's rows (w, T, alpha, stderr) at equal T.
fn against_2d(ts: &[f64], alphas: &[f64], errs: &[f64], fig5: &[[f64; 4]]) -> Against2d {
    let mut out = Against2d {
        t: vec![],
        alpha_3d: vec![],
        alpha_2d: vec![],
        widths: vec![],
        diff: vec![],
        diff_err: vec![],
    };
    for k in 0..ts.len() {
        let rows: Vec<&[f64; 4]> = fig5.iter().filter(|r| r[1] == ts[k]).collect();
        if rows.is_empty() {
            continue;
        }
        let n = rows.len() as f64;
        let mean = rows.iter().map(|r| r[2]).sum::<f64>() / n;
        let err = rows.iter().map(|r| r[3] * r[3]).sum::<f64>().sqrt() / n;
        out.t.push(ts[k]);
        out.alpha_3d.push(alphas[k]);
        out.alpha_2d.push(mean);
        out.widths.push(n);
        out.diff.push(alphas[k] - mean);
        out.diff_err.push(errs[k].hypot(err));
    }
    out
}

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
        &[FIG05, FIG06]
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
        let tables = ctx.run_tasks(tasks, |t| {
            t.data.run(t.seed, t.resume_dir).map(|(table, _)| table)
        })?;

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
                    .with_err(fs.alpha_err())
                    .with_note(format!(
                        "{source} x {} samples, fit {}..{}",
                        phi[0].len(),
                        p.fit[0],
                        p.fit[1]
                    )),
            );
            doc.number(format!("alpha_phi_T{t}"), fs.fit.alpha);
            doc.number(format!("alpha_stderr_phi_T{t}"), fs.alpha_err());
            curves.push(fs.curve(&format!("phi, T = {t}"), Some(10f64.powi(-(k as i32)))));
            ts.push(*t);
            alphas.push(fs.fit.alpha);
            errs.push(fs.alpha_err());
        }
        ctx.write_table("spectra.csv", &spectra)?;
        ctx.write_table(
            "alpha_phi.csv",
            &Table::new()
                .with("T", "sqrt(d/g)", ts.clone())
                .with("alpha_phi", "1", alphas.clone())
                .with("alpha_stderr", "1", errs.clone()),
        )?;
        // Fig. 5's 2D alphas, one group per width.
        let a5 = ctx.read_dependency_table(FIG05, "alpha.csv")?;
        let fig5: Vec<[f64; 4]> = {
            let (w, t, a, e) = (
                a5.values("w")?,
                a5.values("T")?,
                a5.values("alpha")?,
                a5.values("alpha_stderr")?,
            );
            (0..w.len()).map(|i| [w[i], t[i], a[i], e[i]]).collect()
        };
        let mut groups = vec![plot::Group {
            label: format!("3D, w = {} (alpha_phi)", p.width),
            x: ts.clone(),
            y: alphas.clone(),
            y_err: Some(errs.clone()),
        }];
        let mut widths5: Vec<f64> = fig5.iter().map(|r| r[0]).collect();
        widths5.sort_by(f64::total_cmp);
        widths5.dedup();
        for w in widths5 {
            let rows: Vec<&[f64; 4]> = fig5.iter().filter(|r| r[0] == w).collect();
            groups.push(plot::Group {
                label: format!("2D, w = {w} (Fig. 5)"),
                x: rows.iter().map(|r| r[1]).collect(),
                y: rows.iter().map(|r| r[2]).collect(),
                y_err: Some(rows.iter().map(|r| r[3]).collect()),
            });
        }
        let vs = against_2d(&ts, &alphas, &errs, &fig5);
        ctx.write_table(
            "alpha_phi_vs_2d.csv",
            &Table::new()
                .with("T", "sqrt(d/g)", vs.t.clone())
                .with("alpha_phi", "1", vs.alpha_3d.clone())
                .with("alpha_2d_mean", "1", vs.alpha_2d.clone())
                .with("widths_2d", "1", vs.widths.clone())
                .with("difference", "1", vs.diff.clone())
                .with("difference_stderr", "1", vs.diff_err.clone()),
        )?;
        let svg = plot::scatter_svg(&plot::ScatterPlot {
            title: format!(
                "alpha_phi (3D, w = {}, H = {}) and Fig. 5's alpha against T",
                p.width, p.release_height
            ),
            x: plot::Axis {
                scale: plot::Scale::Log,
                ..plot::Axis::linear("T [sqrt(d/g)]")
            },
            y: plot::Axis::linear("alpha [1] (S ~ f^alpha)"),
            groups,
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
            y: plot::Axis::log("S(f) [rad² per frequency bin]"),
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
        let own = |t: f64| (t != t6).then(|| format!("T={t}"));
        let falls = Comparison::claim(
            format!("alpha_phi(T = {}) - alpha_phi(T = {})", ts[0], ts[n - 1]),
            "",
            drop,
            Some(drop_err),
            "alpha_phi falls as T grows",
            Rule::above(
                paper.least_fall,
                format!("alpha_phi falls as T grows: fall > {}", paper.least_fall),
            ),
        )
        .from_points([ts[0], ts[n - 1]].into_iter().filter_map(own));
        doc.compare(if at_paper {
            falls
        } else {
            Comparison::info(falls.quantity.clone(), "", drop).with_err(drop_err)
        });
        let small = if at_paper {
            Comparison::claim(
                format!("alpha_phi at the smallest T = {}", ts[0]),
                "",
                alphas[0],
                Some(errs[0]),
                "1/f-like at small T",
                Rule::exponent(1.0),
            )
            .from_points(own(ts[0]))
        } else {
            Comparison::info(
                format!("alpha_phi at the smallest T = {}", ts[0]),
                "",
                alphas[0],
            )
            .with_err(errs[0])
        };
        doc.compare(small);
        if vs.t.is_empty() {
            doc.notes.push(
                "The paper's \"alpha_phi > alpha of Fig. 5\" is not checked: Fig. 5 has none of \
                 our T at this profile."
                    .into(),
            );
        } else {
            let m = vs.t.len() as f64;
            let mean = vs.diff.iter().sum::<f64>() / m;
            let err = vs.diff_err.iter().map(|e| e * e).sum::<f64>().sqrt() / m;
            let per_t: Vec<String> = (0..vs.t.len())
                .map(|k| {
                    format!(
                        "T = {}: {:.2} vs {:.2} ({} w)",
                        vs.t[k], vs.alpha_3d[k], vs.alpha_2d[k], vs.widths[k]
                    )
                })
                .collect();
            let quantity = "alpha_phi - alpha of Fig. 5 (mean over the common T)";
            let c = if at_paper {
                Comparison::claim(
                    quantity,
                    "",
                    mean,
                    Some(err),
                    "alpha_phi > alpha of Fig. 5",
                    Rule::above(0.0, "alpha_phi > alpha of Fig. 5: mean difference > 0"),
                )
                .from_points(vs.t.iter().filter_map(|&t| own(t)))
            } else {
                Comparison::info(quantity, "", mean).with_err(err)
            };
            doc.compare(c.with_note(format!(
                "per T, alpha_phi vs the mean of Fig. 5's alphas over its widths (Fig. 5: 2D, H = 20, its own fit \
                 window): {}",
                per_t.join("; ")
            )));
            doc.number("alpha_phi_minus_2d", mean);
            doc.number("alpha_phi_minus_2d_stderr", err);
        }
        ctx.write_result(&doc)?;
        Ok(())
    }
}
