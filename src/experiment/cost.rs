//! Cost estimates: how big a task is (grains x steps), how fast this machine integrates
//! (grain-steps per second on one core, measured), and what a planned run will cost.
//!
//! - A task may carry a [`TaskSize`] ([`crate::experiment::Task::sized`]); for a pile run it is
//!   [`scene_size`]: the mobile grains of the initial pile (the lattice the scene fills before
//!   settling, counted without simulating) times the steps of warm-up and sampling. A fed pile
//!   keeps about its initial number of grains (what falls off balances what is fed), so this is
//!   the work a run does, within the scatter of the pile's size. Building an initial pile that is
//!   not yet in the state cache (settling, at most `settle_max_time`) is not counted.
//! - The throughput is measured, never assumed: [`calibrate`] runs the standard flowing scene of
//!   `make bench` (2D, w = 80, fed at T = 2, sleeping off) for [`CALIBRATION_DURATION`] time units
//!   on one thread and records the grain-steps per second of wall time in
//!   `<state dir>/throughput.json` ([`throughput_path`]). `sandpile calibrate` re-measures;
//!   `sandpile plan` and a paper-profile `sandpile run` calibrate once if no record exists.
//!   `SANDPILE_THROUGHPUT=<grain-steps/s>` overrides the record (e.g. with the figure `make bench`
//!   prints as `particle-steps/s` for `2d_flow`, or one measured on a cluster's compute nodes).
//! - 3D tasks have their own throughput: a 3D grain-step costs about four times a 2D one (about
//!   six contacts per grain instead of ~3.4, and the 3D tangential history is transported every
//!   step), so the 2D figure would make 3D estimates about 3x too low. [`calibrate_3d`] runs the
//!   bench's flowing 3D scene (w = 30, H = 30, fed at T = 2, sleeping and freezing off: `3d_flow`
//!   of `make bench`) for [`CALIBRATION_DURATION_3D`] time units and records it in
//!   `<state dir>/throughput3d.json` ([`throughput_3d_path`]); `SANDPILE_THROUGHPUT_3D`
//!   overrides it. It starts from the 3D experiments' shared prepared pile, which takes about ten
//!   minutes of one core to build: `sandpile calibrate` builds it if needed, but `plan` measures
//!   the 3D throughput only if the pile is already cached, and otherwise (or when the 2D figure
//!   was given by hand) uses the 2D throughput times [`RATIO_3D_TO_2D`], a measured ratio, and
//!   says so.
//! - [`Estimate`]: core-seconds = grain-steps / throughput (of the task's dimension); the wall time
//!   on P cores is at least core-seconds / P and at least the longest task. Tasks that put resting
//!   grains to sleep do less work than their size says (slow feeding: much less), so with them the
//!   estimate is an upper bound, and says so. (Every 3D experiment sleeps and freezes: measured at
//!   w = 30, T = 2, such a run costs 1.15 s of one core per time unit, 1.05e7 grain-steps per CPU
//!   second, 1.7x to 2x faster than the sleep-off calibration, and slower feeding saves more.)
//!
//! Timings on a shared machine are noisy: the throughput is that of one core while the
//! calibration ran, so an estimate is good to a factor of about 1.5, not better.

use std::path::PathBuf;
use std::time::{SystemTime, UNIX_EPOCH};

use serde::{Deserialize, Serialize};

use super::atomic::write_atomic;
use super::error::{ExperimentError, Result};
use crate::dem::config::SceneConfig;
use crate::dem::dim::{D2, D3};
use crate::dem::error::DemError;
use crate::dem::integrate::World;
use crate::dem::scene::{Scene, TableDim};

/// The size of one task: the work it asks of the engine.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct TaskSize {
    /// Mobile grains integrated per step (the initial pile's) [1].
    pub grains: f64,
    /// Steps of the run (warm-up and sampling) [1].
    pub steps: f64,
    /// Whether resting grains sleep (then the run does less work than `grains x steps`).
    pub sleep: bool,
    /// Spatial dimension of the scene (2 or 3): which throughput prices it.
    #[serde(default = "two")]
    pub dim: usize,
}

fn two() -> usize {
    2
}

