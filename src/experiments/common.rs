//! Pieces the figure modules share: a 2D pile run as a task (config in, raw series out), and the
//! spectrum-and-fit reduction of several replicas with its plot curve. Composition only; the
//! physics is in [`crate::dem`], the statistics in [`crate::analysis`].

use crate::analysis::{self, fit_power_law, log_bin, FitWindow, SpectrumPlan};
use crate::dem::config::{FeedPoint, PileConfig, Release, SceneConfig};
use crate::dem::D2;
use crate::experiment::result::format_number;
use crate::experiment::{plot, scene_size, Comparison, ExperimentError, Rule, Table, TaskSize};
use crate::simulate::{
    pile_cache_dir, run_checkpointed, run_from, steady_scene, RunOutput, RunSource,
};
use serde::{Deserialize, Serialize};
use std::path::Path;

/// The settings of one 2D pile run, as experiments' profiles give them.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PileRun {
    /// Table width w [d].
    pub width: f64,
    /// Release height H above the surface below the feed point [d].
    pub release_height: f64,
    /// Feed interval T [sqrt(d/g)].
    pub feed_interval: f64,
    /// Feed point rule.
    pub feed: FeedPoint,
    /// Feeding before sampling [sqrt(d/g)].
    pub warmup: f64,
    /// Sampled time [sqrt(d/g)].
    pub duration: f64,
    /// Sample interval [sqrt(d/g)].
    pub sample_dt: f64,
    /// Time step [sqrt(d/g)]; None: the default.
    pub dt: Option<f64>,
    /// Put resting grains to sleep ([`crate::dem::sleep`], default thresholds): pays off when
    /// feeding is slow (T = 80), costs about 18% when it is fast (T = 2; docs/perf-notes.md).
    pub sleep: bool,
}

impl PileRun {
    /// The scene config of this run with `seed`.
    pub fn config(&self, seed: u64) -> Result<SceneConfig, ExperimentError> {
        let cfg = SceneConfig {
            dim: 2,
            width: self.width,
            release_height: self.release_height,
            feed_interval: self.feed_interval,
            release: Release::AboveSurface,
            feed: self.feed,
            warmup: self.warmup,
            duration: self.duration,
            sample_dt: self.sample_dt,
            seed,
            dt: self.dt,
            contact: None,
            pile: PileConfig::default(),
            ke_bin_width: 0.0,
            sleep: crate::dem::sleep::SleepConfig {
                enabled: self.sleep,
                ..Default::default()
            },
            checkpoint_every: None,
            unchecked_dt: false,
            sort_steps: 0,
        };
        cfg.validate()
            .map_err(|e| ExperimentError::wrap("scene config", e))?;
        Ok(cfg)
    }

    /// Runs the pile with `seed` and returns its observables (`t, x_top, y_top, k_l, k_r, n_l,
    /// n_r, n_grains`), the raw data a task caches. Checkpoints in `resume` ([`PileRun::run`]).
    pub fn observables(&self, seed: u64, resume: &Path) -> Result<Table, ExperimentError> {
        Ok(self.run(seed, resume)?.series)
    }

    /// Runs the pile with `seed`: series, summary and final grains. The run checkpoints into
    /// `resume` (a task's [`crate::experiment::TaskInput::resume_dir`]) every
    /// [`task_checkpoint_every`] and resumes from a checkpoint it finds there, so a killed task
    /// continues where it was; the data are the same as an uninterrupted run's, bit for bit.
    pub fn run(
        &self,
        seed: u64,
        resume: &Path,
    ) -> Result<RunOutput<crate::dem::D2>, ExperimentError> {
        run_resumable(self.config(seed)?, resume, "pile run")
    }

