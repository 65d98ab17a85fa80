//! A scene of one's own, run from the library: a small 2D table fed at one point, then what it did.
//!
//! ```sh
//! cargo run --release --example custom_scene              # w = 20, T = 2 (about 10 s)
//! cargo run --release --example custom_scene -- 40 5      # w = 40, T = 5
//! ```
//!
//! The scene is written as the same TOML a user gives `sandpile simulate` (see
//! `experiments/scene2d.toml` for every key), parsed and validated by [`SceneConfig::from_toml`],
//! and run by [`sandpile::simulate::run_2d`], which grows the initial pile once and caches it
//! (`sandpile::simulate::pile_cache_dir`). The run's series is a [`sandpile::experiment::Table`]
//! of the observables, one row per sample: here its mean apex and grain count, and the exponent
//! alpha of the apex position's spectrum, S(f) ~ f^alpha, in the paper's window.

use sandpile::analysis::fit::{alpha_noise_floor, fit_power_law, FitWindow};
use sandpile::analysis::spectrum::power_spectrum;
use sandpile::dem::config::SceneConfig;
use sandpile::simulate::{pile_cache_dir, run_2d};
use std::path::Path;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let width: f64 = args.first().map_or(Ok(20.0), |a| a.parse())?;
    let interval: f64 = args.get(1).map_or(Ok(2.0), |a| a.parse())?;

    // The paper's units: d = m = g = 1. Keys left out take the paper's 2D values.
    let toml = format!(
        "dim = 2\n\
         width = {width:?}          # w [d]\n\
         feed_interval = {interval:?}  # T [sqrt(d/g)]\n\
         release_height = 20.0      # H above the surface [d]\n\
         warmup = 100.0             # feeding before sampling [sqrt(d/g)]\n\
         duration = 1024.0          # sampled time [sqrt(d/g)]\n\
         sample_dt = 1.0\n\
         seed = 7\n\
         ke_bin_width = 0.0         # no kinetic-energy map\n"
    );
    let cfg = SceneConfig::from_toml(&toml, Path::new("<custom_scene>"))?;
    let out = run_2d(&cfg, &pile_cache_dir())?;

    let mean = |name: &str| -> Result<f64, Box<dyn std::error::Error>> {
        let v = &out.series.column(name)?.values;
        Ok(v.iter().sum::<f64>() / v.len() as f64)
    };
    println!(
        "w = {width} d, T = {interval} sqrt(d/g): {} samples, {} grains fed, {} fell off",
        out.series.n_rows(),
        out.summary.fed,
        out.summary.removed
    );
    println!(
        "mean grains on the table {:.1}, apex at x = {:.2} d, height {:.2} d",
        mean("n_grains")?,
        mean("x_top")?,
        mean("y_top")?
    );
    println!(
        "flank angles at the end: left {:.1} deg, right {:.1} deg",
        out.summary.slope_left_deg, out.summary.slope_right_deg
    );

    let x_top = &out.series.column("x_top")?.values;
    let spectrum = power_spectrum(x_top, cfg.sample_dt)?;
    let fit = fit_power_law(&spectrum, FitWindow::PAPER)?;
    // One run's periodogram scatters: the exponent's error is at least its noise floor.
    let error = fit
        .alpha_stderr
        .max(alpha_noise_floor(&spectrum, FitWindow::PAPER)?);
    println!(
        "x_top spectrum: alpha = {:.2} +- {:.2} over {} frequencies (one run: replicas narrow it)",
        fit.alpha, error, fit.n_points
    );
    Ok(())
}
