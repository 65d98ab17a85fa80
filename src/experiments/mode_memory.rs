//! The paper's mode-memory tables (section 4.2): at w = 80, T = 2, feeding is stopped, the pile
//! left until k_l, k_r < 1e-6, and feeding resumed; the mode read over tau_m = 500 before the
//! stop is compared with the mode read over tau_m after the resume (tau_f = 1000 of feeding from
//! a resume to the next stop; a window is a left or right mode when K has one sign on at least
//! 0.8 of it, else competitive, CS). The paper: from a mode (139 stops) the same mode 56%, CS 42%,
//! the other mode 2%; from CS (211 stops) CS 73%, a mode 27%: the memory of the mode is in the
//! pile's shape, not in the grains' motion.
//!
//! Tasks: independent feed-stop chains ([`super::feed_stop`]), one per replica, each its own pile
//! and seed; their sample tables are the raw data. Reduction: the (before, after) mode of every
//! stop ([`crate::analysis::mode_before_after`]), the two tables with counts, percentages and 95%
//! Wilson intervals beside the paper's, what the waits cost in particle-steps, and per chain a
//! plot of -k_l and k_r with the windows and waits shaded.

use super::feed_stop::{stop_events, FeedStop};
use crate::analysis::{mode_before_after, Mode, ModeParams, Share, TransitionTable};
use crate::experiment::{
    plot, Comparison, Experiment, ExperimentError, ResultDoc, Rule, RunContext, Table, Task,
};
use serde::Deserialize;
use std::fmt::Write as _;

/// The experiment.
pub struct ModeMemory;

/// Profile parameters (`experiments/mode_memory.toml`).
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct Params {
    /// Independent chains (replicas), one task each [1].
    chains: u64,
    /// Stops per chain [1].
    stops: usize,
    /// Table width w [d]. Paper: 80.
    width: f64,
    /// Release height H [d]; not given by the paper for this experiment (20 as in its other
    /// w = 80 runs).
    release_height: f64,
    /// Feed interval T [sqrt(d/g)]. Paper: 2.
    feed_interval: f64,
    /// Feeding before the first feeding phase [sqrt(d/g)].
    warmup: f64,
    /// tau_f [sqrt(d/g)]. Paper: 1000.
    tau_f: f64,
    /// tau_m [sqrt(d/g)]. Paper: 500.
    tau_m: f64,
    /// Sample interval [sqrt(d/g)].
    sample_dt: f64,
    /// Still when k_l, k_r < rest_energy [m g d]. Paper: 1e-6.
    rest_energy: f64,
    /// Longest wait before resuming anyway [sqrt(d/g)].
    max_wait: f64,
    /// Fraction of a window one sign of K must reach for a mode. Paper: 0.8.
    threshold: f64,
    /// Energy above which a sample counts as an avalanche, for the onset delay after a resume
    /// [m g d]. Default 1 (the paper's avalanche threshold of T_a).
    #[serde(default = "one")]
    avalanche_energy: f64,
    /// Time step [sqrt(d/g)]; absent: the default.
    #[serde(default)]
    dt: Option<f64>,
}

