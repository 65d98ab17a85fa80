//! Reliability when runs share a machine, a cache goes bad, a scheduler stops a job or the disk
//! fills (issue 37), each through the real `sandpile` binary:
//! - three concurrent `run --with-deps` sharing a dependency all succeed, with the fingerprints of
//!   a lone run (the output directory lock);
//! - a task cache edited in a well-formed way is reported, naming the file and both hashes, and
//!   recomputed (its receipt), never reused;
//! - SIGTERM mid-task checkpoints and exits 143 within seconds; the same command resumes with the
//!   bits of an uninterrupted run;
//! - a full file system fails the run with exit 1 naming the path, leaves the outputs written
//!   before intact, and the same command resumes once there is room;
//! - and, for a batch job's log, progress lines with an ETA (issue 35).

use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};
use std::time::{Duration, Instant};

use sandpile::experiment::receipt::read_receipt;
use sandpile::experiment::{verify, Manifest};

fn temp_dir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("sandpile-reliab-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// `sandpile run NAME --profile ci --out ROOT/ci/NAME` with the prepared piles in `state`.
fn run_cmd(name: &str, root: &Path, state: &Path, extra: &[&str]) -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_sandpile"));
    c.args(["run", name, "--profile", "ci", "--no-progress"])
        .arg("--out")
        .arg(root.join("ci").join(name))
        .args(extra)
        .env("SANDPILE_STATE_DIR", state)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped());
    c
}

fn ok(o: &Output) -> String {
    let err = String::from_utf8_lossy(&o.stderr).into_owned();
    assert!(o.status.success(), "exit {:?}: {err}", o.status.code());
    err
}

fn fingerprint(root: &Path, name: &str) -> String {
    let dir = root.join("ci").join(name);
    assert!(
        verify(&dir).unwrap().ok,
        "{} does not verify",
        dir.display()
    );
    Manifest::read(&dir).unwrap().content_fingerprint()
}

/// Every task cache under `dir/tasks` has the hash its receipt records; no temporary file is left.
fn caches_match_receipts(dir: &Path) -> usize {
    let mut n = 0;
    let tasks = dir.join("tasks");
    let Ok(entries) = std::fs::read_dir(&tasks) else {
        return 0;
    };
    for e in entries {
        let p = e.unwrap().path();
        let name = p.file_name().unwrap().to_string_lossy().into_owned();
        assert!(
            !name.contains(".sandpile-tmp-"),
            "temporary file left: {name}"
        );
        if name.ends_with(".csv") || name.ends_with(".csv.gz") {
            let r = read_receipt(&p).unwrap_or_else(|| panic!("no receipt for {name}"));
            let (sha, bytes) = sandpile::experiment::atomic::sha256_file(&p).unwrap();
            assert_eq!(
                (sha, bytes),
                (r.sha256, r.bytes),
                "{name} differs from its receipt"
            );
            n += 1;
        }
    }
    n
}

/// Three runs at once into one reports directory, `fig3 --with-deps` twice and `fig5
/// --with-deps`, all needing `fig04_spectra` (which none has run yet): all succeed, and every
/// experiment's content fingerprint is that of a lone run, in each of three rounds. Without the
/// lock, a second run of fig04 deleted the task caches and stamp under the first
/// (`cache-stamp.json: No such file`; 6 of 7 rounds failed so before the lock).
#[test]
fn concurrent_runs_sharing_a_dependency_all_succeed() {
    let dir = temp_dir("concurrent");
    let state = dir.join("state");
    let lone = dir.join("lone");
    for name in ["fig03_apex_series", "fig05_alpha_vs_interval"] {
        ok(&run_cmd(name, &lone, &state, &["--with-deps"])
            .output()
            .unwrap());
    }
    // Three rounds: the race the lock prevents did not show in every round before it.
    for round in 0..3 {
        let shared = dir.join(format!("shared{round}"));
        let children: Vec<_> = [
            "fig03_apex_series",
            "fig05_alpha_vs_interval",
            "fig03_apex_series",
        ]
        .iter()
        .map(|name| {
            run_cmd(name, &shared, &state, &["--with-deps"])
                .spawn()
                .unwrap()
        })
        .collect();
        for c in children {
            ok(&c.wait_with_output().unwrap());
        }
        for name in [
            "fig04_spectra",
            "fig03_apex_series",
            "fig05_alpha_vs_interval",
        ] {
            assert_eq!(
                fingerprint(&shared, name),
                fingerprint(&lone, name),
                "{name}, round {round}"
            );
        }
    }
    std::fs::remove_dir_all(&dir).unwrap();
}

