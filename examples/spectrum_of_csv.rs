//! The spectrum of one's own series: read a column of a CSV file, compute its power spectrum and
//! fit S(f) ~ f^alpha, with the error the periodogram's own scatter allows.
//!
//! ```sh
//! sandpile simulate experiments/scene2d.toml --out /tmp/run   # or any CSV with a header row
//! cargo run --release --example spectrum_of_csv -- /tmp/run/series.csv x_top 0.0005 0.01
//! ```
//!
//! Arguments: the CSV file, the column (a header cell `name` or `name [unit]`), and optionally
//! the fit window's edges in 1/time (default the paper's 0.0005 < f < 0.01). Samples must be
//! evenly spaced; the spacing is read from a `t` column if there is one, else taken as 1.
//! A single series' periodogram is noisy: its exponent's error is at least the noise floor
//! ([`alpha_noise_floor`]), larger than the residuals' error for one replica. The `sandpile
//! spectrum` command does the same with more options.

use sandpile::analysis::fit::{alpha_noise_floor, fit_power_law, FitWindow};
use sandpile::analysis::spectrum::{log_bin, power_spectrum};

fn main() -> std::process::ExitCode {
    match run() {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("spectrum_of_csv: {e}");
            std::process::ExitCode::FAILURE
        }
    }
}

fn run() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let (Some(path), Some(column)) = (args.first(), args.get(1)) else {
        return Err("usage: spectrum_of_csv FILE.csv COLUMN [F_LO F_HI]".into());
    };
    let window = match (args.get(2), args.get(3)) {
        (Some(lo), Some(hi)) => FitWindow {
            f_lo: lo.parse()?,
            f_hi: hi.parse()?,
        },
        _ => FitWindow::PAPER,
    };

    let mut reader = csv::Reader::from_path(path).map_err(|e| format!("{path}: {e}"))?;
    let headers = reader.headers()?.clone();
    // A header cell is `name [unit]`; match on the name.
    let index = |name: &str| {
        headers
            .iter()
            .position(|h| h.split(" [").next() == Some(name))
    };
    let col = index(column).ok_or_else(|| {
        let names: Vec<&str> = headers.iter().collect();
        format!(
            "{path}: no column {column:?}; columns: {}",
            names.join(", ")
        )
    })?;
    let t_col = index("t");
    let (mut values, mut times) = (Vec::new(), Vec::new());
    for (row, record) in reader.records().enumerate() {
        let record = record?;
        let cell = |i: usize| -> Result<f64, String> {
            record[i]
                .trim()
                .parse()
                .map_err(|_| format!("{path}: row {}: {:?} is not a number", row + 2, &record[i]))
        };
        values.push(cell(col)?);
        if let Some(t) = t_col {
            times.push(cell(t)?);
        }
    }
    let dt = if times.len() >= 2 {
        (times[times.len() - 1] - times[0]) / (times.len() - 1) as f64
    } else {
        1.0
    };

    let spectrum = power_spectrum(&values, dt)?;
    let fit = fit_power_law(&spectrum, window)?;
    let floor = alpha_noise_floor(&spectrum, window)?;
    println!(
        "{column}: {} samples at dt = {dt:.6}; over {} < f < {}: alpha = {:.2} +- {:.2} \
         ({} frequencies; error = max(fit {:.2}, noise floor {:.2}))",
        values.len(),
        window.f_lo,
        window.f_hi,
        fit.alpha,
        fit.alpha_stderr.max(floor),
        fit.n_points,
        fit.alpha_stderr,
        floor
    );
    // Log-binned, for a look at the whole curve: 5 bins per decade.
    let binned = log_bin(&spectrum, 5)?;
    println!("{:>12} {:>12} {:>6}", "f [1/time]", "S(f)", "bins");
    for ((f, s), n) in binned.f.iter().zip(&binned.s).zip(&binned.counts) {
        println!("{f:>12.4e} {s:>12.4e} {n:>6}");
    }
    Ok(())
}