fn one() -> f64 {
    1.0
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct FromModePaper {
    total: usize,
    same: f64,
    competitive: f64,
    other: f64,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct FromCompetitivePaper {
    total: usize,
    competitive: f64,
    mode: f64,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct PaperValues {
    width: f64,
    feed_interval: f64,
    from_mode: FromModePaper,
    from_competitive: FromCompetitivePaper,
}

/// Mode codes in `stops.csv`.
fn mode_code(m: Mode) -> f64 {
    match m {
        Mode::Left => -1.0,
        Mode::Right => 1.0,
        Mode::Competitive => 0.0,
        Mode::Still => 2.0,
    }
}

fn mode_name(m: Mode) -> &'static str {
    match m {
        Mode::Left => "left mode",
        Mode::Right => "right mode",
        Mode::Competitive => "CS",
        Mode::Still => "still",
    }
}

/// One stop as the reduction sees it.
struct StopRecord {
    chain: usize,
    t_stop: f64,
    wait: f64,
    capped: bool,
    before: Mode,
    after: Mode,
    onset: f64,
}

/// How far (percentage points) our share of a table cell may lie from the paper's and still
/// count as the same: the effect size the mode-memory cells are decided at.
pub const SHARE_TOLERANCE: f64 = 15.0;

use crate::experiment::result::Z95;

/// A table cell against the paper's percentage: the same share within [`SHARE_TOLERANCE`]
/// points, decided with our sampling error (from the 95% Wilson interval's half-width) and the
/// paper's (binomial, from its stop count) combined.
fn cell(
    quantity: String,
    share: Share,
    total: usize,
    paper: f64,
    paper_total: usize,
) -> Comparison {
    let Some(p) = share.proportion else {
        return Comparison::info(quantity, "%", f64::NAN)
            .with_paper_text(format!("{paper}% of {paper_total}"))
            .with_note("no stops in this row");
    };
    let ours_se = (p.ci95_high - p.ci95_low) / (2.0 * Z95);
    let q = paper / 100.0;
    let paper_se = 100.0 * (q * (1.0 - q) / paper_total as f64).sqrt();
    Comparison::claim(
        quantity,
        "%",
        p.percent,
        Some(ours_se.hypot(paper_se)),
        format!("{paper}% of {paper_total}"),
        Rule::near(
            paper,
            SHARE_TOLERANCE,
            format!(
                "the paper's share: within {SHARE_TOLERANCE} points of {paper}% (our and the \
                 paper's sampling errors combined)"
            ),
        ),
    )
    .with_interval(
        (p.percent - Z95 * ours_se.hypot(paper_se)).max(0.0),
        (p.percent + Z95 * ours_se.hypot(paper_se)).min(100.0),
    )
    .with_note(format!(
        "{} of {total} stops (a share lies in [0, 100]: the interval is clipped there); our 95% Wilson interval [{:.0}, {:.0}]%; the paper's own error \
         {paper_se:.1} points",
        share.count, p.ci95_low, p.ci95_high
    ))
}

impl Experiment for ModeMemory {
    fn name(&self) -> &'static str {
        "mode_memory"
    }
    fn target(&self) -> &'static str {
        "modes"
    }
    fn title(&self) -> &'static str {
        "Mode memory: the slope mode before a feed stop and after the resume, w = 80, T = 2"
    }

    fn run(&self, ctx: &mut RunContext) -> Result<(), ExperimentError> {
        let p: Params = ctx.params()?;
        let paper: PaperValues = ctx.paper_values_as()?;
        let chain = FeedStop {
            width: p.width,
            release_height: p.release_height,
            feed_interval: p.feed_interval,
            warmup: p.warmup,
            tau_f: p.tau_f,
            tau_m: p.tau_m,
            stops: p.stops,
            sample_dt: p.sample_dt,
            rest_energy: p.rest_energy,
            max_wait: p.max_wait,
            dt: p.dt,
        };
        chain.validate()?;
        let params = ModeParams {
            threshold: p.threshold,
            rest_energy: 0.0,
        };
        let size = chain.size()?; // for `sandpile plan`'s cost estimate
        let tasks = (0..p.chains)
            .map(|r| Task::with_data("chain", r, chain.clone()).sized(size))
            .collect();
        let tables = ctx.run_tasks(tasks, |t| t.data.run_chain(t.seed))?;

        let tau = chain.window_samples();
        let wrap = |e| ExperimentError::wrap("mode windows", e);
        let mut stops = Vec::new();
        let (mut ps_wait, mut ps_feed, mut t_wait, mut t_feed) = (0.0, 0.0, 0.0, 0.0);
        for (c, table) in tables.iter().enumerate() {
            let (kl, kr) = (table.values("k_l")?, table.values("k_r")?);
            let t = table.values("t")?;
            let feeding = table.values("feeding")?;
            let ps = table.values("particle_steps")?;
            for (i, &f) in feeding.iter().enumerate() {
                if f != 0.0 {
                    ps_feed += ps[i];
                    t_feed += p.sample_dt;
                } else {
                    ps_wait += ps[i];
                    t_wait += p.sample_dt;
                }
            }
            for e in stop_events(table)? {
                let (before, after) =
                    mode_before_after(kl, kr, e.stop, e.resume, tau, &params).map_err(wrap)?;
                let last = e.resume - 1;
                let capped = !(kl[last] < p.rest_energy && kr[last] < p.rest_energy);
                let onset = (e.resume..kl.len())
                    .find(|&i| kl[i].max(kr[i]) > p.avalanche_energy)
                    .map_or(f64::NAN, |i| (i + 1 - e.resume) as f64 * p.sample_dt);
                stops.push(StopRecord {
                    chain: c,
                    t_stop: t[e.stop - 1],
                    wait: e.wait_samples() as f64 * p.sample_dt,
                    capped,
                    before,
                    after,
                    onset,
                });
            }
        }
        let pairs: Vec<(Mode, Mode)> = stops.iter().map(|s| (s.before, s.after)).collect();
        let table = TransitionTable::from_pairs(&pairs);

        ctx.write_table(
            "stops.csv",
            &Table::new()
                .with("chain", "1", stops.iter().map(|s| s.chain as f64).collect())
                .with(
                    "t_stop",
                    "sqrt(d/g)",
                    stops.iter().map(|s| s.t_stop).collect(),
                )
                .with("wait", "sqrt(d/g)", stops.iter().map(|s| s.wait).collect())
                .with(
                    "wait_capped",
                    "1",
                    stops.iter().map(|s| s.capped as u8 as f64).collect(),
                )
                .with(
                    "mode_before",
                    "-1 left, 1 right, 0 CS, 2 still",
                    stops.iter().map(|s| mode_code(s.before)).collect(),
                )
                .with(
                    "mode_after",
                    "-1 left, 1 right, 0 CS, 2 still",
                    stops.iter().map(|s| mode_code(s.after)).collect(),
                )
                .with(
                    "onset_delay",
                    "sqrt(d/g)",
                    // No avalanche in the rest of the chain: written as -1 (CSV holds no NaN).
                    stops
                        .iter()
                        .map(|s| if s.onset.is_finite() { s.onset } else { -1.0 })
                        .collect(),
                ),
        )?;
        ctx.write_text(
            "transitions.md",
            &transitions_markdown(&table, &paper, stops.len(), &p),
        )?;

        let mut doc = ResultDoc::new();
        let m = table.from_mode;
        let c = table.from_competitive;
        let pm = &paper.from_mode;
        let pc = &paper.from_competitive;
        let at_paper = p.width == paper.width && p.feed_interval == paper.feed_interval;
        let mut cells = vec![
            cell(
                "from a mode: the same mode after the resume".into(),
                m.same,
                m.total,
                pm.same,
                pm.total,
            ),
            cell(
                "from a mode: CS after the resume".into(),
                m.competitive,
                m.total,
                pm.competitive,
                pm.total,
            ),
            cell(
                "from a mode: the other mode after the resume".into(),
                m.other,
                m.total,
                pm.other,
                pm.total,
            ),
            cell(
                "from CS: CS after the resume".into(),
                c.competitive,
                c.total,
                pc.competitive,
                pc.total,
            ),
            cell(
                "from CS: a mode after the resume".into(),
                c.mode,
                c.total,
                pc.mode,
                pc.total,
            ),
        ];
        if !at_paper {
            cells = cells
                .into_iter()
                .map(|c| {
                    Comparison::info(c.quantity, c.unit, c.ours)
                        .with_note(format!("not the paper's w and T; {}", c.note))
                })
                .collect();
        }
        for cmp in cells {
            doc.compare(cmp);
        }
        // The paper's reading: a mode rarely turns into the other one (memory), and CS mostly
        // stays CS.
        // Same minus other share of the stops from a mode: the multinomial error of a difference
        // of two cells, sqrt((p1 + p2 - (p1 - p2)^2) / n), for the text; the verdict's 95%
        // interval adds the two cells' Wilson half-widths on each side (conservative: the cells
        // are anticorrelated, and the sum of two standard deviations bounds their difference's),
        // so that a handful of stops decides nothing (1 of 1: [-58, 100]%).
        let (p1, p2) = (pct(m.same) / 100.0, pct(m.other) / 100.0);
        let diff_se = 100.0 * ((p1 + p2 - (p1 - p2).powi(2)) / m.total as f64).sqrt();
        let diff = pct(m.same) - pct(m.other);
        let memory = Comparison::claim(
            "from a mode: same-mode share minus other-mode share",
            "%",
            diff,
            Some(if m.total > 0 { diff_se } else { f64::NAN }),
            "same mode 56% against the other mode 2%: the mode is remembered",
            Rule::above(
                0.0,
                "the mode is remembered: more stops return to it than to the other",
            ),
        );
        let memory = match (m.same.proportion, m.other.proportion) {
            (Some(a), Some(b)) => memory.with_interval(
                diff - (a.percent - a.ci95_low) - (b.ci95_high - b.percent),
                diff + (a.ci95_high - a.percent) + (b.percent - b.ci95_low),
            ),
            _ => memory,
        };
        doc.compare(memory.with_note(format!(
            "{} stops from a mode; 95% interval from the two cells' Wilson intervals",
            m.total
        )));
        let cs = c.competitive.proportion;
        let cs_claim = Comparison::claim(
            "from CS: CS share",
            "%",
            pct(c.competitive),
            Some(f64::NAN),
            "CS 73%: CS mostly stays CS",
            Rule::above(
                50.0,
                "CS mostly stays CS: more than half of the stops from CS",
            ),
        );
        doc.compare(
            match cs {
                Some(p) => cs_claim.with_interval(p.ci95_low, p.ci95_high),
                None => cs_claim,
            }
            .with_note(format!("{} stops from CS; 95% Wilson interval", c.total)),
        );
        // What a "no memory" table would give: the after-mode of a stop drawn from the overall
        // distribution of after-modes.
        let n_after = pairs.len() as f64;
        let share_after = |mode: Mode| pairs.iter().filter(|(_, a)| *a == mode).count() as f64;
        let from_mode: Vec<Mode> = pairs
            .iter()
            .filter(|(b, _)| b.is_mode())
            .map(|(b, _)| *b)
            .collect();
        let same_by_chance = if from_mode.is_empty() || n_after == 0.0 {
            f64::NAN
        } else {
            100.0 * from_mode.iter().map(|&b| share_after(b)).sum::<f64>()
                / (from_mode.len() as f64 * n_after)
        };
        doc.compare(
            Comparison::info(
                "from a mode: same-mode share without memory",
                "%",
                same_by_chance,
            )
            .with_note(
                "the share expected if the mode after a resume were drawn from the overall \
                     distribution of after-resume modes, independent of the mode before",
            ),
        );

        let waits: Vec<f64> = stops.iter().map(|s| s.wait).collect();
        let mean_wait = waits.iter().sum::<f64>() / waits.len().max(1) as f64;
        let max_wait = waits.iter().cloned().fold(0.0, f64::max);
        let capped = stops.iter().filter(|s| s.capped).count();
        let cost_ratio = (ps_wait / t_wait.max(1e-300)) / (ps_feed / t_feed.max(1e-300));
        doc.compare(
            Comparison::info(
                "mean wait until k_l, k_r < rest_energy",
                "sqrt(d/g)",
                mean_wait,
            )
            .with_note(format!(
                "longest {max_wait}; {capped} of {} waits reached max_wait = {} and resumed \
                     anyway; resting grains sleep during the waits",
                stops.len(),
                p.max_wait
            )),
        );
        doc.compare(
            Comparison::info(
                "cost of a waiting time unit relative to a feeding one",
                "",
                cost_ratio,
            )
            .with_note(format!(
                "integrated particle-steps per time unit; the waits took {:.1}% of all \
                 particle-steps and {:.1}% of the simulated time",
                100.0 * ps_wait / (ps_wait + ps_feed),
                100.0 * t_wait / (t_wait + t_feed)
            )),
        );
        let onsets: Vec<f64> = stops
            .iter()
            .map(|s| s.onset)
            .filter(|o| o.is_finite())
            .collect();
        let mean_onset = onsets.iter().sum::<f64>() / onsets.len().max(1) as f64;
        doc.compare(
            Comparison::info(
                "mean delay from a resume to the first avalanche sample",
                "sqrt(d/g)",
                mean_onset,
            )
            .with_note(format!(
                "first sample with max(k_l, k_r) > {} m g d; the after-resume window of tau_m = \
                 {} starts at the resume, so this much of it precedes any avalanche",
                p.avalanche_energy, p.tau_m
            )),
        );

        doc.number("stops", stops.len() as f64);
        doc.number("stops_from_mode", m.total as f64);
        doc.number("stops_from_cs", c.total as f64);
        doc.number("stops_from_still", table.from_still as f64);
        doc.number("from_mode_same", m.same.count as f64);
        doc.number("from_mode_cs", m.competitive.count as f64);
        doc.number("from_mode_other", m.other.count as f64);
        doc.number("from_mode_still", m.still.count as f64);
        doc.number("from_cs_cs", c.competitive.count as f64);
        doc.number("from_cs_mode", c.mode.count as f64);
        doc.number("from_cs_still", c.still.count as f64);
        doc.number("mean_wait", mean_wait);
        doc.number("max_wait", max_wait);
        doc.number("waits_capped", capped as f64);
        doc.number("wait_cost_ratio", cost_ratio);
        doc.number("wait_particle_step_share", ps_wait / (ps_wait + ps_feed));
        doc.number("mean_onset_delay", mean_onset);
        doc.summary = format!(
            "{} stops in {} chains: from a mode {} (same {}, CS {}, other {}), from CS {} (CS {}, \
             mode {}); waits {:.0} time units on average at {:.2} of the feeding cost per time \
             unit.",
            stops.len(),
            p.chains,
            m.total,
            m.same.count,
            m.competitive.count,
            m.other.count,
            c.total,
            c.competitive.count,
            c.mode.count,
            mean_wait,
            cost_ratio
        );
        doc.notes.push(format!(
            "H = {} (the paper does not state H for this experiment); windows of tau_m = {} \
             samples of dt = {}; threshold {}; a window with every sample at k_l = k_r = 0 would \
             be 'still' (none is expected while feeding).",
            p.release_height, tau, p.sample_dt, p.threshold
        ));
        ctx.write_result(&doc)?;

        for (ci, table) in tables.iter().enumerate() {
            let svg = chain_plot(ci, table, &stops, &p, tau)?;
            ctx.write_svg(&format!("chain_{ci}.svg"), svg)?;
        }
        Ok(())
    }
}