    /// Like [`PileRun::observables`], but branched from the point's steady pile: the prepared
    /// pile fed for `grow` time units once ([`crate::simulate::steady_scene`], shared by every
    /// replica of the point), re-seeded with `seed` (the fed grains' diameters are this
    /// replica's from the first one on), fed for the warm-up (the decorrelation time), then
    /// sampled. `grow` = None is [`PileRun::observables`] itself. Checkpoints in `resume`.
    pub fn observables_grown(
        &self,
        seed: u64,
        resume: &Path,
        grow: Option<f64>,
    ) -> Result<Table, ExperimentError> {
        let Some(grow) = grow else {
            return self.observables(seed, resume);
        };
        let mut cfg = self.config(seed)?;
        cfg.checkpoint_every = Some(task_checkpoint_every(cfg.warmup, cfg.duration));
        let cache = pile_cache_dir();
        let start = || Ok(steady_scene::<D2>(&cfg, grow, &cache)?.reseeded(seed));
        let source = RunSource {
            start: &start,
            rng_seed: seed,
            extra_columns: &[],
            extra: &|_| Vec::new(),
        };
        Ok(run_from::<D2>(&cfg, &source, Some(resume))
            .map_err(|e| ExperimentError::wrap("pile run from the steady pile", e))?
            .series)
    }

    /// The run's size for cost estimates: initial grains x steps ([`scene_size`]).
    pub fn size(&self) -> Result<TaskSize, ExperimentError> {
        scene_size(&self.config(0)?).map_err(|e| ExperimentError::wrap("task size", e))
    }

    /// Runs the pile with `seed` and also samples the kinetic energy summed in x bins of
    /// `ke_bin_width` [d] over the table (the space-time map of Fig. 8): returns the observables
    /// with the map's columns (`ke_x<centre>`, m g d) appended, one row per sample.
    /// Checkpoints in `resume` ([`PileRun::run`]).
    pub fn observables_with_ke_map(
        &self,
        seed: u64,
        ke_bin_width: f64,
        resume: &Path,
    ) -> Result<Table, ExperimentError> {
        let mut cfg = self.config(seed)?;
        cfg.ke_bin_width = ke_bin_width;
        let out = run_resumable(cfg, resume, "pile run")?;
        let mut table = out.series;
        let map = out.ke_map.ok_or_else(|| {
            ExperimentError::wrap("pile run", "no kinetic-energy map (ke_bin_width = 0)")
        })?;
        for col in map.columns.into_iter().skip(1) {
            table.columns.push(col);
        }
        table.validate()?;
        Ok(table)
    }

    /// Samples per series.
    pub fn n_samples(&self) -> usize {
        (self.duration / self.sample_dt).round() as usize
    }
}

/// The shortest checkpoint interval of a task's run [sqrt(d/g)] ([`task_checkpoint_every`]).
pub const MIN_TASK_CHECKPOINT: f64 = 100.0;

/// The checkpoint interval of a task's run [sqrt(d/g)] with `warmup` and `duration`: a 256th of
/// its simulated time, at least [`MIN_TASK_CHECKPOINT`] (a ci-profile run writes none). A
/// checkpoint costs a few milliseconds for a w = 80 pile; a killed task loses at most one
/// interval.
pub fn task_checkpoint_every(warmup: f64, duration: f64) -> f64 {
    ((warmup + duration) / 256.0).max(MIN_TASK_CHECKPOINT)
}

/// Runs a task's 2D scene `cfg` (checked here) with the pile cache folder, checkpointing into
/// `resume` (the task's [`crate::experiment::TaskInput::resume_dir`]) every
/// [`task_checkpoint_every`] and resuming from a checkpoint found there; `what` names the run in
/// an error.
pub fn run_resumable(
    mut cfg: SceneConfig,
    resume: &Path,
    what: &str,
) -> Result<RunOutput<D2>, ExperimentError> {
    cfg.checkpoint_every = Some(task_checkpoint_every(cfg.warmup, cfg.duration));
    cfg.validate()
        .map_err(|e| ExperimentError::wrap("scene config", e))?;
    run_checkpointed::<D2>(&cfg, &pile_cache_dir(), resume)
        .map_err(|e| ExperimentError::wrap(what, e))
}

/// K(t) (eq. 6: +1 when k_l < k_r, else -1) of an observables table.
pub fn k_of(table: &Table) -> Result<Vec<f64>, ExperimentError> {
    let k_l = table.values("k_l")?;
    let k_r = table.values("k_r")?;
    analysis::modes::k_series(k_l, k_r).map_err(|e| ExperimentError::wrap("K series", e))
}

