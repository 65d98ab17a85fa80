//! Edge scenes (issue 8): an empty table, one grain, every grain falling off. Each runs to the end
//! with finite outputs and the numbers the scene implies.

use sandpile::dem::config::SceneConfig;
use sandpile::dem::dim::Linear;
use sandpile::simulate::run_2d;
use std::path::{Path, PathBuf};
use std::process::Command;

fn temp_dir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!(
        "sandpile-robust-edge-{name}-{}",
        std::process::id()
    ));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// `sandpile simulate` on `text` into `dir/out`: the summary.
fn simulate(dir: &Path, text: &str) -> serde_json::Value {
    let cfg = dir.join("c.toml");
    std::fs::write(&cfg, text).unwrap();
    let o = Command::new(env!("CARGO_BIN_EXE_sandpile"))
        .args(["simulate", cfg.to_str().unwrap()])
        .args(["--out", dir.join("out").to_str().unwrap()])
        .args(["--state-dir", dir.join("state").to_str().unwrap()])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    serde_json::from_slice(&o.stdout).unwrap()
}

/// The rows of a CSV written by the package (header skipped), as numbers.
fn rows(path: &Path) -> Vec<Vec<f64>> {
    std::fs::read_to_string(path)
        .unwrap()
        .lines()
        .skip(1)
        .map(|l| l.split(',').map(|v| v.parse::<f64>().unwrap()).collect())
        .collect()
}

/// An empty table (`fill_angle_deg = 0`) that is never fed: ten samples of zeros (no apex: x_top
/// = y_top = 0), an all-zero KE map, and a summary with no grains and no slope (`null`, not NaN).
#[test]
fn empty_table() {
    let dir = temp_dir("empty");
    let s = simulate(
        &dir,
        "width = 6\nduration = 10\nfeed_interval = 1e6\n[pile]\nfill_angle_deg = 0\n",
    );
    assert_eq!(s["grains"], 0);
    assert_eq!(s["fed"], 0);
    assert!(
        s["slope_left_deg"].is_null() && s["slope_right_deg"].is_null(),
        "{s}"
    );
    let obs = rows(&dir.join("out/observables.csv"));
    assert_eq!(obs.len(), 10);
    for r in &obs {
        assert!(r[1..].iter().all(|&v| v == 0.0), "{r:?}");
    }
    for r in rows(&dir.join("out/ke_map.csv")) {
        assert!(r[1..].iter().all(|&v| v == 0.0), "{r:?}");
    }
    std::fs::remove_dir_all(&dir).unwrap();
}

/// One grain fed at x = 0 onto an empty w = 4 table comes to rest in the groove between the two
/// middle table grains (centres x = -0.5, 0.5, y = 0, radius 1/2): by symmetry at x = 0 exactly,
/// and at a height of static equilibrium (plane geometry and Hooke's law): at most the rigid
/// height y0 = sqrt((1/2 + r)^2 - 1/4), and at least y0 lowered by the frictionless compression
/// (each contact carrying N = m g / (2 cos a), cos a = y0 / (1/2 + r), overlapping N / k_n, the
/// centre sinking by that over cos a); the tangential springs take part of the load, so it rests
/// in between. At rest, it is the apex and counts in neither flank.
#[test]
fn one_grain_rests_in_the_groove() {
    let dir = temp_dir("one");
    let cfg = SceneConfig::from_toml(
        "width = 4\nduration = 15\nfeed_interval = 10\nrelease_height = 2\n\
         [pile]\nfill_angle_deg = 0\n",
        Path::new("one.toml"),
    )
    .unwrap();
    let out = run_2d(&cfg, &dir).unwrap();
    assert_eq!(out.summary.fed, 1);
    let g = &out.grains;
    let mobile: Vec<usize> = (0..g.len()).filter(|&i| !g.is_fixed(i)).collect();
    assert_eq!(mobile.len(), 1);
    let i = mobile[0];
    let (r, m) = (g.r[i], g.m[i]);
    let reach = 0.5 + r;
    let y0 = (reach * reach - 0.25).sqrt();
    let cos_a = y0 / reach;
    let overlap = m / (2.0 * cos_a) / cfg.params().k_n;
    let y_rest = y0 - overlap / cos_a;
    assert_eq!(g.x[i].x, 0.0, "symmetry broken");
    let y = g.x[i].y;
    assert!(
        y >= y_rest - 1e-9 && y < y0,
        "y = {y}, not in [{y_rest}, {y0})"
    );
    assert!(g.v[i].norm() < 1e-6 && g.n_contacts[i] == 2);
    let last = out.series.n_rows() - 1;
    let col = |name: &str| out.series.values(name).unwrap()[last];
    assert_eq!(col("n_grains"), 1.0);
    assert_eq!(col("x_top"), 0.0);
    assert_eq!(col("y_top"), g.x[i].y);
    assert_eq!(col("k_l") + col("k_r"), 0.0);
    std::fs::remove_dir_all(&dir).unwrap();
}

/// Grains fed at the very edge of a w = 2 table (x_f = w/2 = 1, above the outer half of the right
/// table grain) all roll off and are removed: fed = removed + the few still falling, no apex is
/// ever held for long, the outputs are finite, and the slopes are not measurable (`null`).
#[test]
fn every_grain_falls_off() {
    let dir = temp_dir("off");
    let s = simulate(
        &dir,
        "width = 2\nduration = 30\nfeed_interval = 1\nrelease_height = 1\n\
         [feed]\nkind = \"point\"\nx = 1.0\n[pile]\nfill_angle_deg = 0\n",
    );
    let (fed, removed, grains) = (
        s["fed"].as_u64().unwrap(),
        s["removed"].as_u64().unwrap(),
        s["grains"].as_u64().unwrap(),
    );
    assert!(fed >= 10, "{s}");
    assert_eq!(fed, removed + grains, "{s}");
    assert!(grains <= 3, "grains stayed on the table: {s}");
    assert!(s["slope_left_deg"].is_null(), "{s}");
    let obs = rows(&dir.join("out/observables.csv"));
    assert_eq!(obs.len(), 30);
    assert!(obs.iter().all(|r| r.iter().all(|v| v.is_finite())));
    assert!(obs.iter().all(|r| r[7] <= 3.0), "a pile grew");
    std::fs::remove_dir_all(&dir).unwrap();
}
