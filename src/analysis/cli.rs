//! The `spectrum` subcommand: power spectrum and exponent of a column of one or more CSV files
//! (one replica each), so any series, from this engine or elsewhere, can be analysed.
//!
//! Each file needs a header row; lines starting with `#` are comments. The column is chosen by
//! `--column NAME`, which matches a header field either exactly or with its bracketed unit
//! suffix stripped (`x_top` matches `x_top [d]`). The sample interval comes from `--dt`, or else
//! from a `t` column (matched the same way), which must be uniformly spaced and agree across
//! files. The replicas' spectra are averaged ([`super::spectrum`]) and fitted
//! ([`super::fit`]); the result is returned as JSON and, with `--out`, the averaged spectrum is
//! written as `f,S` CSV columns.

use std::fs::File;
use std::io::Write;
use std::path::{Path, PathBuf};

use serde::Serialize;

use super::fit::{fit_power_law, FitWindow, PowerLawFit};
use super::spectrum::{mean_power_spectrum, Spectrum};
use super::{check_positive, check_series, AnalysisError, Result};

/// Arguments of the `spectrum` subcommand.
#[derive(clap::Args, Debug, Clone)]
pub struct SpectrumArgs {
    /// CSV files with a header row, one replica (independent run) each; all must have the same
    /// number of rows and the same sample interval.
    #[arg(required = true, value_name = "FILE")]
    pub files: Vec<PathBuf>,

    /// Column to analyse: its full header, or the header without its bracketed unit (`x_top`
    /// for `x_top [d]`).
    #[arg(long, value_name = "NAME")]
    pub column: String,

    /// Sample interval in time units sqrt(d/g); if absent it is read from a uniformly spaced
    /// `t` column. Overrides any `t` column.
    #[arg(long, value_name = "SAMPLE_DT")]
    pub dt: Option<f64>,

    /// Fit window LO:HI in 1/time, exclusive at both ends.
    #[arg(long, value_name = "LO:HI", default_value = "0.0005:0.01")]
    pub fit: FitWindow,

    /// Write the averaged spectrum as CSV columns `f,S` to this file (atomically: a sibling
    /// temporary file renamed into place).
    #[arg(long, value_name = "SPECTRUM.csv")]
    pub out: Option<PathBuf>,
}

/// What `spectrum` reports (serialised as the returned JSON object).
#[derive(Debug, Clone, Serialize)]
pub struct SpectrumReport {
    /// The fit: alpha, alpha_stderr, intercept, r2, n_points, f_lo, f_hi (flattened into the
    /// top level of the JSON).
    #[serde(flatten)]
    pub fit: PowerLawFit,
    /// Number of replicas (files) averaged.
    pub replicas: usize,
    /// Samples per replica.
    pub n_samples: usize,
    /// Sample interval, time (sqrt(d/g)).
    pub dt: f64,
    /// Where dt came from: `"--dt"` or `"t column"`.
    pub dt_source: &'static str,
    /// Frequency resolution 1/(n dt), 1/time.
    pub resolution: f64,
    /// Nyquist frequency 1/(2 dt), 1/time.
    pub nyquist: f64,
    /// Total power (sum of S): the replica-averaged population variance, (column unit)^2.
    pub variance: f64,
    /// The header field analysed, as written in the first file.
    pub column: String,
    /// The input files, in order.
    pub files: Vec<PathBuf>,
    /// The spectrum file written, if any.
    pub out: Option<PathBuf>,
}

/// Runs the `spectrum` subcommand and returns its report as a JSON object.
///
/// Errors name the offending file, column, line or window: unreadable files, an unknown column
/// (listing the available ones), non-numeric cells, missing or non-uniform `t`, replicas of
/// unequal length or dt, or a fit window with fewer than 3 points.
pub fn run_spectrum(args: &SpectrumArgs) -> Result<serde_json::Value> {
    let report = spectrum_report(args)?;
    Ok(serde_json::to_value(report).expect("a SpectrumReport always serialises"))
}