fn pct(s: Share) -> f64 {
    s.proportion.map_or(f64::NAN, |p| p.percent)
}

fn transitions_markdown(t: &TransitionTable, paper: &PaperValues, n: usize, p: &Params) -> String {
    let mut s = String::new();
    let _ = writeln!(
        s,
        "# Mode memory: mode after the resume, by mode before the stop\n\n\
         w = {}, H = {}, T = {}, tau_f = {}, tau_m = {}, still at k_l, k_r < {:e}; {} stops in \
         {} chains. Percentages of the row's stops, with 95% Wilson score intervals.\n",
        p.width, p.release_height, p.feed_interval, p.tau_f, p.tau_m, p.rest_energy, n, p.chains
    );
    let row = |s: &mut String, label: &str, sh: Share, paper: Option<f64>| {
        let (pc, ci) = match sh.proportion {
            Some(q) => (
                format!("{:.0}%", q.percent),
                format!("[{:.0}, {:.0}]%", q.ci95_low, q.ci95_high),
            ),
            None => ("-".into(), "-".into()),
        };
        let pp = paper.map_or("-".to_string(), |v| format!("{v}%"));
        let _ = writeln!(s, "| {label} | {} | {pc} | {ci} | {pp} |", sh.count);
    };
    let _ = writeln!(
        s,
        "## Before the stop: a mode ({} stops; paper {})\n\n\
         | after the resume | count | ours | 95% interval | paper |\n| --- | --- | --- | --- | --- |",
        t.from_mode.total, paper.from_mode.total
    );
    row(
        &mut s,
        "same mode",
        t.from_mode.same,
        Some(paper.from_mode.same),
    );
    row(
        &mut s,
        "CS",
        t.from_mode.competitive,
        Some(paper.from_mode.competitive),
    );
    row(
        &mut s,
        "other mode",
        t.from_mode.other,
        Some(paper.from_mode.other),
    );
    row(&mut s, "still", t.from_mode.still, None);
    let _ = writeln!(
        s,
        "\n## Before the stop: CS ({} stops; paper {})\n\n\
         | after the resume | count | ours | 95% interval | paper |\n| --- | --- | --- | --- | --- |",
        t.from_competitive.total, paper.from_competitive.total
    );
    row(
        &mut s,
        "CS",
        t.from_competitive.competitive,
        Some(paper.from_competitive.competitive),
    );
    row(
        &mut s,
        "mode",
        t.from_competitive.mode,
        Some(paper.from_competitive.mode),
    );
    row(&mut s, "still", t.from_competitive.still, None);
    let _ = writeln!(
        s,
        "\nStops whose window before the stop was still (in neither table): {}.",
        t.from_still
    );
    s
}

