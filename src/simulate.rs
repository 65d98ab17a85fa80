//! A free scene run from a config: config -> prepared pile -> warm-up -> sampled series, with
//! checkpoints that let a long run be killed and resumed bit-identically.
//!
//! The initial pile is prepared once per (dimension, width, seed, contact constants, dt, pile
//! settings) and cached as a state file under the pile cache folder, so that every run and every
//! experiment with the same settings starts from the same pile, bit for bit.
//!
//! # Checkpoints ([`run_in_dir`], `sandpile simulate CONFIG --out DIR`)
//! With `checkpoint_every` set, the run writes `DIR/checkpoint/` every that much simulated time
//! (rounded to whole sample intervals, at least one), in the warm-up and in the sampled part:
//! - `scene.state`: a state file of kind `checkpoint` ([`crate::dem::state`]: version, sha256),
//!   holding the whole scene with its forces and predicted velocities
//!   ([`SceneState::capture_exact`]) and the run's [`Progress`] (phase, steps done, the start of
//!   sampling, the particle-step count, wall time so far, the sample chunks written);
//! - `rows-NNNNNN.f64`: the samples taken since the previous checkpoint, one file per checkpoint,
//!   as little-endian f64 records (the observables, then the KE map bins), each listed in
//!   `scene.state` with its row count and sha256.
//!
//! Every file is written atomically (temporary file, fsync, rename), the state last, so a kill at
//! any instant leaves the previous checkpoint whole. The same command finds `scene.state` and
//! resumes from it: the scene is restored, the neighbour list built at the restored positions, and
//! the chunks read back; the uninterrupted run rebuilds its neighbour list at every checkpoint step
//! too, so both runs do the same arithmetic from there, and the outputs are bit-identical (tested
//! with a SIGKILL in `tests/robust_checkpoint.rs`). The list's build schedule does not enter the
//! force sums anyway (only touching pairs contribute, in slot order), so a run with checkpoints
//! gives the same data as one without. A checkpoint of another config is refused (exit 2) naming
//! the field that differs; `checkpoint_every` itself may change between attempts. When the run
//! completes, its outputs are written (atomically) and `DIR/checkpoint/` is removed.
//!
//! `sandpile run` caches each finished task in `tasks/`, and the 2D pile tasks
//! ([`crate::experiments::common::PileRun`], the spectrum runs of `speed_vs_error`) also
//! checkpoint inside, in their task's resume directory
//! ([`crate::experiment::TaskInput::resume_dir`]), so a killed run loses at most one checkpoint
//! interval of each task in flight. So do the 3D pile tasks
//! ([`crate::experiments::pile3d::Pile3dRun`]) and `sleep_effect`'s runs, through [`run_from`]: the
//! same loop from another first scene (a shared 3D pile re-seeded per replica, whose stream's
//! seed the checkpoint keeps) with extra columns.
//!
//! # Trajectories ([`run_in_dir_with`], `dump_every` in the config; `docs/trajectories.md`)
//! With `dump_every` ([`OutputConfig`]) the run writes a frame of every grain every that much
//! simulated time of the sampled part (rounded to whole sample intervals), on the samples at
//! t = dump_every, 2 dump_every, ... (the `t` of `observables.csv`):
//! - [`TRAJECTORY_XYZ`]: one extended XYZ frame per dump, appended ([`crate::observe::dump::xyz_frame`]:
//!   count line, `Lattice`, `Origin`, `Properties`, `Time=<t>`), for OVITO and ASE. While the run
//!   goes the frames are appended to [`TRAJECTORY_PARTIAL`] (which OVITO can already open); when
//!   it completes, that file is fsynced and renamed to [`TRAJECTORY_XYZ`], so the final file
//!   appears whole or not at all;
//! - [`TRAJECTORY_VTK_DIR`]`/frame-NNNNNN.vtk` (N = 1, 2, ...): the same frame as legacy VTK, each
//!   written atomically, and [`TRAJECTORY_SERIES`] beside them (ParaView's file-series index with
//!   the frames' times), written when the run completes.
//!
//! A checkpoint records the frames and the bytes of [`TRAJECTORY_PARTIAL`] written by then; a
//! resumed run cuts the file back to that length (frames written after the checkpoint are written
//! again, with the same bytes) and carries on, so the trajectory of a killed and resumed run is
//! that of a run that never stopped. A checkpoint whose trajectory settings differ from the
//! config's is refused. A run without `dump_every` removes a trajectory left in its folder by an
//! earlier run.

use crate::dem::config::{OutputConfig, SceneConfig};
use crate::dem::dim::{Dim, D2, D3};
use crate::dem::error::DemError;
use crate::dem::grain::Grains;
use crate::dem::scene::{build_scene, Scene, TableDim};
use crate::dem::state::{decode, encode, SceneState};
use crate::experiment::atomic::{remove_stale_temp_files, sha256_hex, write_atomic};
use crate::experiment::Table;
use crate::interrupt;
use crate::observe::dump::{vtk_frame, vtk_series, xyz_frame, ParticleFrame, Up};
use crate::observe::{
    ke_bins, sample, sample_3d, slope_angles, OBSERVABLE_COLUMNS, OBSERVABLE_COLUMNS_3D,
};
use serde::{Deserialize, Serialize};
use sha2::{Digest, Sha256};
use std::io::Write;
use std::path::{Path, PathBuf};
use std::time::Instant;

/// The folder of a run's checkpoint inside its output folder.
pub const CHECKPOINT_DIR: &str = "checkpoint";
/// The checkpoint's state file inside [`CHECKPOINT_DIR`].
pub const CHECKPOINT_STATE: &str = "scene.state";
/// The `kind` of a checkpoint state file.
pub const KIND_CHECKPOINT: &str = "checkpoint";
/// The trajectory of a completed run with `dump_every`, in its output folder: extended XYZ, one
/// frame after another (module doc).
pub const TRAJECTORY_XYZ: &str = "trajectory.xyz";
/// The trajectory of a run in progress, frames appended as they are taken; renamed to
/// [`TRAJECTORY_XYZ`] when the run completes.
pub const TRAJECTORY_PARTIAL: &str = "trajectory.xyz.partial";
/// The folder of the trajectory's VTK frames (`frame-NNNNNN.vtk`, [`vtk_frame_name`]).
pub const TRAJECTORY_VTK_DIR: &str = "trajectory";
/// ParaView's file-series index of the VTK frames (their names and times), in
/// [`TRAJECTORY_VTK_DIR`].
pub const TRAJECTORY_SERIES: &str = "frames.vtk.series";

