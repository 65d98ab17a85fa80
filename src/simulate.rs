//! A free scene run from a config: config -> prepared pile -> warm-up -> sampled series.
//!
//! The initial pile is prepared once per (dimension, width, seed, contact constants, dt, pile
//! settings) and cached as a state file under the pile cache folder, so that every run and every
//! experiment with the same settings starts from the same pile, bit for bit.

use crate::dem::config::SceneConfig;
use crate::dem::dim::{D2, D3};
use crate::dem::error::DemError;
use crate::dem::scene::{build_scene, Scene, TableDim};
use crate::dem::state::SceneState;
use crate::experiment::atomic::write_atomic;
use crate::experiment::Table;
use crate::observe::{
    ke_bins, sample, sample_3d, slope_angles, OBSERVABLE_COLUMNS, OBSERVABLE_COLUMNS_3D,
};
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

/// The prepared pile of dimension `D` for `cfg` with its feeder set from `cfg`: loaded from the
/// cache in `cache_dir` if present, else built (poured and settled) and saved there.
pub fn prepared_scene<D: TableDim>(
    cfg: &SceneConfig,
    cache_dir: &Path,
) -> Result<Scene<D>, DemError> {
    cfg.validate()?;
    let path = cache_dir.join(format!("{}.json", pile_key(cfg)));
    // A freshly built pile is saved and then continued from its saved state, like a cached one:
    // both paths then run the same code from the same bits (continuing the in-memory scene would
    // differ in the last bits, through the forces re-evaluated on loading, and diverge).
    let text = if path.exists() {
        std::fs::read_to_string(&path).map_err(|e| DemError::io(&path, e))?
    } else {
        let scene = build_scene::<D>(cfg)?;
        let text = SceneState::capture(&scene, cfg).to_json();
        write_atomic(&path, text.as_bytes()).map_err(|e| DemError::State {
            path: path.clone(),
            message: e.to_string(),
        })?;
        text
    };
    let mut scene = SceneState::<D>::from_json(&text, &path)?.restore();
    scene.feeder = Scene::<D>::feeder_from(cfg, scene.world.t);
    scene.world.set_sleep(cfg.sleep);
    Ok(scene)
}

/// [`prepared_scene`] for 2D.
pub fn prepared_scene_2d(cfg: &SceneConfig, cache_dir: &Path) -> Result<Scene<D2>, DemError> {
    prepared_scene::<D2>(cfg, cache_dir)
}

/// [`prepared_scene`] for 3D.
pub fn prepared_scene_3d(cfg: &SceneConfig, cache_dir: &Path) -> Result<Scene<D3>, DemError> {
    prepared_scene::<D3>(cfg, cache_dir)
}

/// The observables a free run of dimension `D` samples.
pub trait Observed: TableDim {
    /// Column names and units of a sample row.
    fn columns() -> &'static [(&'static str, &'static str)];
    /// One sample row at time `t` (measured from the start of sampling).
    fn sample_row(scene: &Scene<Self>, t: f64) -> Vec<f64>;
}

impl Observed for D2 {
    fn columns() -> &'static [(&'static str, &'static str)] {
        &OBSERVABLE_COLUMNS
    }
    fn sample_row(scene: &Scene<D2>, t: f64) -> Vec<f64> {
        sample(&scene.world.grains, t).values().to_vec()
    }
}

impl Observed for D3 {
    fn columns() -> &'static [(&'static str, &'static str)] {
        &OBSERVABLE_COLUMNS_3D
    }
    fn sample_row(scene: &Scene<D3>, t: f64) -> Vec<f64> {
        sample_3d(&scene.world.grains, t, scene.table_top, 0.5 * scene.width)
            .values()
            .to_vec()
    }
}

/// What a run produced.
pub struct RunOutput<D: crate::dem::Dim> {
    /// The observables ([`OBSERVABLE_COLUMNS`] in 2D, [`OBSERVABLE_COLUMNS_3D`] in 3D), one row
    /// per sample.
    pub series: Table,
    /// Kinetic energy per x bin, one row per sample (first column t), if enabled.
    pub ke_map: Option<Table>,
    /// Summary numbers.
    pub summary: RunSummary,
    /// The grains at the end of the run.
    pub grains: crate::dem::grain::Grains<D>,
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
    /// Slope angle of the left flank at the end [degrees] (see [`crate::observe::slope_angles`]).
    pub slope_left_deg: f64,
    /// Slope angle of the right flank at the end [degrees].
    pub slope_right_deg: f64,
}

/// Runs a scene of dimension `D` from `cfg`: prepares (or loads) the pile, feeds for `warmup`,
/// then samples every `sample_dt` for `duration`.
pub fn run<D: Observed>(cfg: &SceneConfig, cache_dir: &Path) -> Result<RunOutput<D>, DemError> {
    let mut scene = prepared_scene::<D>(cfg, cache_dir)?;
    let start = std::time::Instant::now();
    let steps0 = scene.world.steps;
    let mut particle_steps = 0.0;
    let count = |s: &Scene<D>| s.mobile_count() as f64;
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
    let mut rows: Vec<Vec<f64>> = Vec::new();
    let mut map_rows: Vec<Vec<f64>> = vec![Vec::new(); n_bins];
    let mut map_t = Vec::new();
    let mut bins = Vec::new();
    scene.run(cfg.duration, cfg.sample_dt, |s| {
        let t = s.world.t - t0;
        rows.push(D::sample_row(s, t));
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
    for (k, (name, unit)) in D::columns().iter().enumerate() {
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
    let (slope_left_deg, slope_right_deg) = slope_angles(&scene.world.grains, cfg.width);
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
        slope_left_deg,
        slope_right_deg,
    };
    Ok(RunOutput {
        series,
        ke_map,
        summary,
        grains: scene.world.grains,
    })
}

/// [`run`] for 2D.
pub fn run_2d(cfg: &SceneConfig, cache_dir: &Path) -> Result<RunOutput<D2>, DemError> {
    run::<D2>(cfg, cache_dir)
}

/// [`run`] for 3D.
pub fn run_3d(cfg: &SceneConfig, cache_dir: &Path) -> Result<RunOutput<D3>, DemError> {
    run::<D3>(cfg, cache_dir)
}
