//! The 3D scene from the user's side (issue 5): the commented example config
//! `experiments/scene3d.toml` is the paper's 3D scene, and `sandpile simulate` runs a 3D config
//! end to end, writing the 3D observables (eq. 7's theta, the apex azimuth phi).

use sandpile::dem::config::{Release, SceneConfig};
use sandpile::dem::contact::ContactParams;
use std::f64::consts::PI;
use std::path::Path;
use std::process::Command;

fn temp_dir(name: &str) -> std::path::PathBuf {
    let d = std::env::temp_dir().join(format!("sandpile-scene3d-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// `experiments/scene3d.toml` parses, validates, and is the paper's 3D setting (`docs/model.md`, Units
/// and scene; Parameters): w = 30, H = 30 above the table, T = 2, the 3D contact constants (k_n = 1e4,
/// eta_n = 140, k_t = 2500, eta_t = 72, mu = 0.2), and the default dt resolves the shortest
/// collision (two free 0.8 d grains, t_c = 8.99e-3) 50 times: dt = 1.799e-4.
#[test]
fn example_config_is_the_papers_3d_scene() {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("experiments/scene3d.toml");
    let cfg = SceneConfig::load(&path).unwrap();
    cfg.validate().unwrap();
    assert_eq!(cfg.dim, 3);
    assert_eq!(
        (cfg.width, cfg.release_height, cfg.feed_interval),
        (30.0, 30.0, 2.0)
    );
    assert_eq!(cfg.release, Release::AboveTable);
    assert_eq!(cfg.params(), ContactParams::PAPER_3D);
    let p = ContactParams::PAPER_3D;
    assert_eq!(
        (p.k_n, p.eta_n, p.k_t, p.eta_t, p.mu),
        (1.0e4, 1.4e2, 2.5e3, 7.2e1, 0.2)
    );
    assert!(
        (cfg.time_step() / 1.799e-4 - 1.0).abs() < 1e-3,
        "{}",
        cfg.time_step()
    );
}

/// `sandpile simulate` on a small 3D table (w = 6, fed at T = 1 from H = 6 above the table)
/// writes the 3D columns with units; every sample has phi and theta in [-pi, pi] (atan2;
/// `docs/model.md`, Apex and Avalanche direction theta (eq. 7)), n_table <= n_grains, and the apex above the table; the fed grains arrive (the count
/// grows by about duration / T, less what leaves the table).
#[test]
fn simulate_runs_a_3d_scene() {
    let dir = temp_dir("sim");
    let cfg = dir.join("s.toml");
    std::fs::write(
        &cfg,
        "dim = 3\nwidth = 6\nrelease_height = 6\nfeed_interval = 1\nrelease = \"above_table\"\n\
         warmup = 1\nduration = 8\nsample_dt = 0.5\nseed = 5\n\
         [pile]\nfill_angle_deg = 25\nsettle_max_time = 5\n",
    )
    .unwrap();
    let out = dir.join("out");
    let run = Command::new(env!("CARGO_BIN_EXE_sandpile"))
        .args([
            "simulate",
            cfg.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
            "--state-dir",
            dir.join("state").to_str().unwrap(),
        ])
        .output()
        .unwrap();
    assert!(
        run.status.success(),
        "{}",
        String::from_utf8_lossy(&run.stderr)
    );
    let csv = std::fs::read_to_string(out.join("observables.csv")).unwrap();
    let mut lines = csv.lines();
    assert_eq!(
        lines.next().unwrap(),
        "t [sqrt(d/g)],x_top [d],y_top [d],z_top [d],phi [rad],p_1 [m sqrt(g d)],\
         p_2 [m sqrt(g d)],theta [rad],n_table [1],n_grains [1]"
    );
    let rows: Vec<Vec<f64>> = lines
        .map(|l| l.split(',').map(|v| v.parse().unwrap()).collect())
        .collect();
    assert_eq!(rows.len(), 16);
    for r in &rows {
        assert!(r.iter().all(|v| v.is_finite()), "{r:?}");
        let (z_top, phi, theta, n_table, n_grains) = (r[3], r[4], r[7], r[8], r[9]);
        assert!((-PI..=PI).contains(&phi) && (-PI..=PI).contains(&theta));
        assert!(n_table <= n_grains && n_table > 0.0);
        assert!(z_top > 0.0);
    }
    let (first, last) = (rows[0][9], rows[rows.len() - 1][9]);
    assert!(last > first, "no fed grain arrived: {first} -> {last}");
    assert!(last - first <= 9.0, "{first} -> {last}");
    assert!(out.join("summary.json").exists());
}
