//! The command line: `sandpile run | list | verify | report | plan | merge | calibrate`, as clap
//! structs and functions.
//!
//! The binary (`src/main.rs`) flattens [`Command`] into its own subcommands and calls
//! [`dispatch`] with the experiments' registry; [`ExperimentError::exit_code`] gives the exit code.
//!
//! - `sandpile run <name|target> [--profile ci|quick|decide|paper] [--out DIR] [--threads N] [--fresh]
//!   [--with-deps] [--shard I/N] [--no-progress]` runs one experiment. The default output
//!   directory is `<reports root>/<profile>/<name>/`, where the reports root is
//!   `$SANDPILE_REPORTS_DIR` or else `<crate dir>/reports` (see [`reports_root`]); experiments it
//!   depends on are read from sibling directories (`--deps-dir DIR`: from `DIR/<dependency>`).
//!   `--with-deps` first runs every dependency whose output is missing, modified or made with
//!   another config, into the directory it is read from.
//! - `sandpile list` prints the experiments with their make targets and whether each has a
//!   complete run at the profile.
//! - `sandpile verify DIR` re-hashes the files of one experiment directory, or of every
//!   experiment directory below DIR (e.g. `reports/quick`); a mismatch is an error (exit 3).
//! - `sandpile report [--profile P]` rebuilds `reports/<profile>/index.html` and `index.md`.
//! - `sandpile plan <name> [--profile P] [--out DIR] [--shards N] [--shared] [--format sh|make]
//!   [--threads T] [--cores C]` prints one command per shard with the estimated cost, running
//!   nothing; `sandpile merge <name> [--profile P] [--out DIR] [--from DIR]...` collects the
//!   shards' tasks and runs the reduction (see [`super::shard`]).
//! - `sandpile calibrate` measures the throughput cost estimates use (see [`super::cost`]). A
//!   paper-profile `run` prints its estimated cost before it starts.
//!
//! Exit codes ([`ExperimentError::exit_code`]): 0 success (also a finished `--shard`, reported
//! on stdout), 1 run failure, 2 bad config or usage (also a merge with missing or stale shards),
//! 3 verification mismatch, 4 missing dependency.

use std::path::{Path, PathBuf};

use clap::{Args, Parser, Subcommand};

use super::checks::CHECKS_DIR;
use super::context::{Shard, TASKS_DIR};
use super::cost::{
    calibrate, calibrate_3d, calibration_pile_3d_cached, throughput_3d_path,
    throughput_or_calibrate, throughput_path, Estimate, TaskSize,
};
use super::error::{ExperimentError, Result};
use super::manifest::{verify as verify_dir, Manifest, VerifyReport, MANIFEST_FILE};
use super::profile::{experiments_dir, ExperimentConfig, Profile};
use super::report::{build_report, experiment_dir, reports_root, ReportPaths};
use super::runner::{run_experiment_with, Experiment, Registry, RunOptions};
use super::shard::{
    merge as merge_shards, plan_experiment, render_make, render_sh, CostInfo, Layout, MergeReport,
    PlanSpec,
};

/// `sandpile`: regenerate the figures and tables of Urabe's sandpile paper.
#[derive(Debug, Parser)]
#[command(name = "sandpile", version, about, long_about = None)]
pub struct Cli {
    /// What to do.
    #[command(subcommand)]
    pub command: Command,
}

/// The subcommands.
#[derive(Debug, Subcommand)]
pub enum Command {
    /// Run one experiment (a figure or table of the paper).
    Run(RunArgs),
    /// List the experiments and their make targets.
    List(ListArgs),
    /// Check an output directory against its manifest(s).
    Verify(VerifyArgs),
    /// Rebuild the HTML and Markdown report from existing outputs.
    Report(ReportArgs),
    /// Print one command per independent shard of an experiment (parameter point x replica),
    /// with the estimated cost; run them with make -j, GNU parallel or a Slurm job array.
    Plan(PlanArgs),
    /// Collect the shards' outputs and run the reduction: the same data and manifest as a
    /// single-process run.
    Merge(MergeArgs),
    /// Measure this machine's throughput (grain-steps per second on one core) for cost
    /// estimates, 2D and 3D (the 3D scene's pile is built first if not cached: ~10 min).
    Calibrate,
}

