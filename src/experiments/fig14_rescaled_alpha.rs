//! Fig. 14: the alphas of Fig. 5 against T_s / T_a = T f(w) / T_a (eq. 8: T_s is the time to
//! charge an avalanche, T_a the mean avalanche lifetime), for w = 20, 40, 80, 160 at H = 20. The
//! paper finds that the curves for different w collapse onto one ("alpha is a function of
//! T_s/T_a").
//!
//! No simulation: alpha is read from Fig. 5's `alpha.csv`, f(w) from Fig. 13's `f_w.csv` and T_a
//! from the T_a experiment's `lifetime.csv` (their hashed outputs at the same profile, as Fig. 3
//! reads Fig. 4's). How well the curves collapse is measured by the spread of alpha between
//! curves at equal x ([`crate::analysis::collapse_spread`]: root mean square of the differences
//! between each point and the other curves interpolated in log x, beside the noise floor their
//! fit errors give), once with x = T (Fig. 5) and once with x = T_s / T_a.

use super::fig05_alpha_vs_interval::alpha_reference_lines;
use crate::analysis::{collapse_spread, CollapseSpread, CurvePoints};
use crate::experiment::{
    plot, Comparison, Experiment, ExperimentError, ResultDoc, Rule, RunContext, Table,
};
use serde::Deserialize;

/// The experiment.
pub struct Fig14;

const FIG05: &str = "fig05_alpha_vs_interval";
const FIG13: &str = "fig13_fluctuation";
const LIFETIME: &str = "lifetime";

/// Which T_a divides T_s.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "snake_case")]
enum TaChoice {
    /// Each width's own T_a.
    PerWidth,
    /// The mean of T_a over the widths (the paper: T_a does not depend on w).
    MeanOverWidths,
}

/// Profile parameters (`experiments/fig14_rescaled_alpha.toml`).
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct Params {
    /// Which T_a the plot and the verdict use: "per_width" or "mean_over_widths". Required. The
    /// other is reported beside it.
    t_a: TaChoice,
}

/// One width's curve: Fig. 5's points and the width's f(w) and T_a.
struct WidthCurve {
    width: f64,
    t: Vec<f64>,
    alpha: Vec<f64>,
    alpha_err: Vec<f64>,
    f_w: f64,
    t_a: f64,
}

/// The largest spread after / spread before rescaling that counts as a collapse: rescaling must
/// remove at least half the spread between the curves.
const COLLAPSE_RATIO: f64 = 0.5;

