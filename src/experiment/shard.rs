//! Shards: one experiment's tasks run as independent processes (on one machine with `make -j` or
//! GNU parallel, or on a cluster as a Slurm job array), then merged into the same data and
//! manifest as a single-process run.
//!
//! - [`plan_experiment`] lists an experiment's tasks without running any: it runs the
//!   experiment's `run` with a planning context whose first `run_tasks` records the task list
//!   (keys, points, replicas, seeds, cache file names, sizes) and stops the experiment; so does
//!   its first output or a dependency that is not there yet. Nothing is written. Only the first
//!   task list is planned: an experiment whose later task lists depend on the first's results
//!   computes those in the merge (none of the current experiments has a second list).
//! - [`shard_commands`] turns a plan into one command line per shard:
//!   `sandpile run NAME --profile P --shard I/N --out DIR --threads 1 --no-progress`, shard `I`
//!   computing the tasks `j` with `j % N == I` (by default `N` is the number of tasks: one task per
//!   shard, one parameter point x replica). Each shard writes into its own directory
//!   `<out>.shards/<I>/` ([`shards_root`]), or with the shared layout all into `<out>` itself
//!   (safe: shards leave each other's temporary files alone and check the cache stamp under a
//!   lock; on a network file system without locks prefer the separate directories).
//!   [`render_sh`] prints the lines for a shell, GNU parallel or a job array; [`render_make`] a
//!   makefile whose default goal runs every shard and then the merge (`make -j N -f plan.mk`).
//! - [`merge`] finds every planned task's cache file in `<out>/tasks/` or in the shard
//!   directories, refuses shard directories computed with another config, package version or
//!   `cache_version` (their cache stamp differs), refuses two copies of a task that differ, lists
//!   the tasks still missing (and runs nothing) if any are, then copies the files into
//!   `<out>/tasks/` and runs the experiment: every task is read back from its cache, so only the
//!   reduction runs. The cache files are the bytes the shard wrote, and a cached task reads back
//!   bit-exactly, so data, plots, result and the manifest's file list equal a single-process run's
//!   byte for byte; of the manifest itself only the run's own record (wall time, start time,
//!   threads, task counts cached/computed) differs ([`crate::experiment::Manifest::content_fingerprint`]
//!   is equal).

use std::path::{Path, PathBuf};

use super::context::{clear_task_caches, CacheStamp, TASKS_DIR};
use super::cost::{duration, Estimate, TaskSize, Throughputs};
use super::error::{ExperimentError, Result};
use super::manifest::Manifest;
use super::profile::Profile;
use super::runner::{plan_context, run_experiment_with, Experiment, RunOptions};

/// One task of a plan.
#[derive(Debug, Clone, PartialEq)]
pub struct PlannedTask {
    /// Position in the task list (shard `I` of `N` computes the tasks with `index % N == I`).
    pub index: usize,
    /// The task's key, e.g. `T=2/rep=3`.
    pub key: String,
    /// Its parameter point.
    pub point: String,
    /// Its replica.
    pub replica: u64,
    /// Its seed.
    pub seed: u64,
    /// Its cache file's name in `tasks/`.
    pub file: String,
    /// Its size, if the experiment declares one.
    pub size: Option<TaskSize>,
}

/// Where planning stopped.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum PlanEnd {
    /// At the first task list (the usual case).
    TaskList,
    /// At the first output, before any task list: the experiment has no tasks.
    Output,
    /// At a dependency whose outputs are not there yet (run it first).
    Dependency(String),
    /// The experiment returned without tasks or outputs.
    Finished,
}

/// An experiment's task list at a profile, computed without running it.
#[derive(Debug, Clone)]
pub struct Plan {
    /// The experiment's name.
    pub experiment: &'static str,
    /// Its make target.
    pub target: &'static str,
    /// The experiments it reads.
    pub depends_on: &'static [&'static str],
    /// The profile.
    pub profile: Profile,
    /// The tasks of its first task list, in task order.
    pub tasks: Vec<PlannedTask>,
    /// Where planning stopped.
    pub end: PlanEnd,
    pub(crate) stamp: CacheStamp,
}

impl Plan {
    /// The tasks' sizes, in task order.
    pub fn sizes(&self) -> Vec<Option<TaskSize>> {
        self.tasks.iter().map(|t| t.size).collect()
    }

    /// Whether any task is a 3D scene (then its cost needs the 3D throughput).
    pub fn has_3d(&self) -> bool {
        self.tasks
            .iter()
            .any(|t| t.size.is_some_and(|s| s.dim == 3))
    }
}