/// Arguments of `sandpile run`.
#[derive(Debug, Clone, Args)]
pub struct RunArgs {
    /// Experiment name (e.g. fig10_random_feed) or make target (e.g. fig10).
    pub name: String,
    /// Profile: ci (seconds), quick (default, <= 30 min on 2 cores), paper (the paper's sizes).
    #[arg(long, value_enum, default_value_t = Profile::Quick)]
    pub profile: Profile,
    /// Output directory. Default: REPORTS_ROOT/PROFILE/NAME/ (REPORTS_ROOT: $SANDPILE_REPORTS_DIR,
    /// else the crate's reports/).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Worker threads. Default: RAYON_NUM_THREADS, else one per core.
    #[arg(long)]
    pub threads: Option<usize>,
    /// Discard cached tasks and recompute everything.
    #[arg(long)]
    pub fresh: bool,
    /// First run dependencies whose outputs are missing, modified or stale.
    #[arg(long)]
    pub with_deps: bool,
    /// Compute only shard I of N of every task list, then stop (resume later without it).
    #[arg(long, value_name = "I/N")]
    pub shard: Option<Shard>,
    /// Print no progress (by default: a bar on a terminal, else a line per running task every
    /// $SANDPILE_PROGRESS_EVERY seconds, default 10, with its simulated time, rate and ETA).
    #[arg(long, visible_alias = "quiet")]
    pub no_progress: bool,
    /// Where the outputs of the experiments it reads are. Default: the parent of the output
    /// directory (`sandpile plan` passes it to shards, whose directories are elsewhere).
    #[arg(long, value_name = "DIR")]
    pub deps_dir: Option<PathBuf>,
    /// Read the experiment's config from FILE (a copy of experiments/NAME.toml, edited; the same
    /// schema) instead of experiments/NAME.toml; recorded in the manifest. Needs --out, so that a
    /// variation never overwrites the standard run. Dependencies keep their own configs.
    #[arg(long, value_name = "FILE", requires = "out")]
    pub config: Option<PathBuf>,
}

/// The output format of `sandpile plan`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum PlanFormat {
    /// Shell lines, one command per shard (for sh, GNU parallel, a job array).
    Sh,
    /// A makefile: one target per shard, the default goal merges (`make -j N -f FILE`).
    Make,
}

/// Arguments of `sandpile plan`.
#[derive(Debug, Clone, Args)]
pub struct PlanArgs {
    /// Experiment name or make target.
    pub name: String,
    /// Profile.
    #[arg(long, value_enum, default_value_t = Profile::Quick)]
    pub profile: Profile,
    /// The experiment's output directory (where `merge` assembles the run). Default: as for
    /// `run`.
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Number of shards (each computes every N-th task). Default: one per task.
    #[arg(long, value_name = "N")]
    pub shards: Option<usize>,
    /// Let every shard write into the output directory itself instead of its own directory
    /// OUT.shards/I/ (fine on one machine; avoid on file systems without file locks).
    #[arg(long)]
    pub shared: bool,
    /// Output format.
    #[arg(long, value_enum, default_value_t = PlanFormat::Sh)]
    pub format: PlanFormat,
    /// Worker threads per shard.
    #[arg(long, default_value_t = 1)]
    pub threads: usize,
    /// Cores the shards will share, for the wall-time estimate. Default: this machine's.
    #[arg(long)]
    pub cores: Option<usize>,
}

/// Arguments of `sandpile merge`.
#[derive(Debug, Clone, Args)]
pub struct MergeArgs {
    /// Experiment name or make target.
    pub name: String,
    /// Profile.
    #[arg(long, value_enum, default_value_t = Profile::Quick)]
    pub profile: Profile,
    /// The experiment's output directory. Default: as for `run`.
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Shard directories (or directories holding them) to collect from; repeatable. Default:
    /// OUT.shards/ (and the tasks already in OUT).
    #[arg(long, value_name = "DIR")]
    pub from: Vec<PathBuf>,
    /// Worker threads for the reduction. Default: RAYON_NUM_THREADS, else one per core.
    #[arg(long)]
    pub threads: Option<usize>,
    /// Never show a progress bar.
    #[arg(long)]
    pub no_progress: bool,
}

