//! State files (issue 8): a checkpoint or cached pile that is truncated, corrupted, of another
//! version, foreign, inconsistent or of another config is refused (exit 2) with a message that
//! says which, and is left in place; an intact checkpoint resumes.

use sandpile::dem::config::SceneConfig;
use sandpile::dem::state::{decode, encode};
use sandpile::dem::D2;
use sandpile::simulate::{
    pile_key, run_checkpointed, CHECKPOINT_DIR, CHECKPOINT_STATE, KIND_CHECKPOINT,
};
use std::path::{Path, PathBuf};
use std::process::Command;

const CONFIG: &str = "width = 10\nseed = 7\nduration = 6\nsample_dt = 0.5\ncheckpoint_every = 2\n";

fn temp_dir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!(
        "sandpile-robust-state-{name}-{}",
        std::process::id()
    ));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn copy_dir(from: &Path, to: &Path) {
    std::fs::create_dir_all(to).unwrap();
    for e in std::fs::read_dir(from).unwrap().flatten() {
        let p = e.path();
        if p.is_dir() {
            copy_dir(&p, &to.join(e.file_name()));
        } else {
            std::fs::copy(&p, to.join(e.file_name())).unwrap();
        }
    }
}

/// (exit code, stdout, stderr) of `sandpile simulate cfg --out out`.
fn simulate(cfg: &Path, out: &Path, state: &Path) -> (Option<i32>, String, String) {
    let o = Command::new(env!("CARGO_BIN_EXE_sandpile"))
        .args([
            "simulate",
            cfg.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
        ])
        .args(["--state-dir", state.to_str().unwrap()])
        .output()
        .unwrap();
    (
        o.status.code(),
        String::from_utf8_lossy(&o.stdout).into_owned(),
        String::from_utf8_lossy(&o.stderr).into_owned(),
    )
}

