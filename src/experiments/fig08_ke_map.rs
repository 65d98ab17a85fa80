//! Fig. 8: the space-time map of kinetic energy of a 2D pile, w = 80, H = 20, T = 2: the kinetic
//! energy summed over the grains in each x bin, against time, on a log colour scale. The paper
//! sees continuous avalanches (T is small), a switch of the avalanches from the right slope to
//! the left one (a mode switch), and runs of avalanches on one slope lasting much longer than T.
//!
//! Tasks: one pile run per replica, its observables and its kinetic-energy map (bins of
//! `ke_bin_width`) cached as raw data. Reduction: per replica, the heat map (x horizontal, time
//! vertical, averaged over `map_time_bin` samples per row), -k_l and k_r with the modes of
//! windows of `mode_window` shaded, and three numbers beside the paper's words: the share of
//! samples with an avalanche running, the number of left <-> right mode switches, and the
//! correlation time of K in units of T.

use super::common::PileRun;
use crate::analysis::ModeParams;
use crate::analysis::{classify_window, correlation_time, k_series, mode_switches, phases, Mode};
use crate::dem::config::FeedPoint;
use crate::experiment::{
    plot, Comparison, Experiment, ExperimentError, ResultDoc, Rule, RunContext, Table, Task,
};
use serde::Deserialize;

/// The experiment.
pub struct Fig08;

/// Profile parameters (`experiments/fig08_ke_map.toml`).
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct Params {
    /// Table width w [d]. Paper: 80.
    width: f64,
    /// Release height H [d]. Paper: 20.
    release_height: f64,
    /// Feed interval T [sqrt(d/g)]. Paper: 2.
    feed_interval: f64,
    /// Independent replicas (one map each) [1].
    replicas: u64,
    /// Feeding before sampling [sqrt(d/g)].
    warmup: f64,
    /// Sampled time per replica [sqrt(d/g)].
    duration: f64,
    /// Sample interval [sqrt(d/g)].
    sample_dt: f64,
    /// Width of the x bins of the map [d].
    ke_bin_width: f64,
    /// Samples averaged into one row of the plotted map [1] (keeps the SVG small).
    map_time_bin: usize,
    /// Lowest energy of the colour scale [m g d]; cells below get the lowest colour.
    colour_min: f64,
    /// Length of the windows classified as left mode, right mode or CS [sqrt(d/g)].
    mode_window: f64,
    /// Fraction of a window one sign of K must reach for a mode. Paper: 0.8.
    threshold: f64,
    /// Energy above which k_l + k_r counts as an avalanche running [m g d]. Default 1 (the
    /// paper's avalanche threshold of T_a).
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
struct PaperValues {
    /// Share of samples with an avalanche running at and above which avalanches count as
    /// continuous (our reading of "continuous avalanches").
    continuous_share: f64,
    /// K correlation time, in units of T, at and above which runs count as "much longer than T".
    long_runs_in_t: f64,
}

fn mode_label(m: Mode) -> &'static str {
    match m {
        Mode::Left => "left mode",
        Mode::Right => "right mode",
        Mode::Competitive => "CS",
        Mode::Still => "still",
    }
}

