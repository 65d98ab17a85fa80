//! Sleeping changes no observable beyond its statistical error (issue 7): paired pile runs with
//! sleeping off and on (the default thresholds of [`crate::dem::sleep`], or the profile's
//! `criterion` table to try others), the same seed for both runs of a pair, compared on what the
//! paper measures:
//! - **Fig. 4 setting** (H = 20, T = 2): alpha of the x_top spectrum (replica-averaged, fitted
//!   over the profile's window; error: the larger of the fit's, its noise floor included, and
//!   the spread of the pairs' own differences);
//! - **slope at T = 2** (the speed-vs-error experiment's small pile, where sleeping moved the
//!   slope angle by -1.63 +- 0.63 deg): the mean slope angle of both flanks, mean N_l, N_r;
//! - **slow feeding** (H = 20, T = 80, several w): T_a (mean avalanche lifetime, k > threshold;
//!   error over blocks, below), f(w) (std of N_l, N_r), and at one width the time
//!   shares of the Fig. 9 modes (windows classified as in [`super::fig09_slow_modes`]).
//!
//! Errors of T_a, f(w), the slope, N and the mode shares: each replica's series is cut into `blocks`
//! equal blocks, the quantity computed per block, and the standard error taken over all blocks
//! of all replicas (blocks much longer than the correlation time are needed for this to be
//! honest; the profiles say how long they are). The two runs of a pair start from the same
//! state with the same seed, but the dynamics is chaotic, so they decorrelate within a few time
//! units and the difference's error is sqrt(s_off^2 + s_on^2). A difference counts as "no
//! change" when it is within 2 of those errors; at ~20 compared quantities about one may exceed
//! 2 sigma by chance, so the report lists every z.
//!
//! Cost: each task records the awake grains at every sample (`n_moving`); the work ratio
//! off / on is the mobile grains summed over the samples over the awake ones (deterministic). The
//! wall time of each task run in this invocation is reported in `summary.md` (not in the data:
//! cached tasks show none).
//!
//! Composition only: the physics is in [`crate::dem`], the statistics in [`crate::analysis`].

use super::common::task_checkpoint_every;
use super::common::{block_mean, block_stat, column_sum, FittedSpectrum, Pair, PileRun};
use crate::analysis::{avalanche_runs, classify_active_window, fluctuation, Mode};
use crate::dem::config::FeedPoint;
use crate::dem::scene::Scene;
use crate::dem::sleep::SleepConfig;
use crate::dem::D2;
use crate::experiment::{
    plot, Comparison, Experiment, ExperimentError, ResultDoc, RunContext, Table, Task,
};
use crate::observe::slope_angles;
use crate::simulate::{pile_cache_dir, prepared_scene_2d, run_from, RunSource};
use serde::Deserialize;
use std::collections::BTreeMap;
use std::path::Path;
use std::sync::Mutex;

/// The experiment.
pub struct SleepEffect;

/// One pile setting (H, T, w, replicas, lengths).
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct Setting {
    /// Table width w [d].
    width: f64,
    /// Release height H [d]. Paper: 20.
    release_height: f64,
    /// Feed interval T [sqrt(d/g)].
    feed_interval: f64,
    /// Pairs of runs (off, on) [1].
    replicas: u64,
    /// Feeding before sampling [sqrt(d/g)].
    warmup: f64,
    /// Sampled time per run [sqrt(d/g)].
    duration: f64,
    /// Sample interval [sqrt(d/g)].
    sample_dt: f64,
}

/// The Fig. 4 block: a setting and the fit window.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct SpectrumBlock {
    #[serde(flatten)]
    setting: Setting,
    /// Fit window [f_lo, f_hi] [1/sqrt(d/g)].
    fit: [f64; 2],
}