/// As [`run_spectrum`], returning the typed report.
pub fn spectrum_report(args: &SpectrumArgs) -> Result<SpectrumReport> {
    if args.files.is_empty() {
        return Err(AnalysisError::TooShort {
            field: "files".into(),
            len: 0,
            min: 1,
        });
    }
    if let Some(dt) = args.dt {
        check_positive("dt", dt)?;
    }
    let want_t = args.dt.is_none();
    let tables: Vec<Table> = args
        .files
        .iter()
        .map(|p| read_table(p, &args.column, want_t))
        .collect::<Result<_>>()?;

    let first = &tables[0];
    for t in &tables[1..] {
        if t.values.len() != first.values.len() {
            return Err(AnalysisError::LengthMismatch {
                field_a: first.path.display().to_string(),
                len_a: first.values.len(),
                field_b: t.path.display().to_string(),
                len_b: t.values.len(),
            });
        }
    }

    let (dt, dt_source) = match args.dt {
        Some(dt) => (dt, "--dt"),
        None => {
            let dts: Vec<f64> = tables.iter().map(Table::sample_dt).collect::<Result<_>>()?;
            for (t, &d) in tables.iter().zip(&dts).skip(1) {
                if (d - dts[0]).abs() > 1e-9 * dts[0] {
                    return Err(AnalysisError::DtMismatch {
                        path_a: first.path.clone(),
                        dt_a: dts[0],
                        path_b: t.path.clone(),
                        dt_b: d,
                    });
                }
            }
            (dts[0], "t column")
        }
    };

    let series: Vec<&[f64]> = tables.iter().map(|t| t.values.as_slice()).collect();
    let spectrum = mean_power_spectrum(&series, dt)?;
    let fit = fit_power_law(&spectrum, args.fit)?;
    if let Some(out) = &args.out {
        write_spectrum_atomic(out, &spectrum, &first.header)?;
    }
    Ok(SpectrumReport {
        fit,
        replicas: spectrum.replicas,
        n_samples: spectrum.n_samples,
        dt,
        dt_source,
        resolution: spectrum.resolution(),
        nyquist: spectrum.nyquist(),
        variance: spectrum.total_power(),
        column: first.header.clone(),
        files: args.files.clone(),
        out: args.out.clone(),
    })
}

/// The header field without a trailing bracketed unit: `x_top [d]` -> `x_top`.
fn strip_unit(header: &str) -> &str {
    let h = header.trim();
    match (h.ends_with(']'), h.rfind('[')) {
        (true, Some(i)) => h[..i].trim_end(),
        _ => h,
    }
}

/// The bracketed unit of a header field, if any: `x_top [d]` -> `d`.
fn unit_of(header: &str) -> Option<&str> {
    let h = header.trim();
    match (h.ends_with(']'), h.rfind('[')) {
        (true, Some(i)) => Some(h[i + 1..h.len() - 1].trim()),
        _ => None,
    }
}

/// Index of the header field matching `name`: an exact match first, else a unique match after
/// stripping units. `Ok(None)` if nothing matches.
fn match_column(headers: &[String], name: &str, path: &Path) -> Result<Option<usize>> {
    let name = name.trim();
    if let Some(i) = headers.iter().position(|h| h.trim() == name) {
        return Ok(Some(i));
    }
    let hits: Vec<usize> = (0..headers.len())
        .filter(|&i| strip_unit(&headers[i]) == strip_unit(name))
        .collect();
    match hits.as_slice() {
        [] => Ok(None),
        [i] => Ok(Some(*i)),
        _ => Err(AnalysisError::AmbiguousColumn {
            path: path.to_owned(),
            name: name.to_owned(),
            matches: hits.iter().map(|&i| headers[i].clone()).collect(),
        }),
    }
}

/// One file's column (and `t` column if wanted).
struct Table {
    path: PathBuf,
    header: String,
    values: Vec<f64>,
    /// (line, t) for each row, when the sample interval is to be read from `t`.
    times: Option<Vec<(u64, f64)>>,
}

impl Table {
    /// The sample interval from the `t` column: the mean step (t_last - t_first)/(n - 1), after
    /// checking every step equals it to 1e-9 relative (plus 4 ulp of t for the rounding of the
    /// times themselves).
    fn sample_dt(&self) -> Result<f64> {
        let times = self
            .times
            .as_ref()
            .ok_or_else(|| AnalysisError::MissingTime {
                path: self.path.clone(),
            })?;
        if times.len() < 2 {
            return Err(AnalysisError::TooShort {
                field: format!("{}: t", self.path.display()),
                len: times.len(),
                min: 2,
            });
        }
        let (t0, t1) = (times[0].1, times[times.len() - 1].1);
        let dt = (t1 - t0) / (times.len() - 1) as f64;
        if !(dt > 0.0 && dt.is_finite()) {
            return Err(AnalysisError::InvalidParameter {
                name: format!("dt from the t column of {}", self.path.display()),
                value: dt,
                allowed: "0 < dt < inf (t must increase)".into(),
            });
        }
        for w in times.windows(2) {
            let step = w[1].1 - w[0].1;
            let ulp = f64::EPSILON * w[0].1.abs().max(w[1].1.abs());
            if (step - dt).abs() > 1e-9 * dt + 4.0 * ulp {
                return Err(AnalysisError::NonUniformTime {
                    path: self.path.clone(),
                    line: w[1].0,
                    step,
                    dt,
                });
            }
        }
        Ok(dt)
    }
}