/// The file name of VTK frame `n` (1, 2, ...: the frame at t = n dump_every).
pub fn vtk_frame_name(n: u64) -> String {
    format!("frame-{n:06}.vtk")
}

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
/// cache in `cache_dir` if present, else built (poured and settled) and saved there. A cached file
/// that is refused (its sha256 differs from the one recorded in it, or another version) is
/// reported on stderr and rebuilt.
pub fn prepared_scene<D: TableDim>(
    cfg: &SceneConfig,
    cache_dir: &Path,
) -> Result<Scene<D>, DemError> {
    cfg.validate()?;
    let path = cache_dir.join(format!("{}.json", pile_key(cfg)));
    // A freshly built pile is saved and then continued from its saved state, like a cached one:
    // both paths then run the same code from the same bits (continuing the in-memory scene would
    // differ in the last bits, through the forces re-evaluated on loading, and diverge).
    cached_scene(
        cfg,
        &path,
        "a cached pile: delete the file to rebuild it",
        || Ok(SceneState::capture(&build_scene::<D>(cfg)?, cfg).to_text()),
    )
}

/// The scene saved at `path` (made by `make` and saved there first if it is missing), restored
/// with its feeder, sleeping and sorting set from `cfg`. A made scene is saved and then
/// continued from its saved state, like a cached one, so both paths run the same code from the
/// same bits. `refused` says what to do with a file that is refused.
fn cached_scene<D: TableDim>(
    cfg: &SceneConfig,
    path: &Path,
    refused: &str,
    make: impl FnOnce() -> Result<String, DemError>,
) -> Result<Scene<D>, DemError> {
    // A cached file is checked against the sha256 its header recorded when it was written
    // (`SceneState::from_text`); one that is refused (edited, damaged, another version) is
    // reported and made again, never used.
    let cached = if path.exists() {
        let bytes = std::fs::read(path).map_err(|e| DemError::io(path, e))?;
        match SceneState::<D>::from_text(&bytes, path) {
            Ok(state) => Some(state),
            Err(e) => {
                eprintln!("{e}: making it again");
                None
            }
        }
    } else {
        None
    };
    let state = match cached {
        Some(state) => state,
        None => {
            let text = make()?;
            write_atomic(path, text.as_bytes()).map_err(|e| DemError::Write {
                path: path.to_path_buf(),
                message: e.to_string(),
            })?;
            SceneState::<D>::from_text(text.as_bytes(), path).map_err(|e| match e {
                DemError::State { path, message } => DemError::State {
                    message: format!("{message} ({refused})"),
                    path,
                },
                other => other,
            })?
        }
    };
    let mut scene = state.restore();
    scene.feeder = Scene::<D>::feeder_from(cfg, scene.world.t);
    scene.world.set_sleep(cfg.sleep);
    scene.world.sort_every = cfg.sort_steps;
    Ok(scene)
}

/// The cache key of the steady pile ([`steady_scene`]) a config grows to in `grow` time units,
/// and the seed of the pile it grows from: what determines that pile (the prepared pile's
/// settings, the feeding, the contact law, the time step, sleeping, `grow`) and not the
/// replica's seed, warm-up, length or sampling. The seed is taken from the key's hash, so every
/// replica of a point branches from the same pile.
pub fn steady_key(cfg: &SceneConfig, grow: f64) -> (String, u64) {
    let mut plain = cfg.clone();
    plain.seed = 0;
    let key = serde_json::json!({
        "state_version": crate::dem::state::VERSION,
        "pile": pile_key(&plain),
        "release_height": cfg.release_height,
        "feed_interval": cfg.feed_interval,
        "release": cfg.release,
        "feed": cfg.feed,
        "sleep": cfg.sleep,
        "sort_steps": cfg.sort_steps,
        "grow": grow,
    });
    let hash = Sha256::digest(key.to_string().as_bytes());
    let hex: String = hash.iter().take(8).map(|b| format!("{b:02x}")).collect();
    let seed = u64::from_le_bytes(hash[8..16].try_into().expect("8 bytes"));
    (
        format!(
            "steady-{}d-w{}-T{}-grow{}-{hex}",
            cfg.dim, cfg.width, cfg.feed_interval, grow
        ),
        seed,
    )
}

/// One steady pile grown at a time in this process: the replicas of a point that need the same
/// pile wait for the first to grow it, then read it.
static STEADY_LOCK: std::sync::Mutex<()> = std::sync::Mutex::new(());

/// The steady pile of `cfg`: the prepared pile ([`prepared_scene`]) fed at `cfg`'s interval for
/// `grow` time units with the random stream of the prepared pile's own seed (not a replica's),
/// saved in `cache_dir` as `<steady_key>.json` and reused by every replica and experiment with
/// the same settings. The caller re-seeds it per replica and feeds a decorrelation time before
/// sampling, so replicas share one growth instead of each growing its own pile. Like a prepared
/// pile, a freshly grown one is saved and continued from its saved state.
pub fn steady_scene<D: TableDim>(
    cfg: &SceneConfig,
    grow: f64,
    cache_dir: &Path,
) -> Result<Scene<D>, DemError> {
    cfg.validate()?;
    if !(grow.is_finite() && grow >= 0.0) {
        return Err(DemError::config("grow", grow, "a time >= 0 [sqrt(d/g)]"));
    }
    let (key, seed) = steady_key(cfg, grow);
    let path = cache_dir.join(format!("{key}.json"));
    let _one = STEADY_LOCK.lock().unwrap_or_else(|e| e.into_inner());
    cached_scene(
        cfg,
        &path,
        "a cached steady pile: delete the file to regrow it",
        || {
            let mut grow_cfg = cfg.clone();
            grow_cfg.seed = seed;
            let mut scene = prepared_scene::<D>(&grow_cfg, cache_dir)?;
            grow_pile(&mut scene, grow, cfg.sample_dt)?;
            Ok(SceneState::capture(&scene, &grow_cfg).to_text())
        },
    )
}