impl TaskSize {
    /// Grains x steps [grain-steps].
    pub fn grain_steps(&self) -> f64 {
        self.grains * self.steps
    }
}

/// The size of a pile run from its scene config: the initial pile's mobile grains (the lattice
/// [`TableDim::fill_pile`] places, counted without settling) times `(warmup + duration) / dt`.
/// Cheap: no step is taken.
pub fn scene_size(cfg: &SceneConfig) -> std::result::Result<TaskSize, DemError> {
    cfg.validate()?;
    let grains = match cfg.dim {
        3 => initial_grains::<D3>(cfg),
        _ => initial_grains::<D2>(cfg),
    };
    let dt = cfg.time_step();
    Ok(TaskSize {
        grains: grains as f64,
        steps: ((cfg.warmup + cfg.duration) / dt).ceil(),
        sleep: cfg.sleep.enabled,
        dim: if cfg.dim == 3 { 3 } else { 2 },
    })
}

fn initial_grains<D: TableDim>(cfg: &SceneConfig) -> usize {
    let mut world = World::<D>::new(cfg.params(), cfg.time_step(), true);
    D::add_table(&mut world, cfg.width);
    let feeder = Scene::<D>::feeder_from(cfg, 0.0);
    let mut scene = Scene::from_world(world, cfg.width, feeder, cfg.seed);
    scene.table_top = D::TABLE_TOP;
    D::fill_pile(&mut scene, &cfg.pile);
    scene.mobile_count()
}

/// The throughput record's file name in the state directory.
pub const THROUGHPUT_FILE: &str = "throughput.json";

/// The environment variable that overrides the recorded throughput [grain-steps/s].
pub const THROUGHPUT_ENV: &str = "SANDPILE_THROUGHPUT";

/// Simulated time of the calibration run [sqrt(d/g)] (about 49 000 steps of ~1200 grains: a few
/// seconds).
pub const CALIBRATION_DURATION: f64 = 10.0;

/// The 3D throughput record's file name in the state directory.
pub const THROUGHPUT_3D_FILE: &str = "throughput3d.json";

/// The environment variable that overrides the recorded 3D throughput [grain-steps/s].
pub const THROUGHPUT_3D_ENV: &str = "SANDPILE_THROUGHPUT_3D";

/// Simulated time of the 3D calibration run [sqrt(d/g)] (about 11 000 steps of ~2200 grains:
/// a few seconds).
pub const CALIBRATION_DURATION_3D: f64 = 2.0;

/// 3D throughput / 2D throughput, used when the 3D throughput is not measured: `make bench`'s
/// `3d_flow` over `2d_flow` particle-steps per second, both scenes in one run on one machine
/// (one core each; 2026-12-18 with the AVX contact lanes: 6.05e6 / 2.17e7; `sandpile calibrate`
/// the same day: 6.8e6 / 2.25e7 = 0.30; see `docs/perf-notes.md`).
pub const RATIO_3D_TO_2D: f64 = 0.28;

/// The throughputs the report prices a claim's cost to decide with [grain-steps per core-second]:
/// this machine's, fixed here so that a report depends on its inputs only (2D: `2d_flow` of `make
/// bench`, ours, 2026-12; 3D: the 3D experiments' rate with sleeping and freezing on, 1.05e7 at
/// w = 30, T = 2). `sandpile plan` prices a run with the throughput measured where it runs.
pub const REFERENCE_THROUGHPUT: [f64; 2] = [2.3e7, 1.05e7];

/// CPU-hours of `grain_steps` of dimension `dim` at [`REFERENCE_THROUGHPUT`].
pub fn reference_cpu_hours(grain_steps: f64, dim: usize) -> f64 {
    let rate = if dim == 3 {
        REFERENCE_THROUGHPUT[1]
    } else {
        REFERENCE_THROUGHPUT[0]
    };
    grain_steps / rate / 3600.0
}

