//! Fig. 9: -k_l and k_r against time for slow feeding, w = 80, H = 20, T = 80, with the left and
//! right modes and the competitive phases marked. At T = 80 the avalanches are intermittent, so
//! the paper redefines a mode as a series of avalanches continuing on the same slope; it sees
//! left and right modes, one left mode lasting 1.0e5 time units, and competing phases (small
//! avalanches on both slopes).
//!
//! Tasks: one pile run per replica (resting grains sleep between the feeds), its observables
//! cached as raw data. Reduction: the series cut into windows of `mode_window`; each window is
//! classified by its avalanche samples only ([`crate::analysis::classify_active_window`]: samples
//! with max(k_l, k_r) > `active_energy`; a left or right mode when K has one sign on at least
//! `threshold` of them, CS otherwise, quiet when fewer than `min_active`); consecutive windows of
//! the same class form a phase. Per replica a plot of -k_l and k_r with the phases shaded; the
//! phases in `phases.csv`; the time shares and the longest mode beside the paper's words.

use super::common::PileRun;
use crate::analysis::{classify_active_window, phases, Mode};
use crate::dem::config::FeedPoint;
use crate::experiment::{
    plot, Comparison, Experiment, ExperimentError, ResultDoc, Rule, RunContext, Table, Task,
};
use serde::Deserialize;

/// The experiment.
pub struct Fig09;

/// Profile parameters (`experiments/fig09_slow_modes.toml`).
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct Params {
    /// Table width w [d]. Paper: 80.
    width: f64,
    /// Release height H [d]. Paper: 20.
    release_height: f64,
    /// Feed interval T [sqrt(d/g)]. Paper: 80.
    feed_interval: f64,
    /// Independent replicas [1].
    replicas: u64,
    /// Feeding before sampling [sqrt(d/g)].
    warmup: f64,
    /// Sampled time per replica [sqrt(d/g)].
    duration: f64,
    /// Sample interval [sqrt(d/g)].
    sample_dt: f64,
    /// Put resting grains to sleep (a speed-up for slow feeding). Default true.
    #[serde(default = "yes")]
    sleep: bool,
    /// Length of the classified windows [sqrt(d/g)].
    mode_window: f64,
    /// A sample is an avalanche sample when max(k_l, k_r) exceeds this [m g d]. Default 1 (the
    /// paper's avalanche threshold of T_a).
    #[serde(default = "one")]
    active_energy: f64,
    /// Fewest avalanche samples for a window to be classified (else quiet) [1].
    min_active: usize,
    /// Fraction of the avalanche samples one sign of K must reach for a mode. Paper: 0.8.
    threshold: f64,
    /// Time step [sqrt(d/g)]; absent: the default.
    #[serde(default)]
    dt: Option<f64>,
}

fn yes() -> bool {
    true
}

fn one() -> f64 {
    1.0
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct PaperValues {
    /// The left mode the paper shows [sqrt(d/g)].
    longest_left_mode: f64,
}

fn label(m: Mode) -> &'static str {
    match m {
        Mode::Left => "left mode",
        Mode::Right => "right mode",
        Mode::Competitive => "competitive (CS)",
        Mode::Still => "quiet",
    }
}

fn code(m: Mode) -> f64 {
    match m {
        Mode::Left => -1.0,
        Mode::Right => 1.0,
        Mode::Competitive => 0.0,
        Mode::Still => 2.0,
    }
}

