//! A free scene run from a config: config -> prepared pile -> warm-up -> sampled series.
//!
//! The initial pile is prepared once per (dimension, width, seed, contact constants, dt, pile
//! settings) and cached as a state file under the pile cache folder, so that every run and every
//! experiment with the same settings starts from the same pile, bit for bit.

use crate::dem::config::SceneConfig;
use crate::dem::dim::D2;
use crate::dem::error::DemError;
use crate::dem::scene::{build_scene_2d, Scene};
use crate::dem::state::SceneState;
use crate::experiment::atomic::write_atomic;
use crate::experiment::Table;
use crate::observe::{ke_bins, sample, OBSERVABLE_COLUMNS};
use serde::Serialize;
use sha2::{Digest, Sha256};
use std::path::{Path, PathBuf};

/// The folder where prepared piles are cached: `$SANDPILE_STATE_DIR`, else `state/` in the
/// package's folder.
pub fn pile_cache_dir() -> PathBuf {
    std::env::var_os("SANDPILE_STATE_DIR")
        .map(PathBuf::from)
        .unwrap_or_else(|| Path::new(env!("CARGO_MANIFEST_DIR")).join("state"))
}

/// The cache key of the initial pile a config leads to: what determines the pile and nothing else.
pub fn pile_key(cfg: &SceneConfig) -> String {
    let key = serde_json::json!({
        "state_version": crate::dem::state::VERSION,
        "dim": cfg.dim,
        "width": cfg.width,
        "seed": cfg.seed,
        "contact": cfg.params(),
        "dt": cfg.time_step(),
        "pile": cfg.pile,
    });
    let hash = Sha256::digest(key.to_string().as_bytes());
    let hex: String = hash.iter().take(8).map(|b| format!("{b:02x}")).collect();
    format!("pile-{}d-w{}-s{}-{hex}", cfg.dim, cfg.width, cfg.seed)
}

/// The prepared 2D pile for `cfg` with its feeder set from `cfg`: loaded from the cache in
/// `cache_dir` if present, else built (poured and settled) and saved there.
pub fn prepared_scene_2d(cfg: &SceneConfig, cache_dir: &Path) -> Result<Scene<D2>, DemError> {
    cfg.validate()?;
    let path = cache_dir.join(format!("{}.json", pile_key(cfg)));
    let mut scene = if path.exists() {
        let text = std::fs::read_to_string(&path).map_err(|e| DemError::io(&path, e))?;
        SceneState::<D2>::from_json(&text, &path)?.restore()
    } else {
        let scene = build_scene_2d(cfg)?;
        let text = SceneState::capture(&scene, cfg).to_json();
        write_atomic(&path, text.as_bytes()).map_err(|e| DemError::State {
            path: path.clone(),
            message: e.to_string(),
        })?;
        scene
    };
    scene.feeder = Scene::<D2>::feeder_from(cfg, scene.world.t);
    scene.world.set_sleep(cfg.sleep);
    Ok(scene)
}

/// What a run produced.
pub struct RunOutput {
    /// The observables ([`OBSERVABLE_COLUMNS`]), one row per sample.
    pub series: Table,
    /// Kinetic energy per x bin, one row per sample (first column t), if enabled.
    pub ke_map: Option<Table>,
    /// Summary numbers.
    pub summary: RunSummary,
}

/// Summary of a run.
#[derive(Clone, Debug, Serialize)]
pub struct RunSummary {
    /// Mobile grains at the end.
    pub grains: usize,
    /// Grains fed during warm-up and run.
    pub fed: u64,
    /// Grains removed (fell off).
    pub removed: u64,
    /// Steps that a release waited for a free release point.
    pub delayed_releases: u64,
    /// Time step [sqrt(d/g)].
    pub dt: f64,
    /// Steps taken.
    pub steps: u64,
    /// Sum over steps of the grains integrated (mobile grains).
    pub particle_steps: f64,
    /// Wall time [s].
    pub wall_time_s: f64,
    /// particle_steps / wall_time_s.
    pub particle_steps_per_s: f64,
}

/// Runs a 2D scene from `cfg`: prepares (or loads) the pile, feeds for `warmup`, then samples every
/// `sample_dt` for `duration`.
pub fn run_2d(cfg: &SceneConfig, cache_dir: &Path) -> Result<RunOutput, DemError> {
    let mut scene = prepared_scene_2d(cfg, cache_dir)?;
    let start = std::time::Instant::now();
    let steps0 = scene.world.steps;
    let mut particle_steps = 0.0;
    let count = |s: &Scene<D2>| s.mobile_count() as f64;
    if cfg.warmup > 0.0 {
        scene.run(cfg.warmup, cfg.sample_dt, |s| {
            particle_steps += count(s) * (cfg.sample_dt / s.world.dt)
        })?;
    }
    let t0 = scene.world.t;
    let n_bins = if cfg.ke_bin_width > 0.0 {
        (cfg.width / cfg.ke_bin_width).ceil() as usize
    } else {
        0
    };
    let mut rows: Vec<[f64; 8]> = Vec::new();
    let mut map_rows: Vec<Vec<f64>> = vec![Vec::new(); n_bins];
    let mut map_t = Vec::new();
    let mut bins = Vec::new();
    scene.run(cfg.duration, cfg.sample_dt, |s| {
        let t = s.world.t - t0;
        rows.push(sample(&s.world.grains, t).values());
        if n_bins > 0 {
            ke_bins(&s.world.grains, cfg.ke_bin_width, n_bins, &mut bins);
            map_t.push(t);
            for (col, &v) in map_rows.iter_mut().zip(&bins) {
                col.push(v);
            }
        }
        particle_steps += count(s) * (cfg.sample_dt / s.world.dt);
    })?;
    let mut series = Table::new();
    for (k, (name, unit)) in OBSERVABLE_COLUMNS.iter().enumerate() {
        series = series.with(*name, *unit, rows.iter().map(|r| r[k]).collect());
    }
    let ke_map = (n_bins > 0).then(|| {
        let mut map = Table::new().with("t", "sqrt(d/g)", map_t);
        let lo = -0.5 * n_bins as f64 * cfg.ke_bin_width;
        for (k, col) in map_rows.into_iter().enumerate() {
            let centre = lo + (k as f64 + 0.5) * cfg.ke_bin_width;
            map = map.with(format!("ke_x{centre:+.1}"), "m g d", col);
        }
        map
    });
    let wall = start.elapsed().as_secs_f64();
    let summary = RunSummary {
        grains: scene.mobile_count(),
        fed: scene.stats.fed,
        removed: scene.stats.removed,
        delayed_releases: scene.stats.delayed,
        dt: scene.world.dt,
        steps: scene.world.steps - steps0,
        particle_steps,
        wall_time_s: wall,
        particle_steps_per_s: particle_steps / wall.max(1e-9),
    };
    Ok(RunOutput {
        series,
        ke_map,
        summary,
    })
}
