//! Checkpoints (issue 8): a run killed with SIGKILL and started again with the same command
//! resumes and ends with the same bytes as a run that was never interrupted; a state captured
//! with its dynamics and restored continues bit-identically (2D with sleeping, random feed points
//! and waiting releases; 3D with its table wall), whether or not the saving run rebuilt its
//! neighbour list.

use sandpile::dem::config::SceneConfig;
use sandpile::dem::scene::{Scene, TableDim};
use sandpile::dem::state::SceneState;
use sandpile::dem::{D2, D3};
use sandpile::experiment::atomic::sha256_file;
use sandpile::simulate::{prepared_scene, CHECKPOINT_DIR};
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

fn temp_dir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("sandpile-robust-ck-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn simulate(cfg: &Path, out: &Path, state: &Path) -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_sandpile"));
    c.args([
        "simulate",
        cfg.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ])
    .args(["--state-dir", state.to_str().unwrap()]);
    c
}

fn hashes(out: &Path) -> Vec<String> {
    ["observables.csv", "ke_map.csv"]
        .iter()
        .map(|f| sha256_file(&out.join(f)).unwrap().0)
        .collect()
}

/// A w = 12 pile fed at random points with sleeping on (feeder RNG, removal, sleep states all in
/// play), 10 time units of warm-up and 300 sampled, checkpointed every 10. The run is killed
/// with SIGKILL once three sample chunks are on disk (mid-way), and the same command is run
/// again: it resumes (`resumed` = 1) and its observables.csv and ke_map.csv have the sha256 of
/// an uninterrupted run with checkpoints and of one without checkpoints.
#[test]
fn sigkill_mid_run_then_same_command_resumes_bit_identically() {
    let dir = temp_dir("sigkill");
    let state = dir.join("state");
    let base = "width = 12\nseed = 5\nwarmup = 10\nduration = 300\nsample_dt = 0.5\n\
                ke_bin_width = 2\n[feed]\nkind = \"uniform\"\n[sleep]\nenabled = true\n";
    let plain = dir.join("plain.toml");
    std::fs::write(&plain, base).unwrap();
    let ck = dir.join("ck.toml");
    std::fs::write(&ck, format!("checkpoint_every = 10\n{base}")).unwrap();

    let (out_plain, out_whole, out_killed) =
        (dir.join("plain"), dir.join("whole"), dir.join("killed"));
    for (cfg, out) in [(&plain, &out_plain), (&ck, &out_whole)] {
        let o = simulate(cfg, out, &state).output().unwrap();
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    }
    assert!(
        !out_whole.join(CHECKPOINT_DIR).exists(),
        "checkpoint left after completion"
    );

    let mut child = simulate(&ck, &out_killed, &state)
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let third_chunk = out_killed.join(CHECKPOINT_DIR).join("rows-000002.f64");
    let t0 = Instant::now();
    while !third_chunk.exists() {
        assert!(
            child.try_wait().unwrap().is_none(),
            "the run ended before it could be killed"
        );
        assert!(
            t0.elapsed() < Duration::from_secs(120),
            "no checkpoint written"
        );
        std::thread::sleep(Duration::from_millis(10));
    }
    child.kill().unwrap(); // SIGKILL
    let status = child.wait().unwrap();
    {
        use std::os::unix::process::ExitStatusExt;
        assert_eq!(status.signal(), Some(9), "{status:?}");
    }
    assert!(
        !out_killed.join("observables.csv").exists(),
        "killed before the end"
    );
    assert!(out_killed.join(CHECKPOINT_DIR).join("scene.state").exists());

    let o = simulate(&ck, &out_killed, &state).output().unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let summary: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(summary["resumed"], 1, "{summary}");
    assert!(!out_killed.join(CHECKPOINT_DIR).exists());

    let want = hashes(&out_plain);
    assert_eq!(hashes(&out_whole), want, "checkpoints changed the data");
    assert_eq!(hashes(&out_killed), want, "the resumed run differs");
    let rows = std::fs::read_to_string(out_killed.join("observables.csv")).unwrap();
    assert_eq!(rows.lines().count(), 1 + 600);
    std::fs::remove_dir_all(&dir).unwrap();
}

