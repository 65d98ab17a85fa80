//! [`RunContext`]: everything an experiment may touch while it runs, and the task cache.
//!
//! An experiment never opens files itself. It asks the context for its parameters
//! ([`RunContext::params`]), for seeds ([`RunContext::seed`]), runs its independent pieces of work
//! with [`RunContext::run_tasks`], and writes its outputs with `write_table`, `write_svg`,
//! `write_text` and `write_result`. Every file written or reused through the context is recorded,
//! and the runner lists exactly those in `manifest.json`.
//!
//! # Tasks and resume
//!
//! A [`Task`] is one independent computation (one replica at one parameter point) with a string
//! key such as `T=2/rep=3`; it returns a [`Table`]. `run_tasks` runs the tasks in parallel on the
//! run's rayon pool and returns their tables in task order, so results do not depend on the
//! thread count. Each task's table is written atomically to `tasks/<sanitised key>.csv` as soon as
//! the task finishes (the key with `/` turned into `__` and characters outside
//! `[A-Za-z0-9._=+,-]` into `_`). On a later run, a task whose cache file exists is read back
//! (bit-exactly, see [`Table`]) instead of recomputed, so a killed run loses only the tasks that
//! were in flight. When one task fails, the others still run to completion (and are cached); the
//! error of the first failed task in task order is returned. A task that panics counts as failed
//! (the panic is caught), and a table holding NaN or infinity is refused as a failure of its task.
//! [`RunContext::run_tasks_streamed`] does the same but hands the tables to a consumer in task
//! order, a few pool-widths at a time, for runs whose tables do not fit in memory together.
//!
//! With a [`Shard`] the run computes (or finds cached) only the shard's own tasks and stops with
//! `ExperimentError::ShardDone` before the reduction. Shards may share one output directory and
//! run at once: a sharded run removes no temporary files, and the cache stamp below is checked
//! under a lock on `tasks/`. In a planning context ([`super::shard::plan_experiment`]) the first
//! task list is recorded instead of run, and it, the first output or a missing dependency stops
//! the experiment with nothing written. A task may declare its size ([`Task::sized`]) for cost
//! estimates.
//!
//! A long task can also resume from inside: [`TaskInput::resume_dir`] names a directory
//! (`tasks/<sanitised key>.resume/`, not created by the runner) where the task may keep a
//! checkpoint of its own, such as [`crate::simulate::run_checkpointed`]'s. The runner removes it
//! once the task's table is cached; a killed or failed task leaves it, so the next attempt
//! continues from its last checkpoint instead of from the start. A task that uses it must give the
//! same table, bit for bit, whether or not it resumed. [`clear_task_caches`] removes these
//! directories with the caches.
//!
//! Caches are only reused for the same computation: `tasks/cache-stamp.json` records the
//! experiment, profile, config hash (of the profile table), package version and the
//! experiment's `cache_version()`. If any differs, the cached tasks are deleted before running.
//! Code changes inside the engine are not detected: bump `Experiment::cache_version` or run with
//! `--fresh` after changing what a task computes.

use std::collections::{BTreeMap, BTreeSet, HashMap, HashSet};
use std::io::IsTerminal;
use std::panic::{catch_unwind, AssertUnwindSafe};
use std::path::{Path, PathBuf};
use std::sync::Arc;

use rayon::prelude::*;
use serde::de::DeserializeOwned;
use serde::{Deserialize, Serialize};

use super::atomic::{
    is_temp_file_name, remove_stale_temp_files, sha256_file, sha256_hex, write_atomic, write_json,
};
use super::cost::TaskSize;
use super::error::{BoxError, ExperimentError, Result};
use super::manifest::{DependencyRecord, Manifest, SeedRecord, MANIFEST_FILE};
use super::profile::{ExperimentConfig, Profile};
use super::receipt::{
    is_receipt_name, receipt_of, receipt_path, write_receipt, ComputeTime, Receipt,
};
use super::result::{ResultDoc, RESULT_FILE};
use super::seed::derive_seed;
use super::shard::{PlanEnd, PlannedTask};
use super::table::Table;

/// The directory of task caches inside an experiment directory.
pub const TASKS_DIR: &str = "tasks";

/// The stamp that ties task caches to one configuration.
pub const CACHE_STAMP_FILE: &str = "tasks/cache-stamp.json";

/// One independent unit of work for [`RunContext::run_tasks`], with optional data `D` (e.g. the
/// parameter point's settings).
#[derive(Debug, Clone)]
pub struct Task<D = ()> {
    /// Unique key within the experiment, e.g. `T=2/rep=3`; names the cache file.
    pub key: String,
    /// The parameter point, part of the seed, e.g. `T=2`.
    pub point: String,
    /// The replica index, part of the seed.
    pub replica: u64,
    /// Whatever the task function needs beyond key, point and seed.
    pub data: D,
    /// The work the task asks of the engine, for cost estimates ([`super::cost`]); `None`:
    /// unknown (not counted).
    pub size: Option<TaskSize>,
}

impl Task<()> {
    /// A task with key `<point>/rep=<replica>`.
    pub fn new(point: impl Into<String>, replica: u64) -> Self {
        Task::with_data(point, replica, ())
    }
}

impl<D> Task<D> {
    /// A task carrying `data`, with key `<point>/rep=<replica>`.
    pub fn with_data(point: impl Into<String>, replica: u64, data: D) -> Self {
        let point = point.into();
        Task {
            key: format!("{point}/rep={replica}"),
            point,
            replica,
            data,
            size: None,
        }
    }

