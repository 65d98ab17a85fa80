//! The `sandpile` command line: parses arguments, calls the library, maps errors to exit codes.

use clap::{Parser, Subcommand};
use sandpile::analysis::AnalysisError;
use sandpile::dem::collision::{run_collision, Partner};
use sandpile::dem::config::SceneConfig;
use sandpile::dem::integrate::{default_dt, D_MIN};
use sandpile::dem::DemError;
use sandpile::dem::{Dim, D2, D3};
use sandpile::simulate::{pile_cache_dir, run_in_dir_with};
use std::path::PathBuf;
use std::process::ExitCode;

#[derive(Parser)]
#[command(
    name = "sandpile",
    version,
    about = "Reproduce Urabe's sandpile paper: DEM, analysis, figures"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Head-on collision of two grains without gravity; prints one JSON object.
    Collide {
        /// Dimension: 2 or 3 (selects the paper's parameter set too).
        #[arg(long, default_value_t = 2)]
        dim: u8,
        /// The partner: an immovable grain or a free one.
        #[arg(long, value_enum, default_value_t = Partner::Fixed)]
        partner: Partner,
        /// Impact speed [sqrt(g d)].
        #[arg(long, default_value_t = 1.0, allow_negative_numbers = true)]
        speed: f64,
        /// Time step [sqrt(d/g)]; default: the scene default (shortest collision time / 50).
        #[arg(long, allow_negative_numbers = true)]
        dt: Option<f64>,
        /// Grain diameter [d].
        #[arg(long, default_value_t = 1.0)]
        diameter: f64,
        /// Where inside a step the grains touch, as a fraction of dt in [0, 1).
        #[arg(long, default_value_t = 0.37)]
        onset_phase: f64,
    },
    /// Averaged power spectrum of a column of CSV series (one replica per file) and its power-law
    /// fit; prints one JSON object.
    Spectrum(sandpile::analysis::cli::SpectrumArgs),
    /// Experiments: run, list, verify, report.
    #[command(flatten)]
    Experiment(sandpile::experiment::cli::Command),
    /// Runs a free scene from a TOML config (see experiments/scene2d.toml, scene3d.toml) and writes
    /// its series: observables.csv, ke_map.csv, summary.json. With `checkpoint_every` in the
    /// config it checkpoints into OUT/checkpoint/, and the same command resumes from there. With
    /// `dump_every` it also writes a trajectory: OUT/trajectory.xyz (extended XYZ, for OVITO and
    /// ASE) and OUT/trajectory/frame-NNNNNN.vtk (for ParaView); see docs/trajectories.md.
    Simulate {
        /// The scene config.
        config: PathBuf,
        /// Output folder.
        #[arg(long)]
        out: PathBuf,
        /// Folder of cached prepared piles (default: $SANDPILE_STATE_DIR or state/).
        #[arg(long)]
        state_dir: Option<PathBuf>,
    },
}

fn collide<D: Dim>(
    partner: Partner,
    speed: f64,
    dt: Option<f64>,
    diameter: f64,
    phase: f64,
) -> Result<String, Box<dyn std::error::Error>> {
    let p = D::paper_params();
    let dt = dt.unwrap_or_else(|| default_dt(&p, D_MIN));
    let report = run_collision::<D>(p, partner, diameter, speed, dt, phase)?;
    Ok(serde_json::to_string_pretty(&report)?)
}

fn run(cli: Cli) -> Result<(), Box<dyn std::error::Error>> {
    match cli.command {
        Command::Experiment(command) => {
            let registry = sandpile::experiments::registry();
            let cli = sandpile::experiment::cli::Cli { command };
            match sandpile::experiment::cli::dispatch(&cli, &registry) {
                Ok(out) => {
                    if !out.is_empty() {
                        println!("{out}");
                    }
                }
                Err(e) => return Err(Box::new(ExperimentFailure(e))),
            }
        }
        Command::Collide {
            dim,
            partner,
            speed,
            dt,
            diameter,
            onset_phase,
        } => {
            let out = match dim {
                2 => collide::<D2>(partner, speed, dt, diameter, onset_phase)?,
                3 => collide::<D3>(partner, speed, dt, diameter, onset_phase)?,
                other => return Err(format!("invalid `--dim` = {other}; allowed: 2 or 3").into()),
            };
            println!("{out}");
        }
        Command::Simulate {
            config,
            out,
            state_dir,
        } => {
            let (cfg, output) = SceneConfig::load_with_output(&config)?;
            let cache = state_dir.unwrap_or_else(pile_cache_dir);
            let summary = run_in_dir_with(&cfg, &output, &cache, &out)?;
            println!("{summary}");
        }
        Command::Spectrum(args) => {
            let out = sandpile::analysis::cli::run_spectrum(&args)?;
            println!("{}", serde_json::to_string_pretty(&out)?);
        }
    }
    Ok(())
}