impl Experiment for Fig08 {
    fn name(&self) -> &'static str {
        "fig08_ke_map"
    }
    fn target(&self) -> &'static str {
        "fig8"
    }
    fn title(&self) -> &'static str {
        "Fig. 8: space-time map of the kinetic energy, w = 80, H = 20, T = 2"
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
            sleep: false,
        };
        run.config(0)?;
        let positive = |name: &str, v: f64| {
            if v.is_finite() && v > 0.0 {
                Ok(())
            } else {
                Err(ExperimentError::wrap(
                    "fig08 profile",
                    format!("`{name}` = {v}: allowed a finite number > 0"),
                ))
            }
        };
        positive("ke_bin_width", p.ke_bin_width)?;
        positive("colour_min", p.colour_min)?;
        positive("mode_window", p.mode_window)?;
        let window = (p.mode_window / p.sample_dt).round() as usize;
        if window == 0 || window > run.n_samples() || p.map_time_bin == 0 {
            return Err(ExperimentError::wrap(
                "fig08 profile",
                format!(
                    "`mode_window` = {} and `map_time_bin` = {}: allowed sample_dt <= \
                     mode_window <= duration and map_time_bin >= 1",
                    p.mode_window, p.map_time_bin
                ),
            ));
        }
        let size = run.size()?; // for `sandpile plan`'s cost estimate
        let tasks = (0..p.replicas)
            .map(|r| Task::with_data("map", r, run.clone()).sized(size))
            .collect();
        let bin = p.ke_bin_width;
        let tables = ctx.run_tasks(tasks, |t| {
            t.data.observables_with_ke_map(t.seed, bin, t.resume_dir)
        })?;

        let mut doc = ResultDoc::new();
        let params = ModeParams {
            threshold: p.threshold,
            rest_energy: 0.0,
        };
        let wrap = |e| ExperimentError::wrap("modes", e);
        let (mut active, mut samples, mut switches) = (0usize, 0usize, 0usize);
        let mut corr = Vec::new();
        let mut shares = Vec::new();
        let mut first_switch = None;
        let (mut m_rep, mut m_start, mut m_code) = (Vec::new(), Vec::new(), Vec::new());
        for (r, table) in tables.iter().enumerate() {
            let t = table.values("t")?;
            let kl = table.values("k_l")?;
            let kr = table.values("k_r")?;
            let running = kl
                .iter()
                .zip(kr)
                .filter(|(l, r)| *l + *r > p.avalanche_energy)
                .count();
            samples += kl.len();
            active += running;
            shares.push(running as f64 / kl.len() as f64);
            let k = k_series(kl, kr).map_err(wrap)?;
            if let Some(tau) = correlation_time(&k, p.sample_dt).map_err(wrap)? {
                corr.push(tau);
            }
            let modes: Vec<Mode> = kl
                .chunks_exact(window)
                .zip(kr.chunks_exact(window))
                .map(|(a, b)| classify_window(a, b, &params))
                .collect::<Result<_, _>>()
                .map_err(wrap)?;
            let n_sw = mode_switches(&modes);
            switches += n_sw;
            if first_switch.is_none() {
                let mut last: Option<Mode> = None;
                for (i, &m) in modes.iter().enumerate().filter(|(_, m)| m.is_mode()) {
                    if let Some(l) = last.filter(|&l| l != m) {
                        first_switch = Some((r, t[i * window] - p.sample_dt, l, m));
                        break;
                    }
                    last = Some(m);
                }
            }
            for (i, &m) in modes.iter().enumerate() {
                m_rep.push(r as f64);
                m_start.push(t[i * window] - p.sample_dt);
                m_code.push(match m {
                    Mode::Left => -1.0,
                    Mode::Right => 1.0,
                    Mode::Competitive => 0.0,
                    Mode::Still => 2.0,
                });
            }
            ctx.write_svg(&format!("ke_map_rep{r}.svg"), self.heat_map(table, &p, r)?)?;
            let intervals: Vec<plot::Interval> = phases(&modes)
                .iter()
                .map(|ph| plot::Interval {
                    start: t[ph.start * window] - p.sample_dt,
                    end: t[ph.end * window - 1],
                    label: mode_label(ph.mode).into(),
                })
                .collect();
            let svg = super::common::k_lr_svg(
                format!(
                    "replica {r}: -k_l and k_r, w = {}, T = {}; modes of windows of {}, \
                     switches: {n_sw}",
                    p.width, p.feed_interval, p.mode_window
                ),
                t,
                (kl, kr),
                intervals,
                &["left mode", "right mode", "CS", "still"],
                None,
            )?;
            ctx.write_svg(&format!("k_lr_rep{r}.svg"), svg)?;
        }
        let mode_rows = Table::new()
            .with("replica", "1", m_rep)
            .with("t_start", "sqrt(d/g)", m_start)
            .with("mode", "-1 left, 1 right, 0 CS, 2 still", m_code);
        ctx.write_table("modes.csv", &mode_rows)?;

        let share = active as f64 / samples as f64;
        let (_, share_err) = super::common::mean_sem(&shares);
        doc.compare(
            Comparison::claim(
                "share of samples with an avalanche running (k_l + k_r > 1)",
                "",
                share,
                Some(share_err),
                "continuous avalanches",
                Rule::above(
                    paper.continuous_share,
                    format!(
                        "avalanches continuous: running in >= {} of the samples",
                        paper.continuous_share
                    ),
                ),
            )
            .with_note(format!(
                "avalanche: k_l + k_r > {} m g d; error from the {} replicas' own shares",
                p.avalanche_energy,
                shares.len()
            )),
        );
        let switch_note = match first_switch {
            Some((r, t, from, to)) => format!(
                "first: replica {r}, {} to {} at t = {t:.0}; windows of {}",
                mode_label(from),
                mode_label(to),
                p.mode_window
            ),
            None => format!("windows of {}", p.mode_window),
        };
        doc.compare(
            Comparison::claim(
                "left <-> right mode switches in the map",
                "",
                switches as f64,
                None,
                "a switch from the right slope to the left",
                Rule::above(1.0, "a switch occurs: at least one (counted in these runs)"),
            )
            .with_note(format!(
                "{switch_note}; {} replicas x {} time units",
                p.replicas, p.duration
            )),
        );
        let (tau, tau_err) = super::common::mean_sem(&corr);
        let tau_in_t = tau / p.feed_interval;
        doc.compare(
            Comparison::claim(
                "correlation time of K, in units of T",
                "T",
                tau_in_t,
                Some(tau_err / p.feed_interval),
                "runs of avalanches last much longer than T",
                Rule::above(
                    paper.long_runs_in_t,
                    format!(
                        "runs of avalanches much longer than T: K correlated over >= {} T",
                        paper.long_runs_in_t
                    ),
                ),
            )
            .with_note(format!(
                "1/e time of the autocorrelation of K (eq. 6), mean and error over {} replicas",
                corr.len()
            )),
        );
        let label = format!("w = {}, T = {}", p.width, p.feed_interval);
        if let Some(c) = super::common::steady_state(&label, None, &tables) {
            doc.compare(c);
        }
        doc.number("avalanche_share", share);
        doc.number("mode_switches", switches as f64);
        doc.number("k_correlation_time", tau);
        ctx.write_result(&doc)?;
        Ok(())
    }
}