    /// Declares the task's size for cost estimates (builder); see [`super::cost::scene_size`].
    pub fn sized(mut self, size: TaskSize) -> Self {
        self.size = Some(size);
        self
    }

    /// Replaces the key (builder).
    pub fn keyed(mut self, key: impl Into<String>) -> Self {
        self.key = key.into();
        self
    }
}

/// What a task function receives.
#[derive(Debug)]
pub struct TaskInput<'a, D = ()> {
    /// Position in the task list.
    pub index: usize,
    /// The task's key.
    pub key: &'a str,
    /// The task's parameter point.
    pub point: &'a str,
    /// The task's replica.
    pub replica: u64,
    /// `derive_seed(experiment, point, replica)`.
    pub seed: u64,
    /// The task's data.
    pub data: &'a D,
    /// A directory for the task's own checkpoints (module doc): `tasks/<sanitised key>.resume`.
    /// It may not exist; the task creates it if it wants it, and the runner removes it once the
    /// task's table is cached.
    pub resume_dir: &'a Path,
}

/// The resume directory of the task whose cache file is `cache` (module doc): the same for a
/// plain and a compressed cache (`x.csv`, `x.csv.gz`: `x.resume`).
pub fn task_resume_dir(cache: &Path) -> PathBuf {
    let plain = if crate::experiment::table::is_gz(cache) {
        cache.with_extension("")
    } else {
        cache.to_path_buf()
    };
    plain.with_extension(RESUME_EXTENSION)
}

/// The extension of a task's resume directory (module doc).
const RESUME_EXTENSION: &str = "resume";

/// The file name (without directory) of a task's cache: see the module documentation.
pub fn task_file_name(key: &str) -> String {
    let mut s = String::with_capacity(key.len() + 4);
    for ch in key.chars() {
        match ch {
            '/' => s.push_str("__"),
            c if c.is_ascii_alphanumeric() || "._=+,-".contains(c) => s.push(c),
            _ => s.push('_'),
        }
    }
    if s.starts_with('.') || s.is_empty() {
        s.insert(0, '_');
    }
    if s.len() > 100 {
        let hash = sha256_hex(key.as_bytes());
        s.truncate(80);
        s.push('-');
        s.push_str(&hash[..16]);
    }
    s.push_str(".csv");
    s
}

/// A shard of the task list: this process computes the tasks whose index `i` has
/// `i % count == index`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Shard {
    /// 0-based shard index, `< count`.
    pub index: usize,
    /// Number of shards, `>= 1`.
    pub count: usize,
}

impl std::str::FromStr for Shard {
    type Err = String;
    /// Parses `I/N` with `0 <= I < N`.
    fn from_str(s: &str) -> std::result::Result<Self, String> {
        let (i, n) = s
            .split_once('/')
            .ok_or_else(|| format!("`{s}` is not of the form I/N"))?;
        let index: usize = i
            .trim()
            .parse()
            .map_err(|_| format!("bad shard index `{i}`"))?;
        let count: usize = n
            .trim()
            .parse()
            .map_err(|_| format!("bad shard count `{n}`"))?;
        if count == 0 || index >= count {
            return Err(format!("shard {index}/{count}: need 0 <= I < N"));
        }
        Ok(Shard { index, count })
    }
}

/// What `tasks/cache-stamp.json` holds: the task caches beside it were computed by this
/// experiment, profile, config, package version and `cache_version`.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub(crate) struct CacheStamp {
    experiment: String,
    profile: Profile,
    config_sha256: String,
    package_version: String,
    cache_version: u32,
}

impl CacheStamp {
    /// The stamp of a run of `experiment` at `profile` with `config`.
    pub(crate) fn new(
        experiment: &str,
        profile: Profile,
        config: &ExperimentConfig,
        cache_version: u32,
    ) -> Self {
        CacheStamp {
            experiment: experiment.to_string(),
            profile,
            config_sha256: config.profile_sha256.clone(),
            package_version: env!("CARGO_PKG_VERSION").to_string(),
            cache_version,
        }
    }

    /// The stamp in `<out_dir>/tasks/cache-stamp.json`, if readable.
    pub(crate) fn read(out_dir: &Path) -> Option<Self> {
        std::fs::read_to_string(out_dir.join(CACHE_STAMP_FILE))
            .ok()
            .and_then(|t| serde_json::from_str(&t).ok())
    }

    /// Writes the stamp to `<out_dir>/tasks/cache-stamp.json` atomically.
    pub(crate) fn write(&self, out_dir: &Path) -> Result<()> {
        let path = out_dir.join(CACHE_STAMP_FILE);
        write_json(&path, self)
    }
}

/// The message of the error that stops an experiment being planned (the runner recognises a
/// stop by [`RunContext`]'s record, not by this text).
const PLAN_STOP: &str = "planning stops here (no task is run while planning)";

/// Settings the runner passes to a context (see `runner::RunOptions`).
pub(crate) struct ContextSetup {
    pub experiment: &'static str,
    pub title: &'static str,
    pub depends_on: &'static [&'static str],
    pub cache_version: u32,
    pub profile: Profile,
    pub out_dir: PathBuf,
    pub deps_dir: PathBuf,
    pub config: ExperimentConfig,
    pub pool: Arc<rayon::ThreadPool>,
    pub progress: bool,
    pub shard: Option<Shard>,
    pub fresh: bool,
    /// Plan only: record the first task list and stop before any output (see
    /// [`super::shard::plan_experiment`]).
    pub plan: bool,
}