/// One number of a cached task edited, the file still well-formed: the next run reports the
/// cache (file, found and recorded sha256) and recomputes the task; the cache and the run's
/// fingerprint are then those of the first run. A cache whose receipt is gone is checked against
/// the previous manifest instead.
#[test]
fn an_edited_task_cache_is_recomputed_not_reused() {
    let dir = temp_dir("tamper");
    let state = dir.join("state");
    let name = "fig04_spectra";
    ok(&run_cmd(name, &dir, &state, &[]).output().unwrap());
    let before = fingerprint(&dir, name);
    let cache = dir
        .join("ci")
        .join(name)
        .join("tasks")
        .join("central__rep=0.csv");
    let good = std::fs::read_to_string(&cache).unwrap();
    // The last digit of the first number on the third line, changed by one.
    let line_start = good.match_indices('\n').nth(1).unwrap().0 + 1;
    let field_end = line_start + good[line_start..].find([',', '\n']).unwrap();
    let at = good[..field_end]
        .rfind(|c: char| c.is_ascii_digit())
        .unwrap();
    let mut edited = good.clone().into_bytes();
    edited[at] = if edited[at] == b'9' {
        b'8'
    } else {
        edited[at] + 1
    };
    std::fs::write(&cache, &edited).unwrap();

    let err = ok(&run_cmd(name, &dir, &state, &[]).output().unwrap());
    assert!(
        err.contains("recomputing task `central/rep=0`")
            && err.contains("central__rep=0.csv has sha256")
            && err.contains("its receipt records"),
        "{err}"
    );
    assert_eq!(std::fs::read_to_string(&cache).unwrap(), good);
    assert_eq!(fingerprint(&dir, name), before);
    let m = Manifest::read(&dir.join("ci").join(name)).unwrap();
    assert_eq!((m.tasks_cached, m.tasks_computed), (1, 1));

    // Without the receipt, the previous manifest's record catches the same edit.
    std::fs::write(&cache, &edited).unwrap();
    let receipt = sandpile::experiment::receipt::receipt_path(&cache);
    std::fs::remove_file(&receipt).unwrap();
    let err = ok(&run_cmd(name, &dir, &state, &[]).output().unwrap());
    // (The previous manifest's hash became the cache's receipt before the manifest went.)
    assert!(
        err.contains("recomputing task `central/rep=0`") && err.contains("records"),
        "{err}"
    );
    assert_eq!(std::fs::read_to_string(&cache).unwrap(), good);
    assert_eq!(fingerprint(&dir, name), before);
    assert_eq!(caches_match_receipts(&dir.join("ci").join(name)), 2);

    // A receipt that cannot be read counts as a mismatch, not as no receipt.
    std::fs::write(&receipt, "{ not json").unwrap();
    let err = ok(&run_cmd(name, &dir, &state, &[]).output().unwrap());
    assert!(
        err.contains("receipt") && err.contains("unreadable"),
        "{err}"
    );
    assert_eq!(fingerprint(&dir, name), before);
    std::fs::remove_dir_all(&dir).unwrap();
}

/// Fig. 4's ci profile with longer series (1024 time units a replica), in its own experiments
/// folder, so that a task is still running when the signal comes.
fn long_fig04(dir: &Path) -> PathBuf {
    let exps = dir.join("experiments");
    std::fs::create_dir_all(&exps).unwrap();
    let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("experiments/fig04_spectra.toml");
    let text = std::fs::read_to_string(src).unwrap();
    let ci = text.find("[ci]").unwrap();
    let end = ci + text[ci..].find("\n[quick]").unwrap();
    let section = text[ci..end].replace("duration = 128.0", "duration = 1024.0");
    assert!(
        section.contains("duration = 1024.0"),
        "fig04's [ci] changed"
    );
    let text = format!("{}{section}{}", &text[..ci], &text[end..]);
    std::fs::write(exps.join("fig04_spectra.toml"), text).unwrap();
    exps
}