/// Arguments of `sandpile list`.
#[derive(Debug, Clone, Args)]
pub struct ListArgs {
    /// Profile whose run status to show.
    #[arg(long, value_enum, default_value_t = Profile::Quick)]
    pub profile: Profile,
}

/// Arguments of `sandpile verify`.
#[derive(Debug, Clone, Args)]
pub struct VerifyArgs {
    /// An experiment directory, or a directory whose subdirectories are experiment directories.
    pub dir: PathBuf,
}

/// Arguments of `sandpile report`.
#[derive(Debug, Clone, Args)]
pub struct ReportArgs {
    /// Profile to report on.
    #[arg(long, value_enum, default_value_t = Profile::Quick)]
    pub profile: Profile,
}

/// The default output directory of `name` at `profile`: `<reports root>/<profile>/<name>`.
pub fn default_out_dir(profile: Profile, name: &str) -> PathBuf {
    experiment_dir(&reports_root(), profile, name)
}

/// True if `dir` holds a complete, unmodified run of `name` at `profile` with the current
/// config (the runner's own check, [`super::runner::current_manifest`], under `lock`).
fn is_up_to_date(
    dir: &std::path::Path,
    lock: &super::lock::DirLock,
    name: &str,
    profile: Profile,
) -> bool {
    ExperimentConfig::load(&experiments_dir(), name, profile).is_ok_and(|cfg| {
        super::runner::current_manifest(dir, lock, name, profile, &cfg.profile_sha256).is_some()
    })
}

/// `sandpile run`: runs the experiment (after its stale dependencies with `--with-deps`);
/// returns the manifests written, the experiment's last.
pub fn run(args: &RunArgs, registry: &Registry) -> Result<Vec<Manifest>> {
    let exp = registry.get(&args.name)?;
    let out = args
        .out
        .clone()
        .unwrap_or_else(|| default_out_dir(args.profile, exp.name()));
    let parent = out
        .parent()
        .map(PathBuf::from)
        .unwrap_or_else(|| PathBuf::from("."));
    // Where the experiment reads its dependencies, and so where `--with-deps` runs them.
    let deps_root = args.deps_dir.clone().unwrap_or_else(|| parent.clone());
    let mut manifests = Vec::new();
    let order = if args.with_deps {
        registry.dependency_order(exp.name())?
    } else {
        vec![exp]
    };
    for e in order {
        let is_target = e.name() == exp.name();
        let dir = if is_target {
            out.clone()
        } else {
            deps_root.join(e.name())
        };
        if !is_target && dir.is_dir() {
            // Looked at under a shared lock: a run of the dependency elsewhere is waited for,
            // and its outputs are then reused if they are up to date.
            let reading = super::lock::lock_dir(&dir, true, &format!("`{}`", e.name()))?;
            if is_up_to_date(&dir, &reading, e.name(), args.profile) {
                continue;
            }
        }
        let mut opts = RunOptions::new(args.profile, dir);
        opts.threads = args.threads;
        opts.fresh = args.fresh && is_target;
        opts.shard = args.shard;
        opts.reuse_if_current = !is_target;
        opts.progress = !args.no_progress;
        opts.deps_dir = Some(deps_root.clone());
        if is_target {
            opts.config_file.clone_from(&args.config);
        }
        if args.profile == Profile::Paper && args.shard.is_none() {
            print_estimate(e, &opts);
        }
        eprintln!(
            "running {} ({}) at profile {} into {}",
            e.name(),
            e.target(),
            args.profile,
            opts.out_dir.display()
        );
        manifests.push(run_experiment_with(e, &opts)?);
    }
    Ok(manifests)
}

