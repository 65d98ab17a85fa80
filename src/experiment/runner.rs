//! The [`Experiment`] trait, the [`Registry`] of experiments, and [`run_experiment`].
//!
//! One run of one experiment at one profile goes like this:
//!
//! 1. load `experiments/<name>.toml` and select the profile (a bad config stops here, before
//!    anything in the output directory is touched);
//! 2. build a rayon pool of the requested size and call `Experiment::run` inside it, so any
//!    rayon code of the engine or analysis uses the same pool;
//! 3. at the experiment's first output (its first `run_tasks` or `write_*`), create the output
//!    directory, delete its old `manifest.json` (the directory now counts as incomplete),
//!    remove temporary files a killed run left, and with `fresh` the task caches. An experiment
//!    that reads its parameters first therefore leaves an earlier complete run untouched when
//!    its config is bad;
//! 4. after success, hash every file the run wrote or reused and write `manifest.json`, last.
//!
//! Files in the directory that the run neither wrote nor reused (left from an older version of
//! the experiment) are not deleted; they are reported on stderr and by `verify` as unlisted.

use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::time::{Instant, SystemTime, UNIX_EPOCH};

use super::context::{ContextSetup, RunContext, Shard};
use super::error::{ExperimentError, Result};
use super::lock::{lock_dir, lock_output_dir, DirLock};
use super::manifest::{build_git_info, file_records, list_files, Manifest, MANIFEST_SCHEMA};
use super::profile::{experiments_dir, ExperimentConfig, Profile};
use super::shard::PlanEnd;

/// One figure or table of the paper, as something that can be run.
pub trait Experiment: Sync {
    /// The experiment's name, also its config file's and output directory's name:
    /// lowercase ASCII letters, digits and `_`, e.g. `fig10_random_feed`.
    fn name(&self) -> &'static str;
    /// The make target, e.g. `fig10`.
    fn target(&self) -> &'static str;
    /// A title for the report, e.g. `Fig. 10: spectrum of x_top with random feed points`.
    fn title(&self) -> &'static str;
    /// Experiments whose outputs this one reads (with `read_dependency_*`).
    fn depends_on(&self) -> &'static [&'static str] {
        &[]
    }
    /// Bump when what a task computes changes without a config change, to invalidate task
    /// caches. Default 1.
    fn cache_version(&self) -> u32 {
        1
    }
    /// Runs the experiment: read params, run tasks, write tables, plots and the result.
    fn run(&self, ctx: &mut RunContext) -> Result<(), ExperimentError>;
}

/// How to run an experiment. [`RunOptions::new`] gives the defaults.
#[derive(Debug, Clone)]
pub struct RunOptions {
    /// The profile. Default: `quick`.
    pub profile: Profile,
    /// The experiment's output directory (created if missing).
    pub out_dir: PathBuf,
    /// Worker threads for tasks. Default `None` (or `Some(0)`): `RAYON_NUM_THREADS`, else one
    /// per core.
    pub threads: Option<usize>,
    /// Where configs are. Default `None`: [`experiments_dir`].
    pub experiments_dir: Option<PathBuf>,
    /// A config file to read instead of `<experiments_dir>/<name>.toml` (the same schema: a
    /// user's variation). Default `None`.
    pub config_file: Option<PathBuf>,
    /// Where other experiments' output directories are. Default `None`: the parent of
    /// `out_dir`, i.e. `reports/<profile>/` in the standard layout.
    pub deps_dir: Option<PathBuf>,
    /// Delete the task caches before running. Default `false`.
    pub fresh: bool,
    /// Show a progress bar on stderr (only when stderr is a terminal). Default `true`.
    pub progress: bool,
    /// Compute only one shard of every task list and stop (see [`Shard`]). Default `None`.
    pub shard: Option<Shard>,
    /// Return the existing manifest, without running, if the directory already holds a current
    /// run (same config, verified), checked again under the lock: for dependencies that a
    /// concurrent run may have made current meanwhile. Default `false`.
    pub reuse_if_current: bool,
}

