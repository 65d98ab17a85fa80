//! The `sandpile` command line: parses arguments, calls the library, maps errors to exit codes.

use clap::{Parser, Subcommand};
use sandpile::dem::collision::{run_collision, Partner};
use sandpile::dem::integrate::{default_dt, D_MIN};
use sandpile::dem::{Dim, D2, D3};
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
        #[arg(long, default_value_t = 1.0)]
        speed: f64,
        /// Time step [sqrt(d/g)]; default: the scene default (shortest collision / 20).
        #[arg(long)]
        dt: Option<f64>,
        /// Grain diameter [d].
        #[arg(long, default_value_t = 1.0)]
        diameter: f64,
        /// Where inside a step the grains touch, as a fraction of dt in [0, 1).
        #[arg(long, default_value_t = 0.37)]
        onset_phase: f64,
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
    }
    Ok(())
}

fn main() -> ExitCode {
    match run(Cli::parse()) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::from(2)
        }
    }
}