/// Cores for wall-time estimates: `threads` if given, else this machine's.
fn cores(threads: Option<usize>) -> usize {
    threads
        .filter(|&t| t > 0)
        .or_else(|| std::thread::available_parallelism().ok().map(|n| n.get()))
        .unwrap_or(1)
}

/// Prints the estimated cost of running `exp` as `opts` says, before it starts (or why there is
/// no estimate).
fn print_estimate(exp: &dyn Experiment, opts: &RunOptions) {
    let outcome = plan_experiment(exp, opts).and_then(|plan| {
        let t = throughput_or_calibrate(plan.has_3d())?;
        Ok((plan, t))
    });
    match outcome {
        Ok((plan, t)) if !plan.tasks.is_empty() => {
            let mut sizes = plan.sizes();
            // Tasks already cached cost nothing.
            let cached = plan
                .tasks
                .iter()
                .zip(sizes.iter_mut())
                .filter(|(task, _)| opts.out_dir.join(TASKS_DIR).join(&task.file).is_file())
                .map(|(_, size)| {
                    *size = Some(TaskSize {
                        grains: 0.0,
                        steps: 0.0,
                        sleep: false,
                        dim: 2,
                    })
                })
                .count();
            let e = Estimate::of(&sizes, &t);
            eprintln!(
                "[{}] estimated cost: {}{}; throughput {}",
                exp.name(),
                e.describe(cores(opts.threads)),
                if cached > 0 {
                    format!(" ({cached} task(s) already cached, counted as free)")
                } else {
                    String::new()
                },
                t.describe(plan.has_3d())
            );
        }
        Ok(_) => {}
        Err(err) => eprintln!("[{}] no cost estimate: {err}", exp.name()),
    }
}

/// The absolute form of `p` (relative to the current directory).
fn absolute(p: &std::path::Path) -> Result<PathBuf> {
    std::path::absolute(p).map_err(|e| ExperimentError::io(p, e))
}

/// `sandpile plan`: the experiment's shard commands (see [`super::shard`]).
pub fn plan(args: &PlanArgs, registry: &Registry) -> Result<String> {
    let exp = registry.get(&args.name)?;
    let out = absolute(
        &args
            .out
            .clone()
            .unwrap_or_else(|| default_out_dir(args.profile, exp.name())),
    )?;
    let deps_dir = out
        .parent()
        .map(PathBuf::from)
        .unwrap_or_else(|| PathBuf::from("/"));
    let mut opts = RunOptions::new(args.profile, out.clone());
    opts.deps_dir = Some(deps_dir.clone());
    let plan = plan_experiment(exp, &opts)?;
    if args.threads == 0 {
        return Err(ExperimentError::Usage(
            "--threads must be at least 1".to_string(),
        ));
    }
    let program = std::env::current_exe()
        .map_err(|e| ExperimentError::Usage(format!("cannot find this program's path: {e}")))?;
    let spec = PlanSpec {
        program,
        out_dir: out,
        deps_dir,
        shards: args.shards,
        layout: if args.shared {
            Layout::Shared
        } else {
            Layout::Separate
        },
        threads: args.threads,
        experiments_dir: std::env::var_os("SANDPILE_EXPERIMENTS_DIR")
            .map(|_| experiments_dir())
            .map(|d| absolute(&d))
            .transpose()?,
    };
    let cost = if plan.tasks.is_empty() {
        CostInfo::Unknown("no tasks".to_string())
    } else {
        match throughput_or_calibrate(plan.has_3d()) {
            Ok(throughput) => CostInfo::Known {
                throughput,
                cores: cores(args.cores),
            },
            Err(e) => CostInfo::Unknown(e.to_string()),
        }
    };
    let text = match args.format {
        PlanFormat::Sh => render_sh(&plan, &spec, &cost)?,
        PlanFormat::Make => render_make(&plan, &spec, &cost)?,
    };
    Ok(text.trim_end().to_string())
}