/// Plans `exp` as `opts` says (profile, configs, dependencies' directory): see the module
/// documentation. Reads the config (a bad one is an error), writes nothing.
pub fn plan_experiment(exp: &dyn Experiment, opts: &RunOptions) -> Result<Plan> {
    let mut ctx = plan_context(exp, opts)?;
    let stamp = CacheStamp::new(exp.name(), opts.profile, ctx.config(), exp.cache_version());
    Ok(Plan {
        experiment: exp.name(),
        target: exp.target(),
        depends_on: exp.depends_on(),
        profile: opts.profile,
        tasks: std::mem::take(&mut ctx.planned),
        end: ctx.plan_end.take().unwrap_or(PlanEnd::Finished),
        stamp,
    })
}

/// `<out>.shards`: where the shards of the experiment directory `out` write, one directory each.
pub fn shards_root(out_dir: &Path) -> PathBuf {
    let mut name = out_dir
        .file_name()
        .map(|n| n.to_os_string())
        .unwrap_or_else(|| "experiment".into());
    name.push(".shards");
    out_dir.with_file_name(name)
}

/// Shard `index` of `count`'s directory below `root`, zero-padded so that they sort: `root/007`.
pub fn shard_dir(root: &Path, index: usize, count: usize) -> PathBuf {
    let width = count.saturating_sub(1).to_string().len();
    root.join(format!("{index:0width$}"))
}

/// Where the shards write.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Layout {
    /// Each shard into its own directory below [`shards_root`].
    Separate,
    /// Every shard into the experiment's output directory.
    Shared,
}

/// How to turn a plan into commands.
#[derive(Debug, Clone)]
pub struct PlanSpec {
    /// The `sandpile` program to call (absolute, so the lines run from anywhere).
    pub program: PathBuf,
    /// The experiment's output directory (absolute).
    pub out_dir: PathBuf,
    /// The dependencies' directory to pass to each shard (absolute). Default: `out_dir`'s parent.
    pub deps_dir: PathBuf,
    /// Shards; at most the number of tasks. `None`: one per task.
    pub shards: Option<usize>,
    /// Where the shards write.
    pub layout: Layout,
    /// Worker threads per shard.
    pub threads: usize,
    /// A configs directory to pass on as `SANDPILE_EXPERIMENTS_DIR` (when not the default).
    pub experiments_dir: Option<PathBuf>,
}

/// One shard's command.
#[derive(Debug, Clone, PartialEq)]
pub struct ShardCommand {
    /// The shard's index.
    pub index: usize,
    /// The number of shards.
    pub count: usize,
    /// Where it writes.
    pub out_dir: PathBuf,
    /// The plan's task indices it computes.
    pub tasks: Vec<usize>,
    /// The command as arguments, environment assignments first (`NAME=value`, run through `env`).
    pub argv: Vec<String>,
}

/// The number of shards `spec` asks for with `n_tasks` tasks (an error for 0 shards).
pub fn shard_count(spec: &PlanSpec, n_tasks: usize) -> Result<usize> {
    match spec.shards {
        Some(0) => Err(ExperimentError::Usage(
            "--shards must be at least 1".to_string(),
        )),
        Some(k) => Ok(k.min(n_tasks)),
        None => Ok(n_tasks),
    }
}

fn env_prefix(spec: &PlanSpec) -> Vec<String> {
    match &spec.experiments_dir {
        Some(d) => vec![
            "env".to_string(),
            format!("SANDPILE_EXPERIMENTS_DIR={}", d.display()),
        ],
        None => Vec::new(),
    }
}

/// One command per shard (see the module documentation).
pub fn shard_commands(plan: &Plan, spec: &PlanSpec) -> Result<Vec<ShardCommand>> {
    let count = shard_count(spec, plan.tasks.len())?;
    let root = shards_root(&spec.out_dir);
    let profile = plan.profile.to_string();
    Ok((0..count)
        .map(|index| {
            let out_dir = match spec.layout {
                Layout::Separate => shard_dir(&root, index, count),
                Layout::Shared => spec.out_dir.clone(),
            };
            let mut argv = env_prefix(spec);
            argv.extend([
                spec.program.display().to_string(),
                "run".into(),
                plan.experiment.into(),
                "--profile".into(),
                profile.clone(),
                "--shard".into(),
                format!("{index}/{count}"),
                "--out".into(),
                out_dir.display().to_string(),
                "--threads".into(),
                spec.threads.to_string(),
                "--no-progress".into(),
            ]);
            if !plan.depends_on.is_empty() {
                argv.extend(["--deps-dir".into(), spec.deps_dir.display().to_string()]);
            }
            ShardCommand {
                index,
                count,
                out_dir,
                tasks: (index..plan.tasks.len()).step_by(count).collect(),
                argv,
            }
        })
        .collect())
}