fn read_table(path: &Path, column: &str, want_t: bool) -> Result<Table> {
    let file = File::open(path).map_err(|source| AnalysisError::Io {
        action: "cannot read",
        path: path.to_owned(),
        source,
    })?;
    let csv_err = |source| AnalysisError::Csv {
        path: path.to_owned(),
        source,
    };
    let mut reader = csv::ReaderBuilder::new()
        .has_headers(true)
        .comment(Some(b'#'))
        .trim(csv::Trim::All)
        .from_reader(file);
    let headers: Vec<String> = reader
        .headers()
        .map_err(csv_err)?
        .iter()
        .map(str::to_owned)
        .collect();
    let col =
        match_column(&headers, column, path)?.ok_or_else(|| AnalysisError::UnknownColumn {
            path: path.to_owned(),
            name: column.to_owned(),
            available: headers.clone(),
        })?;
    let t_col = if want_t {
        Some(
            match_column(&headers, "t", path)?.ok_or_else(|| AnalysisError::MissingTime {
                path: path.to_owned(),
            })?,
        )
    } else {
        None
    };

    let parse = |cell: Option<&str>, line: u64, c: usize| -> Result<f64> {
        let cell = cell.unwrap_or("");
        cell.parse::<f64>().map_err(|_| AnalysisError::BadNumber {
            path: path.to_owned(),
            line,
            column: headers[c].clone(),
            value: cell.to_owned(),
        })
    };
    let mut values = Vec::new();
    let mut times = t_col.map(|_| Vec::new());
    for record in reader.records() {
        let record = record.map_err(csv_err)?;
        let line = record.position().map_or(0, |p| p.line());
        values.push(parse(record.get(col), line, col)?);
        if let (Some(tc), Some(ts)) = (t_col, times.as_mut()) {
            ts.push((line, parse(record.get(tc), line, tc)?));
        }
    }
    let field = format!("{}: {}", path.display(), headers[col]);
    check_series(&field, &values, 2)?;
    Ok(Table {
        path: path.to_owned(),
        header: headers[col].clone(),
        values,
        times,
    })
}

/// Header of the S column: `S [U^2 per bin]` from the column's unit U.
fn s_header(column_header: &str) -> String {
    match unit_of(column_header) {
        Some(u) if !u.is_empty() && u.chars().all(|c| c.is_alphanumeric() || c == '_') => {
            format!("S [{u}^2 per bin]")
        }
        Some(u) if !u.is_empty() => format!("S [({u})^2 per bin]"),
        _ => format!("S [(unit of {})^2 per bin]", strip_unit(column_header)),
    }
}

/// Writes `f,S` (with unit headers) to a sibling temporary file, syncs it and renames it onto
/// `path`, so readers never see a partial file.
fn write_spectrum_atomic(path: &Path, spectrum: &Spectrum, column_header: &str) -> Result<()> {
    let io_err = |action, source| AnalysisError::Io {
        action,
        path: path.to_owned(),
        source,
    };
    let name = path.file_name().ok_or_else(|| {
        io_err(
            "cannot write",
            std::io::Error::new(std::io::ErrorKind::InvalidInput, "no file name"),
        )
    })?;
    let tmp = path.with_file_name(format!(
        ".{}.tmp-{}",
        name.to_string_lossy(),
        std::process::id()
    ));
    let result = (|| -> Result<()> {
        let file =
            File::create(&tmp).map_err(|e| io_err("cannot create a temporary file for", e))?;
        let mut w = csv::Writer::from_writer(std::io::BufWriter::new(file));
        let csv_err = |source| AnalysisError::Csv {
            path: path.to_owned(),
            source,
        };
        w.write_record(["f [1/sqrt(d/g)]".to_owned(), s_header(column_header)])
            .map_err(csv_err)?;
        for (f, s) in spectrum.f.iter().zip(&spectrum.s) {
            w.write_record([f.to_string(), s.to_string()])
                .map_err(csv_err)?;
        }
        let mut buf = w
            .into_inner()
            .map_err(|e| io_err("cannot write", std::io::Error::other(e.to_string())))?;
        buf.flush().map_err(|e| io_err("cannot write", e))?;
        let file = buf
            .into_inner()
            .map_err(|e| io_err("cannot write", std::io::Error::other(e.to_string())))?;
        file.sync_all().map_err(|e| io_err("cannot sync", e))?;
        std::fs::rename(&tmp, path).map_err(|e| io_err("cannot rename a temporary file onto", e))
    })();
    if result.is_err() {
        // Best effort: the temporary file may not exist if creating it failed.
        let _ = std::fs::remove_file(&tmp);
    }
    result
}

