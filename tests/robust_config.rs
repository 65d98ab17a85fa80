//! Config validation (issue 8): a table of malformed configs, each bad in one way, each refused by
//! `sandpile simulate` with exit code 2 and one line naming the file, the field, the value and the
//! allowed range; and a fuzz test over random configs (parsing, then short runs of the valid ones)
//! that finds no panic.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use sandpile::dem::config::{allowed_range, SceneConfig, MAX_SAMPLES};
use sandpile::dem::DemError;
use sandpile::simulate::run_in_dir;
use std::panic::{catch_unwind, AssertUnwindSafe};
use std::path::{Path, PathBuf};
use std::process::Command;

fn temp_dir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("sandpile-robust-cfg-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

const BASE: &str = "width = 12\nduration = 10\n";

/// (name, config text, the field the error must name, the value it must show).
const MALFORMED: &[(&str, &str, &str, &str)] = &[
    ("unknown_key", "colour = 3\n", "colour", ""),
    ("unknown_nested", "[pile]\nangle = 30\n", "pile.angle", ""),
    (
        "width_string",
        "width = \"wide\"\nduration = 10\n",
        "width",
        "\"wide\"",
    ),
    ("width_small", "width = 1\nduration = 10\n", "width", "1"),
    ("width_nan", "width = nan\nduration = 10\n", "width", "NaN"),
    (
        "width_huge",
        "width = 1e6\nduration = 10\n",
        "width",
        "1000000",
    ),
    ("seed_float", "seed = 1.5\n", "seed", "1.5"),
    ("seed_negative", "seed = -1\n", "seed", "-1"),
    (
        "seed_huge",
        "seed = 18446744073709551615\n",
        "seed",
        "18446744073709551615",
    ),
    ("dim_four", "dim = 4\n", "dim", "4"),
    ("dim_string", "dim = \"2\"\n", "dim", "\"2\""),
    ("no_duration", "width = 12\n", "duration", ""),
    (
        "duration_zero",
        "width = 12\nduration = 0\n",
        "duration",
        "0",
    ),
    (
        "duration_huge",
        "width = 12\nduration = 1e12\n",
        "duration",
        "1000000000000",
    ),
    (
        "duration_lt_sample",
        "width = 12\nduration = 1\nsample_dt = 2\n",
        "duration",
        "1",
    ),
    ("warmup_negative", "warmup = -1\n", "warmup", "-1"),
    (
        "height_low",
        "release_height = 0.5\n",
        "release_height",
        "0.5",
    ),
    (
        "height_inf",
        "release_height = inf\n",
        "release_height",
        "inf",
    ),
    ("interval_zero", "feed_interval = 0\n", "feed_interval", "0"),
    (
        "interval_negative",
        "feed_interval = -2\n",
        "feed_interval",
        "-2",
    ),
    ("dt_unstable", "dt = 0.01\n", "dt", "0.01"),
    ("dt_negative", "dt = -1e-4\n", "dt", "-0.0001"),
    (
        "sample_lt_dt",
        "sample_dt = 1e-7\n",
        "sample_dt",
        "0.0000001",
    ),
    (
        "feed_x_outside",
        "[feed]\nkind = \"point\"\nx = 100\n",
        "feed.x",
        "100",
    ),
    (
        "feed_kind",
        "[feed]\nkind = \"random\"\n",
        "feed.kind",
        "\"random\"",
    ),
    (
        "exclude_too_wide",
        "[feed]\nkind = \"uniform\"\nexclude_half_width = 6\n",
        "feed.exclude_half_width",
        "6",
    ),
    (
        "release_rule",
        "release = \"sideways\"\n",
        "release",
        "\"sideways\"",
    ),
    (
        "fill_angle",
        "[pile]\nfill_angle_deg = 75\n",
        "pile.fill_angle_deg",
        "75",
    ),
    (
        "settle_long",
        "[pile]\nsettle_max_time = 1e9\n",
        "pile.settle_max_time",
        "1000000000",
    ),
    (
        "k_n_zero",
        "[contact]\nk_n = 0\neta_n = 100\nk_t = 2e3\neta_t = 0\nmu = 0.5\n",
        "contact.k_n",
        "0",
    ),
    (
        "mu_negative",
        "[contact]\nk_n = 1e4\neta_n = 100\nk_t = 2e3\neta_t = 0\nmu = -0.1\n",
        "contact.mu",
        "-0.1",
    ),
    (
        "contact_partial",
        "[contact]\nk_n = 1e4\n",
        "contact.eta_n",
        "",
    ),
    (
        "ke_bins",
        "ke_bin_width = 1e-9\n",
        "ke_bin_width",
        "0.000000001",
    ),
    (
        "wake_force",
        "[sleep]\nforce = 0.5\nwake_force = 0.1\n",
        "sleep.wake_force",
        "0.1",
    ),
    ("sleep_bool", "[sleep]\nenabled = 1\n", "sleep.enabled", "1"),
    (
        "checkpoint_short",
        "sample_dt = 1\ncheckpoint_every = 0.1\n",
        "checkpoint_every",
        "0.1",
    ),
];

/// Every malformed config: exit 2, one line, naming the file, the field, the value and "allowed",
/// no panic. A config is the base (width 12, duration 10) with the case's lines in front (TOML
/// takes the first of the keys of the base it repeats only if the case has none; the cases that
/// set width or duration give the whole file).
#[test]
fn malformed_configs_each_get_exit_2_and_one_line_naming_the_field() {
    assert!(MALFORMED.len() >= 20);
    let dir = temp_dir("table");
    for (name, case, field, value) in MALFORMED {
        let whole = case
            .lines()
            .any(|l| l.starts_with("width =") || l.starts_with("duration ="));
        let text = if whole {
            case.to_string()
        } else if case.starts_with('[') {
            format!("{BASE}{case}")
        } else {
            format!("{case}{BASE}")
        };
        let path = dir.join(format!("{name}.toml"));
        std::fs::write(&path, &text).unwrap();
        let o = Command::new(env!("CARGO_BIN_EXE_sandpile"))
            .args(["simulate", path.to_str().unwrap()])
            .args(["--out", dir.join("out").to_str().unwrap()])
            .args(["--state-dir", dir.join("state").to_str().unwrap()])
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{name}: {err}");
        assert!(!err.contains("panicked"), "{name}: {err}");
        assert_eq!(
            err.trim_end().lines().count(),
            1,
            "{name}: not one line: {err}"
        );
        assert!(
            err.contains(&format!("{name}.toml")),
            "{name}: no file: {err}"
        );
        assert!(
            err.contains(&format!("`{field}`")),
            "{name}: no `{field}`: {err}"
        );
        assert!(err.contains(value), "{name}: no value {value}: {err}");
        assert!(err.contains("allowed"), "{name}: no allowed range: {err}");
        assert!(!dir.join("out").exists(), "{name}: wrote output");
        // The library names the same field.
        let e = SceneConfig::from_toml(&text, &path).unwrap_err();
        assert_eq!(e.field(), Some(*field), "{name}: {e}");
    }
    std::fs::remove_dir_all(&dir).unwrap();
}

/// The known fields (dotted) and some that are not.
const FIELDS: &[&str] = &[
    "dim",
    "width",
    "release_height",
    "feed_interval",
    "release",
    "warmup",
    "duration",
    "sample_dt",
    "seed",
    "dt",
    "ke_bin_width",
    "checkpoint_every",
    "unchecked_dt",
    "pile.fill_angle_deg",
    "pile.settle_speed",
    "pile.settle_max_time",
    "feed.kind",
    "feed.x",
    "feed.exclude_half_width",
    "contact.k_n",
    "contact.eta_n",
    "contact.k_t",
    "contact.eta_t",
    "contact.mu",
    "sleep.enabled",
    "sleep.speed",
    "sleep.force",
    "sleep.time",
    "sleep.wake_force",
    "colour",
    "pile.shape",
    "feed.y",
];

/// A random TOML value: numbers of every kind and size, strings, booleans, arrays, tables.
fn random_value(rng: &mut ChaCha8Rng) -> String {
    match rng.random_range(0..14) {
        0 => "nan".into(),
        1 => ["inf", "-inf"][rng.random_range(0..2)].into(),
        2 => "0".into(),
        3 => format!("{}", rng.random_range(-5i64..100)),
        4 => format!("{:e}", 10f64.powi(rng.random_range(-320..320))),
        5 => format!("{:e}", -(10f64.powi(rng.random_range(-30..30)))),
        6 => format!("{}", rng.random_range(0.0..2.0)),
        7 => format!("{}", rng.random_range(0.0..100.0)),
        8 => format!("{}", rng.random_range(0.0..1e4)),
        9 => [
            "\"point\"",
            "\"uniform\"",
            "\"above_table\"",
            "\"x\"",
            "\"\"",
        ][rng.random_range(0..5)]
        .into(),
        10 => ["true", "false"][rng.random_range(0..2)].into(),
        11 => "[1, 2]".into(),
        12 => "{ a = 1 }".into(),
        _ => format!("{}", rng.random::<u64>()),
    }
}

/// A random config: the base, plus 1 to 4 random assignments (or a random line of junk) in
/// random tables.
fn random_config(rng: &mut ChaCha8Rng) -> String {
    let mut top = vec![
        "width = 12".to_string(),
        "duration = 10".to_string(),
        "sample_dt = 0.5".to_string(),
    ];
    let mut tables: std::collections::BTreeMap<&str, Vec<String>> = Default::default();
    for _ in 0..rng.random_range(1..5) {
        if rng.random_range(0..25) == 0 {
            let junk = [
                "= 3",
                "width",
                "[[x]]",
                "a.b.c = 1",
                "\u{0}",
                "ключ = 1",
                "x = \"é",
            ];
            top.push(junk[rng.random_range(0..junk.len())].into());
            continue;
        }
        let field = FIELDS[rng.random_range(0..FIELDS.len())];
        let value = random_value(rng);
        match field.split_once('.') {
            Some((t, k)) => tables.entry(t).or_default().push(format!("{k} = {value}")),
            None => {
                top.retain(|l| !l.starts_with(&format!("{field} =")));
                top.push(format!("{field} = {value}"));
            }
        }
    }
    let mut text = top.join("\n") + "\n";
    for (t, lines) in tables {
        text.push_str(&format!("[{t}]\n{}\n", lines.join("\n")));
    }
    text
}

/// 20 000 random configs, fixed seed: parsing and validating never panics; every refusal is one
/// line and names the file, and, unless it is TOML syntax, a field; every accepted config is
/// within the documented ranges. (The count of each outcome is printed.)
#[test]
fn fuzz_random_configs_never_panic() {
    let mut rng = ChaCha8Rng::seed_from_u64(8);
    let path = Path::new("fuzz.toml");
    let (mut ok, mut refused_field, mut refused_syntax) = (0, 0, 0);
    const CASES: usize = 20_000;
    for case in 0..CASES {
        let text = random_config(&mut rng);
        let r = catch_unwind(|| SceneConfig::from_toml(&text, path))
            .unwrap_or_else(|_| panic!("case {case} panicked on:\n{text}"));
        match r {
            Ok(cfg) => {
                ok += 1;
                assert!(cfg.width >= 2.0 && cfg.width <= 1e4, "{text}");
                assert!(cfg.duration / cfg.sample_dt <= MAX_SAMPLES, "{text}");
                assert!(cfg.feed_interval >= cfg.time_step(), "{text}");
                assert!(cfg.validate().is_ok());
            }
            Err(e) => {
                let m = e.to_string();
                assert!(!m.contains('\n'), "case {case}: not one line: {m}");
                assert!(m.starts_with("fuzz.toml: "), "case {case}: {m}");
                match e.field() {
                    Some(f) => {
                        refused_field += 1;
                        // A field of the config, or a key the file has.
                        let key = f.rsplit('.').next().unwrap();
                        let known = allowed_range(f).is_some();
                        assert!(known || text.contains(key), "case {case}: `{f}`: {m}");
                        assert!(m.contains(&format!("`{f}`")), "case {case}: {m}");
                    }
                    None => {
                        refused_syntax += 1;
                        assert!(matches!(e, DemError::Parse { .. }), "case {case}: {m}");
                    }
                }
            }
        }
    }
    println!(
        "{CASES} random configs: {ok} accepted, {refused_field} refused naming a field, \
         {refused_syntax} refused as TOML syntax"
    );
    assert_eq!(ok + refused_field + refused_syntax, CASES);
    assert!(
        ok > 100 && refused_field > 1000,
        "the generator is too narrow"
    );
}

/// 30 random small scenes (2D and 3D, random widths 2..16, heights, intervals, feed rules,
/// contact constants within their ranges, sleeping on or off), each run for a few time units
/// through `simulate`'s whole path: each either completes with finite outputs or stops with a
/// clean error (a guard, exit 3); none panics.
#[test]
fn fuzz_random_small_runs_never_panic() {
    let mut rng = ChaCha8Rng::seed_from_u64(88);
    let dir = temp_dir("runs");
    let (mut done, mut stopped) = (0, 0);
    const RUNS: usize = 30;
    for case in 0..RUNS {
        let dim = if case % 3 == 2 { 3 } else { 2 };
        let width = if dim == 3 {
            rng.random_range(3.0..8.0)
        } else {
            rng.random_range(2.0..16.0)
        };
        let k_n: f64 = 10f64.powf(rng.random_range(2.5..4.5));
        let text = format!(
            "dim = {dim}\nwidth = {width}\nrelease_height = {}\nfeed_interval = {}\n\
             release = \"{}\"\nwarmup = {}\nduration = {}\nsample_dt = 0.25\nseed = {}\n\
             ke_bin_width = {}\ncheckpoint_every = 0.5\n\
             [feed]\n{}\n[pile]\nfill_angle_deg = {}\nsettle_max_time = 3\n\
             [contact]\nk_n = {k_n}\neta_n = {}\nk_t = {}\neta_t = {}\nmu = {}\n\
             [sleep]\nenabled = {}\n",
            rng.random_range(1.0..40.0),
            rng.random_range(0.05..3.0),
            ["above_surface", "above_table"][rng.random_range(0..2)],
            rng.random_range(0.0..1.0),
            rng.random_range(0.25..2.0),
            rng.random_range(0..i64::MAX as u64),
            [0.0, 0.5, 1.0, 3.0][rng.random_range(0..4)],
            if rng.random_bool(0.5) {
                format!(
                    "kind = \"point\"\nx = {}",
                    rng.random_range(-0.5..0.5) * width
                )
            } else {
                format!(
                    "kind = \"uniform\"\nexclude_half_width = {}",
                    rng.random_range(0.0..0.45) * width
                )
            },
            [0.0, 10.0, 25.0, 40.0][rng.random_range(0..4)],
            rng.random_range(0.0..300.0),
            rng.random_range(0.0..0.5) * k_n,
            rng.random_range(0.0..100.0),
            rng.random_range(0.0..1.0),
            rng.random_bool(0.5),
        );
        let path = dir.join(format!("run{case}.toml"));
        let cfg = SceneConfig::from_toml(&text, &path)
            .unwrap_or_else(|e| panic!("case {case}: generator made a bad config: {e}\n{text}"));
        let out = dir.join(format!("run{case}"));
        let r = catch_unwind(AssertUnwindSafe(|| {
            run_in_dir(&cfg, &dir.join("state"), &out)
        }))
        .unwrap_or_else(|_| panic!("case {case} panicked on:\n{text}"));
        match r {
            Ok(_) => {
                done += 1;
                let csv = std::fs::read_to_string(out.join("observables.csv")).unwrap();
                assert!(!csv.to_lowercase().contains("nan"), "case {case}");
                let dt = cfg.time_step();
                let samples = (cfg.duration / dt).round() as u64 / (0.25 / dt).round() as u64;
                assert_eq!(csv.lines().count(), 1 + samples as usize, "case {case}");
            }
            Err(DemError::Unstable { .. }) => stopped += 1,
            Err(e) => panic!("case {case}: {e}\n{text}"),
        }
    }
    println!("{RUNS} random runs: {done} completed, {stopped} stopped by a guard");
    assert!(done >= RUNS / 2, "most random scenes should run");
    std::fs::remove_dir_all(&dir).unwrap();
}
