//! The feed-stop protocol of the paper's mode-memory experiment (section 4.2): feed a 2D pile,
//! stop feeding, wait until the pile is still (k_l, k_r < `rest_energy`), resume, and repeat,
//! sampling k_l, k_r throughout. Composition only: the scene is driven through its public API
//! ([`Scene::advance`], the feeder's `enabled` / `next_time`, [`World::set_sleep`]).
//!
//! One chain is: the prepared pile, `warmup` of feeding, then `stops` cycles of [feed `tau_f`,
//! stop, wait], then a last feeding phase of `tau_m` (the window after the last resume). Feeding
//! restarts one T after the resume. Each sample row says whether the feeder was on (`feeding`), so
//! the stop and resume sample indices are the edges of the `feeding` column.
//!
//! Resting grains sleep ([`crate::dem::sleep`], the given thresholds) during the waits only, so
//! the feeding phases are the same dynamics as every other T = 2 run, and a still pile costs
//! nothing: once every grain sleeps, k_l = k_r = 0 exactly and the wait ends at the next sample.
//! Sleeping is switched off at the resume; the grains that slept then restart from rest (their
//! first half step uses the gravity-only force a plain sleeper carries, a displacement of
//! g dt^2 / 2 ~ 2e-8 d, against contact overlaps of ~1e-4 d).
//!
//! What the waits cost is recorded without a clock: each row holds the particle-steps integrated
//! since the previous sample (`particle_steps`, the awake grains summed over the steps actually
//! taken; skipped steps of a still scene count 0), so the reduction can compare the waits' cost
//! with the feeding phases' deterministically.

use super::common::PileRun;
use crate::dem::config::FeedPoint;
use crate::dem::scene::Scene;
use crate::dem::sleep::SleepConfig;
use crate::dem::D2;
use crate::experiment::{ExperimentError, Table, TaskSize};
use crate::observe::sample;
use crate::simulate::{pile_cache_dir, prepared_scene_2d};
use serde::{Deserialize, Serialize};
use std::path::Path;

/// The settings of one feed-stop chain, as a profile gives them.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FeedStop {
    /// Table width w [d]. Paper: 80.
    pub width: f64,
    /// Release height H [d]. The paper does not state it for this experiment; 20 as in its other
    /// w = 80 runs (Figs. 3, 4, 8, 9).
    pub release_height: f64,
    /// Feed interval T [sqrt(d/g)]. Paper: 2.
    pub feed_interval: f64,
    /// Feeding before the first feeding phase [sqrt(d/g)].
    pub warmup: f64,
    /// tau_f: feeding time from a resume to the next stop [sqrt(d/g)]. Paper: 1000.
    pub tau_f: f64,
    /// tau_m: length of the windows the modes are read over, before a stop and after a resume
    /// [sqrt(d/g)]; also the length of the last feeding phase. Paper: 500. Must be <= tau_f / 2
    /// so that a feeding phase holds both windows without overlap.
    pub tau_m: f64,
    /// Stops per chain [1], >= 1.
    pub stops: usize,
    /// Sample interval [sqrt(d/g)]; also how often the stillness test is made while waiting.
    pub sample_dt: f64,
    /// The pile counts as still when k_l and k_r are both below this [m g d]. Paper: 1e-6.
    pub rest_energy: f64,
    /// Longest wait [sqrt(d/g)]: a wait that reaches it resumes anyway (and is counted as such).
    pub max_wait: f64,
    /// Time step [sqrt(d/g)]; absent: the default (shortest collision / 50).
    #[serde(default)]
    pub dt: Option<f64>,
}

/// Column names and units of a chain's table, in order.
pub const CHAIN_COLUMNS: [(&str, &str); 8] = [
    ("t", "sqrt(d/g)"),
    ("k_l", "m g d"),
    ("k_r", "m g d"),
    ("x_top", "d"),
    ("n_grains", "1"),
    ("feeding", "1"),
    ("awake", "1"),
    ("particle_steps", "1"),
];

impl FeedStop {
    /// The pile run this chain starts from (feeding phases without sleeping).
    pub fn pile(&self) -> PileRun {
        PileRun {
            width: self.width,
            release_height: self.release_height,
            feed_interval: self.feed_interval,
            feed: FeedPoint::Point { x: 0.0 },
            warmup: self.warmup,
            duration: self.tau_f,
            sample_dt: self.sample_dt,
            dt: self.dt,
            sleep: false,
        }
    }

    /// Checks the settings; errors name the field and the allowed range.
    pub fn validate(&self) -> Result<(), ExperimentError> {
        self.pile().config(0)?;
        let bad = |field: &str, value: f64, allowed: String| {
            Err(ExperimentError::wrap(
                "feed-stop settings",
                format!("`{field}` = {value}: allowed {allowed}"),
            ))
        };
        if !(self.tau_f.is_finite() && self.tau_f > 0.0) {
            return bad("tau_f", self.tau_f, "a finite number > 0".into());
        }
        if !(self.tau_m >= self.sample_dt && self.tau_m <= 0.5 * self.tau_f) {
            return bad(
                "tau_m",
                self.tau_m,
                format!("sample_dt <= tau_m <= tau_f / 2 = {}", 0.5 * self.tau_f),
            );
        }
        if self.stops == 0 {
            return bad("stops", 0.0, ">= 1".into());
        }
        if !(self.rest_energy.is_finite() && self.rest_energy > 0.0) {
            return bad(
                "rest_energy",
                self.rest_energy,
                "a finite number > 0".into(),
            );
        }
        if !(self.max_wait.is_finite() && self.max_wait >= self.sample_dt) {
            return bad(
                "max_wait",
                self.max_wait,
                format!(">= sample_dt = {}", self.sample_dt),
            );
        }
        Ok(())
    }

