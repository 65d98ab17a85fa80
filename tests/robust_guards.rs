//! Run-time guards (issue 8): a blow-up stops the run with exit code 3 and a diagnostic (grains,
//! time, overlap, speed, dt, and the dt that would resolve it), no NaN reaches any file, and the
//! last good checkpoint stays and resumes to the same stop.

use sandpile::dem::dim::{Dim, Linear, Vec2};
use sandpile::dem::integrate::{World, MAX_OVERLAP_FRACTION};
use sandpile::dem::state::decode;
use sandpile::dem::{ContactParams, DemError, D2, D3};
use sandpile::simulate::{CHECKPOINT_DIR, CHECKPOINT_STATE, KIND_CHECKPOINT};
use std::path::{Path, PathBuf};
use std::process::Command;

fn temp_dir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!(
        "sandpile-robust-guard-{name}-{}",
        std::process::id()
    ));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// Runs `sandpile simulate` on `text`; returns (exit code, stderr).
fn simulate(dir: &Path, name: &str, text: &str) -> (Option<i32>, String) {
    let cfg = dir.join(format!("{name}.toml"));
    std::fs::write(&cfg, text).unwrap();
    let o = Command::new(env!("CARGO_BIN_EXE_sandpile"))
        .args(["simulate", cfg.to_str().unwrap()])
        .args(["--out", dir.join(name).to_str().unwrap()])
        .args(["--state-dir", dir.join("state").to_str().unwrap()])
        .output()
        .unwrap();
    (
        o.status.code(),
        String::from_utf8_lossy(&o.stderr).into_owned(),
    )
}

/// Every file under `dir`, recursively.
fn files(dir: &Path) -> Vec<PathBuf> {
    let mut out = Vec::new();
    if let Ok(rd) = std::fs::read_dir(dir) {
        for e in rd.flatten() {
            let p = e.path();
            if p.is_dir() {
                out.extend(files(&p));
            } else {
                out.push(p);
            }
        }
    }
    out
}

/// No text file holds a NaN or infinity, no f64 chunk a non-finite value.
fn assert_no_nan(dir: &Path) {
    for f in files(dir) {
        let bytes = std::fs::read(&f).unwrap();
        if f.extension().is_some_and(|e| e == "f64") {
            for c in bytes.chunks_exact(8) {
                let v = f64::from_le_bytes(c.try_into().unwrap());
                assert!(v.is_finite(), "{} holds {v}", f.display());
            }
        } else {
            let text = String::from_utf8_lossy(&bytes).to_lowercase();
            for bad in ["nan", "inf"] {
                assert!(!text.contains(bad), "{} holds `{bad}`", f.display());
            }
        }
    }
}

/// dt ten times the stability limit (t_c/5 = 2.03e-3 for the 2D set; forced past the config
/// check with `unchecked_dt`): the pile blows up while it settles; exit 3, the diagnostic names
/// grains, overlap, speed, the dt and the dt that would resolve it (the default t_c/50), nothing
/// is written and no NaN appears anywhere. Without `unchecked_dt` the same dt is refused (exit 2).
#[test]
fn forced_blow_up_stops_with_exit_3_and_a_diagnostic() {
    let dir = temp_dir("blowup");
    let cfg = "width = 12\nduration = 20\nsample_dt = 0.5\ndt = 0.0203\ncheckpoint_every = 1\n";
    let (code, err) = simulate(&dir, "refused", cfg);
    assert_eq!(code, Some(2), "{err}");
    assert!(
        err.contains("`dt` = 0.0203") && err.contains("0 < dt <= 2.032e-3"),
        "{err}"
    );

    let (code, err) = simulate(&dir, "blown", &format!("unchecked_dt = true\n{cfg}"));
    assert_eq!(code, Some(3), "{err}");
    assert!(!err.contains("panicked"), "{err}");
    for part in [
        "simulation stopped at t = ",
        "grain",
        "dt = 2.0000e-2",
        "a dt <= 2.03",
    ] {
        assert!(err.contains(part), "diagnostic lacks `{part}`: {err}");
    }
    assert!(
        err.contains("overlap by") || err.contains("non-finite"),
        "{err}"
    );
    assert!(err.contains("speed") || err.contains("v = "), "{err}");
    assert!(!dir.join("blown/observables.csv").exists());
    assert_no_nan(&dir);
    std::fs::remove_dir_all(&dir).unwrap();
}