/// A measured throughput.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Throughput {
    /// Mobile grains times steps per second of CPU time of the measuring thread (per second of
    /// wall time where CPU time cannot be read): the speed of one core given to one shard
    /// [grain-steps/s].
    pub grain_steps_per_s: f64,
    /// CPU time / wall time of the measurement: below 1 when the machine was busy with other
    /// work (then the wall time of a run there is longer than the estimate by about 1 / this).
    /// `None` if given by hand or CPU time was unreadable.
    #[serde(default)]
    pub cpu_share: Option<f64>,
    /// Where the figure comes from (the calibration scene, or the environment variable).
    pub source: String,
    /// When it was measured, seconds since the Unix epoch (UTC); `None` if given by hand.
    pub measured_utc: Option<u64>,
    /// Wall time of the measurement [s].
    pub wall_s: f64,
}

impl Throughput {
    /// `"2.10e7 grain-steps/s per core (<source>, measured 2026-05-01)"`.
    pub fn describe(&self) -> String {
        let when = self
            .measured_utc
            .map(|t| format!(", measured {}", utc_date(t)))
            .unwrap_or_default();
        let share = self
            .cpu_share
            .filter(|&c| c < 0.9)
            .map(|c| {
                format!(
                    "; the calibration got {:.0}% of a core: runs on a machine this busy take \
                     about {:.1}x longer",
                    100.0 * c,
                    1.0 / c
                )
            })
            .unwrap_or_default();
        format!(
            "{:.3e} grain-steps/s per core ({}{when}{share})",
            self.grain_steps_per_s, self.source
        )
    }
}

/// `<state dir>/throughput.json` (the state dir: `$SANDPILE_STATE_DIR`, else `state/`).
pub fn throughput_path() -> PathBuf {
    crate::simulate::pile_cache_dir().join(THROUGHPUT_FILE)
}

/// `<state dir>/throughput3d.json`: the 3D throughput record.
pub fn throughput_3d_path() -> PathBuf {
    crate::simulate::pile_cache_dir().join(THROUGHPUT_3D_FILE)
}

/// A throughput given in the environment variable `var`, if set; malformed: an error naming it.
fn env_throughput(var: &str) -> Result<Option<Throughput>> {
    let Some(v) = std::env::var_os(var) else {
        return Ok(None);
    };
    let s = v.to_string_lossy();
    let rate: f64 = s.trim().parse().map_err(|_| {
        ExperimentError::Usage(format!(
            "{var} = `{s}`: expected grain-steps per second, a number > 0"
        ))
    })?;
    if !(rate.is_finite() && rate > 0.0) {
        return Err(ExperimentError::Usage(format!(
            "{var} = {rate}: must be a finite number > 0 (grain-steps/s)"
        )));
    }
    Ok(Some(Throughput {
        grain_steps_per_s: rate,
        source: format!("${var}"),
        cpu_share: None,
        measured_utc: None,
        wall_s: 0.0,
    }))
}

/// The throughput record at `path`, if readable and valid.
fn read_record(path: &std::path::Path) -> Option<Throughput> {
    let text = std::fs::read_to_string(path).ok()?;
    serde_json::from_str::<Throughput>(&text)
        .ok()
        .filter(|t| t.grain_steps_per_s.is_finite() && t.grain_steps_per_s > 0.0)
}

/// The throughput from `$SANDPILE_THROUGHPUT`, else from the record, else `None`. A malformed
/// variable is an error naming it.
pub fn recorded_throughput() -> Result<Option<Throughput>> {
    if let Some(t) = env_throughput(THROUGHPUT_ENV)? {
        return Ok(Some(t));
    }
    Ok(read_record(&throughput_path()))
}

/// The 3D throughput from `$SANDPILE_THROUGHPUT_3D`, else from the 3D record, else `None`.
pub fn recorded_throughput_3d() -> Result<Option<Throughput>> {
    if let Some(t) = env_throughput(THROUGHPUT_3D_ENV)? {
        return Ok(Some(t));
    }
    Ok(read_record(&throughput_3d_path()))
}

