//! Fig. 5: the exponent alpha of the x_top spectrum (S ~ f^alpha, fitted as in Fig. 4) against
//! the feed interval T, for w = 20, 40, 80, 160 at H = 20 and T <= 70 (so that the feed frequency
//! 1/T stays above the fit window; checked). The paper finds alpha rising sharply towards -1 as
//! T falls, larger alpha for smaller w, and w = 160 rising less (its low-f part bending away from
//! a power law at small T).
//!
//! Tasks: one pile run per (w, T, replica), the profile listing per w its intervals, replicas and
//! series length. The point Fig. 4 computes (w = 80, T = 2 in the paper; whatever Fig. 4's
//! profile holds, provided its H is ours) is read from Fig. 4's runs instead of recomputed.
//! Reduction, per point: the replica-averaged spectrum and its fit (alpha and the fit's standard
//! error), and every replica's own fit (mean and standard error over replicas: the spread);
//! `alpha.csv`, alpha against T with either error bar, one spectrum plot per w, and the paper's
//! trends (rise as T falls, order in w) decided from our numbers.

use super::common::{mean_sem, FittedSpectrum, PileRun};
use super::fig04_spectra::{self, POINT as FIG04_POINT};
use super::width_interval_sweep::{config_error, run_sweep, SweepPoint, SweepRuns};
use crate::experiment::{
    plot, Comparison, Experiment, ExperimentError, Manifest, ResultDoc, Rule, RunContext, Table,
};
use serde::Deserialize;

/// The experiment.
pub struct Fig05;

/// The name of the experiment whose runs provide one point.
const FIG04: &str = "fig04_spectra";

/// Fewest spectrum frequencies a series must put inside the fit window.
const MIN_FIT_POINTS: usize = 8;

/// Profile parameters (`experiments/fig05_alpha_vs_interval.toml`).
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct Params {
    /// Release height H [d]. Required. Paper: 20 (Fig. 4's H must be the same).
    release_height: f64,
    /// Feeding before sampling [sqrt(d/g)]. Required. With `grow`, the replicas' decorrelation
    /// time after branching from the grown pile.
    warmup: f64,
    /// Grow each (w, T) pile once for this long and branch its replicas from it
    /// ([`SweepRuns::grow`]) [sqrt(d/g)]. Default: none (each replica grows its own).
    #[serde(default)]
    grow: Option<f64>,
    /// Sample interval [sqrt(d/g)]. Required. Fig. 4: 1.
    sample_dt: f64,
    /// Fit window [f_lo, f_hi] [1/sqrt(d/g)]. Required. Paper: [0.0005, 0.01].
    fit: [f64; 2],
    /// Feed intervals T [sqrt(d/g)] at and above which resting grains sleep (measured: ~1.5x
    /// faster at T = 20, ~6x at T = 70; 12% slower at T = 5). Default: never.
    #[serde(default)]
    sleep_from_interval: Option<f64>,
    /// One entry per table width: the curves of the figure. Required.
    curves: Vec<Curve>,
}

/// One curve of the figure: a width and the intervals run at it.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct Curve {
    /// Table width w [d]. Required.
    width: f64,
    /// Feed intervals T [sqrt(d/g)]. Required; each with 1/T above the fit window.
    intervals: Vec<f64>,
    /// Independent replicas at each T [1], >= 1. Required.
    replicas: u64,
    /// Sampled time per replica [sqrt(d/g)]. Required; must put at least 8 frequencies
    /// k / duration inside the fit window.
    duration: f64,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct PaperValues {
    /// The least rise of alpha from a curve's largest T to its smallest that counts as "alpha
    /// rises as T falls"; below it the curve is flat.
    least_rise: f64,
    /// A curve's smallest T counts as "small" at or below this [sqrt(d/g)].
    small_interval: f64,
    /// The widths the paper shows reaching about -1 at small T (w = 160 rises less) [d].
    rising_widths: Vec<f64>,
}

/// One point of the figure with its series.
struct Point {
    width: f64,
    feed_interval: f64,
    /// x_top of each replica.
    series: Vec<Vec<f64>>,
    sample_dt: f64,
    /// Read from Fig. 4's runs.
    from_fig04: bool,
}

/// One fitted point.
struct Alpha {
    width: f64,
    feed_interval: f64,
    /// Fit of the replica-averaged spectrum.
    fit: FittedSpectrum,
    /// Mean and standard error of the replicas' own alphas (error 0 for one replica).
    replica_mean: f64,
    replica_sem: f64,
    replicas: usize,
    samples: usize,
    from_fig04: bool,
}