/// A replica-averaged spectrum with its fit and the exponent's honest error.
pub struct FittedSpectrum {
    /// The averaged spectrum.
    pub spectrum: analysis::Spectrum,
    /// Its power-law fit over the window.
    pub fit: analysis::PowerLawFit,
    /// Log-binned for plotting (20 bins per decade).
    pub binned: analysis::LogBinnedSpectrum,
    /// The periodogram's noise floor on alpha for these replicas and frequencies
    /// ([`analysis::alpha_noise_floor`]).
    pub alpha_floor: f64,
    /// The jackknife over replicas ([`analysis::alpha_jackknife`]; 4 or more replicas).
    pub alpha_jackknife: Option<f64>,
}

impl FittedSpectrum {
    /// Averages the spectra of `series` (one per replica, equal lengths, sample interval `dt`)
    /// and fits a power law over `window` = [f_lo, f_hi].
    pub fn of(series: &[Vec<f64>], dt: f64, window: [f64; 2]) -> Result<Self, ExperimentError> {
        let wrap = |e| ExperimentError::wrap("spectrum", e);
        let n = series.first().map_or(0, Vec::len);
        let mut plan = SpectrumPlan::new(n, dt).map_err(wrap)?;
        let spectrum = plan.mean_spectrum(series).map_err(wrap)?;
        let window = FitWindow::new(window[0], window[1]).map_err(wrap)?;
        let fit = fit_power_law(&spectrum, window).map_err(wrap)?;
        let binned = log_bin(&spectrum, 20).map_err(wrap)?;
        let alpha_floor = analysis::alpha_noise_floor(&spectrum, window).map_err(wrap)?;
        let alpha_jackknife = if series.len() >= 4 {
            let own = series
                .iter()
                .map(|s| plan.spectrum(s))
                .collect::<Result<Vec<_>, _>>()
                .map_err(wrap)?;
            analysis::alpha_jackknife(&own, window).map_err(wrap)?
        } else {
            None
        };
        Ok(FittedSpectrum {
            spectrum,
            fit,
            binned,
            alpha_floor,
            alpha_jackknife,
        })
    }

    /// The error of alpha the experiments report: the largest of the fit's residual standard
    /// error, the periodogram's noise floor and (from 4 replicas) the jackknife over replicas.
    /// Its +- 2 sigma interval holds a known exponent in 90-99% of synthetic trials
    /// (`analysis::fit` tests).
    pub fn alpha_err(&self) -> f64 {
        self.fit
            .alpha_stderr
            .max(self.alpha_floor)
            .max(self.alpha_jackknife.unwrap_or(0.0))
    }

    /// The plot curve: the log-binned spectrum with the fit line, labelled `label`.
    pub fn curve(&self, label: &str, shift: Option<f64>) -> plot::SpectrumCurve {
        plot::SpectrumCurve {
            label: label.to_string(),
            f: self.binned.f.clone(),
            s: self.binned.s.clone(),
            fit: Some(plot::PowerLawFit {
                alpha: self.fit.alpha,
                alpha_err: Some(self.alpha_err()),
                intercept: self.fit.intercept,
                f_lo: self.fit.f_lo,
                f_hi: self.fit.f_hi,
            }),
            shift,
        }
    }

    /// A dashed reference slope through the fit's value at the window's geometric centre.
    pub fn reference(&self, label: &str, slope: f64) -> plot::ReferenceSlope {
        let f_anchor = (self.fit.f_lo * self.fit.f_hi).sqrt();
        plot::ReferenceSlope {
            label: label.to_string(),
            slope,
            f_anchor,
            s_anchor: self.fit.predict(f_anchor) * 3.0,
            f_lo: self.fit.f_lo,
            f_hi: self.fit.f_hi,
        }
    }

    /// The raw averaged spectrum as a table (`f`, `S`), `unit` being S's unit.
    pub fn table(&self, unit: &str) -> Table {
        Table::new()
            .with("f", "1/sqrt(d/g)", self.spectrum.f.clone())
            .with("S", unit, self.spectrum.s.clone())
    }
}

/// `v` with every non-finite value (an error that is not known: one replica) written as 0, for
/// a table column (tables hold finite numbers only); the column's doc says 0 means "not known".
pub fn finite_or_zero(v: &[f64]) -> Vec<f64> {
    v.iter()
        .map(|&x| if x.is_finite() { x } else { 0.0 })
        .collect()
}