    /// The chain's size for cost estimates ([`PileRun::size`]): the initial pile's grains times
    /// the steps of the feeding phases (warm-up, `stops` x tau_f, the last tau_m). The waits are
    /// left out: their grains sleep, and a still pile costs nothing.
    pub fn size(&self) -> Result<TaskSize, ExperimentError> {
        let mut run = self.pile();
        run.duration = self.stops as f64 * self.tau_f + self.tau_m;
        run.size()
    }

    /// Samples in a window of tau_m.
    pub fn window_samples(&self) -> usize {
        (self.tau_m / self.sample_dt).round() as usize
    }

    /// Runs one chain from the pile prepared with `seed` (cached in [`pile_cache_dir`]); returns
    /// its samples ([`CHAIN_COLUMNS`]), `t` measured from the end of the warm-up.
    pub fn run_chain(&self, seed: u64) -> Result<Table, ExperimentError> {
        self.run_chain_in(seed, &pile_cache_dir())
    }

    /// [`FeedStop::run_chain`] with the prepared piles cached in `cache_dir`.
    pub fn run_chain_in(&self, seed: u64, cache_dir: &Path) -> Result<Table, ExperimentError> {
        self.validate()?;
        let cfg = self.pile().config(seed)?;
        let dem = |e| ExperimentError::wrap("feed-stop chain", e);
        let mut scene = prepared_scene_2d(&cfg, cache_dir).map_err(dem)?;
        if self.warmup > 0.0 {
            scene
                .run(self.warmup, self.sample_dt, |_| {})
                .map_err(dem)?;
        }
        let t0 = scene.world.t;
        let per_sample = ((self.sample_dt / scene.world.dt).round() as u64).max(1);
        let phase_samples = |time: f64| (time / self.sample_dt).round() as usize;
        let wait_sleep = SleepConfig {
            enabled: true,
            ..Default::default()
        };
        let mut rows: Vec<[f64; 8]> = Vec::new();
        for cycle in 0..=self.stops {
            let len = if cycle == self.stops {
                self.tau_m
            } else {
                self.tau_f
            };
            for _ in 0..phase_samples(len) {
                rows.push(sample_row(&mut scene, per_sample, t0, true).map_err(dem)?);
            }
            if cycle == self.stops {
                break;
            }
            scene.feeder.enabled = false;
            scene.world.set_sleep(wait_sleep);
            for _ in 0..phase_samples(self.max_wait) {
                let row = sample_row(&mut scene, per_sample, t0, false).map_err(dem)?;
                rows.push(row);
                if row[1] < self.rest_energy && row[2] < self.rest_energy {
                    break;
                }
            }
            scene.world.set_sleep(SleepConfig {
                enabled: false,
                ..wait_sleep
            });
            scene.feeder.enabled = true;
            scene.feeder.next_time = scene.world.t + scene.feeder.interval;
        }
        let mut table = Table::new();
        for (k, (name, unit)) in CHAIN_COLUMNS.iter().enumerate() {
            table = table.with(*name, *unit, rows.iter().map(|r| r[k]).collect());
        }
        Ok(table)
    }
}

/// Advances `scene` by `per_sample` steps (skipping those of a still scene) and returns the
/// sample row: t - t0, k_l, k_r, x_top, n_grains, feeding, awake grains, particle-steps taken.
fn sample_row(
    scene: &mut Scene<D2>,
    per_sample: u64,
    t0: f64,
    feeding: bool,
) -> Result<[f64; 8], crate::dem::error::DemError> {
    let mut s = 0;
    let mut particle_steps = 0u64;
    while s < per_sample {
        // The grains awake at the start of an advance are those it moves at every step it
        // takes (none when it skips the steps of a still scene).
        let awake = scene.world.sleep.moving.len() as u64;
        let k = scene.advance(per_sample - s);
        particle_steps += awake * k;
        s += k;
    }
    scene.world.check_finite()?;
    let o = sample(&scene.world.grains, scene.world.t - t0);
    Ok([
        o.t,
        o.k_l,
        o.k_r,
        o.x_top,
        o.n_grains,
        if feeding { 1.0 } else { 0.0 },
        scene.world.sleep.moving.len() as f64,
        particle_steps as f64,
    ])
}

/// One stop of a chain, found from its `feeding` column.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct StopEvent {
    /// Index of the first sample taken with the feeder off.
    pub stop: usize,
    /// Index of the first sample after the resume (feeder on again).
    pub resume: usize,
}