impl Fig08 {
    /// The heat map of one replica's kinetic-energy columns, `map_time_bin` samples per row.
    fn heat_map(&self, table: &Table, p: &Params, r: usize) -> Result<String, ExperimentError> {
        let cols: Vec<&[f64]> = table
            .columns
            .iter()
            .filter(|c| c.name.starts_with("ke_x"))
            .map(|c| c.values.as_slice())
            .collect();
        let nx = cols.len();
        let rows = table.n_rows() / p.map_time_bin;
        let t = table.values("t")?;
        let t0 = t[0] - p.sample_dt;
        let lo = -0.5 * nx as f64 * p.ke_bin_width;
        let x_edges = (0..=nx).map(|k| lo + k as f64 * p.ke_bin_width).collect();
        let row_time = p.map_time_bin as f64 * p.sample_dt;
        let y_edges = (0..=rows).map(|k| t0 + k as f64 * row_time).collect();
        let mut values = Vec::with_capacity(nx * rows);
        let mut vmax = 0.0f64;
        for iy in 0..rows {
            let span = iy * p.map_time_bin..(iy + 1) * p.map_time_bin;
            for col in &cols {
                let v = col[span.clone()].iter().sum::<f64>() / p.map_time_bin as f64;
                vmax = vmax.max(v);
                values.push(v);
            }
        }
        plot::heat_map_svg(&plot::HeatMap {
            title: format!(
                "replica {r}: KE per {} d bin, w = {}, H = {}, T = {}",
                p.ke_bin_width, p.width, p.release_height, p.feed_interval
            ),
            colour_label: format!("kinetic energy [m g d], mean over {row_time}"),
            x_edges,
            y_edges,
            values,
            log_colour: true,
            colour_range: Some((p.colour_min, vmax.max(p.colour_min * 10.0))),
            size: (720, 820),
            ..Default::default()
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The ci, quick and paper profiles of `experiments/fig08_ke_map.toml` all parse.
    #[test]
    fn every_profile_parses() {
        let dir = crate::experiment::experiments_dir();
        let all =
            crate::experiment::profile::check_all_profiles::<Params>(&dir, "fig08_ke_map").unwrap();
        assert_eq!(all.len(), 3);
    }
}