/// Feeds `scene` for `grow` [sqrt(d/g)] as one `Scene::run` would, in pieces of about one time
/// unit with a look for a stop request between them (a growth is not checkpointed: a stop loses
/// it, and the next attempt grows the pile again from the prepared one).
fn grow_pile<D: TableDim>(scene: &mut Scene<D>, grow: f64, sample_dt: f64) -> Result<(), DemError> {
    let dt = scene.world.dt;
    let total = (grow / dt).round() as u64;
    let per_sample = ((sample_dt / dt).round() as u64).max(1);
    let poll = per_sample * ((1.0 / sample_dt).round() as u64).max(1);
    let mut done = 0;
    while done < total {
        let piece = poll.min(total - done);
        let span = if piece == total {
            grow
        } else {
            piece as f64 * dt
        };
        scene.run(span, sample_dt, |_| {})?;
        done += piece;
        crate::progress::report("growing its steady pile", done as f64 * dt, grow);
        if let (Some(signal), true) = (interrupt::requested(), done < total) {
            return Err(DemError::Interrupted {
                signal,
                t: scene.world.t,
                checkpointed: false,
            });
        }
    }
    Ok(())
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
    /// Column names and units of a sample row (the first is the time `t`).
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
    /// Wall time [s], over every attempt of a resumed run.
    pub wall_time_s: f64,
    /// particle_steps / wall_time_s.
    pub particle_steps_per_s: f64,
    /// Slope angle of the left flank at the end [degrees] (see [`crate::observe::slope_angles`];
    /// `null` in JSON when the flank is too short to measure).
    pub slope_left_deg: f64,
    /// Slope angle of the right flank at the end [degrees].
    pub slope_right_deg: f64,
    /// How many times the run resumed from a checkpoint.
    pub resumed: u32,
    /// Frames of the trajectory written (`dump_every`; absent without one).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub trajectory_frames: Option<u64>,
}

/// The part of a run a checkpoint is in.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Phase {
    /// Feeding before sampling.
    Warmup,
    /// The sampled part.
    Sampling,
}

impl Phase {
    /// The phase in words, for progress lines.
    pub fn label(self) -> &'static str {
        match self {
            Phase::Warmup => "warm-up",
            Phase::Sampling => "sampling",
        }
    }
}

/// A file of samples written with a checkpoint.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Chunk {
    /// File name inside [`CHECKPOINT_DIR`].
    pub file: String,
    /// Sample records it holds.
    pub rows: u64,
    /// Its sha256.
    pub sha256: String,
}

/// How far a run has come (saved in checkpoints).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Progress {
    /// The current part of the run.
    pub phase: Phase,
    /// Steps done in it.
    pub done: u64,
    /// Simulated time at which sampling began [sqrt(d/g)] (set when the phase is `sampling`).
    pub t0: f64,
    /// Particle steps so far (see [`RunSummary::particle_steps`]).
    pub particle_steps: f64,
    /// Wall time of the attempts before the current one [s].
    pub wall_time_s: f64,
    /// CPU time of the attempts before the current one [s] (0 in checkpoints of before it was
    /// kept).
    #[serde(default)]
    pub cpu_time_s: f64,
    /// How many times the run resumed.
    pub resumed: u32,
    /// The step count of the prepared pile the run started from.
    pub steps0: u64,
    /// The sample chunks written so far, in order.
    pub chunks: Vec<Chunk>,
    /// The trajectory written so far (`dump_every`), if the run writes one.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub trajectory: Option<TrajectoryProgress>,
}

/// How much of a trajectory a run has written (saved in checkpoints; module doc).
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct TrajectoryProgress {
    /// Samples between two frames.
    pub samples_per_frame: u64,
    /// Frames written.
    pub frames: u64,
    /// Bytes of [`TRAJECTORY_PARTIAL`] that hold them.
    pub xyz_bytes: u64,
}

/// A checkpoint's body: the run's progress and the scene.
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(bound = "")]
pub struct Checkpoint<D: Dim> {
    /// How far the run has come.
    pub progress: Progress,
    /// The scene, with its dynamics.
    pub scene: SceneState<D>,
}

/// Runs a scene of dimension `D` from `cfg`: prepares (or loads) the pile, feeds for `warmup`,
/// then samples every `sample_dt` for `duration`. No checkpoints (see [`run_checkpointed`]).
pub fn run<D: Observed>(cfg: &SceneConfig, cache_dir: &Path) -> Result<RunOutput<D>, DemError> {
    let start = || prepared_scene::<D>(cfg, cache_dir);
    run_from::<D>(cfg, &RunSource::plain(cfg, &start), None)
}

/// [`run`] with checkpoints in `out_dir/checkpoint/` every `cfg.checkpoint_every` (none if it is
/// unset), resuming from the checkpoint there if one exists (module doc). The checkpoint is left
/// in place; [`run_in_dir`] removes it once the outputs are written.
pub fn run_checkpointed<D: Observed>(
    cfg: &SceneConfig,
    cache_dir: &Path,
    out_dir: &Path,
) -> Result<RunOutput<D>, DemError> {
    let start = || prepared_scene::<D>(cfg, cache_dir);
    run_from::<D>(cfg, &RunSource::plain(cfg, &start), Some(out_dir))
}

/// Where a run's first scene comes from and what it samples beyond `D`'s observables
/// ([`run_from`]).
pub struct RunSource<'a, D: Observed> {
    /// Makes the first scene; called only when no checkpoint is found.
    pub start: &'a dyn Fn() -> Result<Scene<D>, DemError>,
    /// The seed of that scene's random stream ([`Scene::rng_seed`]): a checkpoint whose stream
    /// has another is refused (it belongs to another replica).
    pub rng_seed: u64,
    /// Names and units of the extra columns, appended to [`Observed::columns`].
    pub extra_columns: &'a [(&'static str, &'static str)],
    /// Their values at a sample (one per extra column); must only read the scene.
    pub extra: &'a dyn Fn(&Scene<D>) -> Vec<f64>,
}

impl<'a, D: Observed> RunSource<'a, D> {
    /// `start` with the stream of `cfg.seed` and no extra columns (what [`run`] and
    /// [`run_checkpointed`] use, `start` making the prepared pile).
    fn plain(cfg: &SceneConfig, start: &'a dyn Fn() -> Result<Scene<D>, DemError>) -> Self {
        RunSource {
            start,
            rng_seed: cfg.seed,
            extra_columns: &[],
            extra: &|_| Vec::new(),
        }
    }
}