/// Runs `scene` for `duration` on the calling thread and returns its throughput per CPU second
/// (wall second where CPU time cannot be read), described as `what`, recorded in `path`.
fn measure<D: crate::dem::dim::Dim>(
    scene: &mut Scene<D>,
    duration: f64,
    what: &str,
    path: &std::path::Path,
) -> Result<Throughput> {
    let wrap = |e: DemError| ExperimentError::wrap("throughput calibration", e);
    let cpu0 = thread_cpu_seconds();
    let m = crate::bench::time_run(scene, duration).map_err(wrap)?;
    let cpu = thread_cpu_seconds()
        .zip(cpu0)
        .map(|(b, a)| b - a)
        .filter(|&c| c > 0.0);
    let t = Throughput {
        grain_steps_per_s: m.particle_steps / cpu.unwrap_or(m.wall_s).max(1e-9),
        cpu_share: cpu.map(|c| (c / m.wall_s).min(1.0)),
        source: format!(
            "calibration: {what}, {} grains x {} steps on one thread, per {} second, {}",
            m.grains,
            m.steps,
            if cpu.is_some() { "CPU" } else { "wall" },
            path.display()
        ),
        measured_utc: SystemTime::now()
            .duration_since(UNIX_EPOCH)
            .ok()
            .map(|d| d.as_secs()),
        wall_s: m.wall_s,
    };
    let mut text = serde_json::to_string_pretty(&t).map_err(|e| ExperimentError::Serde {
        action: "serialise",
        what: path.display().to_string(),
        message: e.to_string(),
    })?;
    text.push('\n');
    write_atomic(path, text.as_bytes())?;
    Ok(t)
}

/// Measures the throughput on the calibration scene (see the module documentation) on the
/// calling thread and records it in [`throughput_path`].
pub fn calibrate() -> Result<Throughput> {
    let wrap = |e: DemError| ExperimentError::wrap("throughput calibration", e);
    let cfg = crate::bench::config_2d(80.0, 2.0);
    let cache = crate::simulate::pile_cache_dir();
    let mut scene = crate::simulate::prepared_scene_2d(&cfg, &cache).map_err(wrap)?;
    measure(
        &mut scene,
        CALIBRATION_DURATION,
        "2D w = 80 fed at T = 2",
        &throughput_path(),
    )
}

/// The 3D calibration scene's config (`make bench`'s `3d_flow`: w = 30, H = 30, T = 2, sleeping
/// and freezing off).
fn calibration_config_3d() -> Result<SceneConfig> {
    crate::bench::config_3d(30.0, 2.0)
}

/// Whether the 3D calibration scene's prepared pile is in the state cache (then
/// [`calibrate_3d`] takes seconds, else it first builds the pile: about ten minutes).
pub fn calibration_pile_3d_cached() -> bool {
    calibration_config_3d()
        .map(|cfg| {
            crate::simulate::pile_cache_dir()
                .join(format!("{}.json", crate::simulate::pile_key(&cfg)))
                .is_file()
        })
        .unwrap_or(false)
}

/// Measures the 3D throughput (see the module documentation) on the calling thread and records
/// it in [`throughput_3d_path`]. Builds the shared prepared 3D pile first if it is not cached.
pub fn calibrate_3d() -> Result<Throughput> {
    let wrap = |e: DemError| ExperimentError::wrap("3D throughput calibration", e);
    let cfg = calibration_config_3d()?;
    let cache = crate::simulate::pile_cache_dir();
    let mut scene = crate::simulate::prepared_scene_3d(&cfg, &cache).map_err(wrap)?;
    measure(
        &mut scene,
        CALIBRATION_DURATION_3D,
        "3D w = 30, H = 30 fed at T = 2, sleeping and freezing off",
        &throughput_3d_path(),
    )
}

/// The 3D throughput derived from the 2D one by [`RATIO_3D_TO_2D`] (when it is not measured).
pub fn derived_3d(d2: &Throughput) -> Throughput {
    Throughput {
        grain_steps_per_s: d2.grain_steps_per_s * RATIO_3D_TO_2D,
        cpu_share: d2.cpu_share,
        source: format!(
            "not measured: the 2D figure x {RATIO_3D_TO_2D} (the 3D/2D ratio of `make bench`); \
             `sandpile calibrate` measures it"
        ),
        measured_utc: d2.measured_utc,
        wall_s: 0.0,
    }
}

/// The throughputs that price 2D and 3D tasks.
#[derive(Debug, Clone, PartialEq)]
pub struct Throughputs {
    /// For 2D tasks.
    pub d2: Throughput,
    /// For 3D tasks.
    pub d3: Throughput,
}