/// The slow-feeding block (T_a, f(w), modes).
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct SlowBlock {
    /// Table widths w [d].
    widths: Vec<f64>,
    /// Release height H [d]. Paper: 20.
    release_height: f64,
    /// Feed interval T [sqrt(d/g)]. Paper: 80.
    feed_interval: f64,
    /// Pairs of runs per width [1].
    replicas: u64,
    /// Feeding before sampling [sqrt(d/g)].
    warmup: f64,
    /// Sampled time per run [sqrt(d/g)].
    duration: f64,
    /// Sample interval [sqrt(d/g)]; must resolve avalanche lifetimes (0.1).
    sample_dt: f64,
    /// Avalanche threshold of T_a [m g d]. Paper: 1.
    threshold: f64,
    /// The width whose series are classified into modes [d] (one of `widths`).
    modes_width: f64,
    /// Length of a classified window [sqrt(d/g)].
    mode_window: f64,
    /// Fewest avalanche samples for a classified window [1].
    min_active: usize,
    /// Fraction of avalanche samples one sign of K must reach for a mode [1]. Paper: 0.8.
    mode_threshold: f64,
}

/// The sleep criterion of the sleep-on runs (the `criterion` table; every field defaults to
/// [`SleepConfig`]'s default, so an absent table means the default thresholds).
#[derive(Clone, Copy, Debug, Deserialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
struct Criterion {
    /// Still speed, for |v| and r |w| [sqrt(g d)]. Default 0.01 (`sleep.speed`).
    speed: f64,
    /// Still net force and torque / r [m_i g]. Default 0.1 (`sleep.force`).
    force: f64,
    /// Still time before sleeping [sqrt(d/g)]. Default 1.0 (`sleep.time`).
    time: f64,
    /// Net force on a boundary sleeper that wakes it [m_i g]. Default 0.3 (`sleep.wake_force`).
    wake_force: f64,
}

impl Default for Criterion {
    fn default() -> Self {
        let d = SleepConfig::default();
        Criterion {
            speed: d.speed,
            force: d.force,
            time: d.time,
            wake_force: d.wake_force,
        }
    }
}

impl Criterion {
    /// The scene's sleep config with these thresholds (sleeping on).
    fn config(self) -> SleepConfig {
        SleepConfig {
            enabled: true,
            speed: self.speed,
            force: self.force,
            time: self.time,
            wake_force: self.wake_force,
            ..SleepConfig::default()
        }
    }

    /// How the report names it.
    fn describe(self) -> String {
        let tag = if self == Criterion::default() {
            "the default thresholds"
        } else {
            "thresholds not the default"
        };
        format!(
            "{tag}: speed {}, force {}, time {}, wake_force {}",
            self.speed, self.force, self.time, self.wake_force
        )
    }
}

/// Profile parameters (`experiments/sleep_effect.toml`).
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct Params {
    /// Blocks per series for the block standard errors [1] (>= 2).
    blocks: usize,
    /// Differences beyond this many combined standard errors count as a change [1].
    max_z: f64,
    /// Fig. 4 setting.
    spectrum: SpectrumBlock,
    /// Further spectrum settings where sleeping is used (Fig. 5 at T >= 20, the T = 80 runs):
    /// alpha of x_top off and on at each. Default: none.
    #[serde(default)]
    more_spectra: Vec<SpectrumBlock>,
    /// Slope at T = 2.
    slope: Setting,
    /// Slow feeding.
    slow: SlowBlock,
    /// The sleep criterion of the sleep-on runs. Default: the default thresholds.
    #[serde(default)]
    criterion: Criterion,
}

/// What a task runs.
#[derive(Clone, Debug)]
struct Job {
    run: PileRun,
    /// Sample the slope angles too.
    slopes: bool,
    /// The sleep criterion if `run.sleep`.
    criterion: Criterion,
}