/// A config with the fields that may differ between the attempts of one run cleared.
fn identity(cfg: &SceneConfig) -> SceneConfig {
    let mut c = cfg.clone();
    c.checkpoint_every = None;
    c
}

/// The first top-level field in which two configs differ, with both values.
fn first_difference(a: &SceneConfig, b: &SceneConfig) -> String {
    let (a, b) = (
        serde_json::to_value(identity(a)).unwrap_or_default(),
        serde_json::to_value(identity(b)).unwrap_or_default(),
    );
    if let (Some(a), Some(b)) = (a.as_object(), b.as_object()) {
        for (k, va) in a {
            let vb = b.get(k).cloned().unwrap_or(serde_json::Value::Null);
            if *va != vb {
                return format!("`{k}` is {vb} in the checkpoint and {va} in the config");
            }
        }
        for (k, vb) in b {
            if !a.contains_key(k) {
                return format!("`{k}` is {vb} in the checkpoint and unset in the config");
            }
        }
    }
    "the configs differ".into()
}

fn f64s_to_bytes(values: &[f64]) -> Vec<u8> {
    values.iter().flat_map(|v| v.to_le_bytes()).collect()
}

fn bytes_to_f64s(bytes: &[u8]) -> Vec<f64> {
    bytes
        .chunks_exact(8)
        .map(|c| f64::from_le_bytes(c.try_into().expect("8 bytes")))
        .collect()
}

/// Loads the checkpoint in `dir` for `cfg`, if there is one: the scene, the progress and the
/// sample records so far (`width` values each).
#[allow(clippy::type_complexity)]
fn load_checkpoint<D: Observed>(
    cfg: &SceneConfig,
    rng_seed: u64,
    dir: &Path,
    width: usize,
) -> Result<Option<(Scene<D>, Progress, Vec<f64>)>, DemError> {
    let path = dir.join(CHECKPOINT_STATE);
    if !path.exists() {
        return Ok(None);
    }
    let bytes = std::fs::read(&path).map_err(|e| DemError::io(&path, e))?;
    let body = decode(&bytes, KIND_CHECKPOINT, D::NAME, &path)?;
    let ck: Checkpoint<D> = serde_json::from_str(body)
        .map_err(|e| DemError::state(&path, format!("not a valid checkpoint: {e}")))?;
    ck.scene
        .check()
        .map_err(|m| DemError::state(&path, format!("inconsistent: {m}")))?;
    if identity(&ck.scene.config) != identity(cfg) {
        return Err(DemError::state(
            &path,
            format!(
                "a checkpoint of a different config ({}); delete {} to start over, or use \
                 another --out",
                first_difference(cfg, &ck.scene.config),
                dir.display()
            ),
        ));
    }
    if ck.scene.seed() != rng_seed {
        return Err(DemError::state(
            &path,
            format!(
                "a checkpoint of another replica (its random stream has seed {}, this run's {}); \
                 delete {} to start over",
                ck.scene.seed(),
                rng_seed,
                dir.display()
            ),
        ));
    }
    let mut progress = ck.progress;
    let mut records = Vec::new();
    for chunk in &progress.chunks {
        let file = dir.join(&chunk.file);
        if chunk.file.contains('/') || chunk.file.contains('\\') || chunk.file.starts_with('.') {
            return Err(DemError::state(
                &path,
                format!("lists a bad chunk name `{}`", chunk.file),
            ));
        }
        let data = std::fs::read(&file).map_err(|e| {
            DemError::state(&path, format!("its sample chunk {}: {e}", file.display()))
        })?;
        let want = chunk.rows as usize * width * 8;
        if data.len() != want {
            return Err(DemError::state(
                &file,
                format!(
                    "{}: {} bytes where the checkpoint lists {want}",
                    if data.len() < want {
                        "truncated"
                    } else {
                        "corrupted"
                    },
                    data.len()
                ),
            ));
        }
        if sha256_hex(&data) != chunk.sha256 {
            return Err(DemError::state(
                &file,
                "corrupted: its sha256 differs from the checkpoint's",
            ));
        }
        records.extend(bytes_to_f64s(&data));
    }
    if progress.phase == Phase::Warmup && !records.is_empty() {
        return Err(DemError::state(
            &path,
            "inconsistent: samples before sampling began",
        ));
    }
    progress.resumed += 1;
    Ok(Some((ck.scene.restore(), progress, records)))
}

/// Writes a checkpoint of `scene` into `dir` (module doc).
fn write_checkpoint<D: Observed>(
    scene: &mut Scene<D>,
    cfg: &SceneConfig,
    dir: &Path,
    progress: &mut Progress,
    records: &[f64],
    width: usize,
    (wall_now, cpu_now): (f64, f64),
) -> Result<(), DemError> {
    scene.world.check_guards()?;
    scene.world.rebuild_neighbors();
    let werr = |path: &Path, e: crate::experiment::ExperimentError| DemError::Write {
        path: path.to_path_buf(),
        message: e.to_string(),
    };
    let saved: u64 = progress.chunks.iter().map(|c| c.rows).sum();
    let rows = (records.len() / width) as u64;
    if rows > saved {
        let data = f64s_to_bytes(&records[saved as usize * width..]);
        let file = format!("rows-{:06}.f64", progress.chunks.len());
        let path = dir.join(&file);
        write_atomic(&path, &data).map_err(|e| werr(&path, e))?;
        progress.chunks.push(Chunk {
            file,
            rows: rows - saved,
            sha256: sha256_hex(&data),
        });
    }
    let mut p = progress.clone();
    p.wall_time_s += wall_now;
    p.cpu_time_s += cpu_now;
    let ck = Checkpoint {
        progress: p,
        scene: SceneState::capture_exact(scene, cfg),
    };
    let body = serde_json::to_string(&ck).expect("a checkpoint always serialises");
    let path = dir.join(CHECKPOINT_STATE);
    write_atomic(&path, encode(KIND_CHECKPOINT, D::NAME, &body).as_bytes())
        .map_err(|e| werr(&path, e))
}