/// SIGTERM (what Slurm sends at the wall-time limit) once a task has checkpointed: the run
/// writes a checkpoint of every running task, exits 143 within a few seconds, and the same
/// command resumes (no task from scratch) to the fingerprint of an uninterrupted run.
#[test]
fn sigterm_checkpoints_exits_143_and_the_same_command_resumes_bit_identically() {
    let dir = temp_dir("sigterm");
    let state = dir.join("state");
    let exps = long_fig04(&dir);
    let name = "fig04_spectra";
    let cmd = |root: &Path| {
        let mut c = run_cmd(name, root, &state, &[]);
        c.env("SANDPILE_EXPERIMENTS_DIR", &exps);
        c
    };
    let whole = dir.join("whole");
    ok(&cmd(&whole).output().unwrap());

    let stopped = dir.join("stopped");
    let mut child = cmd(&stopped).spawn().unwrap();
    let ck = stopped
        .join("ci")
        .join(name)
        .join("tasks")
        .join("central__rep=0.resume")
        .join("checkpoint")
        .join("scene.state");
    let t0 = Instant::now();
    while !ck.exists() {
        assert!(
            child.try_wait().unwrap().is_none(),
            "the run ended before the signal"
        );
        assert!(
            t0.elapsed() < Duration::from_secs(120),
            "no checkpoint appeared"
        );
        std::thread::sleep(Duration::from_millis(20));
    }
    let first = std::fs::read(&ck).unwrap();
    let sent = Instant::now();
    let kill = Command::new("kill")
        .args(["-TERM", &child.id().to_string()])
        .status()
        .unwrap();
    assert!(kill.success());
    let out = child.wait_with_output().unwrap();
    let took = sent.elapsed();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(143), "{err}");
    assert!(took < Duration::from_secs(20), "took {took:?} to stop");
    assert!(err.contains("stopped by signal 15"), "{err}");
    assert!(
        err.contains("task `central/rep=0`: pile run: stopped by signal 15 at t = ")
            && err.contains("after writing a checkpoint"),
        "the stop wrote no checkpoint of its own: {err}"
    );
    assert!(ck.exists(), "no checkpoint after the stop");
    assert_ne!(
        std::fs::read(&ck).unwrap(),
        first,
        "the stop wrote no checkpoint of its own"
    );
    assert!(!stopped.join("ci").join(name).join("manifest.json").exists());

    ok(&cmd(&stopped).output().unwrap());
    assert_eq!(fingerprint(&stopped, name), fingerprint(&whole, name));
    std::fs::remove_dir_all(&dir).unwrap();
}