impl Alpha {
    fn err(&self) -> f64 {
        self.fit.alpha_err()
    }
}

impl Experiment for Fig05 {
    fn name(&self) -> &'static str {
        "fig05_alpha_vs_interval"
    }
    fn target(&self) -> &'static str {
        "fig5"
    }
    fn title(&self) -> &'static str {
        "Fig. 5: alpha of the x_top spectrum against T, one curve per table width w, H = 20"
    }
    fn depends_on(&self) -> &'static [&'static str] {
        &[FIG04]
    }

    fn run(&self, ctx: &mut RunContext) -> Result<(), ExperimentError> {
        let p: Params = ctx.params()?;
        let paper: PaperValues = ctx.paper_values_as()?;
        // Fig. 4's manifest, read under its lock like every dependency file.
        let manifest = ctx.read_dependency_manifest(FIG04)?;
        let bad = |field: &str, message: String| config_error(ctx, field, message);
        crate::analysis::FitWindow::new(p.fit[0], p.fit[1])
            .map_err(|e| bad("fit", e.to_string()))?;
        for (i, c) in p.curves.iter().enumerate() {
            if c.replicas == 0 {
                return Err(bad(&format!("curves[{i}].replicas"), "must be >= 1".into()));
            }
            if c.intervals.is_empty() {
                return Err(bad(
                    &format!("curves[{i}].intervals"),
                    "needs at least one T".into(),
                ));
            }
            for &t in &c.intervals {
                check_point(p.fit, c.width, t, c.duration, p.sample_dt)
                    .map_err(|m| bad(&format!("curves[{i}]"), m))?;
            }
        }

        // Fig. 4's point, from its own record of the config it ran with.
        let f4 = fig04_params(&manifest, ctx.profile().as_str())?;
        if f4.release_height != p.release_height {
            return Err(bad(
                "release_height",
                format!(
                    "{} differs from Fig. 4's H = {} (Fig. 5 reads Fig. 4's runs as one of its \
                     points, so both must use the same H)",
                    p.release_height, f4.release_height
                ),
            ));
        }
        check_point(p.fit, f4.width, f4.feed_interval, f4.duration, f4.sample_dt)
            .map_err(|m| bad("-", format!("Fig. 4's point: {m}")))?;
        if p.curves
            .iter()
            .any(|c| c.width == f4.width && c.intervals.contains(&f4.feed_interval))
        {
            return Err(bad(
                "curves",
                format!(
                    "w = {}, T = {} is Fig. 4's point, read from its runs; do not list it again",
                    f4.width, f4.feed_interval
                ),
            ));
        }
        let mut fig04_series = Vec::new();
        for r in 0..f4.replicas {
            let t =
                ctx.read_dependency_table(FIG04, &format!("tasks/{FIG04_POINT}__rep={r}.csv"))?;
            fig04_series.push(t.values("x_top")?.to_vec());
        }

        // Our own runs.
        let runs = SweepRuns {
            release_height: p.release_height,
            warmup: p.warmup,
            sample_dt: p.sample_dt,
            grow: p.grow,
            dt: None,
        };
        let mut sweep = Vec::new();
        for c in &p.curves {
            for &t in &c.intervals {
                sweep.push(SweepPoint {
                    label: format!("w={}/T={t}", c.width),
                    width: c.width,
                    feed_interval: t,
                    replicas: c.replicas,
                    duration: c.duration,
                    sleep: p.sleep_from_interval.is_some_and(|t0| t >= t0),
                });
            }
        }
        let tables = run_sweep(ctx, &runs, &sweep, |run: &PileRun, seed, resume, grow| {
            run.observables_grown(seed, resume, grow)
        })?;
        let steady: Vec<Comparison> = sweep
            .iter()
            .zip(&tables)
            .filter_map(|(sp, reps)| {
                let label = format!("w = {}, T = {}", sp.width, sp.feed_interval);
                super::common::steady_state(&label, Some(&sp.label), reps)
            })
            .collect();
        let mut points = Vec::new();
        for (sp, reps) in sweep.iter().zip(&tables) {
            points.push(Point {
                width: sp.width,
                feed_interval: sp.feed_interval,
                series: reps
                    .iter()
                    .map(|t| t.values("x_top").map(<[f64]>::to_vec))
                    .collect::<Result<_, _>>()?,
                sample_dt: p.sample_dt,
                from_fig04: false,
            });
        }
        points.push(Point {
            width: f4.width,
            feed_interval: f4.feed_interval,
            series: fig04_series,
            sample_dt: f4.sample_dt,
            from_fig04: true,
        });
        points.sort_by(|a, b| {
            (a.width, a.feed_interval)
                .partial_cmp(&(b.width, b.feed_interval))
                .expect("finite w and T")
        });

        let alphas = points
            .iter()
            .map(|pt| fit_point(pt, p.fit))
            .collect::<Result<Vec<_>, _>>()?;
        write_outputs(ctx, &p, &alphas)?;
        let mut doc = result(&p, &paper, &alphas);
        doc.comparisons.extend(steady);
        ctx.write_result(&doc)?;
        Ok(())
    }
}