/// The merge command for `spec`'s layout.
pub fn merge_command(plan: &Plan, spec: &PlanSpec) -> Vec<String> {
    let mut argv = env_prefix(spec);
    argv.extend([
        spec.program.display().to_string(),
        "merge".into(),
        plan.experiment.into(),
        "--profile".into(),
        plan.profile.to_string(),
        "--out".into(),
        spec.out_dir.display().to_string(),
    ]);
    argv
}

/// `s` quoted for a POSIX shell when it holds anything but `[A-Za-z0-9_./=:,+@%-]`.
pub fn sh_quote(s: &str) -> String {
    let safe = !s.is_empty()
        && s.chars()
            .all(|c| c.is_ascii_alphanumeric() || "_./=:,+@%-".contains(c));
    if safe {
        s.to_string()
    } else {
        format!("'{}'", s.replace('\'', r"'\''"))
    }
}

/// A command line for a shell.
pub fn sh_line(argv: &[String]) -> String {
    argv.iter()
        .map(|a| sh_quote(a))
        .collect::<Vec<_>>()
        .join(" ")
}

/// What the cost comments say: an estimate, or why there is none.
#[derive(Debug, Clone)]
pub enum CostInfo {
    /// The throughput used and the cores to spread the work over.
    Known {
        /// The throughput.
        throughput: Throughputs,
        /// Cores for the wall-time figure.
        cores: usize,
    },
    /// No estimate (the reason).
    Unknown(String),
}

fn header(plan: &Plan, spec: &PlanSpec, shards: &[ShardCommand], cost: &CostInfo) -> Vec<String> {
    let mut h = vec![format!(
        "sandpile plan: {} ({}) at profile {}: {} task(s) in {} shard(s)",
        plan.experiment,
        plan.target,
        plan.profile,
        plan.tasks.len(),
        shards.len()
    )];
    match cost {
        CostInfo::Known { throughput, cores } => {
            let e = Estimate::of(&plan.sizes(), throughput);
            h.push(format!("estimated cost: {}", e.describe(*cores)));
            h.push(format!(
                "throughput: {}",
                throughput.describe(plan.has_3d())
            ));
        }
        CostInfo::Unknown(why) => h.push(format!("estimated cost: unknown ({why})")),
    }
    match &plan.end {
        PlanEnd::TaskList => {}
        PlanEnd::Output | PlanEnd::Finished => h.push(
            "the experiment has no tasks: its whole run is the reduction, which the merge runs"
                .to_string(),
        ),
        PlanEnd::Dependency(d) => h.push(format!(
            "it reads `{d}`, which has no complete run at this profile yet: plan, run and merge \
             `{d}` first, then plan this one again"
        )),
    }
    if !plan.depends_on.is_empty() {
        h.push(format!(
            "it reads {} (in {})",
            plan.depends_on.join(", "),
            spec.deps_dir.display()
        ));
    }
    match spec.layout {
        _ if shards.is_empty() => {}
        Layout::Separate => h.push(format!(
            "each shard writes into {}/<shard>/",
            shards_root(&spec.out_dir).display()
        )),
        Layout::Shared => h.push(format!(
            "every shard writes into {}",
            spec.out_dir.display()
        )),
    }
    h
}

fn shard_note(plan: &Plan, cmd: &ShardCommand, cost: &CostInfo) -> String {
    let keys = match cmd.tasks.as_slice() {
        [one] => plan.tasks[*one].key.clone(),
        many => format!("{} tasks", many.len()),
    };
    let sizes: Vec<Option<TaskSize>> = cmd.tasks.iter().map(|&i| plan.tasks[i].size).collect();
    match cost {
        CostInfo::Known { throughput, .. } if sizes.iter().all(Option::is_some) => {
            let e = Estimate::of(&sizes, throughput);
            format!("{keys}, ~{}", duration(e.core_s()))
        }
        _ => keys,
    }
}