/// Each damage to a checkpoint, applied to a fresh copy of one, and the words its refusal must
/// contain.
#[test]
fn damaged_checkpoints_are_refused_with_a_clear_message() {
    let dir = temp_dir("ck");
    let state = dir.join("state");
    let cfg_path = dir.join("c.toml");
    std::fs::write(&cfg_path, CONFIG).unwrap();
    let cfg = SceneConfig::load(&cfg_path).unwrap();
    // A run that completes leaves its last checkpoint (t = 4) when not run through run_in_dir.
    let master = dir.join("master");
    run_checkpointed::<D2>(&cfg, &state, &master).unwrap();
    let ck_state = master.join(CHECKPOINT_DIR).join(CHECKPOINT_STATE);
    let good = std::fs::read(&ck_state).unwrap();
    let body = decode(&good, KIND_CHECKPOINT, "2d", &ck_state)
        .unwrap()
        .to_string();
    let chunk = |k: usize| format!("{CHECKPOINT_DIR}/rows-{k:06}.f64");

    type Damage = Box<dyn Fn(&Path)>;
    let write_state = |text: Vec<u8>| -> Damage {
        Box::new(move |out: &Path| {
            std::fs::write(out.join(CHECKPOINT_DIR).join(CHECKPOINT_STATE), &text).unwrap()
        })
    };
    let mut flipped = good.clone();
    let k = good.len() - 100;
    flipped[k] = if flipped[k] == b'5' { b'6' } else { b'5' };
    let other_version = String::from_utf8(good.clone())
        .unwrap()
        .replacen(" v2 ", " v3 ", 1)
        .into_bytes();
    let inconsistent = encode(
        KIND_CHECKPOINT,
        "2d",
        &body.replacen("\"n_contacts\":[", "\"n_contacts\":[0,", 1),
    );
    let c0 = chunk(0);
    let c1 = chunk(1);
    let cases: Vec<(&str, Damage, Vec<&str>)> = vec![
        (
            "truncated",
            write_state(good[..good.len() / 2].to_vec()),
            vec!["truncated", "bytes its header announces"],
        ),
        ("empty", write_state(Vec::new()), vec!["empty file"]),
        (
            "corrupted",
            write_state(flipped),
            vec!["corrupted", "sha256"],
        ),
        (
            "version",
            write_state(other_version),
            vec!["version 3", "this build reads version 2"],
        ),
        (
            "foreign",
            write_state(b"\x89PNG\r\n\x1a\n not a state".to_vec()),
            vec!["not a sandpile-state file", "foreign"],
        ),
        (
            "old",
            write_state(r#"{"format":"sandpile-state","version":1,"dim":"2d"}"#.into()),
            vec!["old version 1 state file"],
        ),
        (
            "inconsistent",
            write_state(inconsistent.into_bytes()),
            vec!["inconsistent", "dynamics arrays"],
        ),
        (
            "chunk_truncated",
            Box::new(move |out: &Path| {
                let p = out.join(&c0);
                let b = std::fs::read(&p).unwrap();
                std::fs::write(&p, &b[..b.len() - 8]).unwrap();
            }),
            vec!["rows-000000.f64", "truncated"],
        ),
        (
            "chunk_corrupted",
            Box::new(move |out: &Path| {
                let p = out.join(&c1);
                let mut b = std::fs::read(&p).unwrap();
                b[3] ^= 0x40;
                std::fs::write(&p, &b).unwrap();
            }),
            vec!["rows-000001.f64", "corrupted"],
        ),
    ];
    for (name, damage, words) in &cases {
        let out = dir.join(name);
        copy_dir(&master, &out);
        damage(&out);
        let (code, _, err) = simulate(&cfg_path, &out, &state);
        assert_eq!(code, Some(2), "{name}: {err}");
        assert!(!err.contains("panicked"), "{name}: {err}");
        assert!(
            err.contains(CHECKPOINT_DIR),
            "{name}: the file is not named: {err}"
        );
        for w in words {
            assert!(err.contains(w), "{name}: `{w}` missing from: {err}");
        }
        assert!(
            out.join(CHECKPOINT_DIR).exists(),
            "{name}: checkpoint removed"
        );
    }

    // Another config: refused, naming the field.
    let other = dir.join("other.toml");
    std::fs::write(&other, CONFIG.replace("duration = 6", "duration = 7")).unwrap();
    let out = dir.join("other");
    copy_dir(&master, &out);
    let (code, _, err) = simulate(&other, &out, &state);
    assert_eq!(code, Some(2), "{err}");
    assert!(
        err.contains("different config") && err.contains("`duration`"),
        "{err}"
    );

    // The intact checkpoint resumes (its interval may change between attempts).
    let changed = dir.join("changed.toml");
    std::fs::write(
        &changed,
        CONFIG.replace("checkpoint_every = 2", "checkpoint_every = 1"),
    )
    .unwrap();
    let out = dir.join("intact");
    copy_dir(&master, &out);
    let (code, stdout, err) = simulate(&changed, &out, &state);
    assert_eq!(code, Some(0), "{err}");
    let summary: serde_json::Value = serde_json::from_str(&stdout).unwrap();
    assert_eq!(summary["resumed"], 1);
    let fresh = dir.join("fresh");
    let (code, _, err) = simulate(&cfg_path, &fresh, &state);
    assert_eq!(code, Some(0), "{err}");
    for f in ["observables.csv", "ke_map.csv"] {
        assert_eq!(
            std::fs::read(out.join(f)).unwrap(),
            std::fs::read(fresh.join(f)).unwrap(),
            "{f}"
        );
    }
    std::fs::remove_dir_all(&dir).unwrap();
}

/// A damaged cached pile (truncated, or one number edited in a well-formed way) is checked
/// against the sha256 recorded in it when it was written (issue 37): the mismatch is reported,
/// naming the file and both hashes, and the pile is rebuilt, never used; the rebuilt pile and the
/// run's data are the same as before, bit for bit.
#[test]
fn damaged_pile_cache_is_reported_and_rebuilt() {
    let dir = temp_dir("pile");
    let state = dir.join("state");
    let cfg_path = dir.join("c.toml");
    std::fs::write(&cfg_path, CONFIG).unwrap();
    let cfg = SceneConfig::load(&cfg_path).unwrap();
    let (code, _, err) = simulate(&cfg_path, &dir.join("a"), &state);
    assert_eq!(code, Some(0), "{err}");
    let pile = state.join(format!("{}.json", pile_key(&cfg)));
    let good = std::fs::read(&pile).unwrap();
    assert!(good.starts_with(b"sandpile-state v2 scene 2d sha256="));

    // Truncated.
    std::fs::write(&pile, &good[..good.len() - 1]).unwrap();
    let (code, _, err) = simulate(&cfg_path, &dir.join("b"), &state);
    assert_eq!(code, Some(0), "{err}");
    assert!(
        err.contains("truncated") && err.contains(&pile.display().to_string()),
        "{err}"
    );
    assert_eq!(
        std::fs::read(&pile).unwrap(),
        good,
        "the rebuilt pile differs"
    );

    // One digit of the body changed, the length kept: only the hash can tell.
    let text = String::from_utf8(good.clone()).unwrap();
    let body_start = text.find('\n').unwrap() + 1;
    let at = body_start
        + text[body_start..]
            .find(|c: char| c.is_ascii_digit() && c != '9')
            .unwrap();
    let mut edited = good.clone();
    edited[at] += 1;
    std::fs::write(&pile, &edited).unwrap();
    let (code, _, err) = simulate(&cfg_path, &dir.join("c"), &state);
    assert_eq!(code, Some(0), "{err}");
    assert!(
        err.contains("sha256") && err.contains("differs") && err.contains("making it again"),
        "{err}"
    );
    assert_eq!(
        std::fs::read(&pile).unwrap(),
        good,
        "the rebuilt pile differs"
    );
    for out in ["b", "c"] {
        assert_eq!(
            std::fs::read(dir.join("a/observables.csv")).unwrap(),
            std::fs::read(dir.join(out).join("observables.csv")).unwrap(),
            "{out}"
        );
    }
    std::fs::remove_dir_all(&dir).unwrap();
}