impl Throughputs {
    /// Both from one figure (the 3D one derived by [`RATIO_3D_TO_2D`]).
    pub fn from_2d(d2: Throughput) -> Self {
        let d3 = derived_3d(&d2);
        Throughputs { d2, d3 }
    }

    /// The throughput for a task of dimension `dim`.
    pub fn for_dim(&self, dim: usize) -> &Throughput {
        if dim == 3 {
            &self.d3
        } else {
            &self.d2
        }
    }

    /// [`Throughput::describe`] of the 2D figure, and of the 3D one if `with_3d`.
    pub fn describe(&self, with_3d: bool) -> String {
        if with_3d {
            format!("2D {}; 3D {}", self.d2.describe(), self.d3.describe())
        } else {
            self.d2.describe()
        }
    }
}

/// CPU time (user + system) of the calling thread [s], from `/proc/thread-self/stat` (Linux;
/// clock ticks of 1/100 s, the fixed USER_HZ of Linux); `None` elsewhere.
fn thread_cpu_seconds() -> Option<f64> {
    let text = std::fs::read_to_string("/proc/thread-self/stat").ok()?;
    // Fields after the command name (which is in parentheses and may hold spaces): state is
    // field 3, utime 14 and stime 15.
    let rest = text.rsplit_once(')')?.1;
    let f: Vec<&str> = rest.split_whitespace().collect();
    let utime: f64 = f.get(11)?.parse().ok()?;
    let stime: f64 = f.get(12)?.parse().ok()?;
    Some((utime + stime) / 100.0)
}

/// [`recorded_throughput`], or a [`calibrate`] run (announced on stderr) if there is none; and
/// for 3D tasks (if `need_3d`) [`recorded_throughput_3d`], else a [`calibrate_3d`] run if its pile
/// is cached and the 2D figure was measured (not given by hand), else [`derived_3d`].
pub fn throughput_or_calibrate(need_3d: bool) -> Result<Throughputs> {
    let d2 = match recorded_throughput()? {
        Some(t) => t,
        None => {
            eprintln!(
                "measuring this machine's throughput for the cost estimate (a \
                 {CALIBRATION_DURATION} time-unit pile run; recorded in {}) ...",
                throughput_path().display()
            );
            calibrate()?
        }
    };
    if !need_3d {
        return Ok(Throughputs::from_2d(d2));
    }
    if let Some(d3) = recorded_throughput_3d()? {
        return Ok(Throughputs { d2, d3 });
    }
    if std::env::var_os(THROUGHPUT_ENV).is_none() && calibration_pile_3d_cached() {
        eprintln!(
            "measuring this machine's 3D throughput for the cost estimate (a \
             {CALIBRATION_DURATION_3D} time-unit 3D pile run; recorded in {}) ...",
            throughput_3d_path().display()
        );
        let d3 = calibrate_3d()?;
        return Ok(Throughputs { d2, d3 });
    }
    Ok(Throughputs::from_2d(d2))
}

/// The estimated cost of a set of tasks.
#[derive(Debug, Clone, PartialEq)]
pub struct Estimate {
    /// Tasks counted.
    pub tasks: usize,
    /// Of those, without a size (not in the sums).
    pub unsized_tasks: usize,
    /// Of those, with sleeping grains (their cost is an upper bound).
    pub sleeping_tasks: usize,
    /// Of those, 3D (priced at the 3D throughput).
    pub tasks_3d: usize,
    /// Sum of grains x steps [grain-steps].
    pub grain_steps: f64,
    /// Sum of the tasks' CPU times [s], each at its dimension's throughput.
    pub core_seconds: f64,
    /// The longest task's CPU time [s].
    pub longest_s: f64,
}

impl Estimate {
    /// The estimate for `sizes` (one per task) at `throughput` (2D or 3D by each task's `dim`).
    pub fn of(sizes: &[Option<TaskSize>], throughput: &Throughputs) -> Self {
        let known: Vec<&TaskSize> = sizes.iter().flatten().collect();
        let cost = |s: &TaskSize| s.grain_steps() / throughput.for_dim(s.dim).grain_steps_per_s;
        Estimate {
            tasks: sizes.len(),
            unsized_tasks: sizes.len() - known.len(),
            sleeping_tasks: known.iter().filter(|s| s.sleep).count(),
            tasks_3d: known.iter().filter(|s| s.dim == 3).count(),
            grain_steps: known
                .iter()
                .map(|s| s.grain_steps())
                .fold(0.0, |a, b| a + b),
            core_seconds: known.iter().map(|s| cost(s)).fold(0.0, |a, b| a + b),
            longest_s: known.iter().map(|s| cost(s)).fold(0.0, f64::max),
        }
    }

