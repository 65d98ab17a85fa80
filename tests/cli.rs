//! End-to-end tests of the `sandpile` binary: JSON outputs and clear errors on bad input.

use std::process::Command;

fn sandpile(args: &[&str]) -> (bool, String, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_sandpile"))
        .args(args)
        .output()
        .expect("run sandpile");
    (
        out.status.success(),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

fn temp_dir(name: &str) -> std::path::PathBuf {
    let d = std::env::temp_dir().join(format!("sandpile-cli-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// `collide` prints one JSON object with e, contact_time, max_overlap, dt; e for an immovable
/// partner is the exact 0.2984 of the 2D set within 0.2%.
#[test]
fn collide_prints_json_with_restitution() {
    let (ok, stdout, _) = sandpile(&[
        "collide",
        "--dim",
        "2",
        "--partner",
        "fixed",
        "--speed",
        "1",
    ]);
    assert!(ok);
    let v: serde_json::Value = serde_json::from_str(&stdout).unwrap();
    for key in ["e", "contact_time", "max_overlap", "dt"] {
        assert!(v[key].is_number(), "missing {key}");
    }
    assert!((v["e"].as_f64().unwrap() / 0.2984 - 1.0).abs() < 2e-3);
    let (ok, stdout, _) = sandpile(&[
        "collide",
        "--dim",
        "3",
        "--partner",
        "free",
        "--speed",
        "10",
    ]);
    assert!(ok);
    let v: serde_json::Value = serde_json::from_str(&stdout).unwrap();
    assert!((v["e"].as_f64().unwrap() / 0.1372 - 1.0).abs() < 2e-3);
}

/// Bad input ends with a message naming the field and a non-zero exit, never a panic.
#[test]
fn bad_input_is_a_clear_error() {
    let dir = temp_dir("bad");
    let cases = [
        (
            "unknown.toml",
            "width = 40\nduration = 1\nfeed_rate = 3\n",
            "feed_rate",
        ),
        ("narrow.toml", "width = 1\nduration = 1\n", "`width`"),
        ("negative.toml", "width = -40\nduration = 1\n", "`width`"),
        (
            "interval.toml",
            "width = 40\nduration = 1\nfeed_interval = 0\n",
            "`feed_interval`",
        ),
        ("dt.toml", "width = 40\nduration = 1\ndt = 0.005\n", "`dt`"),
    ];
    for (file, text, field) in cases {
        let path = dir.join(file);
        std::fs::write(&path, text).unwrap();
        let (ok, _, stderr) = sandpile(&[
            "simulate",
            path.to_str().unwrap(),
            "--out",
            dir.join("out").to_str().unwrap(),
        ]);
        assert!(!ok, "{file} accepted");
        assert!(stderr.contains(field), "{file}: {stderr}");
        assert!(!stderr.contains("panicked"), "{file}: {stderr}");
    }
    let (ok, _, stderr) = sandpile(&["collide", "--dim", "4"]);
    assert!(!ok && stderr.contains("--dim"));
    let (ok, _, stderr) = sandpile(&["collide", "--speed", "-1"]);
    assert!(!ok && stderr.contains("speed"), "{stderr}");
}

/// `simulate` writes the series with unit-bearing headers and a summary.
#[test]
fn simulate_writes_series() {
    let dir = temp_dir("sim");
    let cfg = dir.join("s.toml");
    std::fs::write(
        &cfg,
        "width = 10\nduration = 5\nwarmup = 1\nsample_dt = 0.5\n",
    )
    .unwrap();
    let out = dir.join("out");
    let (ok, stdout, stderr) = sandpile(&[
        "simulate",
        cfg.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--state-dir",
        dir.join("state").to_str().unwrap(),
    ]);
    assert!(ok, "{stderr}");
    let summary: serde_json::Value = serde_json::from_str(&stdout).unwrap();
    assert!(summary["grains"].as_u64().unwrap() > 10);
    let csv = std::fs::read_to_string(out.join("observables.csv")).unwrap();
    let mut lines = csv.lines();
    assert_eq!(
        lines.next().unwrap(),
        "t [sqrt(d/g)],x_top [d],y_top [d],k_l [m g d],k_r [m g d],n_l [1],n_r [1],n_grains [1]"
    );
    assert_eq!(lines.count(), 10);
    assert!(out.join("ke_map.csv").exists());
}

/// `sandpile verify` passes on an experiment's output and fails (exit 3, naming the file) after
/// one byte of its raw data is changed.
#[test]
fn verify_detects_a_changed_byte() {
    let dir = temp_dir("verify");
    let out = dir.join("fig10");
    let (ok, _, stderr) = sandpile(&[
        "run",
        "fig10",
        "--profile",
        "ci",
        "--out",
        out.to_str().unwrap(),
        "--no-progress",
    ]);
    assert!(ok, "{stderr}");
    let (ok, stdout, _) = sandpile(&["verify", out.to_str().unwrap()]);
    assert!(ok, "{stdout}");
    let task = out.join("tasks").join("whole__T=2__rep=0.csv");
    let mut bytes = std::fs::read(&task).unwrap();
    let k = bytes.len() / 2;
    bytes[k] = if bytes[k] == b'1' { b'2' } else { b'1' };
    std::fs::write(&task, bytes).unwrap();
    let out_cmd = Command::new(env!("CARGO_BIN_EXE_sandpile"))
        .args(["verify", out.to_str().unwrap()])
        .output()
        .unwrap();
    assert_eq!(out_cmd.status.code(), Some(3));
    let text = String::from_utf8_lossy(&out_cmd.stdout).into_owned()
        + &String::from_utf8_lossy(&out_cmd.stderr);
    assert!(text.contains("whole__T=2__rep=0.csv"), "{text}");
    std::fs::remove_dir_all(&dir).unwrap();
}