/// Runs `a` for `duration` in pieces of `piece`; at each piece's end captures it exactly and
/// restores the capture into a new scene that runs to the end too. Every resumed scene must end
/// with the same state file text as `a` (grains, contacts, forces, predicted velocities, sleep,
/// feeder, RNG, counters: everything). With `rebuild`, `a` rebuilds its neighbour list at each
/// capture, as a checkpointing run does; without, the claim that the list's build schedule does
/// not enter the arithmetic is tested.
fn resume_everywhere<D: TableDim>(
    cfg: &SceneConfig,
    cache: &Path,
    duration: f64,
    piece: f64,
    rebuild: bool,
) -> Scene<D> {
    let mut a = prepared_scene::<D>(cfg, cache).unwrap();
    let pieces = (duration / piece).round() as usize;
    let mut resumed: Vec<(usize, Scene<D>)> = Vec::new();
    for k in 0..pieces {
        for (from, s) in &mut resumed {
            if *from <= k {
                s.run(piece, piece, |_| {}).unwrap();
            }
        }
        a.run(piece, piece, |_| {}).unwrap();
        if rebuild {
            a.world.rebuild_neighbors();
        }
        if k + 1 < pieces {
            let text = SceneState::capture_exact(&a, cfg).to_text();
            let state = SceneState::<D>::from_text(text.as_bytes(), Path::new("mem")).unwrap();
            assert!(state.dynamics.is_some());
            resumed.push((k + 1, state.restore()));
        }
    }
    let want = SceneState::capture_exact(&a, cfg).to_text();
    for (from, s) in &resumed {
        let got = SceneState::capture_exact(s, cfg).to_text();
        assert!(
            got == want,
            "resumed at piece {from} of {pieces}: state differs"
        );
    }
    a
}

fn cfg(text: &str) -> SceneConfig {
    SceneConfig::from_toml(text, Path::new("test.toml")).unwrap()
}

/// 2D: fast feeding from low (T = 0.3, H = 1) at uniform random points, so releases wait for
/// their point (the pending point is state), sleeping on; resumed at 11 points.
#[test]
fn exact_state_resumes_bit_identically_2d() {
    let dir = temp_dir("exact2d");
    let c = cfg(
        "width = 10\nduration = 1\nseed = 9\nfeed_interval = 0.3\nrelease_height = 1\n\
                 [feed]\nkind = \"uniform\"\n[sleep]\nenabled = true\n",
    );
    let a = resume_everywhere::<D2>(&c, &dir, 12.0, 1.0, true);
    assert!(
        a.stats.delayed > 0,
        "no release waited: the pending point was not exercised"
    );
    assert!(a.world.sleep.slept > 0, "nobody slept");
    std::fs::remove_dir_all(&dir).unwrap();
}

/// 2D without rebuilding the saving run's neighbour list: still bit-identical.
#[test]
fn neighbour_list_schedule_does_not_enter_the_arithmetic() {
    let dir = temp_dir("schedule");
    let c = cfg("width = 10\nduration = 1\nseed = 4\nfeed_interval = 0.5\n");
    resume_everywhere::<D2>(&c, &dir, 8.0, 1.0, false);
    std::fs::remove_dir_all(&dir).unwrap();
}

/// 3D: the table wall and its contact histories, the rim, sleeping; resumed at 5 points.
#[test]
fn exact_state_resumes_bit_identically_3d() {
    let dir = temp_dir("exact3d");
    let c = cfg(
        "dim = 3\nwidth = 8\nduration = 1\nseed = 2\nrelease = \"above_table\"\n\
                 release_height = 6\nfeed_interval = 0.5\n[pile]\nfill_angle_deg = 25\n\
                 settle_max_time = 10\n[sleep]\nenabled = true\n",
    );
    let a = resume_everywhere::<D3>(&c, &dir, 6.0, 1.0, true);
    assert!(
        !a.world.wall_contacts().is_empty(),
        "no wall contact was exercised"
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

/// 2D with the grains reordered by cell every 700 steps (`sort_steps`; a piece is ~4900 steps,
/// so sorts fall inside pieces and the saved slot order is a sorted one): resumed at 7 points,
/// every resumed run ends with the same bytes.
#[test]
fn exact_state_resumes_bit_identically_with_cell_sort() {
    let dir = temp_dir("exactsort");
    let c = cfg("width = 10\nduration = 1\nseed = 9\nfeed_interval = 0.3\nsort_steps = 700\n");
    let a = resume_everywhere::<D2>(&c, &dir, 8.0, 1.0, false);
    assert_eq!(a.world.sort_every, 700);
}