impl StopEvent {
    /// Samples taken while waiting.
    pub fn wait_samples(&self) -> usize {
        self.resume - self.stop
    }
}

/// The stops of a chain table: each run of `feeding` = 0 followed by a resume.
pub fn stop_events(table: &Table) -> Result<Vec<StopEvent>, ExperimentError> {
    let feeding = table.values("feeding")?;
    let mut out = Vec::new();
    let mut stop = None;
    for (i, &f) in feeding.iter().enumerate() {
        match (f != 0.0, stop) {
            (false, None) if i > 0 && feeding[i - 1] != 0.0 => stop = Some(i),
            (true, Some(s)) => {
                out.push(StopEvent { stop: s, resume: i });
                stop = None;
            }
            _ => {}
        }
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn tiny() -> FeedStop {
        FeedStop {
            width: 10.0,
            release_height: 10.0,
            feed_interval: 2.0,
            warmup: 10.0,
            tau_f: 20.0,
            tau_m: 10.0,
            stops: 2,
            sample_dt: 1.0,
            rest_energy: 1e-6,
            max_wait: 300.0,
            dt: None,
        }
    }

    /// The chain alternates feeding (tau_f = 20 samples), a wait that ends at the first sample
    /// with k_l, k_r < 1e-6, and feeding again; the last phase is tau_m = 10 samples; no grain is
    /// fed while waiting (the grain count does not rise), waits cost fewer particle-steps per
    /// sample than feeding once grains sleep, and the run is bit-identical when repeated.
    #[test]
    fn chain_stops_waits_and_resumes() {
        let dir = std::env::temp_dir().join(format!("sandpile-feedstop-{}", std::process::id()));
        let fs = tiny();
        let t = fs.run_chain_in(3, &dir).unwrap();
        let ev = stop_events(&t).unwrap();
        assert_eq!(ev.len(), 2);
        assert_eq!(ev[0].stop, 20);
        assert_eq!(ev[1].stop, ev[0].resume + 20);
        assert_eq!(t.n_rows(), ev[1].resume + 10);
        let (kl, kr) = (t.values("k_l").unwrap(), t.values("k_r").unwrap());
        let n = t.values("n_grains").unwrap();
        let ps = t.values("particle_steps").unwrap();
        for e in &ev {
            let last = e.resume - 1;
            assert!(kl[last] < 1e-6 && kr[last] < 1e-6, "wait ended before rest");
            for i in e.stop..last {
                assert!(kl[i] >= 1e-6 || kr[i] >= 1e-6, "wait ran past rest at {i}");
            }
            assert!(n[e.stop..e.resume].windows(2).all(|w| w[1] <= w[0]));
            assert!(
                ps[last] < ps[e.stop - 1],
                "{} vs {}",
                ps[last],
                ps[e.stop - 1]
            );
        }
        let again = fs.run_chain_in(3, &dir).unwrap();
        assert!(t.bit_eq(&again));
        let _ = std::fs::remove_dir_all(&dir);
    }

    /// The declared size counts the feeding phases only (warm-up 10 + 2 x tau_f 20 + tau_m 10
    /// = 60 time units of steps), with the grains of the pile the chain starts from.
    #[test]
    fn size_counts_the_feeding_phases() {
        let fs = tiny();
        let size = fs.size().unwrap();
        let pile = fs.pile().size().unwrap();
        let dt = fs.pile().config(0).unwrap().time_step();
        assert_eq!(size.grains, pile.grains);
        assert!(size.grains > 0.0);
        assert_eq!(size.steps, (60.0 / dt).ceil());
        assert!(!size.sleep);
    }

    /// Bad settings name their field.
    #[test]
    fn validation_names_fields() {
        let mut fs = tiny();
        fs.tau_m = 15.0;
        assert!(fs.validate().unwrap_err().to_string().contains("tau_m"));
        let mut fs = tiny();
        fs.stops = 0;
        assert!(fs.validate().unwrap_err().to_string().contains("stops"));
        let mut fs = tiny();
        fs.rest_energy = 0.0;
        assert!(fs
            .validate()
            .unwrap_err()
            .to_string()
            .contains("rest_energy"));
        let mut fs = tiny();
        fs.max_wait = 0.5;
        assert!(fs.validate().unwrap_err().to_string().contains("max_wait"));
    }

    /// Stops are the 1 -> 0 edges of `feeding` and resumes the following 0 -> 1 edges; a table
    /// that starts waiting or ends waiting has no stop there.
    #[test]
    fn stop_events_from_feeding_column() {
        let f = vec![1.0, 1.0, 0.0, 0.0, 1.0, 1.0, 0.0, 1.0, 0.0];
        let t = Table::new().with("feeding", "1", f);
        let ev = stop_events(&t).unwrap();
        assert_eq!(
            ev,
            vec![
                StopEvent { stop: 2, resume: 4 },
                StopEvent { stop: 6, resume: 7 }
            ]
        );
        assert_eq!(ev[0].wait_samples(), 2);
        let t = Table::new().with("feeding", "1", vec![0.0, 1.0, 1.0]);
        assert!(stop_events(&t).unwrap().is_empty());
    }
}