/// Checks one (w, T) point against the fit window `fit`: the feed frequency 1/T must lie above
/// the window, and a series of `duration` sampled every `dt` must put at least
/// [`MIN_FIT_POINTS`] frequencies k / duration inside it. The error says which and how to fix it.
fn check_point(fit: [f64; 2], w: f64, t: f64, duration: f64, dt: f64) -> Result<(), String> {
    if !(t > 0.0 && 1.0 / t > fit[1]) {
        return Err(format!(
            "w = {w}, T = {t}: the feed frequency 1/T must lie above the fit window's f_hi = {} \
             (the paper keeps T <= 70 for that)",
            fit[1]
        ));
    }
    let n = (duration / dt).round() as usize;
    let inside = (1..=n / 2)
        .map(|k| k as f64 / (n as f64 * dt))
        .filter(|&f| fit[0] < f && f < fit[1])
        .count();
    if inside < MIN_FIT_POINTS {
        return Err(format!(
            "w = {w}, T = {t}: {duration} time units sampled every {dt} put {inside} frequencies \
             inside the fit window {fit:?}; at least {MIN_FIT_POINTS} are needed (lengthen the \
             series or widen the window)"
        ));
    }
    Ok(())
}

/// Fig. 4's parameters as its manifest records them (its profile table, canonical TOML).
fn fig04_params(
    manifest: &Manifest,
    profile: &str,
) -> Result<fig04_spectra::Params, ExperimentError> {
    let wrap = |e: String| {
        ExperimentError::wrap(
            format!("reading Fig. 4's config from its manifest ({FIG04}/manifest.json)"),
            e,
        )
    };
    let table: toml::Table = manifest
        .config_profile_text
        .parse()
        .map_err(|e: toml::de::Error| wrap(e.to_string()))?;
    let profile_table = table
        .get(profile)
        .cloned()
        .ok_or_else(|| wrap(format!("no [{profile}] table")))?;
    profile_table
        .try_into()
        .map_err(|e: toml::de::Error| wrap(e.to_string()))
}

/// The fits of one point: averaged spectrum, and each replica alone.
fn fit_point(pt: &Point, window: [f64; 2]) -> Result<Alpha, ExperimentError> {
    let fit = FittedSpectrum::of(&pt.series, pt.sample_dt, window)?;
    let own = pt
        .series
        .iter()
        .map(|s| {
            Ok(
                FittedSpectrum::of(std::slice::from_ref(s), pt.sample_dt, window)?
                    .fit
                    .alpha,
            )
        })
        .collect::<Result<Vec<f64>, ExperimentError>>()?;
    let (replica_mean, replica_sem) = mean_sem(&own);
    Ok(Alpha {
        width: pt.width,
        feed_interval: pt.feed_interval,
        fit,
        replica_mean,
        replica_sem,
        replicas: pt.series.len(),
        samples: pt.series[0].len(),
        from_fig04: pt.from_fig04,
    })
}

/// The distinct widths of `alphas`, in order.
fn widths(alphas: &[Alpha]) -> Vec<f64> {
    let mut w: Vec<f64> = alphas.iter().map(|a| a.width).collect();
    w.dedup();
    w
}

