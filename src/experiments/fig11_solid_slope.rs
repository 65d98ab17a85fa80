//! Fig. 11: k_l against time at T = 5, H = 20 on a wide table (w = 160). The paper: k_l is small
//! on average and stays at zero for long spells, a solid-like slope, where Fig. 12's narrow table
//! (w = 20) swings far more. Runs and reduces as [`super::slope_state`]; reads Fig. 12's numbers
//! (a cheap run) and compares the two slopes.

use super::slope_state::run_slope;
use crate::experiment::{Comparison, Experiment, ExperimentError, Rule, RunContext};

/// Fig. 11: k_l at w = 160.
pub struct Fig11;

impl Experiment for Fig11 {
    fn name(&self) -> &'static str {
        "fig11_solid_slope"
    }
    fn target(&self) -> &'static str {
        "fig11"
    }
    fn title(&self) -> &'static str {
        "Fig. 11: k_l against time on a wide table, w = 160, H = 20, T = 5"
    }
    fn depends_on(&self) -> &'static [&'static str] {
        &["fig12_fluid_slope"]
    }

    fn run(&self, ctx: &mut RunContext) -> Result<(), ExperimentError> {
        let (p, paper, ours, mut doc) = run_slope(ctx, "Fig. 11")?;
        let narrow = ctx.read_dependency_result("fig12_fluid_slope")?;
        let num = |name: &str| {
            narrow.numbers.get(name).copied().ok_or_else(|| {
                ExperimentError::wrap(
                    "fig12_fluid_slope result",
                    format!("no number `{name}` in its result.toml"),
                )
            })
        };
        let (zero20, std20, w20) = (num("zero_fraction")?, num("k_l_std")?, num("width")?);
        let (mean20, median20) = (num("k_l_mean")?, num("k_l_median")?);
        // Errors of fig12's numbers (NaN if its result predates them: undecided).
        let err = |name: &str| narrow.numbers.get(name).copied().unwrap_or(f64::NAN);
        let (zero20_err, mean20_err, std20_err) = (
            err("zero_fraction_err"),
            err("k_l_mean_err"),
            err("k_l_std_err"),
        );
        let point = format!("w={}", p.width);
        let mean_ratio = ours.mean / mean20;
        let mean_ratio_err = mean_ratio * (ours.mean_err / ours.mean).hypot(mean20_err / mean20);
        doc.compare(
            Comparison::claim(
                format!(
                    "mean of k_l: Fig. 11 (w = {}) over Fig. 12 (w = {w20})",
                    p.width
                ),
                "",
                mean_ratio,
                Some(mean_ratio_err),
                "Fig. 11: k_l small on average",
                Rule::below(1.0, "k_l smaller on average on the wide table: ratio < 1"),
            )
            .from_points([point.clone()])
            .with_note(format!(
                "mean {:.4} (w = {}) and {mean20:.4} (w = {w20}); medians {:.4} and \
                 {median20:.4}; block errors of both",
                ours.mean, p.width, ours.median
            )),
        );
        let ratio = std20 / ours.std;
        let ratio_err = ratio * (std20_err / std20).hypot(ours.std_err / ours.std);
        let far = paper.far_larger_ratio.unwrap_or(2.0);
        doc.compare(
            Comparison::claim(
                format!(
                    "std of k_l: Fig. 12 (w = {w20}) over Fig. 11 (w = {})",
                    p.width
                ),
                "",
                ratio,
                Some(ratio_err),
                "Fig. 12: far larger swings than Fig. 11",
                Rule::above(
                    far,
                    format!("far larger swings on the narrow table: std ratio >= {far}"),
                ),
            )
            .from_points([point.clone()])
            .with_note(format!(
                "std {:.4} (w = {w20}) and {:.4} (w = {})",
                std20, ours.std, p.width
            )),
        );
        doc.compare(
            Comparison::claim(
                format!(
                    "fraction of time k_l < {:e}: Fig. 11 minus Fig. 12",
                    p.zero_energy
                ),
                "",
                ours.zero_fraction - zero20,
                Some(ours.zero_fraction_err.hypot(zero20_err)),
                "long spells at k_l = 0 on the wide table, not on the narrow one",
                Rule::above(
                    0.0,
                    "more time at k_l = 0 on the wide table: difference > 0",
                ),
            )
            .from_points([point])
            .with_note(format!(
                "{:.3} (w = {}) and {:.3} (w = {w20})",
                ours.zero_fraction, p.width, zero20
            )),
        );
        doc.number("std_ratio_w20_over_this", ratio);
        ctx.write_result(&doc)?;
        Ok(())
    }
}