    /// CPU time [s] on one core.
    pub fn core_s(&self) -> f64 {
        self.core_seconds
    }

    /// Wall time [s] on `cores` cores, tasks spread evenly: at least the longest task.
    pub fn wall_s(&self, cores: usize) -> f64 {
        (self.core_s() / cores.max(1) as f64).max(self.longest_s)
    }

    /// One line: tasks, grain-steps, core-hours, wall time on `cores`, and the caveats.
    pub fn describe(&self, cores: usize) -> String {
        if self.unsized_tasks == self.tasks {
            return format!(
                "unknown: none of the {} task(s) declares its size",
                self.tasks
            );
        }
        let mut s = format!(
            "{} task(s), {:.3e} grain-steps = {} of one core; on {cores} core(s) about {} \
             (longest task {})",
            self.tasks,
            self.grain_steps,
            duration(self.core_s()),
            duration(self.wall_s(cores)),
            duration(self.longest_s),
        );
        if self.tasks_3d > 0 {
            s.push_str(&format!(
                "; {} 3D task(s) at the 3D throughput",
                self.tasks_3d
            ));
        }
        if self.sleeping_tasks > 0 {
            s.push_str(&format!(
                "; an upper bound: {} task(s) put resting grains to sleep",
                self.sleeping_tasks
            ));
        }
        if self.unsized_tasks > 0 {
            s.push_str(&format!(
                "; {} task(s) of unknown size not counted",
                self.unsized_tasks
            ));
        }
        s
    }
}

/// A duration in the largest fitting unit: `42 s`, `3.5 min`, `2.1 h`, `3.2 days`.
pub fn duration(seconds: f64) -> String {
    if seconds < 90.0 {
        format!("{seconds:.0} s")
    } else if seconds < 5400.0 {
        format!("{:.1} min", seconds / 60.0)
    } else if seconds < 3.0 * 86400.0 {
        format!("{:.1} h", seconds / 3600.0)
    } else {
        format!("{:.1} days", seconds / 86400.0)
    }
}

/// `YYYY-MM-DD` of a Unix time (UTC), by the civil-from-days algorithm (H. Hinnant).
pub fn utc_date(unix_s: u64) -> String {
    let z = (unix_s / 86400) as i64 + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z - era * 146_097;
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let d = doy - (153 * mp + 2) / 5 + 1;
    let m = if mp < 10 { mp + 3 } else { mp - 9 };
    let y = yoe + era * 400 + i64::from(m <= 2);
    format!("{y:04}-{m:02}-{d:02}")
}

#[cfg(test)]
mod tests {
    use super::*;

    fn scene(text: &str) -> SceneConfig {
        SceneConfig::from_toml(text, std::path::Path::new("t.toml")).unwrap()
    }

    #[test]
    fn the_initial_pile_is_counted_without_simulating() {
        // The 2D lattice: rows of spacing 1.02 sqrt(3)/2 up a 35-degree triangle over w = 20,
        // each row the lattice sites within the row's half width; counted by hand here.
        let cfg = scene("width = 20\nduration = 10\nwarmup = 5\n");
        let size = scene_size(&cfg).unwrap();
        let a = 1.02;
        let row_h = a * 3f64.sqrt() / 2.0;
        let slope = (35f64.to_radians().tan() * 1e12).round() / 1e12;
        let mut expected = 0;
        for row in 0.. {
            let half_row = 10.0 - 0.5 - row as f64 * row_h / slope;
            if half_row < 0.0 {
                break;
            }
            let mut x = -10.0 + 0.5 + if row % 2 == 0 { 0.0 } else { 0.5 * a };
            while x <= 9.5 {
                if x.abs() <= half_row {
                    expected += 1;
                }
                x += a;
            }
        }
        assert_eq!(size.grains, expected as f64);
        assert_eq!(size.steps, (15.0 / cfg.time_step()).ceil());
        assert!(!size.sleep);
        // Twice the width: about four times the grains (a triangle), the same steps.
        let wide = scene_size(&scene("width = 40\nduration = 10\nwarmup = 5\n")).unwrap();
        let ratio = wide.grains / size.grains;
        assert!((3.5..4.5).contains(&ratio), "{ratio}");
        // 3D: a cone, many more grains for the same width.
        let cone = scene_size(&scene("dim = 3\nwidth = 20\nduration = 1\n")).unwrap();
        assert!(cone.grains > 3.0 * size.grains, "{}", cone.grains);
    }