/// The run-time services of one experiment run. See the module documentation.
pub struct RunContext {
    setup: ContextSetup,
    written: BTreeSet<String>,
    seeds: Vec<SeedRecord>,
    seed_seen: HashSet<(String, u64)>,
    dependencies: Vec<DependencyRecord>,
    task_files_seen: HashMap<String, String>,
    /// The summed sizes of the run's tasks by point: grain-steps and dimension, for the cost to
    /// decide a comparison resting on those points.
    point_work: BTreeMap<String, (f64, usize)>,
    stamp_checked: bool,
    prepared: bool,
    pub(crate) planned: Vec<PlannedTask>,
    pub(crate) plan_end: Option<PlanEnd>,
    pub(crate) tasks_total: usize,
    pub(crate) tasks_cached: usize,
    pub(crate) tasks_computed: usize,
    /// Wall and CPU seconds of the run's tasks over all their sittings, cached ones included
    /// (from their receipts), and how many tasks have no known time.
    pub(crate) compute: ComputeTime,
    /// Shared locks held on the dependencies' directories while this run reads them.
    dep_locks: HashMap<String, super::lock::DirLock>,
}

impl RunContext {
    pub(crate) fn new(setup: ContextSetup) -> Self {
        RunContext {
            setup,
            written: BTreeSet::new(),
            seeds: Vec::new(),
            seed_seen: HashSet::new(),
            dependencies: Vec::new(),
            task_files_seen: HashMap::new(),
            point_work: BTreeMap::new(),
            stamp_checked: false,
            prepared: false,
            planned: Vec::new(),
            plan_end: None,
            tasks_total: 0,
            tasks_cached: 0,
            tasks_computed: 0,
            compute: ComputeTime::default(),
            dep_locks: HashMap::new(),
        }
    }

