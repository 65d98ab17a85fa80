//! End-to-end test of the `spectrum` subcommand: CSV files in, JSON report and spectrum CSV
//! out, checked against the library routines applied to the same numbers.

use std::fmt::Write as _;
use std::fs;
use std::path::{Path, PathBuf};

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use sandpile::analysis::cli::{run_spectrum, SpectrumArgs};
use sandpile::analysis::{fit_power_law, mean_power_spectrum, FitWindow};

/// A fresh directory under the system temp dir, unique to this test and process.
fn scratch_dir(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("sandpile-analysis-{}-{name}", std::process::id()));
    let _ = fs::remove_dir_all(&dir);
    fs::create_dir_all(&dir).unwrap();
    dir
}

/// A random walk of `n` samples, written as `t [sqrt(d/g)],x_top [d],k_l [m g d]` with
/// t = t0 + i dt. Returns the x_top series exactly as written (Display of f64 round-trips).
fn write_csv(path: &Path, rng: &mut ChaCha8Rng, n: usize, t0: f64, dt: f64) -> Vec<f64> {
    let mut text =
        String::from("# provenance: synthetic random walk\nt [sqrt(d/g)],x_top [d],k_l [m g d]\n");
    let mut x = 0.0;
    let mut xs = Vec::with_capacity(n);
    for i in 0..n {
        x += rng.random::<f64>() - 0.5;
        xs.push(x);
        writeln!(text, "{},{},{}", t0 + dt * i as f64, x, rng.random::<f64>()).unwrap();
    }
    fs::write(path, text).unwrap();
    xs
}

fn args(files: Vec<PathBuf>, column: &str) -> SpectrumArgs {
    SpectrumArgs {
        files,
        column: column.to_owned(),
        dt: None,
        fit: FitWindow::PAPER,
        out: None,
    }
}

/// Two replicas of 2000 samples at dt = 0.5 (resolution 1/(n dt) = 0.001, so the paper's
/// window 0.0005 < f < 0.01 holds f = 0.001 .. 0.009, 9 points). The JSON must equal the fit of
/// the library's own replica-averaged spectrum of the same numbers, and the --out file must
/// hold that spectrum, whose sum is the mean population variance (Parseval).
#[test]
fn spectrum_subcommand_end_to_end() {
    let dir = scratch_dir("e2e");
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    let (a, b) = (dir.join("run0.csv"), dir.join("run1.csv"));
    let xa = write_csv(&a, &mut rng, 2000, 100.0, 0.5);
    let xb = write_csv(&b, &mut rng, 2000, 0.0, 0.5);
    let out = dir.join("spectrum.csv");

    let mut a_args = args(vec![a.clone(), b.clone()], "x_top");
    a_args.out = Some(out.clone());
    let json = run_spectrum(&a_args).unwrap();

    let spectrum = mean_power_spectrum(&[&xa, &xb], 0.5).unwrap();
    let fit = fit_power_law(&spectrum, FitWindow::PAPER).unwrap();
    assert_eq!(json["alpha"].as_f64().unwrap(), fit.alpha);
    assert_eq!(json["alpha_stderr"].as_f64().unwrap(), fit.alpha_stderr);
    assert_eq!(json["intercept"].as_f64().unwrap(), fit.intercept);
    assert_eq!(json["r2"].as_f64().unwrap(), fit.r2);
    assert_eq!(json["n_points"], 9);
    assert_eq!(json["f_lo"].as_f64(), Some(0.0005));
    assert_eq!(json["f_hi"].as_f64(), Some(0.01));
    assert_eq!(json["replicas"], 2);
    assert_eq!(json["n_samples"], 2000);
    assert!((json["dt"].as_f64().unwrap() - 0.5).abs() < 1e-12);
    assert_eq!(json["dt_source"], "t column");
    assert_eq!(json["column"], "x_top [d]");
    // A random walk is red: alpha well below zero.
    assert!(fit.alpha < -1.0, "{json}");

    let text = fs::read_to_string(&out).unwrap();
    let mut lines = text.lines();
    assert_eq!(lines.next(), Some("f [1/sqrt(d/g)],S [d^2 per bin]"));
    let rows: Vec<(f64, f64)> = lines
        .map(|l| {
            let (f, s) = l.split_once(',').unwrap();
            (f.parse().unwrap(), s.parse().unwrap())
        })
        .collect();
    assert_eq!(rows.len(), 1000);
    for (k, &(f, s)) in rows.iter().enumerate() {
        assert!((f - (k + 1) as f64 * 0.001).abs() < 1e-15);
        assert_eq!(s, spectrum.s[k]);
    }
    let var = |x: &[f64]| {
        let m = x.iter().sum::<f64>() / x.len() as f64;
        x.iter().map(|v| (v - m).powi(2)).sum::<f64>() / x.len() as f64
    };
    let mean_var = 0.5 * (var(&xa) + var(&xb));
    let total: f64 = rows.iter().map(|r| r.1).sum();
    assert!((total - mean_var).abs() < 1e-9 * mean_var);
    // No temporary file is left beside the output.
    let leftovers: Vec<_> = fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|n| n.contains(".tmp-"))
        .collect();
    assert!(leftovers.is_empty(), "{leftovers:?}");

    // --dt overrides the t column. Doubling dt halves every frequency and leaves S (variance
    // per bin) unchanged, so over the halved window the same 9 bins give the same alpha and
    // an intercept shifted by alpha log10 2 (log10 S = c + alpha log10 f, f -> f/2).
    let mut d_args = args(vec![a.clone(), b.clone()], "x_top [d]");
    d_args.dt = Some(1.0);
    d_args.fit = FitWindow::new(0.00025, 0.005).unwrap();
    let json2 = run_spectrum(&d_args).unwrap();
    assert_eq!(json2["dt_source"], "--dt");
    assert_eq!(json2["dt"].as_f64(), Some(1.0));
    assert_eq!(json2["n_points"], 9);
    let alpha2 = json2["alpha"].as_f64().unwrap();
    assert!(
        (alpha2 - fit.alpha).abs() < 1e-10,
        "{alpha2} vs {}",
        fit.alpha
    );
    let c2 = json2["intercept"].as_f64().unwrap();
    assert!((c2 - (fit.intercept + fit.alpha * 2f64.log10())).abs() < 1e-10);
    fs::remove_dir_all(&dir).unwrap();
}