impl RunOptions {
    /// Defaults for `profile` writing to `out_dir`.
    pub fn new(profile: Profile, out_dir: impl Into<PathBuf>) -> Self {
        RunOptions {
            profile,
            out_dir: out_dir.into(),
            threads: None,
            experiments_dir: None,
            config_file: None,
            deps_dir: None,
            fresh: false,
            progress: true,
            shard: None,
            reuse_if_current: false,
        }
    }
}

/// Runs `exp` at `profile` into `out_dir` with `threads` workers (`None`: rayon's default);
/// returns the manifest written. See [`run_experiment_with`].
pub fn run_experiment(
    exp: &dyn Experiment,
    profile: Profile,
    out_dir: &Path,
    threads: Option<usize>,
) -> Result<Manifest> {
    let mut opts = RunOptions::new(profile, out_dir);
    opts.threads = threads;
    run_experiment_with(exp, &opts)
}

/// Checks an experiment name: non-empty lowercase ASCII letters, digits and `_`.
pub fn check_name(name: &str) -> Result<()> {
    if name.is_empty()
        || !name
            .chars()
            .all(|c| c.is_ascii_lowercase() || c.is_ascii_digit() || c == '_')
    {
        return Err(ExperimentError::Usage(format!(
            "experiment name `{name}` must be lowercase ASCII letters, digits and `_`"
        )));
    }
    Ok(())
}

/// Loads the config and builds the pool and the context of one run (or, with `plan`, of a
/// planning pass: see [`crate::experiment::shard::plan_experiment`]).
fn make_context(
    exp: &dyn Experiment,
    opts: &RunOptions,
    plan: bool,
) -> Result<(RunContext, Arc<rayon::ThreadPool>)> {
    let name = exp.name();
    check_name(name)?;
    let cfg_dir = opts.experiments_dir.clone().unwrap_or_else(experiments_dir);
    let config = match &opts.config_file {
        Some(file) => ExperimentConfig::load_file(file, name, opts.profile)?,
        None => ExperimentConfig::load(&cfg_dir, name, opts.profile)?,
    };
    let out = &opts.out_dir;
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(if plan { 1 } else { opts.threads.unwrap_or(0) })
        .thread_name(|i| format!("sandpile-task-{i}"))
        .build()
        .map_err(|e| ExperimentError::Usage(format!("cannot build a thread pool: {e}")))?;
    let pool = Arc::new(pool);
    let deps_dir = opts.deps_dir.clone().unwrap_or_else(|| {
        out.parent()
            .map(Path::to_path_buf)
            .unwrap_or_else(|| PathBuf::from("."))
    });
    let ctx = RunContext::new(ContextSetup {
        experiment: name,
        title: exp.title(),
        depends_on: exp.depends_on(),
        cache_version: exp.cache_version(),
        profile: opts.profile,
        out_dir: out.clone(),
        deps_dir,
        config,
        pool: Arc::clone(&pool),
        progress: opts.progress,
        shard: if plan { None } else { opts.shard },
        fresh: opts.fresh && !plan,
        plan,
    });
    Ok((ctx, pool))
}

/// Runs `exp` as `opts` says up to its first task list without running a task or touching the
/// output directory; returns the context holding what was recorded (the planned tasks, where
/// planning stopped, the config).
pub(crate) fn plan_context(exp: &dyn Experiment, opts: &RunOptions) -> Result<RunContext> {
    let (mut ctx, pool) = make_context(exp, opts, true)?;
    let outcome = pool.install(|| exp.run(&mut ctx));
    match (outcome, &ctx.plan_end) {
        (_, Some(_)) => {}
        (Ok(()), None) => ctx.plan_end = Some(PlanEnd::Finished),
        (Err(e), None) => return Err(e),
    }
    Ok(ctx)
}