/// `sandpile merge`: collects the shards and runs the reduction (see [`super::shard::merge`]).
pub fn merge(args: &MergeArgs, registry: &Registry) -> Result<MergeReport> {
    let exp = registry.get(&args.name)?;
    let out = args
        .out
        .clone()
        .unwrap_or_else(|| default_out_dir(args.profile, exp.name()));
    let mut opts = RunOptions::new(args.profile, out);
    opts.threads = args.threads;
    opts.progress = !args.no_progress;
    merge_shards(exp, &opts, &args.from)
}

/// `sandpile list`: one line per experiment: target, name, status at the profile, title,
/// dependencies.
pub fn list(args: &ListArgs, registry: &Registry) -> String {
    let root = reports_root();
    let tw = registry
        .iter()
        .map(|e| e.target().len())
        .max()
        .unwrap_or(6)
        .max(6);
    let nw = registry
        .iter()
        .map(|e| e.name().len())
        .max()
        .unwrap_or(4)
        .max(4);
    let mut s = format!(
        "{:tw$}  {:nw$}  {:10}  title\n",
        "target",
        "name",
        format!("{}", args.profile)
    );
    for e in registry.iter() {
        let dir = experiment_dir(&root, args.profile, e.name());
        let status = if dir.join(MANIFEST_FILE).is_file() {
            "done"
        } else if dir.is_dir() {
            "incomplete"
        } else {
            "not run"
        };
        let deps = if e.depends_on().is_empty() {
            String::new()
        } else {
            format!("  (reads {})", e.depends_on().join(", "))
        };
        s.push_str(&format!(
            "{:tw$}  {:nw$}  {:10}  {}{deps}\n",
            e.target(),
            e.name(),
            status,
            e.title()
        ));
    }
    s
}

/// The directories directly below `dir` that hold a manifest, sorted.
fn manifest_dirs(dir: &Path) -> Result<Vec<PathBuf>> {
    let mut subdirs: Vec<PathBuf> = std::fs::read_dir(dir)
        .map_err(|e| ExperimentError::io(dir, e))?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.join(MANIFEST_FILE).is_file())
        .collect();
    subdirs.sort();
    Ok(subdirs)
}

/// `sandpile verify`: verifies `dir` (an experiment directory) or every experiment directory
/// directly below it and below its `checks/` (a profile's artefact checks). Errors if any file
/// is missing or changed, or if there is no manifest.
pub fn verify(args: &VerifyArgs) -> Result<Vec<VerifyReport>> {
    let dir = &args.dir;
    let reports = if dir.join(MANIFEST_FILE).is_file() {
        vec![verify_dir(dir)?]
    } else {
        let mut subdirs = manifest_dirs(dir)?;
        // A profile's artefact checks (`checks/NAME`, runs of a variant config) are verified
        // with it.
        let checks = dir.join(CHECKS_DIR);
        if checks.is_dir() {
            subdirs.extend(manifest_dirs(&checks)?);
        }
        if subdirs.is_empty() {
            return Err(ExperimentError::Usage(format!(
                "no {MANIFEST_FILE} in {} or in its subdirectories",
                dir.display()
            )));
        }
        subdirs
            .iter()
            .map(|d| verify_dir(d))
            .collect::<Result<Vec<_>>>()?
    };
    if reports.iter().all(|r| r.ok) {
        Ok(reports)
    } else {
        let bad: Vec<String> = reports
            .iter()
            .filter(|r| !r.ok)
            .map(|r| r.to_string())
            .collect();
        Err(ExperimentError::Verify {
            dir: dir.clone(),
            summary: format!(
                "{} of {} experiment directories differ from their manifests\n{}",
                bad.len(),
                reports.len(),
                bad.join("\n")
            ),
        })
    }
}

/// `sandpile report`: rebuilds the report of the profile under the reports root.
pub fn report(args: &ReportArgs, registry: &Registry) -> Result<ReportPaths> {
    build_report(&reports_root(), args.profile, registry)
}