/// Mean and standard error of the mean of `v`, independent values (one per replica, or per block
/// several correlation times long): the sample std / sqrt(n), widened by t_{n-1} / z (the 95%
/// quantiles of Student's t with n - 1 degrees of freedom and of the normal,
/// [`crate::analysis::blocks::student_t95`]), so that the 95% interval the verdicts take, mean
/// +- 1.96 errors, is Student's for few values (2 values: x 6.5, 4: x 1.6, 16: x 1.09). The error
/// of a single value is not known: NaN, which keeps a verdict resting on it undecided.
pub fn mean_sem(v: &[f64]) -> (f64, f64) {
    crate::analysis::blocks::mean_and_error_from(v, 2)
}

/// The largest relative change of the grain count between the halves of a sampled series that
/// counts as a steady pile ([`steady_state`]).
pub const STEADY_DRIFT: f64 = 0.02;

/// The steady-state check of a fed pile's sampled runs `tables` (one per replica, with an
/// `n_grains` column; `None` without one): the mean grain count of each series' second half
/// minus its first, averaged over replicas, against its error (each half's block error, blocks
/// of 5 correlation times of the grain count, combined over replicas; from 4 replicas at least
/// their spread). Steady if |drift| < [`STEADY_DRIFT`] of the mean count; a growing pile is not
/// the paper's steady state. `label` names the point, `point` its task point.
pub fn steady_state(label: &str, point: Option<&str>, tables: &[Table]) -> Option<Comparison> {
    use crate::analysis::blocks::{block_len, block_means, correlation_samples, mean_and_error};
    let mut drifts = Vec::new();
    let mut errs = Vec::new();
    let mut total = 0.0;
    let mut count = 0usize;
    for t in tables {
        let n = t.values("n_grains").ok()?;
        if n.len() < 4 {
            return None;
        }
        let half = n.len() / 2;
        let len = block_len(correlation_samples(n));
        let (_, e1) = mean_and_error(&block_means(&n[..half], len));
        let (_, e2) = mean_and_error(&block_means(&n[half..], len));
        let (a, b) = (
            n[..half].iter().sum::<f64>() / half as f64,
            n[half..].iter().sum::<f64>() / (n.len() - half) as f64,
        );
        drifts.push(b - a);
        errs.push(e1.hypot(e2));
        total += n.iter().sum::<f64>();
        count += n.len();
    }
    if drifts.is_empty() {
        return None;
    }
    let r = drifts.len() as f64;
    let drift = drifts.iter().sum::<f64>() / r;
    let blocks = errs.iter().map(|e| e * e).sum::<f64>().sqrt() / r;
    // Blocks within each half when they are several correlation times long; else (or from 4
    // replicas, at least) the replicas' own spread of their drifts.
    let spread = mean_sem(&drifts).1;
    let err = match (blocks.is_finite(), drifts.len()) {
        (true, r) if r >= 4 => blocks.max(spread),
        (true, _) => blocks,
        (false, _) => spread,
    };
    let grains = total / count as f64;
    let z = drift / err;
    let c = Comparison::claim(
        format!("steady state: grains, second half minus first, {label}"),
        "1",
        drift,
        Some(err),
        "a steady pile (the paper samples steady piles)",
        Rule::near(
            0.0,
            STEADY_DRIFT * grains,
            format!(
                "steady: |drift| < {} grains ({}% of the mean {:.0})",
                format_number(STEADY_DRIFT * grains),
                100.0 * STEADY_DRIFT,
                grains
            ),
        ),
    )
    .as_check()
    .with_note(format!(
        "{} replica(s); drift over its error {:.1}; error from blocks of 5 correlation times of \
         the grain count within each half{}",
        drifts.len(),
        z,
        if blocks.is_finite() {
            String::new()
        } else {
            " (too few here: the replicas' spread instead, none for one replica)".to_string()
        }
    ));
    Some(match point {
        Some(p) => c.from_points([p]),
        None => c,
    })
}