/// [`run`] (`out_dir` None) or [`run_checkpointed`] (Some) from another first scene, with extra
/// columns ([`RunSource`]): the 3D experiments re-seed a shared prepared pile per replica and
/// sample more than the observables. With `out_dir`, checkpoints in `out_dir/checkpoint/` every
/// `cfg.checkpoint_every` and resumes from one found there; the data are the same as an
/// uninterrupted run's, bit for bit.
pub fn run_from<D: Observed>(
    cfg: &SceneConfig,
    source: &RunSource<'_, D>,
    out_dir: Option<&Path>,
) -> Result<RunOutput<D>, DemError> {
    run_from_dumping(cfg, source, out_dir, None).map(|(out, _)| out)
}

/// [`run_from`], writing a trajectory into `out_dir` with a frame every `samples_per_frame`
/// samples if that is given (module doc); the trajectory is returned open, for
/// [`TrajectoryOut::finish`] once the run's other outputs are written.
fn run_from_dumping<D: Observed>(
    cfg: &SceneConfig,
    source: &RunSource<'_, D>,
    out_dir: Option<&Path>,
    samples_per_frame: Option<u64>,
) -> Result<(RunOutput<D>, Option<TrajectoryOut>), DemError> {
    cfg.validate()?;
    let start = Instant::now();
    let cpu0 = interrupt::thread_cpu_time();
    let elapsed = || {
        (
            start.elapsed().as_secs_f64(),
            interrupt::thread_cpu_time() - cpu0,
        )
    };
    let n_bins = if cfg.ke_bin_width > 0.0 {
        (cfg.width / cfg.ke_bin_width).ceil() as usize
    } else {
        0
    };
    // A record: the observables, the extra columns, the kinetic-energy bins.
    let n_cols = D::columns().len() + source.extra_columns.len();
    let width = n_cols + n_bins;
    let ck_dir = out_dir.map(|d| d.join(CHECKPOINT_DIR));
    let resumed = match &ck_dir {
        Some(dir) => load_checkpoint::<D>(cfg, source.rng_seed, dir, width)?,
        None => None,
    };
    let (mut scene, mut progress, mut records) = match resumed {
        Some(r) => {
            interrupt::add_prior_time(r.1.wall_time_s, r.1.cpu_time_s);
            r
        }
        None => {
            let scene = (source.start)()?;
            let progress = Progress {
                phase: Phase::Warmup,
                done: 0,
                t0: 0.0,
                particle_steps: 0.0,
                wall_time_s: 0.0,
                cpu_time_s: 0.0,
                resumed: 0,
                steps0: scene.world.steps,
                chunks: Vec::new(),
                trajectory: None,
            };
            (scene, progress, Vec::new())
        }
    };
    let mut trajectory = match out_dir {
        Some(dir) => TrajectoryOut::open(dir, samples_per_frame, &mut progress, ck_dir.as_deref())?,
        None => None,
    };
    let dt = scene.world.dt;
    let per_sample = ((cfg.sample_dt / dt).round() as u64).max(1);
    // Steps between looks for a stop request: whole sample intervals, about one time unit.
    let poll = per_sample * ((1.0 / cfg.sample_dt).round() as u64).max(1);
    // Checkpoint steps: whole numbers of sample intervals from the start of each phase.
    let every = match (&ck_dir, cfg.checkpoint_every) {
        (Some(_), Some(e)) => Some(((e / cfg.sample_dt).round() as u64).max(1) * per_sample),
        _ => None,
    };
    let phases = [
        (Phase::Warmup, cfg.warmup, (cfg.warmup / dt).round() as u64),
        (
            Phase::Sampling,
            cfg.duration,
            (cfg.duration / dt).round() as u64,
        ),
    ];
    let mut bins = Vec::new();
    let n_extra = source.extra_columns.len();
    let mut bad_extra: Option<usize> = None;
    for (phase, duration, total) in phases {
        if phase < progress.phase {
            continue;
        }
        if phase > progress.phase {
            progress.phase = phase;
            progress.done = 0;
            progress.t0 = scene.world.t;
        }
        if phase == Phase::Warmup && cfg.warmup <= 0.0 {
            continue;
        }
        let t0 = progress.t0;
        while progress.done < total {
            let chunk = match every {
                Some(k) => (k - progress.done % k).min(total - progress.done),
                None => total - progress.done,
            };
            // The chunk runs in pieces of whole sample intervals (about one time unit each) with
            // a look for a stop request between them: the same steps and samples as one call,
            // since `Scene::run` keeps no state between calls and the pieces end on sample steps.
            let mut left = chunk;
            while left > 0 {
                let piece = left.min(poll);
                // One call for a whole phase, as without checkpoints; else whole pieces of steps.
                let span = if piece == total {
                    duration
                } else {
                    piece as f64 * dt
                };
                let particle_steps = &mut progress.particle_steps;
                let records = &mut records;
                let bins = &mut bins;
                let bad_extra = &mut bad_extra;
                let mut dumping = trajectory.as_mut().map(|d| (d.every, &mut d.pending));
                scene.run(span, cfg.sample_dt, |s| {
                    if phase == Phase::Sampling {
                        let t = s.world.t - t0;
                        if let Some((every, pending)) = &mut dumping {
                            // The rows so far, this one included (records are whole rows here).
                            let rows = (records.len() / width + 1) as u64;
                            if rows.is_multiple_of(*every) {
                                pending.push(frame_texts(&s.world.grains, t, rows / *every));
                            }
                        }
                        records.extend(D::sample_row(s, t));
                        let extra = (source.extra)(s);
                        if extra.len() != n_extra {
                            bad_extra.get_or_insert(extra.len());
                        }
                        records.extend(
                            extra
                                .into_iter()
                                .chain(std::iter::repeat(f64::NAN))
                                .take(n_extra),
                        );
                        if n_bins > 0 {
                            ke_bins(&s.world.grains, cfg.ke_bin_width, n_bins, bins);
                            records.extend_from_slice(bins);
                        }
                    }
                    *particle_steps += s.mobile_count() as f64 * (cfg.sample_dt / s.world.dt);
                })?;
                if let Some(got) = bad_extra {
                    return Err(DemError::config(
                        "extra columns",
                        got,
                        format!("{n_extra} values per sample, as many as named"),
                    ));
                }
                if let Some(d) = trajectory.as_mut() {
                    d.flush(&mut progress)?;
                }
                left -= piece;
                progress.done += piece;
                let before = if phase == Phase::Sampling {
                    cfg.warmup.max(0.0)
                } else {
                    0.0
                };
                crate::progress::report(
                    phase.label(),
                    before + progress.done as f64 * dt,
                    cfg.warmup.max(0.0) + cfg.duration,
                );
                let finished = phase == Phase::Sampling && progress.done == total;
                if let (Some(signal), false) = (interrupt::requested(), finished) {
                    let checkpointed = ck_dir.is_some() && every.is_some();
                    if let (true, Some(dir)) = (checkpointed, &ck_dir) {
                        if let Some(d) = &trajectory {
                            d.sync()?;
                        }
                        write_checkpoint(
                            &mut scene,
                            cfg,
                            dir,
                            &mut progress,
                            records,
                            width,
                            elapsed(),
                        )?;
                    }
                    return Err(DemError::Interrupted {
                        signal,
                        t: scene.world.t,
                        checkpointed,
                    });
                }
            }
            if let (Some(k), Some(dir)) = (every, &ck_dir) {
                if progress.done % k == 0 && progress.done < total {
                    if let Some(d) = &trajectory {
                        d.sync()?;
                    }
                    write_checkpoint(
                        &mut scene,
                        cfg,
                        dir,
                        &mut progress,
                        &records,
                        width,
                        elapsed(),
                    )?;
                }
            }
        }
    }
    let n_rows = records.len() / width;
    let column = |k: usize| -> Vec<f64> { (0..n_rows).map(|r| records[r * width + k]).collect() };
    let mut series = Table::new();
    for (k, (name, unit)) in D::columns().iter().chain(source.extra_columns).enumerate() {
        series = series.with(*name, *unit, column(k));
    }
    let ke_map = (n_bins > 0).then(|| {
        let mut map = Table::new().with("t", "sqrt(d/g)", column(0));
        let lo = -0.5 * n_bins as f64 * cfg.ke_bin_width;
        for k in 0..n_bins {
            let centre = lo + (k as f64 + 0.5) * cfg.ke_bin_width;
            map = map.with(format!("ke_x{centre:+.1}"), "m g d", column(n_cols + k));
        }
        map
    });
    let wall = progress.wall_time_s + elapsed().0;
    let (slope_left_deg, slope_right_deg) = slope_angles(&scene.world.grains, cfg.width);
    let summary = RunSummary {
        grains: scene.mobile_count(),
        fed: scene.stats.fed,
        removed: scene.stats.removed,
        delayed_releases: scene.stats.delayed,
        dt,
        steps: scene.world.steps - progress.steps0,
        particle_steps: progress.particle_steps,
        wall_time_s: wall,
        particle_steps_per_s: progress.particle_steps / wall.max(1e-9),
        slope_left_deg,
        slope_right_deg,
        resumed: progress.resumed,
        trajectory_frames: progress.trajectory.as_ref().map(|t| t.frames),
    };
    Ok((
        RunOutput {
            series,
            ke_map,
            summary,
            grains: scene.world.grains,
        },
        trajectory,
    ))
}