/// Runs `exp` as `opts` says; returns the manifest written. See the module documentation.
pub fn run_experiment_with(exp: &dyn Experiment, opts: &RunOptions) -> Result<Manifest> {
    let start = Instant::now();
    let started_utc = SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .ok()
        .map(|d| d.as_secs());
    let name = exp.name();
    let out = &opts.out_dir;
    let (mut ctx, pool) = make_context(exp, opts, false)?;
    let config = ctx.config();
    let config_file = display_config_path(&config.file);
    let config_profile_text = config.profile_text.clone();
    let config_sha256 = config.profile_sha256.clone();
    let config_file_sha256 = config.file_sha256.clone();
    let _lock = if opts.reuse_if_current && opts.shard.is_none() {
        // A dependency of the run asked for: if another run made it current meanwhile, reuse it.
        // Looked at under a shared lock first, which does not wait for that run's readers.
        std::fs::create_dir_all(out).map_err(|e| ExperimentError::io(out, e))?;
        if let Some(m) = current_manifest(
            out,
            &lock_dir(out, true, name)?,
            name,
            opts.profile,
            &config_sha256,
        ) {
            return Ok(m);
        }
        let exclusive = lock_output_dir(name, out, false)?;
        if let Some(m) = current_manifest(out, &exclusive, name, opts.profile, &config_sha256) {
            return Ok(m);
        }
        exclusive
    } else {
        lock_output_dir(name, out, opts.shard.is_some())?
    };
    let outcome = pool.install(|| exp.run(&mut ctx));
    if let Err(e) = &outcome {
        if let Some(signal) = interrupted_by(e) {
            return Err(ExperimentError::Interrupted {
                experiment: name.to_string(),
                signal,
            });
        }
    }
    outcome?;
    ctx.prepare_output()?;

    let written: Vec<&str> = ctx.written_files().collect();
    let files = file_records(out, written.iter().copied())?;
    let unlisted: Vec<String> = list_files(out)?
        .into_iter()
        .filter(|p| !written.contains(&p.as_str()))
        .collect();
    if !unlisted.is_empty() {
        ctx.info(format!(
            "{} file(s) in {} were not written by this run and are not in the manifest: {}",
            unlisted.len(),
            out.display(),
            unlisted.join(", ")
        ));
    }
    let (seeds, dependencies) = ctx.take_records();
    let (git_commit, git_dirty) = build_git_info();
    let manifest = Manifest {
        schema: MANIFEST_SCHEMA,
        experiment: name.to_string(),
        title: exp.title().to_string(),
        profile: opts.profile,
        package_version: env!("CARGO_PKG_VERSION").to_string(),
        git_commit,
        git_dirty,
        config_file,
        config_profile_text,
        config_sha256,
        config_file_sha256,
        seeds,
        dependencies,
        files,
        tasks_total: ctx.tasks_total,
        tasks_cached: ctx.tasks_cached,
        tasks_computed: ctx.tasks_computed,
        wall_time_s: start.elapsed().as_secs_f64(),
        compute: Some(ctx.compute),
        threads: pool.current_num_threads(),
        started_utc,
    };
    manifest.write(out)?;
    Ok(manifest)
}