/// A file system that fills during `fig5 --with-deps`: a tmpfs of 128 KiB (as root; else a
/// per-file size limit, RLIMIT_FSIZE, with SIGXFSZ ignored, which fails writes the same way).
/// The run exits 1 naming the file it could not write; what was written before (fig04's
/// complete run, fig05's finished task caches) is intact and no temporary file is left; with
/// room again the same command completes with the fingerprints of a lone run.
#[test]
fn a_full_disk_fails_cleanly_and_the_run_resumes_when_there_is_room() {
    let dir = temp_dir("full");
    let state = dir.join("state");
    let lone = dir.join("lone");
    let name = "fig05_alpha_vs_interval";
    ok(&run_cmd(name, &lone, &state, &["--with-deps"])
        .output()
        .unwrap());

    let small = dir.join("small");
    std::fs::create_dir_all(&small).unwrap();
    let mounted = Command::new("mount")
        .args(["-t", "tmpfs", "-o", "size=128k", "tmpfs"])
        .arg(&small)
        .stderr(Stdio::null())
        .status()
        .is_ok_and(|s| s.success());
    let out = if mounted {
        run_cmd(name, &small, &state, &["--with-deps"])
            .output()
            .unwrap()
    } else {
        eprintln!("cannot mount a tmpfs here: limiting the file size instead");
        let cmd = run_cmd(name, &small, &state, &["--with-deps"]);
        let mut sh = Command::new("sh");
        sh.arg("-c")
            .arg("trap '' XFSZ; ulimit -f 24; exec \"$0\" \"$@\"")
            .arg(cmd.get_program())
            .args(cmd.get_args())
            .env("SANDPILE_STATE_DIR", &state)
            .stdout(Stdio::piped())
            .stderr(Stdio::piped());
        sh.output().unwrap()
    };
    let err = String::from_utf8_lossy(&out.stderr).into_owned();
    let result = std::panic::catch_unwind(|| {
        assert_eq!(out.status.code(), Some(1), "{err}");
        assert!(
            err.contains(&small.display().to_string())
                && (err.contains("No space left") || err.contains("File too large")),
            "{err}"
        );
        if mounted {
            let fig04 = small.join("ci").join("fig04_spectra");
            assert!(
                verify(&fig04).unwrap().ok,
                "fig04's complete run was damaged"
            );
        }
        let n04 = caches_match_receipts(&small.join("ci").join("fig04_spectra"));
        if mounted {
            assert_eq!(n04, 2, "fig04's task caches");
        }
        caches_match_receipts(&small.join("ci").join(name));
        assert!(!small.join("ci").join(name).join("manifest.json").exists());
    });
    // Room again: the same command completes.
    let copy = dir.join("copy");
    let cp = Command::new("cp")
        .arg("-a")
        .arg(&small)
        .arg(&copy)
        .status()
        .unwrap();
    if mounted {
        let _ = Command::new("umount").arg(&small).status();
    }
    result.unwrap();
    assert!(cp.success());
    ok(&run_cmd(name, &copy, &state, &["--with-deps"])
        .output()
        .unwrap());
    for n in ["fig04_spectra", name] {
        assert_eq!(fingerprint(&copy, n), fingerprint(&lone, n), "{n}");
    }
    std::fs::remove_dir_all(&dir).unwrap();
}

/// A batch run (stderr to a pipe, not a terminal) prints a progress line per running task every
/// few seconds, with its simulated time done of the total, its rate and an ETA; `--quiet` none.
#[test]
fn a_batch_run_logs_progress_lines_with_an_eta() {
    let dir = temp_dir("progress");
    let state = dir.join("state");
    let exps = long_fig04(&dir);
    let name = "fig04_spectra";
    let mut c = Command::new(env!("CARGO_BIN_EXE_sandpile"));
    c.args(["run", name, "--profile", "ci"])
        .arg("--out")
        .arg(dir.join("a"))
        .env("SANDPILE_STATE_DIR", &state)
        .env("SANDPILE_EXPERIMENTS_DIR", &exps)
        .env("SANDPILE_PROGRESS_EVERY", "0.5");
    let err = ok(&c.output().unwrap());
    let lines: Vec<&str> = err
        .lines()
        .filter(|l| l.starts_with("[fig04_spectra] ") && l.contains(" tasks done; "))
        .collect();
    assert!(lines.len() >= 2, "{err}");
    let sampling = lines
        .iter()
        .find(|l| l.contains("central/rep=") && l.contains(" sampling ") && l.contains("/1044 ("))
        .unwrap_or_else(|| panic!("no sampling line: {err}"));
    assert!(sampling.contains(" per s, ETA "), "{sampling}");

    let mut q = Command::new(env!("CARGO_BIN_EXE_sandpile"));
    q.args(["run", name, "--profile", "ci", "--quiet", "--fresh"])
        .arg("--out")
        .arg(dir.join("b"))
        .env("SANDPILE_STATE_DIR", &state)
        .env("SANDPILE_EXPERIMENTS_DIR", &exps)
        .env("SANDPILE_PROGRESS_EVERY", "0.5");
    let err = ok(&q.output().unwrap());
    assert!(!err.contains("tasks done;"), "{err}");
    std::fs::remove_dir_all(&dir).unwrap();
}
