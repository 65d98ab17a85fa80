//! The 3D pile run the 3D figures share (Fig. 1's 3D part, Figs. 6 and 7): a circular table of
//! diameter w fed at its centre from the fixed height H above the table (the paper's 3D rule),
//! sampled for the 3D observables (apex, phi, momentum, theta; [`crate::observe::sample_3d`]).
//!
//! # One prepared pile per table
//! Pouring and settling the initial 3D pile costs about ten minutes of one core at w = 30 (2179
//! grains settle for up to 500 time units). So every run on a table of width w starts from the
//! same prepared pile, whatever the experiment, T or replica: its seed (which draws the pile's
//! grain diameters) is [`pile_seed`], the framework's seed of the pseudo-experiment `pile3d` at
//! point `w=<w>`, and the pile is cached in the state folder under that seed. A run's own seed
//! (from experiment, point and replica) then re-seeds the scene's random stream, which draws the
//! fed grains' diameters, so replicas differ from the first fed grain on; the warm-up (feeding
//! before sampling) lets them decorrelate and the pile adapt to T.
//!
//! Composition only: the physics is in [`crate::dem`], the observables in [`crate::observe`].

use super::common::task_checkpoint_every;
use crate::dem::config::{FeedPoint, PileConfig, Release, SceneConfig};
use crate::dem::error::DemError;
use crate::dem::grain::Grains;
use crate::dem::scene::Scene;
use crate::dem::sleep::{FreezeConfig, SleepConfig};
use crate::dem::D3;
use crate::experiment::cost::{scene_size, TaskSize};
use crate::experiment::{derive_seed, ExperimentError, Table};
use crate::observe::OBSERVABLE_COLUMNS_3D;
use crate::simulate::{pile_cache_dir, prepared_scene_3d, run_from, RunOutput, RunSource};
use serde::{Deserialize, Serialize};
use std::path::Path;

/// Slope [degrees] of the lattice cone poured to make the initial 3D pile (as
/// `experiments/scene3d.toml`: mu = 0.2 spheres settle far lower than the 2D pile's 35).
pub const FILL_ANGLE_DEG: f64 = 25.0;

/// The seed of the prepared pile on a table of width `width` [d], shared by every 3D experiment:
/// `derive_seed("pile3d", "w=<width>", 0)`.
pub fn pile_seed(width: f64) -> u64 {
    derive_seed("pile3d", &format!("w={width}"), 0)
}

/// The prepared pile of `cfg` (cached in `cache_dir`) with its random stream re-seeded by `seed`.
fn reseeded(cfg: &SceneConfig, seed: u64, cache_dir: &Path) -> Result<Scene<D3>, DemError> {
    Ok(prepared_scene_3d(cfg, cache_dir)?.reseeded(seed))
}

/// The settings of one 3D pile run, as the 3D experiments' profiles give them.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Pile3dRun {
    /// Table diameter w [d].
    pub width: f64,
    /// Release height H above the table [d].
    pub release_height: f64,
    /// Feed interval T [sqrt(d/g)].
    pub feed_interval: f64,
    /// Feeding before sampling [sqrt(d/g)].
    pub warmup: f64,
    /// Sampled time [sqrt(d/g)].
    pub duration: f64,
    /// Sample interval [sqrt(d/g)].
    pub sample_dt: f64,
    /// Time step [sqrt(d/g)]; None: the default (shortest collision / 50).
    pub dt: Option<f64>,
    /// Longest settling time of the initial pile [sqrt(d/g)] (part of the pile's cache key).
    pub settle_max_time: f64,
    /// Put resting grains to sleep ([`crate::dem::sleep`], default thresholds).
    pub sleep: bool,
    /// Freeze long-buried sleepers ([`crate::dem::sleep`], `[sleep.freeze]` defaults); needs
    /// `sleep`.
    pub freeze: bool,
}

/// Column names and units of a 3D run's task table: the 3D observables
/// ([`OBSERVABLE_COLUMNS_3D`]) and the engine's cost counters.
pub fn columns() -> Vec<(&'static str, &'static str)> {
    let mut c = OBSERVABLE_COLUMNS_3D.to_vec();
    c.push(("n_awake", "1"));
    c.push(("n_frozen", "1"));
    c
}