/// [`run`] for 2D.
pub fn run_2d(cfg: &SceneConfig, cache_dir: &Path) -> Result<RunOutput<D2>, DemError> {
    run::<D2>(cfg, cache_dir)
}

/// [`run`] for 3D.
pub fn run_3d(cfg: &SceneConfig, cache_dir: &Path) -> Result<RunOutput<D3>, DemError> {
    run::<D3>(cfg, cache_dir)
}

/// The output files of [`run_in_dir`] (with `dump_every`, [`run_in_dir_with`] writes the
/// trajectory too: [`TRAJECTORY_XYZ`], [`TRAJECTORY_VTK_DIR`]).
pub const OUTPUT_FILES: [&str; 3] = ["observables.csv", "ke_map.csv", "summary.json"];

/// `sandpile simulate` without output settings: [`run_in_dir_with`] with no trajectory.
pub fn run_in_dir(cfg: &SceneConfig, cache_dir: &Path, out_dir: &Path) -> Result<String, DemError> {
    run_in_dir_with(cfg, &OutputConfig::default(), cache_dir, out_dir)
}

/// `sandpile simulate`: runs `cfg` into `out_dir` with checkpoints ([`run_checkpointed`]), then
/// writes `observables.csv`, `ke_map.csv` (if the map is on) and `summary.json`, each atomically,
/// completes the trajectory if `output` asks for one (module doc; else removes one an earlier run
/// left there), and removes the checkpoint. Returns the summary as pretty JSON.
pub fn run_in_dir_with(
    cfg: &SceneConfig,
    output: &OutputConfig,
    cache_dir: &Path,
    out_dir: &Path,
) -> Result<String, DemError> {
    cfg.validate()?;
    output.validate(cfg)?;
    if out_dir.is_dir() {
        remove_stale_temp_files(out_dir).map_err(|e| DemError::Write {
            path: out_dir.to_path_buf(),
            message: e.to_string(),
        })?;
    }
    let every = output.samples_per_frame(cfg);
    let (series, ke_map, summary, trajectory) = if cfg.dim == 3 {
        let (r, t) = run_checkpointed_dumping::<D3>(cfg, cache_dir, out_dir, every)?;
        (r.series, r.ke_map, r.summary, t)
    } else {
        let (r, t) = run_checkpointed_dumping::<D2>(cfg, cache_dir, out_dir, every)?;
        (r.series, r.ke_map, r.summary, t)
    };
    let werr = |path: PathBuf, e: crate::experiment::ExperimentError| DemError::Write {
        path,
        message: e.to_string(),
    };
    let p = out_dir.join(OUTPUT_FILES[0]);
    series.write_csv(&p).map_err(|e| werr(p.clone(), e))?;
    let p = out_dir.join(OUTPUT_FILES[1]);
    match &ke_map {
        Some(map) => map.write_csv(&p).map_err(|e| werr(p.clone(), e))?,
        // A map left by an earlier run with another config would not belong to this one.
        None if p.exists() => std::fs::remove_file(&p).map_err(|e| DemError::io(&p, e))?,
        None => {}
    }
    let text = serde_json::to_string_pretty(&summary).expect("a summary always serialises");
    let p = out_dir.join(OUTPUT_FILES[2]);
    write_atomic(&p, format!("{text}\n").as_bytes()).map_err(|e| werr(p.clone(), e))?;
    match trajectory {
        Some(t) => {
            let times = series
                .values("t")
                .map_err(|e| werr(out_dir.join(OUTPUT_FILES[0]), e))?;
            t.finish(times)?;
        }
        // A trajectory left by an earlier run with another config would not belong to this one.
        None => remove_trajectory(out_dir)?,
    }
    let ck = out_dir.join(CHECKPOINT_DIR);
    if ck.exists() {
        std::fs::remove_dir_all(&ck).map_err(|e| DemError::io(&ck, e))?;
    }
    Ok(text)
}