fn write_outputs(
    ctx: &mut RunContext,
    p: &Params,
    alphas: &[Alpha],
) -> Result<(), ExperimentError> {
    let col = |f: &dyn Fn(&Alpha) -> f64| alphas.iter().map(f).collect::<Vec<f64>>();
    let table = Table::new()
        .with("w", "d", col(&|a| a.width))
        .with("T", "sqrt(d/g)", col(&|a| a.feed_interval))
        .with("alpha", "", col(&|a| a.fit.fit.alpha))
        .with("alpha_stderr", "", col(&|a| a.err()))
        .with("alpha_replica_mean", "", col(&|a| a.replica_mean))
        .with(
            "alpha_replica_sem",
            "",
            super::common::finite_or_zero(&col(&|a| a.replica_sem)),
        )
        .with("replicas", "1", col(&|a| a.replicas as f64))
        .with("samples", "1", col(&|a| a.samples as f64))
        .with("fit_points", "1", col(&|a| a.fit.fit.n_points as f64))
        .with("r2", "", col(&|a| a.fit.fit.r2))
        .with(
            "from_fig04",
            "",
            col(&|a| f64::from(u8::from(a.from_fig04))),
        );
    ctx.write_table("alpha.csv", &table)?;

    let h_lines = alpha_reference_lines();
    for (file, spread) in [("alpha_vs_T.svg", false), ("alpha_vs_T_replicas.svg", true)] {
        let groups = widths(alphas)
            .into_iter()
            .map(|w| {
                let mine: Vec<&Alpha> = alphas.iter().filter(|a| a.width == w).collect();
                plot::Group {
                    label: format!("w = {w}"),
                    x: mine.iter().map(|a| a.feed_interval).collect(),
                    y: mine
                        .iter()
                        .map(|a| {
                            if spread {
                                a.replica_mean
                            } else {
                                a.fit.fit.alpha
                            }
                        })
                        .collect(),
                    y_err: Some(
                        mine.iter()
                            .map(|a| if spread { a.replica_sem } else { a.err() })
                            .collect(),
                    ),
                }
            })
            .collect();
        let what = if spread {
            "replicas' own fits, spread error bars"
        } else {
            "fit error bars"
        };
        let svg = plot::scatter_svg(&plot::ScatterPlot {
            title: format!(
                "alpha of x_top against T, H = {} ({what})",
                p.release_height
            ),
            x: plot::Axis::log("T [sqrt(d/g)]"),
            y: plot::Axis::linear("alpha [1] (S ~ f^alpha)"),
            groups,
            h_lines: h_lines.clone(),
            ..Default::default()
        })?;
        ctx.write_svg(file, svg)?;
    }
    for w in widths(alphas) {
        let mine: Vec<&Alpha> = alphas.iter().filter(|a| a.width == w).collect();
        let curves = mine
            .iter()
            .enumerate()
            .map(|(k, a)| {
                a.fit.curve(
                    &format!("T = {}", a.feed_interval),
                    Some(10f64.powi(-(k as i32))),
                )
            })
            .collect();
        let first = &mine[0].fit;
        let svg = plot::spectrum_svg(&plot::SpectrumPlot {
            title: format!(
                "w = {w}, H = {}: S(f) of x_top per T (shifted by decades)",
                p.release_height
            ),
            curves,
            references: vec![first.reference("f^-1", -1.0), first.reference("f^-2", -2.0)],
            ..Default::default()
        })?;
        ctx.write_svg(&format!("spectra_w{w}.svg"), svg)?;
    }
    Ok(())
}

/// Horizontal lines at alpha = -1 (1/f) and -2 (1/f^2), for plots of alpha (Fig. 5, Fig. 14).
pub(crate) fn alpha_reference_lines() -> Vec<plot::HLine> {
    [(-1.0, "1/f"), (-2.0, "1/f^2")]
        .into_iter()
        .map(|(y, label)| plot::HLine {
            y,
            label: Some(label.into()),
        })
        .collect()
}

/// The task point of (w, T) in this experiment (Fig. 4's point is priced by its own runs).
fn point_label(a: &Alpha) -> Option<String> {
    (!a.from_fig04).then(|| format!("w={}/T={}", a.width, a.feed_interval))
}