    #[test]
    fn estimates_add_sizes_and_bound_the_wall_time() {
        let t = Throughput {
            grain_steps_per_s: 1e6,
            source: "test".into(),
            cpu_share: Some(0.5),
            measured_utc: Some(0),
            wall_s: 1.0,
        };
        let big = TaskSize {
            grains: 1000.0,
            steps: 3.6e6,
            sleep: false,
            dim: 2,
        };
        let small = TaskSize {
            grains: 100.0,
            steps: 3.6e6,
            sleep: true,
            dim: 2,
        };
        let rates = Throughputs::from_2d(t.clone());
        let e = Estimate::of(&[Some(big), Some(small), None], &rates);
        assert_eq!((e.tasks, e.unsized_tasks, e.sleeping_tasks), (3, 1, 1));
        assert_eq!(e.core_s(), 3960.0);
        // Two cores: the big task alone takes 3600 s > 3960 / 2.
        assert_eq!(e.wall_s(2), 3600.0);
        assert_eq!(e.wall_s(1), 3960.0);
        let text = e.describe(2);
        assert!(
            text.contains("66.0 min") && text.contains("upper bound"),
            "{text}"
        );
        assert!(text.contains("1 task(s) of unknown size"), "{text}");
        assert!(t.describe().contains("2.0x longer"), "{}", t.describe());
    }

    /// A 3D task is priced at the 3D throughput, a 2D one at the 2D throughput; without a 3D
    /// measurement the 3D figure is the 2D one times the measured ratio.
    #[test]
    fn three_d_tasks_use_their_own_throughput() {
        let rate = |r: f64| Throughput {
            grain_steps_per_s: r,
            source: "test".into(),
            cpu_share: None,
            measured_utc: None,
            wall_s: 1.0,
        };
        let rates = Throughputs {
            d2: rate(3e7),
            d3: rate(1e7),
        };
        let task = |dim| TaskSize {
            grains: 2000.0,
            steps: 3e7,
            sleep: false,
            dim,
        };
        let flat = Estimate::of(&[Some(task(2))], &rates);
        let cone = Estimate::of(&[Some(task(3))], &rates);
        assert_eq!(flat.core_s(), 2000.0);
        assert_eq!(cone.core_s(), 6000.0);
        assert_eq!(cone.tasks_3d, 1);
        let both = Estimate::of(&[Some(task(2)), Some(task(3))], &rates);
        assert_eq!(both.core_s(), 8000.0);
        assert_eq!(both.wall_s(2), 6000.0);
        let derived = Throughputs::from_2d(rate(3e7));
        assert_eq!(derived.d3.grain_steps_per_s, 3e7 * RATIO_3D_TO_2D);
        assert!(derived.describe(true).contains("not measured"));
        assert!(!derived.describe(false).contains("3D"));
        // Sizes from configs carry their dimension.
        let d3 = scene_size(&scene("dim = 3\nwidth = 20\nduration = 1\n")).unwrap();
        let d2 = scene_size(&scene("width = 20\nduration = 1\n")).unwrap();
        assert_eq!((d2.dim, d3.dim), (2, 3));
    }

    #[test]
    fn dates_and_durations() {
        assert_eq!(utc_date(0), "1970-01-01");
        assert_eq!(utc_date(951_782_400), "2000-02-29");
        assert_eq!(utc_date(1_700_000_000), "2023-11-14");
        assert_eq!(duration(30.0), "30 s");
        assert_eq!(duration(600.0), "10.0 min");
        assert_eq!(duration(7200.0), "2.0 h");
        assert_eq!(duration(4.0 * 86400.0), "4.0 days");
    }
}