    /// The experiment's name.
    pub fn name(&self) -> &'static str {
        self.setup.experiment
    }

    /// The experiment's title.
    pub fn title(&self) -> &'static str {
        self.setup.title
    }

    /// The profile being run.
    pub fn profile(&self) -> Profile {
        self.setup.profile
    }

    /// The experiment's output directory.
    pub fn out_dir(&self) -> &Path {
        &self.setup.out_dir
    }

    /// Threads of the pool tasks run on.
    pub fn threads(&self) -> usize {
        self.setup.pool.current_num_threads()
    }

    /// The loaded config (file, profile table, hashes).
    pub fn config(&self) -> &ExperimentConfig {
        &self.setup.config
    }

    /// The profile's table deserialised into `P` (which must have
    /// `#[serde(deny_unknown_fields)]`); errors name file, profile, field and what is allowed.
    pub fn params<P: DeserializeOwned>(&self) -> Result<P> {
        self.setup.config.params()
    }

    /// The config's `[paper_values]` table.
    pub fn paper_values(&self) -> &toml::Table {
        &self.setup.config.paper_values
    }

    /// The `[paper_values]` table deserialised into `V`.
    pub fn paper_values_as<V: DeserializeOwned>(&self) -> Result<V> {
        self.setup.config.paper_values_as()
    }

    /// The seed of `(point, replica)` for this experiment, recorded for the manifest.
    pub fn seed(&mut self, point: &str, replica: u64) -> u64 {
        let seed = derive_seed(self.setup.experiment, point, replica);
        if self.seed_seen.insert((point.to_string(), replica)) {
            self.seeds.push(SeedRecord {
                point: point.to_string(),
                replica,
                seed,
            });
        }
        seed
    }

    /// Prints a line to stderr, prefixed with the experiment's name.
    pub fn info(&self, message: impl AsRef<str>) {
        eprintln!("[{}] {}", self.setup.experiment, message.as_ref());
    }

    /// Runs `tasks` in parallel on the run's pool; returns their tables in task order. Each
    /// table is cached in `tasks/<key>.csv`; a task whose cache exists is read back instead of
    /// recomputed. See the module documentation. Keys must be unique over the whole run.
    ///
    /// All tables are held in memory at once; for many large tables use
    /// [`RunContext::run_tasks_streamed`].
    pub fn run_tasks<D, F, E>(&mut self, tasks: Vec<Task<D>>, f: F) -> Result<Vec<Table>>
    where
        D: Sync,
        F: Fn(&TaskInput<'_, D>) -> std::result::Result<Table, E> + Sync + Send,
        E: Into<BoxError>,
    {
        let mut tables = Vec::with_capacity(tasks.len());
        let n = tasks.len();
        self.run_tasks_impl(tasks, n.max(1), f, |_, t| {
            tables.push(t);
            Ok(())
        })?;
        Ok(tables)
    }

    /// Like [`RunContext::run_tasks`], but hands each table to `consume` in task order instead of
    /// collecting them, computing `4 x threads` tasks at a time, so only that many tables are in
    /// memory. After a failed task the remaining tasks are still computed and cached, but
    /// `consume` is not called again; the first error in task order is returned.
    pub fn run_tasks_streamed<D, F, E, C>(
        &mut self,
        tasks: Vec<Task<D>>,
        f: F,
        consume: C,
    ) -> Result<()>
    where
        D: Sync,
        F: Fn(&TaskInput<'_, D>) -> std::result::Result<Table, E> + Sync + Send,
        E: Into<BoxError>,
        C: FnMut(&Task<D>, Table) -> Result<()>,
    {
        let chunk = 4 * self.threads().max(1);
        self.run_tasks_impl(tasks, chunk, f, consume)
    }

    fn run_tasks_impl<D, F, E, C>(
        &mut self,
        tasks: Vec<Task<D>>,
        chunk: usize,
        f: F,
        mut consume: C,
    ) -> Result<()>
    where
        D: Sync,
        F: Fn(&TaskInput<'_, D>) -> std::result::Result<Table, E> + Sync + Send,
        E: Into<BoxError>,
        C: FnMut(&Task<D>, Table) -> Result<()>,
    {
        // Keys: unique over the run, and their file names too.
        let mut names = Vec::with_capacity(tasks.len());
        let compress = self.setup.profile.compresses_tasks();
        for t in &tasks {
            let mut name = task_file_name(&t.key);
            if compress {
                name.push_str(".gz");
            }
            if let Some(other) = self.task_files_seen.get(&name) {
                return Err(ExperimentError::Usage(format!(
                    "task keys `{other}` and `{}` of `{}` map to the same cache file \
                     tasks/{name}; task keys must be unique",
                    t.key, self.setup.experiment
                )));
            }
            self.task_files_seen.insert(name.clone(), t.key.clone());
            names.push(name);
        }
        for t in &tasks {
            self.seed(&t.point, t.replica);
            if let Some(size) = t.size {
                let w = self
                    .point_work
                    .entry(t.point.clone())
                    .or_insert((0.0, size.dim));
                w.0 += size.grain_steps();
            }
        }
        if self.setup.plan {
            let experiment = self.setup.experiment;
            self.planned = tasks
                .iter()
                .zip(names)
                .enumerate()
                .map(|(index, (t, file))| PlannedTask {
                    index,
                    key: t.key.clone(),
                    point: t.point.clone(),
                    replica: t.replica,
                    seed: derive_seed(experiment, &t.point, t.replica),
                    file,
                    size: t.size,
                })
                .collect();
            return Err(self.stop_planning(PlanEnd::TaskList));
        }
        self.prepare_output()?;
        self.check_cache_stamp()?;

        let experiment = self.setup.experiment;
        let tasks_dir = self.setup.out_dir.join(TASKS_DIR);
        let shard = self.setup.shard;
        let n = tasks.len();
        if compress {
            // A plain cache from before compression: compressed in place (the same table).
            for nm in &names {
                let gz = tasks_dir.join(nm);
                let plain = gz.with_extension("");
                if !gz.is_file() && plain.is_file() {
                    // Checked like any cache before it is reused in its new form.
                    match reuse_cache(&plain) {
                        Ok((t, r, _)) => {
                            t.write_csv(&gz)?;
                            let (sha256, bytes) = sha256_file(&gz)?;
                            write_receipt(&gz, &Receipt { sha256, bytes, ..r })?;
                            std::fs::remove_file(&plain)
                                .map_err(|e| ExperimentError::io(&plain, e))?;
                            let stale = receipt_path(&plain);
                            if stale.exists() {
                                std::fs::remove_file(&stale)
                                    .map_err(|e| ExperimentError::io(&stale, e))?;
                            }
                        }
                        Err(why) => eprintln!("[{experiment}] not compressing: {why}"),
                    }
                }
            }
        }
        let cached: Vec<bool> = names
            .iter()
            .map(|nm| tasks_dir.join(nm).is_file())
            .collect();
        // A shard computes (or finds cached) its own tasks only: it hands no table to the
        // reduction, so reading other shards' caches would be wasted work.
        let selected: Vec<bool> = (0..n)
            .map(|i| shard.is_none_or(|s| i % s.count == s.index))
            .collect();
        let n_selected = selected.iter().filter(|&&s| s).count();

        let terminal = std::io::stderr().is_terminal();
        let bar = if self.setup.progress && terminal {
            indicatif::ProgressBar::new(n_selected as u64)
        } else {
            indicatif::ProgressBar::hidden()
        };
        if let Ok(style) = indicatif::ProgressStyle::with_template(
            "{prefix} [{bar:30}] {pos}/{len} tasks, {elapsed} elapsed; {msg}",
        ) {
            bar.set_style(style.progress_chars("=> "));
        }
        bar.set_prefix(experiment);
        // The running tasks' simulated time, rate and ETA: the bar's message on a terminal,
        // plain lines every few seconds otherwise (a batch job's log).
        let finished = Arc::new(std::sync::atomic::AtomicU64::new(0));
        let _reporter = self.setup.progress.then(|| {
            let count = Arc::clone(&finished);
            let total = n_selected as u64;
            crate::progress::Reporter::start(
                experiment,
                crate::progress::interval(),
                terminal.then(|| bar.clone()),
                move || (count.load(std::sync::atomic::Ordering::Relaxed), total),
            )
        });

        let pool = Arc::clone(&self.setup.pool);
        let mut first_err: Option<ExperimentError> = None;
        let mut n_failed = 0;
        let mut n_trusted = 0;
        let n_skipped = (0..n).filter(|&i| !selected[i] && !cached[i]).count();
        let mut start = 0;
        while start < n {
            let end = (start + chunk.max(1)).min(n);
            let outcome: Vec<Option<Result<Ran>>> = pool.install(|| {
                (start..end)
                    .into_par_iter()
                    .map(|index| {
                        if !selected[index] {
                            return None;
                        }
                        let path = tasks_dir.join(&names[index]);
                        let r = run_one(experiment, index, &tasks[index], &path, cached[index], &f);
                        bar.inc(1);
                        finished.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
                        Some(r)
                    })
                    .collect()
            });
            for (offset, r) in outcome.into_iter().enumerate() {
                let index = start + offset;
                match r {
                    None => {}
                    Some(Ok(Ran {
                        table,
                        cached: was_cached,
                        receipt,
                        trusted,
                    })) => {
                        self.written.insert(format!("{TASKS_DIR}/{}", names[index]));
                        self.compute.add(&receipt);
                        n_trusted += usize::from(trusted);
                        if was_cached {
                            self.tasks_cached += 1;
                        } else {
                            self.tasks_computed += 1;
                        }
                        if first_err.is_none() && shard.is_none() {
                            if let Err(e) = consume(&tasks[index], table) {
                                first_err = Some(e);
                            }
                        }
                    }
                    Some(Err(e)) => {
                        if let (ExperimentError::TaskFailed { key, source }, Some(_)) =
                            (&e, super::runner::interrupted_by(&e))
                        {
                            self.info(format!("task `{key}`: {source}"));
                        }
                        n_failed += 1;
                        if first_err.is_none() {
                            first_err = Some(e);
                        }
                    }
                }
            }
            start = end;
        }
        drop(_reporter);
        bar.finish_and_clear();
        self.tasks_total += n;
        if n_trusted > 0 {
            self.info(format!(
                "{n_trusted} cached task(s) had no recorded hash (written before receipts were \
                 kept, and no manifest lists them): their hashes are recorded now"
            ));
        }
        if let Some(signal) = first_err
            .as_ref()
            .and_then(|e| super::runner::interrupted_by(e))
        {
            return Err(ExperimentError::Interrupted {
                experiment: experiment.to_string(),
                signal,
            });
        }
        if let Some(e) = first_err {
            if n_failed > 1 {
                self.info(format!(
                    "{n_failed} of {n} tasks failed; the first in task order is reported"
                ));
            }
            return Err(e);
        }
        if let Some(s) = shard {
            return Err(ExperimentError::ShardDone {
                experiment: experiment.to_string(),
                index: s.index,
                count: s.count,
                computed: n_selected,
                remaining: n_skipped,
            });
        }
        Ok(())
    }

    /// Before the first output: create the directory, delete the old manifest (the directory
    /// now counts as incomplete), remove stale temporary files, and with `fresh` the caches.
    ///
    /// Shards may share one output directory and run at the same time, so a sharded run leaves
    /// temporary files alone (they may be another shard's writes in flight) and does not mind the
    /// old manifest vanishing under it. While planning, the first output stops the experiment.
    pub(crate) fn prepare_output(&mut self) -> Result<()> {
        if self.prepared {
            return Ok(());
        }
        if self.setup.plan {
            return Err(self.stop_planning(PlanEnd::Output));
        }
        let out = &self.setup.out_dir;
        std::fs::create_dir_all(out).map_err(|e| ExperimentError::io(out, e))?;
        let old_manifest = out.join(MANIFEST_FILE);
        if let Ok(m) = Manifest::read(out) {
            // Caches older than receipts: the hashes this manifest recorded become their
            // receipts before the manifest goes, so a run stopped before it reaches them still
            // leaves them checkable.
            let prefix = format!("{TASKS_DIR}/");
            for f in m.files.iter().filter(|f| f.path.starts_with(&prefix)) {
                let cache = out.join(&f.path);
                if cache.is_file() && !receipt_path(&cache).exists() {
                    let r = Receipt {
                        sha256: f.sha256.clone(),
                        bytes: f.bytes,
                        wall_s: None,
                        cpu_s: None,
                    };
                    write_receipt(&cache, &r)?;
                }
            }
        }
        match std::fs::remove_file(&old_manifest) {
            Ok(()) => {}
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => {}
            Err(e) => return Err(ExperimentError::io(&old_manifest, e)),
        }
        if self.setup.shard.is_none() {
            remove_stale_temp_files(out)?;
        }
        if self.setup.fresh {
            clear_task_caches(out)?;
        }
        self.prepared = true;
        Ok(())
    }

    /// Compares the cache stamp with this run's and on a difference deletes the caches and
    /// writes the new stamp. Holds a lock on the `tasks/` directory meanwhile (where the platform
    /// has one), so that shards starting together in one directory cannot delete each other's
    /// first results.
    fn check_cache_stamp(&mut self) -> Result<()> {
        if self.stamp_checked {
            return Ok(());
        }
        let stamp = CacheStamp::new(
            self.setup.experiment,
            self.setup.profile,
            &self.setup.config,
            self.setup.cache_version,
        );
        let tasks_dir = self.setup.out_dir.join(TASKS_DIR);
        std::fs::create_dir_all(&tasks_dir).map_err(|e| ExperimentError::io(&tasks_dir, e))?;
        let lock = std::fs::File::open(&tasks_dir)
            .ok()
            .filter(|f| f.lock().is_ok());
        let old = CacheStamp::read(&self.setup.out_dir);
        if old.as_ref() != Some(&stamp) {
            let removed = clear_task_caches(&self.setup.out_dir)?;
            if removed > 0 {
                self.info(format!(
                    "removed {removed} cached task(s) computed with another config, version or \
                     cache_version"
                ));
            }
            stamp.write(&self.setup.out_dir)?;
        }
        drop(lock);
        self.written.insert(CACHE_STAMP_FILE.to_string());
        self.stamp_checked = true;
        Ok(())
    }

    /// Records where planning stopped and returns the error that unwinds the experiment.
    fn stop_planning(&mut self, end: PlanEnd) -> ExperimentError {
        if self.plan_end.is_none() {
            self.plan_end = Some(end);
        }
        ExperimentError::Usage(PLAN_STOP.to_string())
    }

    /// Checks a relative output path and returns it joined to the output directory.
    fn output_path(&self, rel: &str) -> Result<PathBuf> {
        let bad = |reason: &str| ExperimentError::InvalidPath {
            path: rel.to_string(),
            reason: reason.to_string(),
        };
        if rel.is_empty() || rel.starts_with('/') || rel.contains('\\') {
            return Err(bad("must be a non-empty relative path with `/` separators"));
        }
        if rel
            .split('/')
            .any(|c| c.is_empty() || c == "." || c == ".." || is_temp_file_name(c))
        {
            return Err(bad(
                "must not contain empty, `.`, `..` or temporary-file components",
            ));
        }
        if rel == MANIFEST_FILE || rel == RESULT_FILE {
            return Err(bad(
                "is reserved (manifest.json is the runner's; use write_result)",
            ));
        }
        if rel.split('/').next() == Some(TASKS_DIR) {
            return Err(bad("tasks/ is reserved for task caches"));
        }
        Ok(self.setup.out_dir.join(rel))
    }

    /// Writes raw bytes to `<out>/<rel>` atomically and records the file.
    pub fn write_bytes(&mut self, rel: &str, bytes: &[u8]) -> Result<PathBuf> {
        let path = self.output_path(rel)?;
        self.prepare_output()?;
        write_atomic(&path, bytes)?;
        self.written.insert(rel.to_string());
        Ok(path)
    }

    /// Writes a table as CSV to `<out>/<rel>` (e.g. `spectrum.csv`).
    pub fn write_table(&mut self, rel: &str, table: &Table) -> Result<PathBuf> {
        let path = self.output_path(rel)?;
        self.prepare_output()?;
        table.write_csv(&path)?;
        self.written.insert(rel.to_string());
        Ok(path)
    }

    /// Writes an SVG document (e.g. from `plot::spectrum_svg`) to `<out>/<rel>`.
    pub fn write_svg(&mut self, rel: &str, svg: String) -> Result<PathBuf> {
        if !rel.ends_with(".svg") {
            return Err(ExperimentError::InvalidPath {
                path: rel.into(),
                reason: "an SVG file name must end in .svg".into(),
            });
        }
        self.write_bytes(rel, svg.as_bytes())
    }

    /// Writes text to `<out>/<rel>`.
    pub fn write_text(&mut self, rel: &str, text: &str) -> Result<PathBuf> {
        self.write_bytes(rel, text.as_bytes())
    }

    /// Writes `result.toml`, filling in the experiment's name and profile and, for every
    /// comparison with a rule, the grain-steps of the runs behind it: the tasks of the points it
    /// names ([`crate::experiment::Comparison::from_points`]), else every task of the run.
    pub fn write_result(&mut self, doc: &ResultDoc) -> Result<PathBuf> {
        let mut doc = doc.clone();
        let all = self
            .point_work
            .values()
            .fold((0.0, 2), |acc, w| (acc.0 + w.0, w.1));
        for c in doc.comparisons.iter_mut().filter(|c| c.rule.is_some()) {
            let named: Vec<&(f64, usize)> = c
                .points
                .iter()
                .filter_map(|p| self.point_work.get(p))
                .collect();
            let (work, dim) = if named.is_empty() {
                all
            } else {
                named.iter().fold((0.0, 2), |acc, w| (acc.0 + w.0, w.1))
            };
            if work > 0.0 {
                c.grain_steps = Some(work);
                c.dim = Some(dim);
            }
        }
        doc.experiment = self.setup.experiment.to_string();
        doc.profile = self.setup.profile.to_string();
        self.prepare_output()?;
        let path = self.setup.out_dir.join(RESULT_FILE);
        doc.write(&path)?;
        self.written.insert(RESULT_FILE.to_string());
        Ok(path)
    }

    /// The output directory of experiment `name` for this profile (a sibling of ours).
    pub fn dependency_dir(&self, name: &str) -> PathBuf {
        self.setup.deps_dir.join(name)
    }

    /// Takes a shared lock on dependency `name`'s directory (once per run; held until the run
    /// ends), so that no other run rewrites the dependency while this one reads it. A run of the
    /// dependency in progress elsewhere is waited for.
    fn lock_dependency(&mut self, name: &str) -> Result<()> {
        let dir = self.dependency_dir(name);
        if !self.setup.plan && !self.dep_locks.contains_key(name) && dir.is_dir() {
            let lock = super::lock::lock_dir(
                &dir,
                true,
                &format!("`{name}`, read by `{}`", self.setup.experiment),
            )?;
            self.dep_locks.insert(name.to_string(), lock);
        }
        Ok(())
    }

    /// Dependency `name`'s manifest (read under the dependency's lock, as its files are).
    /// While planning, a dependency that is not there yet stops the plan.
    pub fn read_dependency_manifest(&mut self, name: &str) -> Result<Manifest> {
        self.lock_dependency(name)?;
        let dir = self.dependency_dir(name);
        match Manifest::read(&dir) {
            Ok(m) => Ok(m),
            Err(_) if self.setup.plan => {
                Err(self.stop_planning(PlanEnd::Dependency(name.to_string())))
            }
            Err(e) => Err(ExperimentError::MissingDependency {
                experiment: self.setup.experiment.to_string(),
                dependency: name.to_string(),
                profile: self.setup.profile.to_string(),
                path: dir.join(MANIFEST_FILE),
                reason: e.to_string(),
            }),
        }
    }

    /// Reads `rel` from dependency `name`, checking that the dependency is declared, completed
    /// (has a manifest) at this profile, and that the file is unmodified since.
    /// While planning, a dependency that is not there yet stops the plan (which then names the
    /// dependency to run first).
    fn read_dependency_bytes(&mut self, name: &str, rel: &str) -> Result<Vec<u8>> {
        match self.read_dependency_bytes_checked(name, rel) {
            Err(ExperimentError::MissingDependency { .. }) if self.setup.plan => {
                Err(self.stop_planning(PlanEnd::Dependency(name.to_string())))
            }
            r => r,
        }
    }

    fn read_dependency_bytes_checked(&mut self, name: &str, rel: &str) -> Result<Vec<u8>> {
        if !self.setup.depends_on.contains(&name) {
            return Err(ExperimentError::Usage(format!(
                "experiment `{}` reads outputs of `{name}` but does not list it in depends_on()",
                self.setup.experiment
            )));
        }
        let dir = self.dependency_dir(name);
        let path = dir.join(rel);
        self.lock_dependency(name)?;
        let missing = |reason: String| ExperimentError::MissingDependency {
            experiment: self.setup.experiment.to_string(),
            dependency: name.to_string(),
            profile: self.setup.profile.to_string(),
            path: path.clone(),
            reason,
        };
        let manifest = Manifest::read(&dir).map_err(|_| {
            missing(format!(
                "{} has no readable {MANIFEST_FILE} (never run, or its run did not finish)",
                dir.display()
            ))
        })?;
        if manifest.experiment != name || manifest.profile != self.setup.profile {
            return Err(missing(format!(
                "its manifest is for `{}` at profile {}",
                manifest.experiment, manifest.profile
            )));
        }
        let rec = manifest
            .file(rel)
            .ok_or_else(|| missing(format!("its manifest does not list `{rel}`")))?;
        let bytes = std::fs::read(&path).map_err(|e| missing(format!("cannot read it: {e}")))?;
        if sha256_hex(&bytes) != rec.sha256 {
            return Err(missing(
                "the file was modified after that run (run `sandpile verify` on it)".to_string(),
            ));
        }
        if !self.dependencies.iter().any(|d| d.experiment == name) {
            self.dependencies.push(DependencyRecord {
                experiment: name.to_string(),
                content_fingerprint: manifest.content_fingerprint(),
            });
        }
        Ok(bytes)
    }

    /// Reads dependency `name`'s `result.toml` (same profile, same reports root).
    pub fn read_dependency_result(&mut self, name: &str) -> Result<ResultDoc> {
        let bytes = self.read_dependency_bytes(name, RESULT_FILE)?;
        let path = self.dependency_dir(name).join(RESULT_FILE);
        let text = String::from_utf8(bytes).map_err(|e| ExperimentError::Serde {
            action: "parse",
            what: path.display().to_string(),
            message: e.to_string(),
        })?;
        ResultDoc::from_toml_str(&text, &path)
    }

    /// Reads a CSV table `rel` (e.g. `alpha.csv` or `tasks/T=2__rep=0.csv`) of dependency
    /// `name`; a task cache the dependency kept compressed (`rel.gz`) is read from there.
    pub fn read_dependency_table(&mut self, name: &str, rel: &str) -> Result<Table> {
        self.lock_dependency(name)?;
        let dir = self.dependency_dir(name);
        let gz = format!("{rel}.gz");
        let rel = if !dir.join(rel).exists() && dir.join(&gz).exists() {
            gz.as_str()
        } else {
            rel
        };
        let bytes = self.read_dependency_bytes(name, rel)?;
        Table::from_csv_bytes(&bytes, &dir.join(rel))
    }

    pub(crate) fn written_files(&self) -> impl Iterator<Item = &str> {
        self.written.iter().map(String::as_str)
    }

    pub(crate) fn take_records(&mut self) -> (Vec<SeedRecord>, Vec<DependencyRecord>) {
        (
            std::mem::take(&mut self.seeds),
            std::mem::take(&mut self.dependencies),
        )
    }
}

/// What [`run_one`] gives back: the task's table, whether it came from its cache, its receipt,
/// and whether that receipt was made now for a cache without any earlier record.
struct Ran {
    table: Table,
    cached: bool,
    receipt: Receipt,
    trusted: bool,
}

/// Reads back one task's cache (`cached`: there is a cache file), checked against its receipt,
/// or runs the task and caches its table with a receipt.
fn run_one<D, F, E>(
    experiment: &str,
    index: usize,
    task: &Task<D>,
    path: &Path,
    cached: bool,
    f: &F,
) -> Result<Ran>
where
    F: Fn(&TaskInput<'_, D>) -> std::result::Result<Table, E>,
    E: Into<BoxError>,
{
    let resume_dir = task_resume_dir(path);
    if cached {
        match reuse_cache(path) {
            Ok((table, receipt, trusted)) => {
                // Left over if the run was killed between caching the table and removing it.
                remove_dir_if_present(&resume_dir)?;
                return Ok(Ran {
                    table,
                    cached: true,
                    receipt,
                    trusted,
                });
            }
            Err(why) => eprintln!("[{experiment}] recomputing task `{}`: {why}", task.key),
        }
    }
    let failed = |source: BoxError| ExperimentError::TaskFailed {
        key: task.key.clone(),
        source,
    };
    if let Some(signal) = crate::interrupt::requested() {
        // Not started: nothing to checkpoint, and nothing to say per task.
        return Err(ExperimentError::Interrupted {
            experiment: experiment.to_string(),
            signal,
        });
    }
    let input = TaskInput {
        index,
        key: &task.key,
        point: &task.point,
        replica: task.replica,
        seed: derive_seed(experiment, &task.point, task.replica),
        data: &task.data,
        resume_dir: &resume_dir,
    };
    let _slot = crate::progress::begin(&task.key);
    let start = std::time::Instant::now();
    let cpu0 = crate::interrupt::thread_cpu_time();
    crate::interrupt::take_prior_time();
    let table = match catch_unwind(AssertUnwindSafe(|| f(&input))) {
        Ok(Ok(t)) => t,
        Ok(Err(e)) => return Err(failed(e.into())),
        Err(panic) => {
            let msg = panic
                .downcast_ref::<&str>()
                .map(|s| s.to_string())
                .or_else(|| panic.downcast_ref::<String>().cloned())
                .unwrap_or_else(|| "unknown panic payload".into());
            return Err(failed(format!("panicked: {msg}").into()));
        }
    };
    let (prior_wall, prior_cpu) = crate::interrupt::take_prior_time();
    let wall = start.elapsed().as_secs_f64() + prior_wall;
    let cpu = crate::interrupt::thread_cpu_time() - cpu0 + prior_cpu;
    table.write_csv(path).map_err(|e| failed(Box::new(e)))?;
    let (sha256, bytes) = sha256_file(path).map_err(|e| failed(Box::new(e)))?;
    let receipt = Receipt {
        sha256,
        bytes,
        wall_s: Some(wall),
        cpu_s: Some(cpu),
    };
    write_receipt(path, &receipt).map_err(|e| failed(Box::new(e)))?;
    remove_dir_if_present(&resume_dir).map_err(|e| failed(Box::new(e)))?;
    Ok(Ran {
        table,
        cached: false,
        receipt,
        trusted: false,
    })
}

/// The table of the cache at `path` if its bytes have the hash its receipt records (a cache older
/// than receipts got its previous manifest's hash as receipt in `prepare_output`; with no record
/// at all it is trusted and given a receipt: the third value is then true). Otherwise why not,
/// naming the file and both hashes.
fn reuse_cache(path: &Path) -> std::result::Result<(Table, Receipt, bool), String> {
    let bytes =
        std::fs::read(path).map_err(|e| format!("cache {} unreadable: {e}", path.display()))?;
    let found = sha256_hex(&bytes);
    let receipt = receipt_of(path)?;
    if let Some(want) = receipt.as_ref().map(|r| &r.sha256) {
        if *want != found {
            return Err(format!(
                "cache {} has sha256 {found}, where its receipt records {want} (edited or \
                 damaged since it was written)",
                path.display()
            ));
        }
    }
    let table =
        Table::from_csv_bytes(&bytes, path).map_err(|e| format!("cache unreadable: {e}"))?;
    match receipt {
        Some(r) => Ok((table, r, false)),
        None => {
            let r = Receipt {
                sha256: found,
                bytes: bytes.len() as u64,
                wall_s: None,
                cpu_s: None,
            };
            write_receipt(path, &r).map_err(|e| e.to_string())?;
            Ok((table, r, true))
        }
    }
}

/// Removes `dir` and what it holds, if it exists.
fn remove_dir_if_present(dir: &Path) -> Result<()> {
    if dir.exists() {
        std::fs::remove_dir_all(dir).map_err(|e| ExperimentError::io(dir, e))?;
    }
    Ok(())
}

/// Deletes every cached task (`tasks/*.csv`), every task's resume directory (`tasks/*.resume/`)
/// and the cache stamp; returns how many tasks.
pub fn clear_task_caches(out_dir: &Path) -> Result<usize> {
    let dir = out_dir.join(TASKS_DIR);
    if !dir.is_dir() {
        return Ok(0);
    }
    let mut removed = 0;
    for entry in std::fs::read_dir(&dir).map_err(|e| ExperimentError::io(&dir, e))? {
        let entry = entry.map_err(|e| ExperimentError::io(&dir, e))?;
        let p = entry.path();
        let cache =
            p.extension().is_some_and(|x| x == "csv") || p.to_string_lossy().ends_with(".csv.gz");
        let receipt = is_receipt_name(&entry.file_name().to_string_lossy());
        if p.is_file() && (cache || receipt) {
            std::fs::remove_file(&p).map_err(|e| ExperimentError::io(&p, e))?;
            removed += usize::from(cache);
        } else if p.is_dir() && p.extension().is_some_and(|x| x == RESUME_EXTENSION) {
            remove_dir_if_present(&p)?;
        }
    }
    let stamp = out_dir.join(CACHE_STAMP_FILE);
    if stamp.exists() {
        std::fs::remove_file(&stamp).map_err(|e| ExperimentError::io(&stamp, e))?;
    }
    Ok(removed)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn task_file_names() {
        assert_eq!(task_file_name("T=2/rep=3"), "T=2__rep=3.csv");
        assert_eq!(task_file_name("w=80,T=2/rep=0"), "w=80,T=2__rep=0.csv");
        assert_eq!(task_file_name("a b*c"), "a_b_c.csv");
        assert_eq!(task_file_name(".hidden"), "_.hidden.csv");
        assert_eq!(task_file_name("../x"), "_..__x.csv");
        let long = "x".repeat(300);
        let name = task_file_name(&long);
        assert!(name.len() < 110 && name.ends_with(".csv"));
        assert_ne!(name, task_file_name(&"x".repeat(301)));
        assert_eq!(Task::new("T=2", 3).key, "T=2/rep=3");
    }

    #[test]
    fn shard_parsing() {
        assert_eq!("1/3".parse::<Shard>(), Ok(Shard { index: 1, count: 3 }));
        assert!("3/3".parse::<Shard>().is_err());
        assert!("0/0".parse::<Shard>().is_err());
        assert!("x".parse::<Shard>().is_err());
    }
}