impl Pile3dRun {
    /// The scene config of this run, with the shared pile's seed ([`pile_seed`]).
    pub fn config(&self) -> Result<SceneConfig, ExperimentError> {
        let cfg = SceneConfig {
            dim: 3,
            width: self.width,
            release_height: self.release_height,
            feed_interval: self.feed_interval,
            release: Release::AboveTable,
            feed: FeedPoint::Point { x: 0.0 },
            warmup: self.warmup,
            duration: self.duration,
            sample_dt: self.sample_dt,
            seed: pile_seed(self.width),
            dt: self.dt,
            contact: None,
            pile: PileConfig {
                fill_angle_deg: FILL_ANGLE_DEG,
                settle_max_time: self.settle_max_time,
                ..Default::default()
            },
            ke_bin_width: 0.0,
            checkpoint_every: None,
            unchecked_dt: false,
            sort_steps: 0,
            sleep: SleepConfig {
                enabled: self.sleep,
                freeze: FreezeConfig {
                    enabled: self.freeze,
                    ..Default::default()
                },
                ..Default::default()
            },
        };
        cfg.validate()
            .map_err(|e| ExperimentError::wrap("3D scene config", e))?;
        Ok(cfg)
    }

    /// The run's size for cost estimates: initial grains x steps
    /// ([`crate::experiment::cost::scene_size`]).
    pub fn size(&self) -> Result<TaskSize, ExperimentError> {
        scene_size(&self.config()?).map_err(|e| ExperimentError::wrap("task size", e))
    }

    /// [`Pile3dRun::run_in`] with the pile cache folder ([`pile_cache_dir`]), checkpointing in
    /// `resume` (a task's [`crate::experiment::TaskInput::resume_dir`]).
    pub fn run(&self, seed: u64, resume: &Path) -> Result<(Table, Grains<D3>), ExperimentError> {
        self.run_in(seed, &pile_cache_dir(), Some(resume))
    }

    /// Feeds for the warm-up, then samples every `sample_dt` for `duration`: the task table
    /// ([`columns`]; t from the start of sampling) and the grains at the end. The prepared pile
    /// is cached in `cache_dir`. With `resume`, the run checkpoints there every
    /// [`task_checkpoint_every`] and resumes from a checkpoint it finds there, so a killed task
    /// continues where it was, with the same bits as an uninterrupted run.
    pub fn run_in(
        &self,
        seed: u64,
        cache_dir: &Path,
        resume: Option<&Path>,
    ) -> Result<(Table, Grains<D3>), ExperimentError> {
        self.run_with(seed, cache_dir, resume, &[], |_| Vec::new())
    }

    /// [`Pile3dRun::run_in`] with extra columns: `extra` (names and units) appended to
    /// [`columns`], their values from `sample` at every sample (one value per extra column).
    /// The trajectory is the same as `run_in`'s: `sample` only reads the scene.
    pub fn run_with(
        &self,
        seed: u64,
        cache_dir: &Path,
        resume: Option<&Path>,
        extra: &[(&'static str, &'static str)],
        sample: impl Fn(&Scene<D3>) -> Vec<f64>,
    ) -> Result<(Table, Grains<D3>), ExperimentError> {
        let every = task_checkpoint_every(self.warmup, self.duration);
        let out = self.run_every(seed, cache_dir, resume.map(|r| (r, every)), extra, sample)?;
        Ok((out.series, out.grains))
    }

    /// [`Pile3dRun::run_with`] checkpointing every `resume.1` [sqrt(d/g)] in `resume.0`, returning
    /// the whole run output (its summary says how often it resumed).
    fn run_every(
        &self,
        seed: u64,
        cache_dir: &Path,
        resume: Option<(&Path, f64)>,
        extra: &[(&'static str, &'static str)],
        sample: impl Fn(&Scene<D3>) -> Vec<f64>,
    ) -> Result<RunOutput<D3>, ExperimentError> {
        let mut cfg = self.config()?;
        cfg.checkpoint_every = resume.map(|(_, every)| every);
        let mut all: Vec<(&'static str, &'static str)> =
            columns()[OBSERVABLE_COLUMNS_3D.len()..].to_vec();
        all.extend_from_slice(extra);
        let plain = self.config()?;
        let start = || reseeded(&plain, seed, cache_dir);
        let counters_and_extra = |s: &Scene<D3>| {
            let sl = &s.world.sleep;
            let mut row = vec![
                if sl.enabled() {
                    sl.moving.len() as f64
                } else {
                    s.mobile_count() as f64
                },
                sl.frozen_count() as f64,
            ];
            row.extend(sample(s));
            row
        };
        let source = RunSource {
            start: &start,
            rng_seed: seed,
            extra_columns: &all,
            extra: &counters_and_extra,
        };
        run_from::<D3>(&cfg, &source, resume.map(|(dir, _)| dir))
            .map_err(|e| ExperimentError::wrap("3D pile run", e))
    }

    /// Samples per series.
    pub fn n_samples(&self) -> usize {
        (self.duration / self.sample_dt).round() as usize
    }
}