/// -k_l and k_r of one chain, with the mode windows and the waits shaded.
fn chain_plot(
    ci: usize,
    table: &Table,
    stops: &[StopRecord],
    p: &Params,
    tau: usize,
) -> Result<String, ExperimentError> {
    let t = table.values("t")?;
    let kl = table.values("k_l")?;
    let kr = table.values("k_r")?;
    let mut intervals = Vec::new();
    let dt = p.sample_dt;
    for (e, s) in stop_events(table)?
        .iter()
        .zip(stops.iter().filter(|s| s.chain == ci))
    {
        let t_stop = t[e.stop - 1];
        let t_resume = t[e.resume - 1];
        let w = tau as f64 * dt;
        intervals.push(plot::Interval {
            start: t_stop - w,
            end: t_stop,
            label: mode_name(s.before).into(),
        });
        intervals.push(plot::Interval {
            start: t_stop,
            end: t_resume,
            label: "waiting (feeder off)".into(),
        });
        intervals.push(plot::Interval {
            start: t_resume,
            end: t_resume + w,
            label: mode_name(s.after).into(),
        });
    }
    super::common::k_lr_svg(
        format!(
            "chain {ci}: -k_l and k_r, w = {}, T = {}; mode windows (tau_m = {}), waits",
            p.width, p.feed_interval, p.tau_m
        ),
        t,
        (kl, kr),
        intervals,
        &[
            "left mode",
            "right mode",
            "CS",
            "still",
            "waiting (feeder off)",
        ],
        Some((1100, 540)),
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The ci, quick, decide and paper profiles of `experiments/mode_memory.toml` all parse.
    #[test]
    fn every_profile_parses() {
        let dir = crate::experiment::experiments_dir();
        let all =
            crate::experiment::profile::check_all_profiles::<Params>(&dir, "mode_memory").unwrap();
        assert_eq!(all.len(), 4);
        for p in &all {
            assert!(p.tau_m <= 0.5 * p.tau_f && p.chains >= 1 && p.stops >= 1);
        }
    }
}