impl Experiment for Fig09 {
    fn name(&self) -> &'static str {
        "fig09_slow_modes"
    }
    fn target(&self) -> &'static str {
        "fig9"
    }
    fn title(&self) -> &'static str {
        "Fig. 9: -k_l and k_r with the left, right and competitive phases, w = 80, H = 20, T = 80"
    }

    fn run(&self, ctx: &mut RunContext) -> Result<(), ExperimentError> {
        let p: Params = ctx.params()?;
        let paper: PaperValues = ctx.paper_values_as()?;
        let run = PileRun {
            width: p.width,
            release_height: p.release_height,
            feed_interval: p.feed_interval,
            feed: FeedPoint::Point { x: 0.0 },
            warmup: p.warmup,
            duration: p.duration,
            sample_dt: p.sample_dt,
            dt: p.dt,
            sleep: p.sleep,
        };
        run.config(0)?;
        let window = (p.mode_window / p.sample_dt).round() as usize;
        if window == 0 || window > run.n_samples() || p.min_active == 0 {
            return Err(ExperimentError::wrap(
                "fig09 profile",
                format!(
                    "`mode_window` = {} and `min_active` = {}: allowed sample_dt <= mode_window \
                     <= duration and min_active >= 1",
                    p.mode_window, p.min_active
                ),
            ));
        }
        let size = run.size()?; // for `sandpile plan`'s cost estimate
        let tasks = (0..p.replicas)
            .map(|r| Task::with_data("series", r, run.clone()).sized(size))
            .collect();
        let tables = ctx.run_tasks(tasks, |t| t.data.observables(t.seed, t.resume_dir))?;

        let wrap = |e| ExperimentError::wrap("modes", e);
        let w_time = window as f64 * p.sample_dt;
        let (mut rep, mut start, mut end, mut mode) = (vec![], vec![], vec![], vec![]);
        let mut time_in = [0.0f64; 4]; // left, right, CS, quiet
        let mut longest: [f64; 2] = [0.0, 0.0]; // left, right
        let mut n_phases = [0usize; 4];
        for (r, table) in tables.iter().enumerate() {
            let t = table.values("t")?;
            let kl = table.values("k_l")?;
            let kr = table.values("k_r")?;
            let modes: Vec<Mode> = kl
                .chunks_exact(window)
                .zip(kr.chunks_exact(window))
                .map(|(a, b)| {
                    classify_active_window(a, b, p.active_energy, p.min_active, p.threshold)
                })
                .collect::<Result<_, _>>()
                .map_err(wrap)?;
            let ph = phases(&modes);
            let mut intervals = Vec::new();
            for x in &ph {
                let (a, b) = (t[x.start * window] - p.sample_dt, t[x.end * window - 1]);
                let k = match x.mode {
                    Mode::Left => 0,
                    Mode::Right => 1,
                    Mode::Competitive => 2,
                    Mode::Still => 3,
                };
                time_in[k] += b - a;
                n_phases[k] += 1;
                if k < 2 {
                    longest[k] = longest[k].max(b - a);
                }
                rep.push(r as f64);
                start.push(a);
                end.push(b);
                mode.push(code(x.mode));
                intervals.push(plot::Interval {
                    start: a,
                    end: b,
                    label: label(x.mode).into(),
                });
            }
            let svg = super::common::k_lr_svg(
                format!(
                    "replica {r}: -k_l and k_r, w = {}, H = {}, T = {}; phases from windows of {}",
                    p.width, p.release_height, p.feed_interval, p.mode_window
                ),
                t,
                (kl, kr),
                intervals,
                &["left mode", "right mode", "competitive (CS)", "quiet"],
                Some((1100, 540)),
            )?;
            ctx.write_svg(&format!("k_lr_rep{r}.svg"), svg)?;
        }
        ctx.write_table(
            "phases.csv",
            &Table::new()
                .with("replica", "1", rep)
                .with("start", "sqrt(d/g)", start)
                .with("end", "sqrt(d/g)", end)
                .with("mode", "-1 left, 1 right, 0 CS, 2 quiet", mode),
        )?;

        let total: f64 = time_in.iter().sum();
        let mut doc = ResultDoc::new();
        doc.compare(
            Comparison::claim(
                "fewer of the left and right mode phases",
                "",
                n_phases[0].min(n_phases[1]) as f64,
                None,
                "left and right modes",
                Rule::above(1.0, "both modes occur: at least one phase of each"),
            )
            .with_note(format!(
                "{} left and {} right phases; {:.0}% and {:.0}% of the time (counted in these runs)",
                n_phases[0],
                n_phases[1],
                100.0 * time_in[0] / total,
                100.0 * time_in[1] / total
            )),
        );
        doc.compare(
            Comparison::claim(
                "competitive phases",
                "",
                n_phases[2] as f64,
                None,
                "competing phases (small avalanches on both slopes)",
                Rule::above(1.0, "competitive phases occur: at least one"),
            )
            .with_note(format!(
                "{:.0}% of the time; quiet (fewer than {} avalanche samples per window): {:.0}%",
                100.0 * time_in[2] / total,
                p.min_active,
                100.0 * time_in[3] / total
            )),
        );
        let longest_mode = longest[0].max(longest[1]);
        // Same order of magnitude as the paper's mode: at least half a decade below it. A run
        // shorter than that cannot hold such a mode, so it decides nothing.
        let least = paper.longest_left_mode / 10f64.sqrt();
        let can_hold = p.duration >= least;
        doc.compare(
            Comparison::claim(
                "longest mode phase",
                "sqrt(d/g)",
                longest_mode,
                if can_hold { None } else { Some(f64::NAN) },
                format!("a left mode lasting {:e}", paper.longest_left_mode),
                Rule::above(
                    least,
                    format!(
                        "modes last as long as the paper's: the longest >= {least:.0} (half a \
                         decade below {:e})",
                        paper.longest_left_mode
                    ),
                ),
            )
            .with_note(format!(
                "longest left {:.0}, right {:.0}; {} replicas x {} time units, windows of {w_time}{}",
                longest[0],
                longest[1],
                p.replicas,
                p.duration,
                if can_hold {
                    String::new()
                } else {
                    format!("; undecided: runs shorter than {least:.0} cannot hold such a mode")
                }
            )),
        );
        let label = format!("w = {}, T = {}", p.width, p.feed_interval);
        if let Some(c) = super::common::steady_state(&label, None, &tables) {
            doc.compare(c);
        }
        doc.number("time_share_left", time_in[0] / total);
        doc.number("time_share_right", time_in[1] / total);
        doc.number("time_share_cs", time_in[2] / total);
        doc.number("time_share_quiet", time_in[3] / total);
        doc.number("longest_left", longest[0]);
        doc.number("longest_right", longest[1]);
        doc.number("phases_left", n_phases[0] as f64);
        doc.number("phases_right", n_phases[1] as f64);
        doc.number("phases_cs", n_phases[2] as f64);
        doc.notes.push(
            if p.sleep {
                "sleeping on: resting grains are put to sleep between the feeds (a speed-up); \
                 what it shifts in the mode shares at T = 80 is measured by sleep_effect (not \
                 beyond its errors there, but not excluded either)"
            } else {
                "sleeping off: no grain is ever put to sleep"
            }
            .to_string(),
        );
        ctx.write_result(&doc)?;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The ci, quick and paper profiles of `experiments/fig09_slow_modes.toml` all parse.
    #[test]
    fn every_profile_parses() {
        let dir = crate::experiment::experiments_dir();
        let all =
            crate::experiment::profile::check_all_profiles::<Params>(&dir, "fig09_slow_modes")
                .unwrap();
        assert_eq!(all.len(), 3);
    }
}