/// Runs one pile: the prepared pile fed for the warm-up, then sampled (the observables of
/// [`crate::observe::OBSERVABLE_COLUMNS`], the awake grains `n_moving` and, if asked, both flanks' slope angles
/// with a validity flag: an undefined slope is stored as 0 with `slope_valid` = 0). The same
/// schedule as [`crate::simulate::run_2d`] (so the sleep-off series are those of the other
/// experiments for the same config and seed), checkpointed in `resume` (the task's resume
/// directory) like the other 2D pile tasks, so a killed task continues where it was.
fn run_job(job: &Job, seed: u64, resume: &Path) -> Result<Table, ExperimentError> {
    let mut cfg = job.run.config(seed)?;
    if cfg.sleep.enabled {
        cfg.sleep = job.criterion.config();
    }
    cfg.checkpoint_every = Some(task_checkpoint_every(cfg.warmup, cfg.duration));
    cfg.validate()
        .map_err(|e| ExperimentError::wrap("sleep_effect profile, `criterion`", e))?;
    let width = cfg.width;
    let cache = pile_cache_dir();
    let start = || prepared_scene_2d(&cfg, &cache);
    let mut extra_columns = vec![("n_moving", "1")];
    if job.slopes {
        extra_columns.extend([
            ("slope_left", "deg"),
            ("slope_right", "deg"),
            ("slope_valid", "1"),
        ]);
    }
    let extra = |s: &Scene<D2>| {
        let sl = &s.world.sleep;
        let mut row = vec![if sl.enabled() {
            sl.moving.len() as f64
        } else {
            s.mobile_count() as f64
        }];
        if job.slopes {
            let (l, r) = slope_angles(&s.world.grains, width);
            let ok = l.is_finite() && r.is_finite();
            row.extend([
                if ok { l } else { 0.0 },
                if ok { r } else { 0.0 },
                if ok { 1.0 } else { 0.0 },
            ]);
        }
        row
    };
    let source = RunSource {
        start: &start,
        rng_seed: cfg.seed,
        extra_columns: &extra_columns,
        extra: &extra,
    };
    Ok(run_from::<D2>(&cfg, &source, Some(resume))
        .map_err(|e| ExperimentError::wrap("pile run", e))?
        .series)
}

/// Sleeping off (index 0) or on (1).
const MODES: [&str; 2] = ["off", "on"];

/// The work ratio off / on of paired series: mobile grains summed over the samples of the
/// sleep-off runs over awake grains summed over those of the sleep-on runs.
fn work_ratio(off: &[&Table], on: &[&Table]) -> Result<f64, ExperimentError> {
    Ok(column_sum(off, "n_moving")? / column_sum(on, "n_moving")?.max(1.0))
}