fn result(p: &Params, paper: &PaperValues, alphas: &[Alpha]) -> ResultDoc {
    let mut doc = ResultDoc::new();
    for a in alphas {
        let (w, t) = (a.width, a.feed_interval);
        let source = if a.from_fig04 { "Fig. 4's runs; " } else { "" };
        doc.compare(
            Comparison::info(
                format!("alpha of x_top, w = {w}, T = {t}"),
                "",
                a.fit.fit.alpha,
            )
            .with_err(a.err())
            .with_note(format!(
                "{source}{} replica(s) x {} samples, {} fit points; error: the largest of the \
                 fit's residuals ({:.2}), the periodogram's floor ({:.2}) and the jackknife over \
                 replicas (from 4); replicas' own fits: {:.2} +- {:.2}",
                a.replicas,
                a.samples,
                a.fit.fit.n_points,
                a.fit.fit.alpha_stderr,
                a.fit.alpha_floor,
                a.replica_mean,
                a.replica_sem
            )),
        );
        doc.number(format!("alpha_w{w}_T{t}"), a.fit.fit.alpha);
        doc.number(format!("alpha_stderr_w{w}_T{t}"), a.err());
    }
    // Alpha rises (towards -1) as T falls: per curve, alpha at its smallest T minus at its
    // largest.
    for w in widths(alphas) {
        let mine: Vec<&Alpha> = alphas.iter().filter(|a| a.width == w).collect();
        let (lo, hi) = (mine[0], mine[mine.len() - 1]);
        if mine.len() >= 2 {
            let d = lo.fit.fit.alpha - hi.fit.fit.alpha;
            let e = lo.err().hypot(hi.err());
            doc.compare(
                Comparison::claim(
                    format!(
                        "alpha(T = {}) - alpha(T = {}), w = {w}",
                        lo.feed_interval, hi.feed_interval
                    ),
                    "",
                    d,
                    Some(e),
                    "alpha rises as T falls",
                    Rule::above(
                        paper.least_rise,
                        format!("alpha rises as T falls: rise > {}", paper.least_rise),
                    ),
                )
                .from_points([lo, hi].into_iter().filter_map(point_label)),
            );
            doc.number(format!("rise_w{w}"), d);
        }
        if lo.feed_interval <= paper.small_interval && paper.rising_widths.contains(&w) {
            doc.compare(
                Comparison::claim(
                    format!("alpha at the smallest T (= {}), w = {w}", lo.feed_interval),
                    "",
                    lo.fit.fit.alpha,
                    Some(lo.err()),
                    "towards -1 at small T",
                    Rule::exponent(1.0),
                )
                .from_points(point_label(lo)),
            );
        }
    }
    // Smaller w gives larger alpha: at every T run at two or more widths.
    let mut ts: Vec<f64> = alphas.iter().map(|a| a.feed_interval).collect();
    ts.sort_by(|a, b| a.partial_cmp(b).expect("finite T"));
    ts.dedup();
    for t in ts {
        let at: Vec<&Alpha> = alphas.iter().filter(|a| a.feed_interval == t).collect();
        if at.len() < 2 {
            continue;
        }
        let (small, large) = (at[0], at[at.len() - 1]);
        let d = small.fit.fit.alpha - large.fit.fit.alpha;
        let e = small.err().hypot(large.err());
        doc.compare(
            Comparison::claim(
                format!(
                    "alpha(w = {}) - alpha(w = {}), T = {t}",
                    small.width, large.width
                ),
                "",
                d,
                Some(e),
                "smaller w gives larger alpha",
                Rule::above(0.0, "smaller w gives larger alpha: difference > 0"),
            )
            .from_points([small, large].into_iter().filter_map(point_label)),
        );
    }
    doc.notes.push(format!(
        "fit window {}..{} for every point; sleeping from T = {}; the points marked Fig. 4 are \
         that experiment's runs",
        p.fit[0],
        p.fit[1],
        p.sleep_from_interval
            .map_or("never".to_string(), |t| t.to_string())
    ));
    doc
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The paper's window [0.0005, 0.01]: T = 70 and 80 keep 1/T above it, T = 100 does not;
    /// 2048 samples at dt = 1 put 19 frequencies (k = 2..20) inside, 512 only 5 (k = 1..5).
    #[test]
    fn points_are_checked_against_the_fit_window() {
        let fit = [0.0005, 0.01];
        assert!(check_point(fit, 20.0, 70.0, 2048.0, 1.0).is_ok());
        assert!(check_point(fit, 20.0, 80.0, 2048.0, 1.0).is_ok());
        let e = check_point(fit, 20.0, 100.0, 2048.0, 1.0).unwrap_err();
        assert!(e.contains("feed frequency"), "{e}");
        let e = check_point(fit, 20.0, 2.0, 512.0, 1.0).unwrap_err();
        assert!(e.contains("put 5 frequencies"), "{e}");
        assert!(check_point(fit, 20.0, 2.0, 1024.0, 1.0).is_ok()); // k = 1..10
        assert!(check_point(fit, 20.0, 0.0, 2048.0, 1.0).is_err());
    }

    /// Fig. 4's parameters come back from the canonical profile text its manifest records.
    #[test]
    fn fig04_params_from_manifest_text() {
        let text = "[quick]\nduration = 4096.0\nfeed_interval = 2.0\nfit = [0.0005, 0.01]\n\
                    release_height = 20.0\nreplicas = 2\nsample_dt = 1.0\nwarmup = 300.0\n\
                    width = 80.0\n";
        let table: toml::Table = text.parse().unwrap();
        let p: fig04_spectra::Params = table["quick"].clone().try_into().unwrap();
        assert_eq!((p.width, p.feed_interval, p.replicas), (80.0, 2.0, 2));
        assert_eq!(
            (p.release_height, p.duration, p.sample_dt),
            (20.0, 4096.0, 1.0)
        );
    }
}