/// An experiment command's error, kept whole so its exit code survives.
#[derive(Debug)]
struct ExperimentFailure(sandpile::experiment::ExperimentError);

impl std::fmt::Display for ExperimentFailure {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        self.0.fmt(f)
    }
}

impl std::error::Error for ExperimentFailure {}

/// True if `e` or an error in its source chain is a run stopped by a guard.
fn stopped_by_guard(e: &(dyn std::error::Error + 'static)) -> bool {
    let mut cur = Some(e);
    while let Some(err) = cur {
        if matches!(
            err.downcast_ref::<DemError>(),
            Some(DemError::Unstable { .. })
        ) {
            return true;
        }
        cur = err.source();
    }
    false
}

/// The exit code of a failed command.
fn exit_code(e: &(dyn std::error::Error + 'static)) -> u8 {
    if let Some(f) = e.downcast_ref::<ExperimentFailure>() {
        return if stopped_by_guard(&f.0) {
            3
        } else {
            f.0.exit_code()
        };
    }
    if stopped_by_guard(e) {
        return 3;
    }
    if let Some(a) = e.downcast_ref::<AnalysisError>() {
        return analysis_exit_code(a);
    }
    match e.downcast_ref::<DemError>() {
        Some(d) => d.exit_code(),
        None => 2,
    }
}

/// The exit code of a failed `spectrum`: 1 for a file that cannot be read or written (a missing
/// input among them), 2 for bad input (an unknown column, a malformed CSV, bad arguments).
fn analysis_exit_code(e: &AnalysisError) -> u8 {
    match e {
        AnalysisError::Io { .. } => 1,
        AnalysisError::Csv { source, .. } if source.is_io_error() => 1,
        _ => 2,
    }
}

/// Exit codes: 0 success; 2 bad input (a config, a state file, a CSV or an argument refused); 3 a
/// run stopped by a guard (a blow-up: non-finite value or overlap beyond half a radius; the last
/// checkpoint stays); 1 a failed read or write (a missing input file of `spectrum` among them). Experiment commands keep the framework's codes
/// (1 failure, 2 config or usage, 3 verify mismatch, 4 missing dependency), except that a task
/// stopped by a guard is 3 too. A run stopped by SIGTERM or SIGINT exits 128 + the signal (143,
/// 130) after checkpointing ([`sandpile::interrupt`]).
fn main() -> ExitCode {
    // SIGTERM / SIGINT become a stop request: checkpoint, then exit 128 + signal.
    if let Err(e) = sandpile::interrupt::install() {
        eprintln!("warning: cannot handle SIGTERM/SIGINT ({e}); a stop kills the run");
    }
    match run(Cli::parse()) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e}");
            let mut src = e.source();
            while let Some(s) = src {
                eprintln!("  caused by: {s}");
                src = s.source();
            }
            ExitCode::from(exit_code(e.as_ref()))
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use sandpile::experiment::ExperimentError;

    /// A blow-up is exit 3 wherever it is raised: directly (`simulate`) or inside an experiment's
    /// task (`run`, wrapped twice); a refused config is 2, an experiment's own codes stay.
    #[test]
    fn exit_codes() {
        let blow = || DemError::Unstable {
            t: 1.0,
            message: "x".into(),
        };
        let direct: Box<dyn std::error::Error> = Box::new(blow());
        assert_eq!(exit_code(direct.as_ref()), 3);
        let task = ExperimentFailure(ExperimentError::TaskFailed {
            key: "T=2/rep=0".into(),
            source: Box::new(ExperimentError::wrap("pile run", blow())),
        });
        let boxed: Box<dyn std::error::Error> = Box::new(task);
        assert_eq!(exit_code(boxed.as_ref()), 3);
        let cfg: Box<dyn std::error::Error> = Box::new(DemError::config("width", 1, "w >= 2"));
        assert_eq!(exit_code(cfg.as_ref()), 2);
        let usage: Box<dyn std::error::Error> =
            Box::new(ExperimentFailure(ExperimentError::MissingDependency {
                experiment: "a".into(),
                dependency: "b".into(),
                profile: "ci".into(),
                path: "x".into(),
                reason: "absent".into(),
            }));
        assert_eq!(exit_code(usage.as_ref()), 4);
        let other: Box<dyn std::error::Error> = "bad --dim".into();
        assert_eq!(exit_code(other.as_ref()), 2);
        // `spectrum`: a file that cannot be read is 1 (docs/guide.md), bad input is 2.
        let missing: Box<dyn std::error::Error> = Box::new(AnalysisError::Io {
            action: "cannot read",
            path: "nowhere.csv".into(),
            source: std::io::Error::from(std::io::ErrorKind::NotFound),
        });
        assert_eq!(exit_code(missing.as_ref()), 1);
        let column: Box<dyn std::error::Error> = Box::new(AnalysisError::TooShort {
            field: "files".into(),
            len: 0,
            min: 1,
        });
        assert_eq!(exit_code(column.as_ref()), 2);
    }
}