/// The effect size below which an engine shortcut (sleeping, freezing, a coarser time step)
/// "changes nothing" in a quantity, as the decision rule of its check: 0.15 in an exponent alpha
/// (the shift the honest-verdicts issue asks to resolve), 1 degree in a slope angle, 0.15 in a
/// time share, and otherwise 10% of the reference value `off`.
pub fn no_change_rule(quantity: &str, unit: &str, off: f64) -> crate::experiment::Rule {
    let tol = if quantity.contains("alpha") {
        0.15
    } else if unit.starts_with("deg") {
        1.0
    } else if quantity.contains("share") || quantity.contains("fraction") {
        0.15
    } else {
        0.1 * off.abs()
    };
    crate::experiment::Rule::near(
        0.0,
        tol,
        format!(
            "changes nothing that matters: |on - off| < {}",
            crate::experiment::result::format_number(tol)
        ),
    )
}

/// A measured value with its standard error, for a reference run (`off`) and a changed run
/// (`on`), e.g. sleeping off and on.
#[derive(Clone, Copy, Debug)]
pub struct Pair {
    /// The reference run's value and standard error.
    pub off: (f64, f64),
    /// The changed run's value and standard error.
    pub on: (f64, f64),
}

impl Pair {
    /// on - off.
    pub fn diff(&self) -> f64 {
        self.on.0 - self.off.0
    }
    /// The difference's standard error: the two errors combined (independent runs).
    pub fn sigma(&self) -> f64 {
        (self.off.1.powi(2) + self.on.1.powi(2)).sqrt()
    }
    /// The difference over its standard error (0 for 0 / 0, infinite for x / 0).
    pub fn z(&self) -> f64 {
        let s = self.sigma();
        if s > 0.0 {
            self.diff() / s
        } else if self.diff() == 0.0 {
            0.0
        } else {
            f64::INFINITY
        }
    }
}

/// `f` of every block of every series (`blocks` equal blocks per series; the remainder of a
/// series that does not divide is left out of the last block), pooled: mean and standard error.
pub fn block_stat(
    series: &[&Table],
    blocks: usize,
    f: impl Fn(&Table, usize, usize) -> Result<Option<f64>, ExperimentError>,
) -> Result<(f64, f64), ExperimentError> {
    let mut vals = Vec::new();
    for t in series {
        let n = t.values("t")?.len();
        let len = n / blocks;
        if len == 0 {
            continue;
        }
        for b in 0..blocks {
            if let Some(v) = f(t, b * len, (b + 1) * len)? {
                vals.push(v);
            }
        }
    }
    if vals.is_empty() {
        return Ok((f64::NAN, f64::NAN));
    }
    Ok(mean_sem(&vals))
}

/// A block function for [`block_stat`]: the mean of column `c` over samples `a..b`.
pub fn block_mean(
    c: &'static str,
) -> impl Fn(&Table, usize, usize) -> Result<Option<f64>, ExperimentError> {
    move |t: &Table, a: usize, b: usize| {
        let v = &t.values(c)?[a..b];
        Ok(Some(v.iter().sum::<f64>() / v.len() as f64))
    }
}

/// Column `c` summed over all samples of all `tables` (in order).
pub fn column_sum(tables: &[&Table], c: &str) -> Result<f64, ExperimentError> {
    let mut s = 0.0;
    for t in tables {
        s += t.values(c)?.iter().sum::<f64>();
    }
    Ok(s)
}

/// Sorts shaded intervals (stably) by the position of their label in `order`, so that each label
/// gets the same shading colour in every plot (colours go by first appearance); labels not in
/// `order` go last.
pub fn order_intervals(intervals: &mut [plot::Interval], order: &[&str]) {
    let rank = |l: &str| order.iter().position(|o| *o == l).unwrap_or(order.len());
    intervals.sort_by_key(|iv| rank(&iv.label));
}

/// The "-k_l and k_r" plot of Figs. 8 and 9 and the mode-memory chains: -k_l and k_r [m g d]
/// against `t`, the mode `intervals` shaded in the legend `order` ([`order_intervals`]), a zero
/// line; `size` in pixels, None for the default.
pub fn k_lr_svg(
    title: String,
    t: &[f64],
    (k_l, k_r): (&[f64], &[f64]),
    mut intervals: Vec<plot::Interval>,
    order: &[&str],
    size: Option<(u32, u32)>,
) -> Result<String, ExperimentError> {
    order_intervals(&mut intervals, order);
    let mut chart = plot::TimeSeriesPlot {
        title,
        y: plot::Axis::linear("kinetic energy [m g d]"),
        series: vec![
            plot::Series {
                label: "-k_l".into(),
                x: t.to_vec(),
                y: k_l.iter().map(|v| -v).collect(),
            },
            plot::Series {
                label: "k_r".into(),
                x: t.to_vec(),
                y: k_r.to_vec(),
            },
        ],
        intervals,
        h_lines: vec![plot::HLine {
            y: 0.0,
            label: None,
        }],
        ..Default::default()
    };
    if let Some(size) = size {
        chart.size = size;
    }
    plot::time_series_svg(&chart)
}