/// The plan as shell lines: `#` comments (what, cost, where, the merge), then one command per
/// shard with a trailing comment naming its task and cost. Runnable as is: `sh`, GNU parallel
/// (`parallel -j N < plan.txt`; comment lines are no-ops), or one line per job-array element
/// (`experiments/slurm.sbatch`).
pub fn render_sh(plan: &Plan, spec: &PlanSpec, cost: &CostInfo) -> Result<String> {
    let shards = shard_commands(plan, spec)?;
    let mut s = String::new();
    for line in header(plan, spec, &shards, cost) {
        s.push_str(&format!("# {line}\n"));
    }
    s.push_str(&format!(
        "# when every shard has finished: {}\n",
        sh_line(&merge_command(plan, spec))
    ));
    for cmd in &shards {
        s.push_str(&format!(
            "{}  # {}\n",
            sh_line(&cmd.argv),
            shard_note(plan, cmd, cost)
        ));
    }
    Ok(s)
}

fn make_escape(s: &str) -> String {
    s.replace('$', "$$")
}

/// The plan as a makefile: target `shard-<I>` per shard and the default goal `merge`, which
/// depends on all of them (`make -j N -f plan.mk` runs N shards at a time, then the merge).
pub fn render_make(plan: &Plan, spec: &PlanSpec, cost: &CostInfo) -> Result<String> {
    let shards = shard_commands(plan, spec)?;
    let mut s = String::new();
    for line in header(plan, spec, &shards, cost) {
        s.push_str(&format!("# {line}\n"));
    }
    s.push_str("# run: make -j N -f THIS_FILE (N shards at a time, then the merge)\n");
    let width = shards.len().saturating_sub(1).to_string().len();
    let names: Vec<String> = shards
        .iter()
        .map(|c| format!("shard-{:0width$}", c.index))
        .collect();
    s.push_str(&format!(".PHONY: merge {}\n", names.join(" ")));
    s.push_str(&format!("merge: {}\n", names.join(" ")));
    s.push_str(&format!(
        "\t{}\n",
        make_escape(&sh_line(&merge_command(plan, spec)))
    ));
    for (cmd, name) in shards.iter().zip(&names) {
        s.push_str(&format!(
            "{name}:\n\t{}  # {}\n",
            make_escape(&sh_line(&cmd.argv)),
            make_escape(&shard_note(plan, cmd, cost))
        ));
    }
    Ok(s)
}

/// What [`merge`] did.
#[derive(Debug)]
pub struct MergeReport {
    /// The manifest of the completing run.
    pub manifest: Manifest,
    /// Planned tasks.
    pub tasks: usize,
    /// Of those, copied from shard directories.
    pub copied: usize,
    /// Of those, already in the output directory (shared layout, or an earlier merge).
    pub in_place: usize,
    /// The shard directories read.
    pub sources: Vec<PathBuf>,
}

/// The shard directories below `roots`: each root that holds `tasks/` is one, else its
/// subdirectories that do (sorted). A root that does not exist is skipped if `optional`.
fn shard_sources(roots: &[PathBuf], optional: bool) -> Result<Vec<PathBuf>> {
    let mut out = Vec::new();
    for root in roots {
        if root.join(TASKS_DIR).is_dir() {
            out.push(root.clone());
            continue;
        }
        if !root.is_dir() {
            if optional {
                continue;
            }
            return Err(ExperimentError::Usage(format!(
                "--from {}: not a directory",
                root.display()
            )));
        }
        let mut subs: Vec<PathBuf> = std::fs::read_dir(root)
            .map_err(|e| ExperimentError::io(root, e))?
            .filter_map(|e| e.ok().map(|e| e.path()))
            .filter(|p| p.join(TASKS_DIR).is_dir())
            .collect();
        subs.sort();
        out.extend(subs);
    }
    Ok(out)
}

fn read(path: &Path) -> Result<Vec<u8>> {
    std::fs::read(path).map_err(|e| ExperimentError::io(path, e))
}