impl Experiment for SleepEffect {
    fn name(&self) -> &'static str {
        "sleep_effect"
    }
    fn target(&self) -> &'static str {
        "sleep-effect"
    }
    fn title(&self) -> &'static str {
        "Sleeping off against on: alpha (Fig. 4), slope at T = 2, T_a, f(w) and the Fig. 9 modes"
    }

    fn run(&self, ctx: &mut RunContext) -> Result<(), ExperimentError> {
        let p: Params = ctx.params()?;
        let bad = |field: &str, msg: String| {
            ExperimentError::wrap(format!("sleep_effect profile, `{field}`"), msg)
        };
        if p.blocks < 2 {
            return Err(bad("blocks", format!("{} (allowed: >= 2)", p.blocks)));
        }
        if !(p.max_z.is_finite() && p.max_z > 0.0) {
            return Err(bad("max_z", format!("{} (allowed: > 0)", p.max_z)));
        }
        p.criterion
            .config()
            .validate()
            .map_err(|e| ExperimentError::wrap("sleep_effect profile, `criterion`", e))?;
        let s = &p.slow;
        if !s.widths.contains(&s.modes_width) {
            return Err(bad(
                "slow.modes_width",
                format!(
                    "{} (allowed: one of slow.widths {:?})",
                    s.modes_width, s.widths
                ),
            ));
        }
        let window = (s.mode_window / s.sample_dt).round() as usize;
        if window == 0 || s.mode_window > s.duration || s.min_active == 0 {
            return Err(bad(
                "slow.mode_window",
                format!(
                    "{} with min_active {} (allowed: sample_dt <= mode_window <= duration, \
                     min_active >= 1)",
                    s.mode_window, s.min_active
                ),
            ));
        }
        let pile = |st: &Setting, sleep: bool| PileRun {
            width: st.width,
            release_height: st.release_height,
            feed_interval: st.feed_interval,
            feed: FeedPoint::Point { x: 0.0 },
            warmup: st.warmup,
            duration: st.duration,
            sample_dt: st.sample_dt,
            dt: None,
            sleep,
        };
        let slow_settings: Vec<Setting> = s
            .widths
            .iter()
            .map(|&w| Setting {
                width: w,
                release_height: s.release_height,
                feed_interval: s.feed_interval,
                replicas: s.replicas,
                warmup: s.warmup,
                duration: s.duration,
                sample_dt: s.sample_dt,
            })
            .collect();
        // Blocks: (point, setting, slopes); tasks per block: off and on per replica, the same
        // point (hence seed) for both.
        let mut blocks: Vec<(String, Setting, bool)> = vec![
            ("spectrum".into(), p.spectrum.setting.clone(), false),
            ("slope".into(), p.slope.clone(), true),
        ];
        for st in &slow_settings {
            blocks.push((format!("slow/w={}", st.width), st.clone(), false));
        }
        // The further spectrum settings last, so that the blocks before keep their places.
        let first_more = blocks.len();
        for sp in &p.more_spectra {
            let st = &sp.setting;
            blocks.push((
                format!("spectrum/w={}/T={}", st.width, st.feed_interval),
                st.clone(),
                false,
            ));
        }
        let mut tasks = Vec::new();
        for (point, st, slopes) in &blocks {
            for (m, mode) in MODES.iter().enumerate() {
                let run = pile(st, m == 1);
                let size = run.size()?;
                for r in 0..st.replicas {
                    tasks.push(
                        Task::with_data(
                            point.clone(),
                            r,
                            Job {
                                run: run.clone(),
                                slopes: *slopes,
                                criterion: p.criterion,
                            },
                        )
                        .keyed(format!("{point}/sleep={mode}/rep={r}"))
                        .sized(size),
                    );
                }
            }
        }
        let walls: Mutex<BTreeMap<String, f64>> = Mutex::new(BTreeMap::new());
        let tables = ctx.run_tasks(tasks, |t| {
            let start = std::time::Instant::now();
            let out = run_job(t.data, t.seed, t.resume_dir)?;
            let wall = start.elapsed().as_secs_f64();
            walls
                .lock()
                .map_err(|_| ExperimentError::wrap("wall times", "lock poisoned"))?
                .insert(t.key.to_string(), wall);
            Ok::<_, ExperimentError>(out)
        })?;
        let walls = walls.into_inner().unwrap_or_default();

        // Split the tables back into blocks: off then on, replicas each.
        let mut by_block: Vec<[Vec<&Table>; 2]> = Vec::new();
        let mut k = 0;
        for (_, st, _) in &blocks {
            let n = st.replicas as usize;
            let off: Vec<&Table> = tables[k..k + n].iter().collect();
            let on: Vec<&Table> = tables[k + n..k + 2 * n].iter().collect();
            k += 2 * n;
            by_block.push([off, on]);
        }
        let wall_of = |point: &str, mode: &str| -> Option<f64> {
            let prefix = format!("{point}/sleep={mode}/");
            let v: Vec<f64> = walls
                .iter()
                .filter(|(k, _)| k.starts_with(&prefix))
                .map(|(_, w)| *w)
                .collect();
            (!v.is_empty()).then(|| v.iter().sum())
        };

        let mut rows: Vec<(String, String, Pair)> = Vec::new(); // (quantity, unit, values)
        let nb = p.blocks;

        // Fig. 4: alpha of x_top.
        {
            let st = &p.spectrum.setting;
            let mut fits = Vec::new();
            let mut curves = Vec::new();
            for (m, mode) in MODES.iter().enumerate() {
                let series: Vec<Vec<f64>> = by_block[0][m]
                    .iter()
                    .map(|t| t.values("x_top").map(<[f64]>::to_vec))
                    .collect::<Result<_, _>>()?;
                let fs = FittedSpectrum::of(&series, st.sample_dt, p.spectrum.fit)?;
                curves.push(fs.curve(&format!("x_top, sleeping {mode}"), None));
                fits.push((fs.fit.alpha, fs.alpha_err()));
            }
            rows.push((
                format!("alpha of x_top, w = {}, T = {}", st.width, st.feed_interval),
                "1".into(),
                Pair {
                    off: fits[0],
                    on: fits[1],
                },
            ));
            let svg = plot::spectrum_svg(&plot::SpectrumPlot {
                title: format!(
                    "S(f) of x_top, w = {}, H = {}, T = {}: sleeping off and on",
                    st.width, st.release_height, st.feed_interval
                ),
                curves,
                ..Default::default()
            })?;
            ctx.write_svg("spectrum_x_top.svg", svg)?;
        }

        // Alpha off and on where sleeping is used: the replica-averaged fits (their errors
        // combined as independent) and, pair by pair (the same seed off and on), the replicas' own
        // differences; the larger error decides.
        for (i, sp) in p.more_spectra.iter().enumerate() {
            let st = &sp.setting;
            let [off, on] = &by_block[first_more + i];
            let x = |ts: &[&Table]| -> Result<Vec<Vec<f64>>, ExperimentError> {
                ts.iter()
                    .map(|t| t.values("x_top").map(<[f64]>::to_vec))
                    .collect::<Result<_, _>>()
            };
            let (xo, xn) = (x(off)?, x(on)?);
            let (fo, fn_) = (
                FittedSpectrum::of(&xo, st.sample_dt, sp.fit)?,
                FittedSpectrum::of(&xn, st.sample_dt, sp.fit)?,
            );
            let mut diffs = Vec::new();
            for (a, b) in xo.iter().zip(&xn) {
                let one = |v: &Vec<f64>| {
                    FittedSpectrum::of(std::slice::from_ref(v), st.sample_dt, sp.fit)
                        .map(|f| f.fit.alpha)
                };
                diffs.push(one(b)? - one(a)?);
            }
            let paired = super::common::mean_sem(&diffs).1;
            let pooled = fo.alpha_err().hypot(fn_.alpha_err());
            let err = if paired.is_finite() {
                paired.max(pooled)
            } else {
                pooled
            };
            // The pair's sides carry the fits; the difference's error is the larger estimate.
            let share = err / pooled;
            rows.push((
                format!("alpha of x_top, w = {}, T = {}", st.width, st.feed_interval),
                "1".into(),
                Pair {
                    off: (fo.fit.alpha, fo.alpha_err() * share),
                    on: (fn_.fit.alpha, fn_.alpha_err() * share),
                },
            ));
        }

        // Slope at T = 2, mean N_l and N_r there.
        {
            let st = &p.slope;
            let slope = |t: &Table, a: usize, b: usize| -> Result<Option<f64>, ExperimentError> {
                let (l, r, ok) = (
                    &t.values("slope_left")?[a..b],
                    &t.values("slope_right")?[a..b],
                    &t.values("slope_valid")?[a..b],
                );
                let v: Vec<f64> = (0..b - a)
                    .filter(|&i| ok[i] != 0.0)
                    .map(|i| 0.5 * (l[i] + r[i]))
                    .collect();
                Ok((!v.is_empty()).then(|| v.iter().sum::<f64>() / v.len() as f64))
            };
            let tag = format!("w = {}, T = {}", st.width, st.feed_interval);
            rows.push((
                format!("slope angle (mean of both flanks), {tag}"),
                "deg".into(),
                Pair {
                    off: block_stat(&by_block[1][0], nb, slope)?,
                    on: block_stat(&by_block[1][1], nb, slope)?,
                },
            ));
            for c in ["n_l", "n_r"] {
                rows.push((
                    format!("mean {c}, {tag}"),
                    "1".into(),
                    Pair {
                        off: block_stat(&by_block[1][0], nb, block_mean(c))?,
                        on: block_stat(&by_block[1][1], nb, block_mean(c))?,
                    },
                ));
            }
        }

        // Slow feeding: T_a, f(w), modes.
        let mut ta_plot: [Vec<f64>; 4] = Default::default(); // off, off_err, on, on_err
        let mut fw_plot: [Vec<f64>; 4] = Default::default();
        for (i, st) in slow_settings.iter().enumerate() {
            let [off, on] = &by_block[2 + i];
            let tag = format!("w = {}, T = {}", st.width, st.feed_interval);
            // T_a by the lifetime experiment's rule (gaps shorter than its MERGE_GAP closed), its
            // error from the blocks (several feeds long), not from the avalanches of one run.
            let max_gap = ((super::lifetime::MERGE_GAP / st.sample_dt) - 1e-9).ceil() as usize;
            let ta_of = |t: &Table, a: usize, b: usize| -> Result<Option<f64>, ExperimentError> {
                let mut lifetimes = Vec::new();
                for c in ["k_l", "k_r"] {
                    let runs = avalanche_runs(&t.values(c)?[a..b], s.threshold)
                        .map_err(|e| ExperimentError::wrap("avalanche runs", e))?;
                    lifetimes.extend(
                        crate::analysis::merge_runs(&runs, max_gap)
                            .iter()
                            .filter(|r| !r.is_cut())
                            .map(|r| r.len as f64 * st.sample_dt),
                    );
                }
                Ok((!lifetimes.is_empty())
                    .then(|| lifetimes.iter().sum::<f64>() / lifetimes.len() as f64))
            };
            let ta = [block_stat(off, nb, ta_of)?, block_stat(on, nb, ta_of)?];
            let ta = Pair {
                off: ta[0],
                on: ta[1],
            };
            rows.push((format!("T_a, {tag}"), "sqrt(d/g)".into(), ta));
            let fw = |t: &Table, a: usize, b: usize| -> Result<Option<f64>, ExperimentError> {
                let f = fluctuation(&t.values("n_l")?[a..b], &t.values("n_r")?[a..b])
                    .map_err(|e| ExperimentError::wrap("f(w)", e))?;
                Ok(Some(f.f_w))
            };
            let fwp = Pair {
                off: block_stat(off, nb, fw)?,
                on: block_stat(on, nb, fw)?,
            };
            rows.push((
                format!("f(w) over blocks of {:.0}, {tag}", st.duration / nb as f64),
                "1".into(),
                fwp,
            ));
            for (k, v) in [ta.off.0, ta.off.1, ta.on.0, ta.on.1]
                .into_iter()
                .enumerate()
            {
                ta_plot[k].push(if v.is_finite() { v } else { 0.0 });
            }
            for (k, v) in [fwp.off.0, fwp.off.1, fwp.on.0, fwp.on.1]
                .into_iter()
                .enumerate()
            {
                fw_plot[k].push(v);
            }
            if st.width == s.modes_width {
                // Mode shares per block: the windows of a block classified, their classes'
                // fractions.
                for (class, name) in [
                    (Mode::Left, "left"),
                    (Mode::Right, "right"),
                    (Mode::Competitive, "CS"),
                    (Mode::Still, "quiet"),
                ] {
                    let share = |t: &Table,
                                 a: usize,
                                 b: usize|
                     -> Result<Option<f64>, ExperimentError> {
                        let kl = &t.values("k_l")?[a..b];
                        let kr = &t.values("k_r")?[a..b];
                        let modes: Vec<Mode> = kl
                            .chunks_exact(window)
                            .zip(kr.chunks_exact(window))
                            .map(|(x, y)| {
                                classify_active_window(x, y, 1.0, s.min_active, s.mode_threshold)
                            })
                            .collect::<Result<_, _>>()
                            .map_err(|e| ExperimentError::wrap("modes", e))?;
                        Ok((!modes.is_empty()).then(|| {
                            modes.iter().filter(|&&m| m == class).count() as f64
                                / modes.len() as f64
                        }))
                    };
                    rows.push((
                        format!(
                            "time share of {name} windows ({:.0} long), {tag}",
                            s.mode_window
                        ),
                        "1".into(),
                        Pair {
                            off: block_stat(off, nb, share)?,
                            on: block_stat(on, nb, share)?,
                        },
                    ));
                }
            }
        }

        // Results.
        let mut doc = ResultDoc::new();
        let mut table_cols: [Vec<f64>; 8] = Default::default();
        let mut names = Vec::new();
        let mut changed = 0;
        let mut compared = 0;
        for (q, unit, v) in &rows {
            let z = v.z();
            let ok = z.is_finite() && z.abs() <= p.max_z;
            if v.diff().is_finite() {
                compared += 1;
                if !ok {
                    changed += 1;
                }
            }
            doc.compare(
                Comparison::claim(
                    format!("on - off: {q}"),
                    unit.clone(),
                    v.diff(),
                    Some(v.sigma()),
                    "sleeping changes nothing that matters (our check)",
                    super::common::no_change_rule(q, unit, v.off.0),
                )
                .as_check()
                .with_note(format!(
                    "off {:.4} +- {:.4}, on {:.4} +- {:.4}; difference {:.4} +- {:.4} (z = {:.2})",
                    v.off.0,
                    v.off.1,
                    v.on.0,
                    v.on.1,
                    v.diff(),
                    v.sigma(),
                    z
                )),
            );
            names.push(q.clone());
            for (k, x) in [
                v.off.0,
                v.off.1,
                v.on.0,
                v.on.1,
                v.diff(),
                v.sigma(),
                z,
                if ok { 1.0 } else { 0.0 },
            ]
            .into_iter()
            .enumerate()
            {
                table_cols[k].push(if x.is_finite() { x } else { 0.0 });
            }
        }
        doc.number("quantities_compared", compared as f64);
        doc.number("quantities_beyond_max_z", changed as f64);
        let [a, b, c, d, e, f, g, h] = table_cols;
        let index: Vec<f64> = (0..names.len()).map(|i| i as f64).collect();
        ctx.write_table(
            "comparison.csv",
            &Table::new()
                .with("quantity_index", "1", index)
                .with("off", "", a)
                .with("off_err", "", b)
                .with("on", "", c)
                .with("on_err", "", d)
                .with("difference", "", e)
                .with("difference_err", "", f)
                .with("z", "1", g)
                .with("no_change", "1", h),
        )?;

        // Work ratios (deterministic) and wall times (this invocation only).
        let mut summary = format!(
            "# Sleeping off against on\n\nSleeping on: {}.\n\nQuantities (index in \
             comparison.csv):\n\n",
            p.criterion.describe()
        );
        for (i, (q, unit, v)) in rows.iter().enumerate() {
            summary.push_str(&format!(
                "{i}. {q} [{unit}]: off {:.4} +- {:.4}, on {:.4} +- {:.4}, on - off = {:.4} +- \
                 {:.4} (z = {:.2})\n",
                v.off.0,
                v.off.1,
                v.on.0,
                v.on.1,
                v.diff(),
                v.sigma(),
                v.z()
            ));
        }
        summary.push_str(
            "\nCost of sleeping: work = mobile grains summed over the samples (off) over awake \
             grains summed over the samples (on); wall = the tasks' wall seconds in the run that \
             wrote this file (none for cached tasks; one core each, machine shared).\n\n",
        );
        let mut work_cols: [Vec<f64>; 2] = Default::default();
        for (b, (point, st, _)) in blocks.iter().enumerate() {
            let ratio = work_ratio(&by_block[b][0], &by_block[b][1])?;
            let key = point.replace(['/', '='], "_");
            doc.number(format!("work_ratio_{key}"), ratio);
            work_cols[0].push(st.width);
            work_cols[1].push(ratio);
            let wall = match (wall_of(point, "off"), wall_of(point, "on")) {
                (Some(a), Some(b)) => format!(
                    "wall off {a:.1} s, on {b:.1} s, ratio {:.2}",
                    a / b.max(1e-9)
                ),
                _ => "wall: cached".to_string(),
            };
            summary.push_str(&format!(
                "- {point} (w = {}, T = {}, {} pairs x {} time units): work ratio {ratio:.2}; \
                 {wall}\n",
                st.width, st.feed_interval, st.replicas, st.duration
            ));
        }
        summary.push_str(&format!(
            "\n{changed} of {compared} differences beyond {} combined standard errors.\n",
            p.max_z
        ));
        ctx.write_text("summary.md", &summary)?;
        ctx.write_table(
            "work_ratio.csv",
            &Table::new().with("w", "d", work_cols[0].clone()).with(
                "work_off_over_on",
                "1",
                work_cols[1].clone(),
            ),
        )?;
        let svg = plot::scatter_svg(&plot::ScatterPlot {
            title: format!("T = {}: T_a and f(w), sleeping off and on", s.feed_interval),
            x: plot::Axis::linear("w [d]"),
            y: plot::Axis::linear("T_a [sqrt(d/g)], f(w) [grains]"),
            groups: vec![
                plot::Group {
                    label: "T_a, off".into(),
                    x: s.widths.clone(),
                    y: ta_plot[0].clone(),
                    y_err: Some(ta_plot[1].clone()),
                },
                plot::Group {
                    label: "T_a, on".into(),
                    x: s.widths.clone(),
                    y: ta_plot[2].clone(),
                    y_err: Some(ta_plot[3].clone()),
                },
                plot::Group {
                    label: "f(w), off".into(),
                    x: s.widths.clone(),
                    y: fw_plot[0].clone(),
                    y_err: Some(fw_plot[1].clone()),
                },
                plot::Group {
                    label: "f(w), on".into(),
                    x: s.widths.clone(),
                    y: fw_plot[2].clone(),
                    y_err: Some(fw_plot[3].clone()),
                },
            ],
            ..Default::default()
        })?;
        ctx.write_svg("slow_feeding.svg", svg)?;
        doc.notes.push(format!(
            "paired runs (same seed) with sleeping off and on ({}); errors: alpha's the larger \
             of its fits' (noise floor included) and the pairs' own differences', the rest's \
             (T_a too) over {nb} blocks per series; a difference counts as no change within {} \
             combined errors",
            p.criterion.describe(),
            p.max_z
        ));
        ctx.write_result(&doc)?;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The `criterion` table: absent, the default thresholds; given, its fields replace them
    /// (the rest stay the default); an unknown key or a bad value is refused naming the field.
    #[test]
    fn criterion_table_sets_the_thresholds() {
        let d = SleepConfig::default();
        assert_eq!(
            Criterion::default().config(),
            SleepConfig { enabled: true, ..d }
        );
        let c: Criterion = toml::from_str("time = 0.5\nwake_force = 1.0").unwrap();
        let cfg = c.config();
        assert_eq!((cfg.time, cfg.wake_force), (0.5, 1.0));
        assert_eq!((cfg.speed, cfg.force), (d.speed, d.force));
        assert!(c.describe().contains("not the default"));
        let bad = toml::from_str::<Criterion>("wake = 1.0")
            .unwrap_err()
            .to_string();
        assert!(bad.contains("wake"), "{bad}");
        let low: Criterion = toml::from_str("wake_force = 0.05").unwrap();
        let msg = low.config().validate().unwrap_err().to_string();
        assert!(msg.contains("sleep.wake_force"), "{msg}");
    }

    /// The ci, quick, decide and paper profiles of `experiments/sleep_effect.toml` all parse;
    /// decide adds the alpha checks at T = 20 and T = 80.
    #[test]
    fn every_profile_parses() {
        let dir = crate::experiment::experiments_dir();
        let all =
            crate::experiment::profile::check_all_profiles::<Params>(&dir, "sleep_effect").unwrap();
        assert_eq!(all.len(), 4);
        let t: Vec<f64> = all[2]
            .more_spectra
            .iter()
            .map(|m| m.setting.feed_interval)
            .collect();
        assert_eq!(t, vec![20.0, 80.0]);
    }
}