/// Runs a parsed command; returns what to print on stdout.
pub fn dispatch(cli: &Cli, registry: &Registry) -> Result<String> {
    match &cli.command {
        Command::Run(a) => {
            let manifests = match run(a, registry) {
                // A finished shard is a success: say what it did and what comes next.
                Err(ExperimentError::ShardDone {
                    experiment,
                    index,
                    count,
                    computed,
                    remaining,
                }) => {
                    return Ok(format!(
                        "shard {index}/{count} of `{experiment}` done: {computed} task(s) \
                         computed or found cached here, {remaining} not yet done by other \
                         shards; when every shard is done: `sandpile merge {experiment}` (shards \
                         in separate directories) or `sandpile run {experiment}` (shards in the \
                         output directory)"
                    ))
                }
                r => r?,
            };
            Ok(manifests
                .iter()
                .map(|m| {
                    format!(
                        "{}: {} files, {} tasks ({} cached), {:.1} s, fingerprint {}",
                        m.experiment,
                        m.files.len(),
                        m.tasks_total,
                        m.tasks_cached,
                        m.wall_time_s,
                        &m.content_fingerprint()[..16]
                    )
                })
                .collect::<Vec<_>>()
                .join("\n"))
        }
        Command::List(a) => Ok(list(a, registry)),
        Command::Plan(a) => plan(a, registry),
        Command::Merge(a) => {
            let r = merge(a, registry)?;
            let m = &r.manifest;
            Ok(format!(
                "{}: merged {} task(s) ({} copied from {} shard director{}, {} already in place); \
                 {} files, fingerprint {}",
                m.experiment,
                r.tasks,
                r.copied,
                r.sources.len(),
                if r.sources.len() == 1 { "y" } else { "ies" },
                r.in_place,
                m.files.len(),
                &m.content_fingerprint()[..16]
            ))
        }
        Command::Calibrate => {
            let t = calibrate()?;
            if !calibration_pile_3d_cached() {
                eprintln!(
                    "3D calibration: building the shared 3D pile first (about ten minutes of \
                     one core) ..."
                );
            }
            let t3 = calibrate_3d()?;
            Ok(format!(
                "2D: {:.4e} grain-steps/s per core ({:.1} s of wall time); recorded in {}\n\
                 3D: {:.4e} grain-steps/s per core ({:.1} s of wall time); recorded in {}",
                t.grain_steps_per_s,
                t.wall_s,
                throughput_path().display(),
                t3.grain_steps_per_s,
                t3.wall_s,
                throughput_3d_path().display()
            ))
        }
        Command::Verify(a) => Ok(verify(a)?
            .iter()
            .map(|r| r.to_string())
            .collect::<Vec<_>>()
            .join("\n")),
        Command::Report(a) => {
            let p = report(a, registry)?;
            Ok(format!(
                "wrote {} and {}",
                p.html.display(),
                p.markdown.display()
            ))
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use clap::CommandFactory;

    #[test]
    fn cli_definition_is_valid() {
        Cli::command().debug_assert();
    }

    #[test]
    fn parses_run_with_options() {
        let cli = Cli::try_parse_from([
            "sandpile",
            "run",
            "fig10",
            "--profile",
            "ci",
            "--threads",
            "2",
            "--shard",
            "1/4",
        ])
        .unwrap();
        match cli.command {
            Command::Run(a) => {
                assert_eq!(a.name, "fig10");
                assert_eq!(a.profile, Profile::Ci);
                assert_eq!(a.threads, Some(2));
                assert_eq!(a.shard, Some(Shard { index: 1, count: 4 }));
                assert!(a.out.is_none() && !a.fresh);
            }
            other => panic!("{other:?}"),
        }
        let cli = Cli::try_parse_from(["sandpile", "run", "fig10"]).unwrap();
        assert!(matches!(
            cli.command,
            Command::Run(RunArgs {
                profile: Profile::Quick,
                ..
            })
        ));
        assert!(Cli::try_parse_from(["sandpile", "run", "x", "--profile", "huge"]).is_err());
        assert!(Cli::try_parse_from(["sandpile", "run", "x", "--shard", "4/4"]).is_err());
        let cli = Cli::try_parse_from(["sandpile", "verify", "reports/quick"]).unwrap();
        assert!(matches!(cli.command, Command::Verify(_)));
    }
}