/// Whether `v` is strictly increasing.
pub fn increasing(v: &[f64]) -> bool {
    v.windows(2).all(|w| w[1] > w[0])
}

/// Every value of every column of `t` as its bits, for tests that two runs gave the same table
/// bit for bit (NaN included).
#[cfg(test)]
pub(crate) fn table_bits(t: &Table) -> Vec<Vec<u64>> {
    t.columns
        .iter()
        .map(|c| c.values.iter().map(|v| v.to_bits()).collect())
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The block statistic of a known series: blocks [1, 2] and [3, 4] of a mean give 1.5 and
    /// 3.5, mean 2.5, standard error |3.5 - 1.5| / 2 = 1 (sample std sqrt(2) over sqrt(2)),
    /// widened for two values by t_1 / z = 12.706 / 1.96 (Student's 95% interval).
    #[test]
    fn block_stat_of_a_ramp() {
        let t = Table::new().with("t", "", vec![1.0, 2.0, 3.0, 4.0]).with(
            "x",
            "",
            vec![1.0, 2.0, 3.0, 4.0],
        );
        let (m, e) = block_stat(&[&t], 2, block_mean("x")).unwrap();
        assert!(
            (m - 2.5).abs() < 1e-12 && (e - 12.706 / crate::experiment::result::Z95).abs() < 1e-12,
            "{m} {e}"
        );
    }

    /// z of a pair: the difference over the combined error; zero difference with zero errors is 0.
    #[test]
    fn pair_z() {
        let p = Pair {
            off: (1.0, 0.3),
            on: (2.0, 0.4),
        };
        assert!((p.z() - 2.0).abs() < 1e-12);
        let q = Pair {
            off: (1.0, 0.0),
            on: (1.0, 0.0),
        };
        assert_eq!(q.z(), 0.0);
    }

    /// A task's checkpoints do not enter its data (the claim of [`crate::simulate`]'s module doc
    /// that [`PileRun::run`] relies on): a small sleeping pile (w = 12, T = 4, 30 sampled time
    /// units) checkpointed every 2 time units gives the plain run's observables bit for bit, and
    /// run again in the same directory it resumes from the last checkpoint left there and gives
    /// them again. Also the final grains.
    #[test]
    fn checkpointed_pile_run_equals_plain_run() {
        let dir = std::env::temp_dir().join(format!("sandpile-task-ckpt-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        let (cache, resume) = (dir.join("piles"), dir.join("task.resume"));
        let run = PileRun {
            width: 12.0,
            release_height: 10.0,
            feed_interval: 4.0,
            feed: FeedPoint::Point { x: 0.0 },
            warmup: 6.0,
            duration: 30.0,
            sample_dt: 1.0,
            dt: None,
            sleep: true,
        };
        let cfg = run.config(7).unwrap();
        let plain = crate::simulate::run_2d(&cfg, &cache).unwrap();
        let mut ck = cfg.clone();
        ck.checkpoint_every = Some(2.0);
        let first = run_checkpointed::<D2>(&ck, &cache, &resume).unwrap();
        assert_eq!(first.summary.resumed, 0);
        let again = run_checkpointed::<D2>(&ck, &cache, &resume).unwrap();
        assert_eq!(
            again.summary.resumed, 1,
            "resumed from the checkpoint left in place"
        );
        assert_eq!(plain.series.n_rows(), 30);
        for out in [&first, &again] {
            assert_eq!(table_bits(&out.series), table_bits(&plain.series));
            assert_eq!(out.grains.x, plain.grains.x);
            assert_eq!(out.grains.v, plain.grains.v);
        }
        assert!(plain.summary.steps > 0 && first.summary.steps == plain.summary.steps);
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