impl Experiment for Fig14 {
    fn name(&self) -> &'static str {
        "fig14_rescaled_alpha"
    }
    fn target(&self) -> &'static str {
        "fig14"
    }
    fn title(&self) -> &'static str {
        "Fig. 14: alpha against T_s/T_a = T f(w)/T_a, one curve per table width w, H = 20"
    }
    fn depends_on(&self) -> &'static [&'static str] {
        &[FIG05, FIG13, LIFETIME]
    }

    fn run(&self, ctx: &mut RunContext) -> Result<(), ExperimentError> {
        let p: Params = ctx.params()?;
        let alphas = ctx.read_dependency_table(FIG05, "alpha.csv")?;
        let f_table = ctx.read_dependency_table(FIG13, "f_w.csv")?;
        let ta_table = ctx.read_dependency_table(LIFETIME, "lifetime.csv")?;
        let lookup = |table: &Table, dep: &str, file: &str, col: &str, w: f64| {
            let ws = table.values("w")?;
            let k = ws.iter().position(|&x| x == w).ok_or_else(|| {
                ExperimentError::MissingDependency {
                    experiment: ctx.name().to_string(),
                    dependency: dep.to_string(),
                    profile: ctx.profile().to_string(),
                    path: ctx.dependency_dir(dep).join(file),
                    reason: format!(
                        "Fig. 5 has w = {w} but {file} has only w = {ws:?}; the three \
                         experiments' profiles must cover the same widths"
                    ),
                }
            })?;
            Ok::<_, ExperimentError>((k, table.values(col)?[k]))
        };

        let (ws, ts) = (alphas.values("w")?, alphas.values("T")?);
        let (al, al_err) = (alphas.values("alpha")?, alphas.values("alpha_stderr")?);
        let mut curves: Vec<WidthCurve> = Vec::new();
        for k in 0..ws.len() {
            if curves.last().is_none_or(|c| c.width != ws[k]) {
                let (_, f_w) = lookup(&f_table, FIG13, "f_w.csv", "f_w", ws[k])?;
                let (j, t_a) = lookup(&ta_table, LIFETIME, "lifetime.csv", "T_a", ws[k])?;
                if ta_table.values("avalanches")?[j] < 1.0 || f_w.is_nan() || f_w <= 0.0 {
                    return Err(ExperimentError::MissingDependency {
                        experiment: ctx.name().to_string(),
                        dependency: if f_w > 0.0 { LIFETIME } else { FIG13 }.to_string(),
                        profile: ctx.profile().to_string(),
                        path: ctx.dependency_dir(LIFETIME).join("lifetime.csv"),
                        reason: format!(
                            "w = {}: T_s/T_a needs f(w) > 0 (got {f_w}) and at least one \
                             complete avalanche for T_a",
                            ws[k]
                        ),
                    });
                }
                curves.push(WidthCurve {
                    width: ws[k],
                    t: vec![],
                    alpha: vec![],
                    alpha_err: vec![],
                    f_w,
                    t_a,
                });
            }
            let c = curves.last_mut().expect("pushed above");
            c.t.push(ts[k]);
            c.alpha.push(al[k]);
            c.alpha_err.push(al_err[k]);
        }
        let t_a_mean = curves.iter().map(|c| c.t_a).sum::<f64>() / curves.len() as f64;
        let divisor = |c: &WidthCurve, choice: TaChoice| match choice {
            TaChoice::PerWidth => c.t_a,
            TaChoice::MeanOverWidths => t_a_mean,
        };
        let rescaled = |choice: TaChoice| -> Vec<Vec<f64>> {
            curves
                .iter()
                .map(|c| c.t.iter().map(|t| t * c.f_w / divisor(c, choice)).collect())
                .collect()
        };
        let spread = |xs: &[Vec<f64>]| -> Result<CollapseSpread, ExperimentError> {
            let pts: Vec<CurvePoints> = curves
                .iter()
                .zip(xs)
                .map(|(c, x)| CurvePoints {
                    x,
                    y: &c.alpha,
                    y_err: &c.alpha_err,
                })
                .collect();
            collapse_spread(&pts).map_err(|e| ExperimentError::wrap("collapse spread", e))
        };
        let x_before: Vec<Vec<f64>> = curves.iter().map(|c| c.t.clone()).collect();
        let other = match p.t_a {
            TaChoice::PerWidth => TaChoice::MeanOverWidths,
            TaChoice::MeanOverWidths => TaChoice::PerWidth,
        };
        let x_after = rescaled(p.t_a);
        let before = spread(&x_before)?;
        let after = spread(&x_after)?;
        let after_other = spread(&rescaled(other))?;

        // Outputs.
        let mut table = Table::new();
        let mut cols: [Vec<f64>; 7] = Default::default();
        for (c, x) in curves.iter().zip(&x_after) {
            for k in 0..c.t.len() {
                for (col, v) in cols.iter_mut().zip([
                    c.width,
                    c.t[k],
                    c.f_w,
                    divisor(c, p.t_a),
                    x[k],
                    c.alpha[k],
                    c.alpha_err[k],
                ]) {
                    col.push(v);
                }
            }
        }
        for (col, (name, unit)) in cols.into_iter().zip([
            ("w", "d"),
            ("T", "sqrt(d/g)"),
            ("f_w", "1"),
            ("T_a", "sqrt(d/g)"),
            ("T_s_over_T_a", ""),
            ("alpha", ""),
            ("alpha_stderr", ""),
        ]) {
            table = table.with(name, unit, col);
        }
        ctx.write_table("rescaled.csv", &table)?;
        let groups = |xs: &[Vec<f64>]| -> Vec<plot::Group> {
            curves
                .iter()
                .zip(xs)
                .map(|(c, x)| plot::Group {
                    label: format!("w = {}", c.width),
                    x: x.clone(),
                    y: c.alpha.clone(),
                    y_err: Some(c.alpha_err.clone()),
                })
                .collect()
        };
        let h_lines = alpha_reference_lines();
        let ta_text = match p.t_a {
            TaChoice::PerWidth => "T_a of each w",
            TaChoice::MeanOverWidths => "T_a averaged over w",
        };
        for (file, title, axis, xs) in [
            (
                "alpha_vs_Ts_over_Ta.svg",
                format!("alpha of x_top against T_s/T_a = T f(w)/T_a ({ta_text})"),
                "T_s/T_a = T f(w)/T_a",
                &x_after,
            ),
            (
                "alpha_vs_T.svg",
                "alpha of x_top against T (Fig. 5), before rescaling".to_string(),
                "T [sqrt(d/g)]",
                &x_before,
            ),
        ] {
            let svg = plot::scatter_svg(&plot::ScatterPlot {
                title,
                x: plot::Axis::log(axis),
                y: plot::Axis::linear("alpha [1] (S ~ f^alpha)"),
                groups: groups(xs),
                h_lines: h_lines.clone(),
                ..Default::default()
            })?;
            ctx.write_svg(file, svg)?;
        }

        let mut doc = ResultDoc::new();
        let nan = f64::NAN;
        let describe = |s: &CollapseSpread| {
            format!(
                "{} differences; noise floor from the fit errors {}",
                s.n_pairs,
                s.noise_rms.map_or("n/a".into(), |v| format!("{v:.3}"))
            )
        };
        for (label, s) in [
            ("x = T (before rescaling)", &before),
            ("x = T_s/T_a (after)", &after),
        ] {
            doc.compare(
                Comparison::info(
                    format!("spread of alpha between curves at equal x, {label}"),
                    "",
                    s.rms.unwrap_or(nan),
                )
                .with_note(describe(s)),
            );
        }
        let collapse = match (before.rms, after.rms) {
            (Some(b), Some(a)) if b > 0.0 => {
                let (ratio, err) = ratio_with_error(a, after.n_pairs, b, before.n_pairs);
                Comparison::claim(
                    "spread after / spread before rescaling",
                    "",
                    ratio,
                    Some(err),
                    "the curves for different w collapse",
                    Rule::below(
                        COLLAPSE_RATIO,
                        format!(
                            "the curves collapse: rescaling removes at least half the spread \
                             (ratio < {COLLAPSE_RATIO})"
                        ),
                    ),
                )
                .with_note(format!(
                    "each spread a root mean square of n differences, counted from both curves \
                     of a pair: relative error ~ 1/sqrt(n); before {b:.3} ({}), after {a:.3} ({})",
                    describe(&before),
                    describe(&after)
                ))
            }
            _ => Comparison::info("spread after / spread before rescaling", "", nan).with_note(
                "not measurable: the curves do not overlap in x (before or after), so there \
                 is nothing to compare at equal x",
            ),
        };
        doc.compare(collapse);
        doc.compare(
            Comparison::info(
                format!(
                    "spread at equal x, T_s/T_a with {}",
                    match other {
                        TaChoice::PerWidth => "T_a of each w",
                        TaChoice::MeanOverWidths =>
                            "T_a averaged over w (= x proportional to T f(w))",
                    }
                ),
                "",
                after_other.rms.unwrap_or(nan),
            )
            .with_note(describe(&after_other)),
        );
        for c in &curves {
            doc.number(format!("f_w{}", c.width), c.f_w);
            doc.number(format!("T_a_w{}", c.width), c.t_a);
        }
        for (name, s) in [
            ("before", &before),
            ("after", &after),
            ("after_other_t_a", &after_other),
        ] {
            if let Some(v) = s.rms {
                doc.number(format!("spread_{name}"), v);
            }
            if let Some(v) = s.noise_rms {
                doc.number(format!("noise_{name}"), v);
            }
            doc.number(format!("pairs_{name}"), s.n_pairs as f64);
        }
        doc.notes.push(
            "x carries the uncertainties of f(w) and T_a too; the noise floor counts only the \
             fit errors of alpha"
                .to_string(),
        );
        // Whether the T_a runs put resting grains to sleep (it shortens the avalanches), as the
        // lifetime result says.
        let ta_doc = ctx.read_dependency_result(LIFETIME)?;
        if let Some(sleeping) = ta_doc.notes.iter().find(|n| n.starts_with("sleeping ")) {
            doc.notes
                .push(format!("T_a from the lifetime runs, {sleeping}"));
        }
        ctx.write_result(&doc)?;
        Ok(())
    }
}