/// The signal of a stop request if `e` or an error in its source chain is the stop itself
/// (a guard failure or a full disk met while stopping keeps its own error and exit code).
pub(crate) fn interrupted_by(e: &(dyn std::error::Error + 'static)) -> Option<i32> {
    let mut cur: Option<&(dyn std::error::Error + 'static)> = Some(e);
    while let Some(err) = cur {
        if let Some(ExperimentError::Interrupted { signal, .. }) = err.downcast_ref() {
            return Some(*signal);
        }
        if let Some(crate::dem::error::DemError::Interrupted { signal, .. }) = err.downcast_ref() {
            return Some(*signal);
        }
        cur = err.source();
    }
    None
}

/// The manifest in `out` if it is a complete, unmodified run of `name` at `profile` with the
/// config hash `config_sha256` (read while `_lock` is held).
pub(crate) fn current_manifest(
    out: &Path,
    _lock: &DirLock,
    name: &str,
    profile: Profile,
    config_sha256: &str,
) -> Option<Manifest> {
    let m = Manifest::read(out).ok()?;
    let current = m.experiment == name
        && m.profile == profile
        && m.config_sha256 == config_sha256
        && super::manifest::verify(out).is_ok_and(|r| r.ok);
    current.then_some(m)
}

/// A config path for the manifest: relative to the crate directory when inside it.
fn display_config_path(p: &Path) -> String {
    let crate_dir = Path::new(env!("CARGO_MANIFEST_DIR"));
    p.strip_prefix(crate_dir)
        .unwrap_or(p)
        .to_string_lossy()
        .replace('\\', "/")
}

/// The experiments the binary knows, in report order.
#[derive(Clone)]
pub struct Registry {
    experiments: Vec<&'static dyn Experiment>,
}

impl std::fmt::Debug for Registry {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_list()
            .entries(self.experiments.iter().map(|e| e.name()))
            .finish()
    }
}

impl Registry {
    /// A registry; refuses bad or duplicate names and targets and unknown dependencies.
    pub fn new(experiments: Vec<&'static dyn Experiment>) -> Result<Self> {
        for (i, e) in experiments.iter().enumerate() {
            check_name(e.name())?;
            if e.target().is_empty() || e.target().contains(char::is_whitespace) {
                return Err(ExperimentError::Usage(format!(
                    "experiment `{}` has an empty or blank-containing make target `{}`",
                    e.name(),
                    e.target()
                )));
            }
            for o in &experiments[..i] {
                let clash = [e.name(), e.target()]
                    .iter()
                    .any(|x| *x == o.name() || *x == o.target());
                if clash {
                    return Err(ExperimentError::Usage(format!(
                        "experiments `{}` and `{}` share a name or make target",
                        o.name(),
                        e.name()
                    )));
                }
            }
        }
        let reg = Registry { experiments };
        for e in &reg.experiments {
            for d in e.depends_on() {
                if !reg.experiments.iter().any(|x| x.name() == *d) {
                    return Err(ExperimentError::Usage(format!(
                        "experiment `{}` depends on unknown experiment `{d}`",
                        e.name()
                    )));
                }
            }
        }
        for e in &reg.experiments {
            reg.dependency_order(e.name())?;
        }
        Ok(reg)
    }

    /// The experiment with this name or make target.
    pub fn get(&self, name_or_target: &str) -> Result<&'static dyn Experiment> {
        self.experiments
            .iter()
            .copied()
            .find(|e| e.name() == name_or_target || e.target() == name_or_target)
            .ok_or_else(|| ExperimentError::UnknownExperiment {
                name: name_or_target.to_string(),
                known: self
                    .experiments
                    .iter()
                    .map(|e| format!("{} ({})", e.target(), e.name()))
                    .collect::<Vec<_>>()
                    .join(", "),
            })
    }

    /// All experiments, in registration order.
    pub fn iter(&self) -> impl Iterator<Item = &'static dyn Experiment> + '_ {
        self.experiments.iter().copied()
    }

    /// Number of experiments.
    pub fn len(&self) -> usize {
        self.experiments.len()
    }

    /// True if there are none.
    pub fn is_empty(&self) -> bool {
        self.experiments.is_empty()
    }

    /// `name`'s dependencies, transitively, dependencies first, ending with `name` itself;
    /// an error on a cycle.
    pub fn dependency_order(&self, name: &str) -> Result<Vec<&'static dyn Experiment>> {
        fn visit(
            reg: &Registry,
            e: &'static dyn Experiment,
            stack: &mut Vec<&'static str>,
            out: &mut Vec<&'static dyn Experiment>,
        ) -> Result<()> {
            if out.iter().any(|x| x.name() == e.name()) {
                return Ok(());
            }
            if stack.contains(&e.name()) {
                stack.push(e.name());
                return Err(ExperimentError::Usage(format!(
                    "dependency cycle: {}",
                    stack.join(" -> ")
                )));
            }
            stack.push(e.name());
            for d in e.depends_on() {
                visit(reg, reg.get(d)?, stack, out)?;
            }
            stack.pop();
            out.push(e);
            Ok(())
        }
        let mut out = Vec::new();
        visit(self, self.get(name)?, &mut Vec::new(), &mut out)?;
        Ok(out)
    }
}