/// Input errors name what is wrong: an unknown column lists the available ones, replicas of
/// unequal length or different dt are refused, a file without `t` needs --dt, and a window too
/// narrow for the resolution names the window and 1/(n dt).
#[test]
fn spectrum_subcommand_errors() {
    let dir = scratch_dir("errors");
    let mut rng = ChaCha8Rng::seed_from_u64(8);
    let (a, short, fast) = (
        dir.join("a.csv"),
        dir.join("short.csv"),
        dir.join("fast.csv"),
    );
    write_csv(&a, &mut rng, 500, 0.0, 1.0);
    write_csv(&short, &mut rng, 400, 0.0, 1.0);
    write_csv(&fast, &mut rng, 500, 0.0, 0.25);

    let e = run_spectrum(&args(vec![a.clone()], "phi"))
        .unwrap_err()
        .to_string();
    assert!(e.contains("no column `phi`"), "{e}");
    assert!(e.contains("t [sqrt(d/g)], x_top [d], k_l [m g d]"), "{e}");

    let e = run_spectrum(&args(vec![a.clone(), short.clone()], "x_top"))
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("500 samples") && e.contains("400") && e.contains("short.csv"),
        "{e}"
    );

    let e = run_spectrum(&args(vec![a.clone(), fast.clone()], "x_top"))
        .unwrap_err()
        .to_string();
    assert!(e.contains("fast.csv") && e.contains("0.25"), "{e}");

    let no_t = dir.join("no_t.csv");
    fs::write(&no_t, "x\n1\n2\n3\n4\n").unwrap();
    let e = run_spectrum(&args(vec![no_t.clone()], "x"))
        .unwrap_err()
        .to_string();
    assert!(e.contains("no `t` column") && e.contains("--dt"), "{e}");

    // n dt = 500: resolution 0.002, so 0.0005 < f < 0.01 holds 0.002 .. 0.008, 4 points; a
    // window 0.0005 < f < 0.005 holds only 2.
    let mut narrow = args(vec![a.clone()], "x_top");
    narrow.fit = FitWindow::new(0.0005, 0.005).unwrap();
    let e = run_spectrum(&narrow).unwrap_err().to_string();
    assert!(
        e.contains("0.0005 < f < 0.005") && e.contains("1/(n dt) = 0.002"),
        "{e}"
    );

    let bad = dir.join("bad.csv");
    fs::write(&bad, "t,x\n0,1\n1,oops\n2,3\n").unwrap();
    let e = run_spectrum(&args(vec![bad.clone()], "x"))
        .unwrap_err()
        .to_string();
    assert!(e.contains("line 3") && e.contains("`oops`"), "{e}");

    let missing = dir.join("missing.csv");
    let e = run_spectrum(&args(vec![missing], "x"))
        .unwrap_err()
        .to_string();
    assert!(e.contains("missing.csv"), "{e}");
    fs::remove_dir_all(&dir).unwrap();
}