#[cfg(test)]
mod tests {
    use super::*;
    use clap::Parser;

    #[derive(Parser, Debug)]
    struct Cli {
        #[command(flatten)]
        args: SpectrumArgs,
    }

    fn headers(h: &[&str]) -> Vec<String> {
        h.iter().map(|s| s.to_string()).collect()
    }

    /// `x_top [d]` has name `x_top` and unit `d`; a header without brackets is its own name.
    #[test]
    fn unit_stripping() {
        assert_eq!(strip_unit(" x_top [d] "), "x_top");
        assert_eq!(strip_unit("t[sqrt(d/g)]"), "t");
        assert_eq!(strip_unit("k_l"), "k_l");
        assert_eq!(unit_of("x_top [d]"), Some("d"));
        assert_eq!(unit_of("k_l"), None);
        assert_eq!(s_header("x_top [d]"), "S [d^2 per bin]");
        assert_eq!(s_header("k_l [m g d]"), "S [(m g d)^2 per bin]");
        assert_eq!(s_header("K"), "S [(unit of K)^2 per bin]");
    }

    /// Exact header matches win; otherwise a unique unit-stripped match; two stripped matches
    /// are ambiguous; none is `Ok(None)`.
    #[test]
    fn column_matching() {
        let p = Path::new("a.csv");
        let h = headers(&[
            "t [sqrt(d/g)]",
            "x_top [d]",
            "x_top [m]",
            "x_top",
            "k_l [m g d]",
        ]);
        assert_eq!(match_column(&h, "x_top", p).unwrap(), Some(3));
        assert_eq!(match_column(&h, "x_top [m]", p).unwrap(), Some(2));
        assert_eq!(match_column(&h, "k_l", p).unwrap(), Some(4));
        assert_eq!(match_column(&h, "t", p).unwrap(), Some(0));
        assert_eq!(match_column(&h, "phi", p).unwrap(), None);
        let h2 = headers(&["x_top [d]", "x_top [m]"]);
        let e = match_column(&h2, "x_top", p).unwrap_err().to_string();
        assert!(
            e.contains("ambiguous") && e.contains("x_top [d], x_top [m]"),
            "{e}"
        );
    }

    /// The t column must be uniform: steps equal to 1e-9 relative; a 1e-6 jitter is refused
    /// naming the line; times decreasing are refused.
    #[test]
    fn uniform_time() {
        let table = |ts: &[f64]| Table {
            path: "a.csv".into(),
            header: "x".into(),
            values: vec![0.0; ts.len()],
            times: Some(
                ts.iter()
                    .enumerate()
                    .map(|(i, &t)| (i as u64 + 2, t))
                    .collect(),
            ),
        };
        let ts: Vec<f64> = (0..1000).map(|i| 1e5 + 0.1 * i as f64).collect();
        assert!((table(&ts).sample_dt().unwrap() - 0.1).abs() < 1e-9);
        let mut bad = ts.clone();
        bad[500] += 1e-6;
        let e = table(&bad).sample_dt().unwrap_err().to_string();
        assert!(
            e.contains("line 502") && e.contains("not uniformly spaced"),
            "{e}"
        );
        assert!(table(&[3.0, 2.0, 1.0]).sample_dt().is_err());
        assert!(table(&[3.0]).sample_dt().is_err());
    }

    /// Argument parsing: files are required, --fit defaults to the paper's window and parses
    /// LO:HI, and a malformed window is a usage error.
    #[test]
    fn clap_parsing() {
        let cli = Cli::try_parse_from(["x", "a.csv", "b.csv", "--column", "x_top"]).unwrap();
        assert_eq!(cli.args.files.len(), 2);
        assert_eq!(cli.args.fit, FitWindow::PAPER);
        assert_eq!(cli.args.dt, None);
        let cli = Cli::try_parse_from([
            "x",
            "a.csv",
            "--column",
            "K",
            "--dt",
            "0.5",
            "--fit",
            "0.001:0.1",
        ])
        .unwrap();
        assert_eq!(cli.args.fit, FitWindow::new(0.001, 0.1).unwrap());
        assert_eq!(cli.args.dt, Some(0.5));
        assert!(Cli::try_parse_from(["x", "--column", "K"]).is_err());
        assert!(Cli::try_parse_from(["x", "a.csv", "--column", "K", "--fit", "0.1"]).is_err());
    }
}