/// Merges the shards of `exp` into `opts.out_dir` and runs the reduction (see the module
/// documentation). `from`: shard directories, or directories of them; empty: `<out>.shards`.
pub fn merge(exp: &dyn Experiment, opts: &RunOptions, from: &[PathBuf]) -> Result<MergeReport> {
    let plan = plan_experiment(exp, opts)?;
    let name = plan.experiment;
    let out = &opts.out_dir;
    let sources = if from.is_empty() {
        shard_sources(&[shards_root(out)], true)?
    } else {
        shard_sources(from, false)?
    };
    let sources: Vec<PathBuf> = sources.into_iter().filter(|s| s != out).collect();
    for s in &sources {
        if CacheStamp::read(s).as_ref() != Some(&plan.stamp) {
            return Err(ExperimentError::Usage(format!(
                "merge {name}: the shard directory {} was not computed for {name} at profile {} \
                 with the current config, package version and cache_version (its \
                 tasks/cache-stamp.json differs or is missing); run its shard again or remove it",
                s.display(),
                plan.profile
            )));
        }
    }
    // Held through the reduction below (which locks it again, re-entrantly), so no shard or run
    // writes here while the merge clears and copies caches.
    let _lock = super::lock::lock_output_dir(name, out, false)?;
    let out_valid = CacheStamp::read(out).as_ref() == Some(&plan.stamp);
    let mut copies: Vec<(&str, PathBuf)> = Vec::new();
    let mut missing: Vec<&str> = Vec::new();
    let mut in_place = 0;
    for t in &plan.tasks {
        let here = out.join(TASKS_DIR).join(&t.file);
        let mut found: Vec<PathBuf> = Vec::new();
        if out_valid && here.is_file() {
            found.push(here);
        }
        found.extend(
            sources
                .iter()
                .map(|s| s.join(TASKS_DIR).join(&t.file))
                .filter(|p| p.is_file()),
        );
        let Some(first) = found.first() else {
            missing.push(&t.key);
            continue;
        };
        if found.len() > 1 {
            let bytes = read(first)?;
            for other in &found[1..] {
                if read(other)? != bytes {
                    return Err(ExperimentError::Usage(format!(
                        "merge {name}: task `{}` has two different outputs, {} and {}: the same \
                         task computed twice gave different bytes (a modified file, or a build \
                         that is not bit-reproducible); delete the wrong one",
                        t.key,
                        first.display(),
                        other.display()
                    )));
                }
            }
        }
        if first.starts_with(out.join(TASKS_DIR)) {
            in_place += 1;
        } else {
            copies.push((&t.file, first.clone()));
        }
    }
    if !missing.is_empty() {
        let shown: Vec<&str> = missing.iter().take(8).copied().collect();
        let more = if missing.len() > shown.len() {
            format!(" and {} more", missing.len() - shown.len())
        } else {
            String::new()
        };
        let searched = if sources.is_empty() {
            format!(
                "{} (no shard directories found)",
                out.join(TASKS_DIR).display()
            )
        } else {
            format!(
                "{} and {} shard director{} ({} ...)",
                out.join(TASKS_DIR).display(),
                sources.len(),
                if sources.len() == 1 { "y" } else { "ies" },
                sources[0].display()
            )
        };
        return Err(ExperimentError::Usage(format!(
            "merge {name}: {} of {} task(s) have no output in {searched}: {}{more}; run their \
             shards (`sandpile plan {name} --profile {}`) and merge again",
            missing.len(),
            plan.tasks.len(),
            shown.join(", "),
            plan.profile
        )));
    }
    if !out_valid {
        clear_task_caches(out)?;
        plan.stamp.write(out)?;
    }
    let copied = copies.len();
    for (file, src) in copies {
        let dest = out.join(TASKS_DIR).join(file);
        super::atomic::write_atomic(&dest, &read(&src)?)?;
        // The receipt travels with its cache (the run below checks the cache against it).
        if let Some(r) = super::receipt::read_receipt(&src) {
            super::receipt::write_receipt(&dest, &r)?;
        }
    }
    let mut run_opts = opts.clone();
    run_opts.shard = None;
    run_opts.fresh = false;
    let manifest = run_experiment_with(exp, &run_opts)?;
    Ok(MergeReport {
        manifest,
        tasks: plan.tasks.len(),
        copied,
        in_place,
        sources,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn shell_quoting() {
        assert_eq!(sh_quote("/a/b-c_d.e"), "/a/b-c_d.e");
        assert_eq!(sh_quote("0/12"), "0/12");
        assert_eq!(sh_quote("a b"), "'a b'");
        assert_eq!(sh_quote("it's"), r"'it'\''s'");
        assert_eq!(sh_quote(""), "''");
        assert_eq!(sh_quote("$HOME"), "'$HOME'");
    }

    #[test]
    fn shard_directories_sort_and_sit_beside_the_output() {
        let root = shards_root(Path::new("/r/paper/fig10_random_feed"));
        assert_eq!(root, Path::new("/r/paper/fig10_random_feed.shards"));
        assert_eq!(shard_dir(&root, 3, 12), root.join("03"));
        assert_eq!(shard_dir(&root, 0, 1), root.join("0"));
        assert_eq!(shard_dir(&root, 99, 100), root.join("99"));
    }
}