/// [`run_checkpointed`] writing a trajectory with a frame every `samples_per_frame` samples, if
/// that is given (module doc).
fn run_checkpointed_dumping<D: Observed>(
    cfg: &SceneConfig,
    cache_dir: &Path,
    out_dir: &Path,
    samples_per_frame: Option<u64>,
) -> Result<(RunOutput<D>, Option<TrajectoryOut>), DemError> {
    let start = || prepared_scene::<D>(cfg, cache_dir);
    run_from_dumping::<D>(
        cfg,
        &RunSource::plain(cfg, &start),
        Some(out_dir),
        samples_per_frame,
    )
}

/// One trajectory frame, as text: its number (1, 2, ...), time, extended XYZ frame and VTK file.
struct FrameText {
    n: u64,
    xyz: String,
    vtk: String,
}

/// The frame of `grains` at time `t` (of the sampled part), number `n`: every grain's position
/// and velocity with three components (z = 0 in 2D), radius, fixedness and id, in a cell that
/// holds them all (their bounding box with 1 d to spare; in 2D z from -0.5 to 0.5).
fn frame_texts<D: Dim>(grains: &Grains<D>, t: f64, n: u64) -> Result<FrameText, String> {
    let three = |v: D::Vector| {
        let mut a = [0.0; 3];
        for (k, c) in a.iter_mut().enumerate().take(D::D) {
            *c = D::get(v, k);
        }
        a
    };
    let x: Vec<[f64; 3]> = grains.x.iter().map(|&p| three(p)).collect();
    let (mut lo, mut hi) = ([f64::INFINITY; 3], [f64::NEG_INFINITY; 3]);
    for (p, r) in x.iter().zip(&grains.r) {
        for k in 0..D::D {
            lo[k] = lo[k].min(p[k] - r);
            hi[k] = hi[k].max(p[k] + r);
        }
    }
    for k in 0..3 {
        if k >= D::D {
            (lo[k], hi[k]) = (-0.5, 0.5);
        } else if lo[k].is_finite() && hi[k].is_finite() {
            (lo[k], hi[k]) = (lo[k] - 1.0, hi[k] + 1.0);
        } else {
            (lo[k], hi[k]) = (-1.0, 1.0);
        }
    }
    let frame = ParticleFrame {
        v: grains.v.iter().map(|&v| three(v)).collect(),
        x,
        radius: grains.r.clone(),
        fixed: (0..grains.len()).map(|i| grains.is_fixed(i)).collect(),
        origin: lo,
        lengths: [hi[0] - lo[0], hi[1] - lo[1], hi[2] - lo[2]],
    };
    let ids = Some(grains.id.as_slice());
    let title = format!("sandpile trajectory, frame {n}, t = {t:?}");
    Ok(FrameText {
        n,
        xyz: xyz_frame(&frame, Some(t), ids)?,
        vtk: vtk_frame(&frame, &title, Up::of_dim(D::D), Some(t), ids)?,
    })
}

/// The trajectory of a run being written (module doc).
struct TrajectoryOut {
    /// The run's output folder.
    dir: PathBuf,
    /// Samples between two frames.
    every: u64,
    /// [`TRAJECTORY_PARTIAL`], open for appending.
    file: std::fs::File,
    /// Its path.
    partial: PathBuf,
    /// Frames taken and not yet written.
    pending: Vec<Result<FrameText, String>>,
    /// Frames written.
    frames: u64,
}

impl TrajectoryOut {
    /// The trajectory of a run into `dir` with a frame every `every` samples (None: no
    /// trajectory), carrying on from the one `progress` records if the run resumed from a
    /// checkpoint (in `ck_dir`); sets `progress.trajectory`. A checkpoint whose trajectory does
    /// not match is refused, and so is a partial trajectory shorter than the checkpoint lists.
    fn open(
        dir: &Path,
        every: Option<u64>,
        progress: &mut Progress,
        ck_dir: Option<&Path>,
    ) -> Result<Option<Self>, DemError> {
        let state = ck_dir.unwrap_or(dir).join(CHECKPOINT_STATE);
        let restart = format!("delete {} to start over", ck_dir.unwrap_or(dir).display());
        // Sampling has begun, so frames were (or would have been) taken before the checkpoint.
        let started = progress.phase == Phase::Sampling && progress.done > 0;
        let recorded = progress.trajectory.take();
        let Some(every) = every else {
            if let (Some(tp), true) = (recorded, started) {
                return Err(DemError::state(
                    &state,
                    format!(
                        "a checkpoint of a run that writes a trajectory (a frame every {} \
                         samples); set `dump_every` again, or {restart}",
                        tp.samples_per_frame
                    ),
                ));
            }
            return Ok(None);
        };
        let tp = match recorded {
            Some(tp) if tp.samples_per_frame == every => tp,
            Some(tp) if started => {
                return Err(DemError::state(
                    &state,
                    format!(
                        "a checkpoint of a run with a trajectory frame every {} samples, where \
                         `dump_every` now asks for one every {every}; set it back, or {restart}",
                        tp.samples_per_frame
                    ),
                ))
            }
            None if started => {
                return Err(DemError::state(
                    &state,
                    format!(
                        "a checkpoint of a run without a trajectory (`dump_every`), whose frames \
                         before the checkpoint were never taken; remove `dump_every`, or {restart}"
                    ),
                ))
            }
            _ => TrajectoryProgress {
                samples_per_frame: every,
                frames: 0,
                xyz_bytes: 0,
            },
        };
        std::fs::create_dir_all(dir).map_err(|e| DemError::io(dir, e))?;
        let partial = dir.join(TRAJECTORY_PARTIAL);
        if tp.xyz_bytes > 0 {
            let finished = dir.join(TRAJECTORY_XYZ);
            if !partial.exists() && finished.exists() {
                // The attempt that resumes here had completed the trajectory and was stopped
                // before it removed its checkpoint: carry on from the completed file.
                std::fs::rename(&finished, &partial).map_err(|e| DemError::io(&finished, e))?;
            }
            let len = std::fs::metadata(&partial).map(|m| m.len()).unwrap_or(0);
            if len < tp.xyz_bytes {
                return Err(DemError::state(
                    &partial,
                    format!(
                        "truncated or missing: {len} bytes where the checkpoint lists {} ({} \
                         frames); {restart}",
                        tp.xyz_bytes, tp.frames
                    ),
                ));
            }
        }
        let file = std::fs::OpenOptions::new()
            .create(true)
            .append(true)
            .open(&partial)
            .map_err(|e| DemError::io(&partial, e))?;
        // Frames written after the checkpoint are taken (and written) again.
        file.set_len(tp.xyz_bytes)
            .map_err(|e| DemError::io(&partial, e))?;
        let frames = tp.frames;
        progress.trajectory = Some(tp);
        Ok(Some(TrajectoryOut {
            dir: dir.to_path_buf(),
            every,
            file,
            partial,
            pending: Vec::new(),
            frames,
        }))
    }