#[cfg(test)]
mod tests {
    use super::super::common::table_bits;
    use super::*;

    fn tiny() -> Pile3dRun {
        Pile3dRun {
            width: 6.0,
            release_height: 2.0,
            feed_interval: 2.0,
            warmup: 2.0,
            duration: 6.0,
            sample_dt: 1.0,
            dt: None,
            settle_max_time: 5.0,
            sleep: true,
            freeze: true,
        }
    }

    /// Replicas share the pile (same config, same cache key whatever the run's seed) but not the
    /// fed grains: two seeds give different series (the fed grains' diameters differ), the same
    /// seed the same bits.
    #[test]
    fn replicas_share_the_pile_not_the_feed() {
        let run = tiny();
        let dir = std::env::temp_dir().join(format!("sandpile-pile3d-{}", std::process::id()));
        let (a, _) = run.run_in(1, &dir, None).unwrap();
        let (b, _) = run.run_in(2, &dir, None).unwrap();
        let (a2, _) = run.run_in(1, &dir, None).unwrap();
        assert_eq!(a, a2, "same seed, different bits");
        assert_ne!(a.values("z_top").unwrap(), b.values("z_top").unwrap());
        assert_eq!(a.values("n_grains").unwrap(), b.values("n_grains").unwrap());
        let piles = std::fs::read_dir(&dir).unwrap().count();
        assert_eq!(piles, 1, "one prepared pile for both seeds");
        let t = a.values("t").unwrap();
        assert_eq!(t.len(), run.n_samples());
        for (k, t) in t.iter().enumerate() {
            assert!((t - (k + 1) as f64).abs() < 1e-9, "sample {k} at t = {t}");
        }
        let _ = std::fs::remove_dir_all(&dir);
    }

    /// A task's 3D run resumes from inside (what [`Pile3dRun::run`] relies on): the tiny
    /// sleeping, freezing pile fed for 4 and sampled for 12 time units, checkpointed every 2,
    /// gives the plain run's table (with an extra column) and final grains bit for bit; run again
    /// in the same directory it resumes from the last checkpoint left there (which holds the
    /// re-seeded random stream, so the fed grains are this replica's) and gives them again; and
    /// a run with another seed refuses that checkpoint, naming both seeds.
    #[test]
    fn checkpointed_run_equals_plain_run() {
        let mut run = tiny();
        run.warmup = 4.0;
        run.duration = 12.0;
        let dir = std::env::temp_dir().join(format!("sandpile-pile3d-ckpt-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        let (cache, resume) = (dir.join("piles"), dir.join("task.resume"));
        let extra = [("n_contacts", "1")];
        let contacts = |s: &Scene<D3>| {
            vec![s
                .world
                .grains
                .n_contacts
                .iter()
                .map(|&c| c as f64)
                .sum::<f64>()]
        };
        let plain = run.run_every(5, &cache, None, &extra, contacts).unwrap();
        let first = run
            .run_every(5, &cache, Some((&resume, 2.0)), &extra, contacts)
            .unwrap();
        assert_eq!(first.summary.resumed, 0);
        assert!(resume.join(crate::simulate::CHECKPOINT_DIR).is_dir());
        let again = run
            .run_every(5, &cache, Some((&resume, 2.0)), &extra, contacts)
            .unwrap();
        assert_eq!(
            again.summary.resumed, 1,
            "resumed from the checkpoint left in place"
        );
        assert_eq!(plain.series.n_rows(), run.n_samples());
        assert!(plain
            .series
            .values("n_contacts")
            .unwrap()
            .iter()
            .any(|&c| c > 0.0));
        for out in [&first, &again] {
            assert_eq!(table_bits(&out.series), table_bits(&plain.series));
            assert_eq!(out.grains.x, plain.grains.x);
            assert_eq!(out.grains.v, plain.grains.v);
        }
        let (table, _) = run.run_in(5, &cache, None).unwrap();
        assert_eq!(table.columns.len() + 1, plain.series.columns.len());
        let msg = match run.run_every(6, &cache, Some((&resume, 2.0)), &extra, contacts) {
            Ok(_) => panic!("another replica's checkpoint was accepted"),
            Err(e) => e.to_string(),
        };
        assert!(
            msg.contains("another replica") && msg.contains("seed 5"),
            "{msg}"
        );
        std::fs::remove_dir_all(&dir).unwrap();
    }

    /// Freezing needs sleeping: the config check names the field.
    #[test]
    fn freeze_without_sleep_is_refused() {
        let mut run = tiny();
        run.sleep = false;
        let msg = run.config().unwrap_err().to_string();
        assert!(msg.contains("sleep.freeze.enabled"), "{msg}");
    }
}