/// Soft contacts (k_n = 100, little damping) with a fine dt: a grain fed from H = 20 sinks more
/// than half a radius into the pile at about t = 8. The run stops with exit 3 after writing
/// checkpoints every time unit; the last one stays, holds only finite numbers, and the same
/// command resumes from it and stops at the same time with the same diagnostic.
#[test]
fn mid_run_guard_keeps_the_last_good_checkpoint() {
    let dir = temp_dir("midrun");
    let cfg = "width = 12\nduration = 30\nsample_dt = 0.5\ndt = 3e-4\ncheckpoint_every = 1\n\
               [contact]\nk_n = 100\neta_n = 1\nk_t = 20\neta_t = 0\nmu = 0.5\n";
    let (code, first) = simulate(&dir, "soft", cfg);
    assert_eq!(code, Some(3), "{first}");
    assert!(
        first.contains("overlap by") && first.contains("limit 50%"),
        "{first}"
    );
    assert!(
        first.contains("too fast for the contact stiffness k_n = 100"),
        "{first}"
    );
    let ck = dir.join("soft").join(CHECKPOINT_DIR);
    let bytes = std::fs::read(ck.join(CHECKPOINT_STATE)).unwrap();
    let body = decode(&bytes, KIND_CHECKPOINT, "2d", Path::new("ck")).unwrap();
    assert!(body.contains("\"phase\":\"sampling\""));
    assert!(!dir.join("soft/observables.csv").exists());
    assert_no_nan(&dir);
    let (code, again) = simulate(&dir, "soft", cfg);
    assert_eq!(code, Some(3), "{again}");
    assert_eq!(again, first, "the resumed run stopped elsewhere");
    std::fs::remove_dir_all(&dir).unwrap();
}

/// The guard itself: two grains pushed 0.7 d into each other (140% of the radius) are caught,
/// naming both ids and the limit; a NaN velocity is caught as non-finite; a resting pair is not.
#[test]
fn guard_catches_deep_overlap_and_nan() {
    let p = ContactParams::PAPER_2D;
    let mut w: World<D2> = World::new(p, 1e-4, false);
    w.add_grain(Vec2::new(0.0, 0.0), Vec2::zero(), 1.0, false);
    w.add_grain(Vec2::new(0.99, 0.0), Vec2::zero(), 1.0, false);
    w.step();
    assert!(w.check_guards().is_ok());
    let mut w: World<D2> = World::new(p, 1e-4, false);
    w.add_grain(Vec2::new(0.0, 0.0), Vec2::zero(), 1.0, false);
    w.add_grain(Vec2::new(0.3, 0.0), Vec2::zero(), 1.0, false);
    w.step();
    let msg = match w.check_guards() {
        Err(DemError::Unstable { message, .. }) => message,
        other => panic!("{other:?}"),
    };
    let limit = format!("limit {:.0}%", 100.0 * MAX_OVERLAP_FRACTION);
    assert!(
        msg.contains("grains 0 and 1") && msg.contains(&limit),
        "{msg}"
    );
    let mut w: World<D2> = World::new(p, 1e-4, true);
    w.add_grain(Vec2::new(0.0, 5.0), Vec2::new(f64::NAN, 0.0), 1.0, false);
    let msg = w.check_guards().unwrap_err().to_string();
    assert!(msg.contains("grain 0 has a non-finite"), "{msg}");
}

/// The guard's limit is exact: a pair overlapping just over [`MAX_OVERLAP_FRACTION`] of the
/// radius is caught, one just under it is not (the scan's cheap first test, without square roots,
/// must never pass over a pair that the exact one reports), in 2D and 3D.
#[test]
fn guard_limit_is_sharp() {
    fn overlapped<D: Dim>(p: ContactParams, frac: f64) -> Result<(), DemError> {
        let mut w: World<D> = World::new(p, 1e-5, false);
        let at = |x: f64| D::from_slice(&[x, 0.0, 0.0][..D::D]);
        w.add_grain(at(0.0), D::Vector::zero(), 1.0, false);
        w.add_grain(at(0.3), D::Vector::zero(), 1.0, false);
        w.step();
        // Placed after the step, which marked the pair touching: overlap = frac x radius 0.5.
        w.grains.x[1] = at(1.0 - frac * 0.5);
        w.check_guards()
    }
    for frac in [0.45, 0.49, 0.4999, 0.5001, 0.51, 0.6] {
        let over = frac > MAX_OVERLAP_FRACTION;
        let caught_2d = overlapped::<D2>(ContactParams::PAPER_2D, frac).is_err();
        let caught_3d = overlapped::<D3>(ContactParams::PAPER_3D, frac).is_err();
        assert_eq!(
            (caught_2d, caught_3d),
            (over, over),
            "overlap {frac} of the radius"
        );
    }
}