    /// Writes the frames taken since the last call: appended to [`TRAJECTORY_PARTIAL`] and each
    /// as its VTK file (atomically); `progress.trajectory` counts them.
    fn flush(&mut self, progress: &mut Progress) -> Result<(), DemError> {
        let werr = |path: &Path, message: String| DemError::Write {
            path: path.to_path_buf(),
            message,
        };
        for frame in self.pending.drain(..) {
            let frame = frame.map_err(|m| werr(&self.partial, m))?;
            self.file
                .write_all(frame.xyz.as_bytes())
                .map_err(|e| werr(&self.partial, e.to_string()))?;
            let path = self
                .dir
                .join(TRAJECTORY_VTK_DIR)
                .join(vtk_frame_name(frame.n));
            write_atomic(&path, frame.vtk.as_bytes()).map_err(|e| werr(&path, e.to_string()))?;
            self.frames = frame.n;
            if let Some(tp) = progress.trajectory.as_mut() {
                tp.frames = frame.n;
                tp.xyz_bytes += frame.xyz.len() as u64;
            }
        }
        Ok(())
    }

    /// Makes the frames written so far durable (before a checkpoint records them).
    fn sync(&self) -> Result<(), DemError> {
        self.file.sync_data().map_err(|e| DemError::Write {
            path: self.partial.clone(),
            message: e.to_string(),
        })
    }

    /// Completes the trajectory of a finished run whose sample times are `times` (the `t` of
    /// its series): [`TRAJECTORY_PARTIAL`] fsynced and renamed to [`TRAJECTORY_XYZ`], the
    /// ParaView index [`TRAJECTORY_SERIES`] written, and VTK frames beyond the last (left by an
    /// earlier, longer run) removed. Returns the number of frames.
    fn finish(self, times: &[f64]) -> Result<u64, DemError> {
        let werr = |path: &Path, message: String| DemError::Write {
            path: path.to_path_buf(),
            message,
        };
        self.sync()?;
        let TrajectoryOut {
            dir,
            every,
            file,
            partial,
            frames,
            ..
        } = self;
        drop(file);
        let xyz = dir.join(TRAJECTORY_XYZ);
        std::fs::rename(&partial, &xyz).map_err(|e| werr(&xyz, e.to_string()))?;
        if let Ok(d) = std::fs::File::open(&dir) {
            let _ = d.sync_all();
        }
        let frames = frames.min(times.len() as u64 / every);
        let files: Vec<(String, f64)> = (1..=frames)
            .map(|n| (vtk_frame_name(n), times[(n * every - 1) as usize]))
            .collect();
        let vtk_dir = dir.join(TRAJECTORY_VTK_DIR);
        let index = vtk_dir.join(TRAJECTORY_SERIES);
        write_atomic(&index, vtk_series(&files).as_bytes())
            .map_err(|e| werr(&index, e.to_string()))?;
        remove_vtk_frames_after(&vtk_dir, frames)?;
        Ok(frames)
    }
}

/// Removes the VTK frames numbered above `last` in `vtk_dir` (files named as
/// [`vtk_frame_name`] makes them; nothing else is touched).
fn remove_vtk_frames_after(vtk_dir: &Path, last: u64) -> Result<(), DemError> {
    let Ok(entries) = std::fs::read_dir(vtk_dir) else {
        return Ok(());
    };
    for entry in entries {
        let entry = entry.map_err(|e| DemError::io(vtk_dir, e))?;
        let name = entry.file_name().to_string_lossy().into_owned();
        let number = name
            .strip_prefix("frame-")
            .and_then(|r| r.strip_suffix(".vtk"))
            .filter(|d| !d.is_empty() && d.bytes().all(|b| b.is_ascii_digit()))
            .and_then(|d| d.parse::<u64>().ok());
        if number.is_some_and(|n| n > last || n == 0) {
            let path = entry.path();
            std::fs::remove_file(&path).map_err(|e| DemError::io(&path, e))?;
        }
    }
    Ok(())
}

/// Removes a trajectory an earlier run left in `out_dir`: [`TRAJECTORY_XYZ`],
/// [`TRAJECTORY_PARTIAL`], the VTK frames and their index, and [`TRAJECTORY_VTK_DIR`] if that
/// leaves it empty.
fn remove_trajectory(out_dir: &Path) -> Result<(), DemError> {
    let vtk_dir = out_dir.join(TRAJECTORY_VTK_DIR);
    for p in [
        out_dir.join(TRAJECTORY_XYZ),
        out_dir.join(TRAJECTORY_PARTIAL),
        vtk_dir.join(TRAJECTORY_SERIES),
    ] {
        if p.is_file() {
            std::fs::remove_file(&p).map_err(|e| DemError::io(&p, e))?;
        }
    }
    if vtk_dir.is_dir() {
        remove_vtk_frames_after(&vtk_dir, 0)?;
        // Only if nothing else is in it.
        let _ = std::fs::remove_dir(&vtk_dir);
    }
    Ok(())
}