/// The ratio `a / b` of two root-mean-square spreads over `n_a` and `n_b` differences, and its
/// standard error. Each difference is counted from both curves of its pair, so about n / 2 are
/// independent; the root mean square of m independent normal differences has relative error
/// 1 / sqrt(2 m), i.e. 1 / sqrt(n) here, and the two relative errors add in quadrature.
fn ratio_with_error(a: f64, n_a: usize, b: f64, n_b: usize) -> (f64, f64) {
    let ratio = a / b;
    let rel = (1.0 / n_a as f64 + 1.0 / n_b as f64).sqrt();
    (ratio, ratio * rel)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Equal spreads over 16 and 22 differences: ratio 1 with error sqrt(1/16 + 1/22) = 0.33;
    /// so a ratio of 0.3 (0.3 + 2 x 0.1 < 1) would count as a collapse, 0.9 would not.
    #[test]
    fn ratio_error_from_the_number_of_differences() {
        let (r, e) = ratio_with_error(0.5, 16, 0.5, 22);
        assert_eq!(r, 1.0);
        assert!((e - (1.0f64 / 16.0 + 1.0 / 22.0).sqrt()).abs() < 1e-15);
        let (r, e) = ratio_with_error(0.3, 16, 1.0, 22);
        assert!(r + 2.0 * e < 1.0);
        let (r, e) = ratio_with_error(0.9, 16, 1.0, 22);
        assert!(r + 2.0 * e >= 1.0);
    }
}
