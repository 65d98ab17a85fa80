//! Trajectories of `sandpile simulate` (`dump_every`, docs/trajectories.md): tiny 2D and 3D scenes
//! write a multi-frame extended XYZ file and one legacy VTK file per frame; both are read back
//! field by field (count line, `Lattice`, `Properties`, `Time` per frame, the VTK header, points
//! and `height`, which is y in 2D), and, when python3 with ASE is installed, by ASE's own extxyz
//! reader. A run killed with SIGKILL and resumed writes the trajectory of one never stopped. Bad
//! `dump_every` values are refused naming the file, the field, the value and the range. Also the
//! command-line fixes that came with it: `spectrum` on a missing file exits 1, `collide --help`
//! states the time step the code uses, and a missing dependency suggests what fixes it.

use sandpile::dem::config::{OutputConfig, SceneConfig};
use sandpile::experiment::atomic::sha256_file;
use sandpile::experiment::{ExperimentError, Table};
use sandpile::observe::dump::{SPECIES_FIXED, SPECIES_MOBILE, XYZ_PROPERTIES_WITH_ID};
use sandpile::simulate::{
    run_in_dir, run_in_dir_with, vtk_frame_name, CHECKPOINT_DIR, TRAJECTORY_PARTIAL,
    TRAJECTORY_SERIES, TRAJECTORY_VTK_DIR, TRAJECTORY_XYZ,
};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

fn temp_dir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("sandpile-dump-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn parse(text: &str) -> (SceneConfig, OutputConfig) {
    SceneConfig::from_toml_with_output(text, Path::new("scene.toml")).unwrap()
}

/// One frame of an extended XYZ file: the count line's number, the comment line's key=value
/// pairs (quotes removed) and the grain lines split on spaces.
struct XyzFrame {
    count: usize,
    info: BTreeMap<String, String>,
    rows: Vec<Vec<String>>,
}

impl XyzFrame {
    fn lattice(&self) -> Vec<f64> {
        numbers(&self.info["Lattice"])
    }
    fn origin(&self) -> Vec<f64> {
        numbers(&self.info["Origin"])
    }
    fn time(&self) -> f64 {
        self.info["Time"].parse().unwrap()
    }
    /// Column `k` (0-based, over the split line) of every grain as f64.
    fn column(&self, k: usize) -> Vec<f64> {
        self.rows.iter().map(|r| r[k].parse().unwrap()).collect()
    }
}

fn numbers(s: &str) -> Vec<f64> {
    s.split_whitespace().map(|x| x.parse().unwrap()).collect()
}

/// `key=value` and `key="a b c"` pairs of an extended XYZ comment line.
fn key_values(line: &str) -> BTreeMap<String, String> {
    let mut out = BTreeMap::new();
    let mut rest = line.trim();
    while !rest.is_empty() {
        let (key, after) = rest.split_once('=').expect("key=value");
        let (value, next) = if let Some(q) = after.strip_prefix('"') {
            let end = q.find('"').expect("closing quote");
            (&q[..end], &q[end + 1..])
        } else {
            let end = after.find(' ').unwrap_or(after.len());
            (&after[..end], &after[end..])
        };
        assert!(
            out.insert(key.trim().to_string(), value.to_string())
                .is_none(),
            "{key} twice in {line}"
        );
        rest = next.trim_start();
    }
    out
}

/// Every frame of the extended XYZ text: a count line, a comment line, that many grain lines,
/// and nothing else.
fn xyz_frames(text: &str) -> Vec<XyzFrame> {
    let mut lines = text.lines();
    let mut frames = Vec::new();
    while let Some(count) = lines.next() {
        let count: usize = count.trim().parse().expect("a count line");
        let info = key_values(lines.next().expect("a comment line"));
        let rows: Vec<Vec<String>> = (0..count)
            .map(|_| {
                lines
                    .next()
                    .expect("a grain line")
                    .split(' ')
                    .map(str::to_string)
                    .collect()
            })
            .collect();
        frames.push(XyzFrame { count, info, rows });
    }
    frames
}

/// The sections of a legacy VTK polydata file written by the dump: header, field data, points,
/// and each named point-data array.
struct Vtk {
    header: Vec<String>,
    time: Option<f64>,
    points: Vec<[f64; 3]>,
    arrays: BTreeMap<String, Vec<f64>>,
    velocity: Vec<[f64; 3]>,
}

fn read_vtk(path: &Path) -> Vtk {
    let text = std::fs::read_to_string(path).unwrap();
    let lines: Vec<&str> = text.lines().collect();
    let header: Vec<String> = lines[..4].iter().map(|l| l.to_string()).collect();
    let mut k = 4;
    let mut time = None;
    if lines[k].starts_with("FIELD") {
        assert_eq!(lines[k], "FIELD FieldData 1");
        assert_eq!(lines[k + 1], "TIME 1 1 double");
        time = Some(lines[k + 2].parse().unwrap());
        k += 3;
    }
    let n: usize = lines[k]
        .strip_prefix("POINTS ")
        .and_then(|r| r.strip_suffix(" double"))
        .expect("POINTS n double")
        .parse()
        .unwrap();
    let triple = |l: &str| -> [f64; 3] {
        let v = numbers(l);
        assert_eq!(v.len(), 3, "{l}");
        [v[0], v[1], v[2]]
    };
    let points: Vec<[f64; 3]> = lines[k + 1..k + 1 + n].iter().map(|l| triple(l)).collect();
    k += 1 + n;
    assert_eq!(lines[k], format!("VERTICES {n} {}", 2 * n));
    for i in 0..n {
        assert_eq!(lines[k + 1 + i], format!("1 {i}"));
    }
    k += 1 + n;
    assert_eq!(lines[k], format!("POINT_DATA {n}"));
    k += 1;
    let mut arrays = BTreeMap::new();
    while lines[k].starts_with("SCALARS ") {
        let name = lines[k].split(' ').nth(1).unwrap().to_string();
        assert_eq!(lines[k + 1], "LOOKUP_TABLE default");
        let values: Vec<f64> = lines[k + 2..k + 2 + n]
            .iter()
            .map(|l| l.parse().unwrap())
            .collect();
        arrays.insert(name, values);
        k += 2 + n;
    }
    assert_eq!(lines[k], "VECTORS velocity double");
    let velocity: Vec<[f64; 3]> = lines[k + 1..k + 1 + n].iter().map(|l| triple(l)).collect();
    assert_eq!(lines.len(), k + 1 + n, "{}: trailing lines", path.display());
    Vtk {
        header,
        time,
        points,
        arrays,
        velocity,
    }
}

/// Runs `text` through `run_in_dir_with` into `dir/out` and returns the output folder.
fn simulate_lib(dir: &Path, text: &str) -> PathBuf {
    let (cfg, output) = parse(text);
    let out = dir.join("out");
    run_in_dir_with(&cfg, &output, &dir.join("state"), &out).unwrap();
    out
}

/// Checks the trajectory in `out` of a `dim`-D run against its observables: `frames` frames at
/// the sample times t = n dump_every (every `every`-th row of observables.csv), the XYZ and VTK
/// files field by field. Returns the XYZ frames.
fn check_trajectory(out: &Path, dim: usize, every: usize, frames: usize) -> Vec<XyzFrame> {
    let obs = Table::read_csv(&out.join("observables.csv")).unwrap();
    let t = obs.values("t").unwrap();
    assert!(!out.join(TRAJECTORY_PARTIAL).exists(), "partial file left");
    assert!(!out.join(CHECKPOINT_DIR).exists());
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    assert_eq!(summary["trajectory_frames"], frames as u64);

    let text = std::fs::read_to_string(out.join(TRAJECTORY_XYZ)).unwrap();
    let xyz = xyz_frames(&text);
    assert_eq!(xyz.len(), frames);
    let columns: usize = XYZ_PROPERTIES_WITH_ID
        .split(':')
        .skip(2)
        .step_by(3)
        .map(|c| c.parse::<usize>().unwrap())
        .sum();
    let vtk_dir = out.join(TRAJECTORY_VTK_DIR);
    for (i, f) in xyz.iter().enumerate() {
        let n = i + 1;
        // The comment line: Lattice (a diagonal cell), Origin, Properties, Time, pbc.
        assert_eq!(
            f.info.keys().collect::<Vec<_>>(),
            ["Lattice", "Origin", "Properties", "Time", "pbc"]
        );
        let l = f.lattice();
        assert_eq!(l.len(), 9);
        for (k, v) in l.iter().enumerate() {
            if k % 4 == 0 {
                assert!(*v > 0.0, "frame {n}: Lattice {l:?}");
            } else {
                assert_eq!(*v, 0.0, "frame {n}: Lattice {l:?}");
            }
        }
        let o = f.origin();
        assert_eq!(f.info["Properties"], XYZ_PROPERTIES_WITH_ID);
        assert_eq!(f.info["pbc"], "F F F");
        assert_eq!(f.time(), t[n * every - 1], "frame {n}");
        assert!(f.info["Time"].contains('.') || f.info["Time"].contains('e'));
        // The grains: count line = lines; species a chemical symbol matching `fixed`; inside
        // the cell; z = 0 in 2D; ids unique.
        assert!(f.count > 0);
        assert_eq!(f.rows.len(), f.count);
        let mut ids = std::collections::BTreeSet::new();
        for r in &f.rows {
            assert_eq!(r.len(), columns, "{r:?}");
            let fixed = &r[8];
            match r[0].as_str() {
                s if s == SPECIES_FIXED => assert_eq!(fixed, "1"),
                s if s == SPECIES_MOBILE => assert_eq!(fixed, "0"),
                other => panic!("species {other}"),
            }
            let p: Vec<f64> = r[1..4].iter().map(|x| x.parse().unwrap()).collect();
            for k in 0..3 {
                assert!(
                    p[k] >= o[k] && p[k] <= o[k] + l[4 * k],
                    "{p:?} outside the cell"
                );
            }
            if dim == 2 {
                assert_eq!((r[3].as_str(), r[7].as_str()), ("0", "0"), "{r:?}");
            }
            assert!(ids.insert(r[9].clone()), "id {} twice", r[9]);
        }
        assert!(f.rows.iter().any(|r| r[0] == SPECIES_FIXED));
        assert!(f.rows.iter().any(|r| r[0] == SPECIES_MOBILE));

        // The same frame as VTK.
        let v = read_vtk(&vtk_dir.join(vtk_frame_name(n as u64)));
        assert_eq!(v.header[0], "# vtk DataFile Version 3.0");
        assert!(
            v.header[1].contains(&format!("frame {n}")),
            "{}",
            v.header[1]
        );
        assert_eq!(v.header[2..4], ["ASCII", "DATASET POLYDATA"]);
        assert_eq!(v.time, Some(f.time()));
        assert_eq!(v.points.len(), f.count);
        let (x, y, z) = (f.column(1), f.column(2), f.column(3));
        for i in 0..f.count {
            assert_eq!(v.points[i], [x[i], y[i], z[i]]);
        }
        assert_eq!(
            v.arrays.keys().collect::<Vec<_>>(),
            ["fixed", "height", "id", "radius"]
        );
        // height is the vertical coordinate: y in 2D, z in 3D.
        let up = if dim == 2 { &y } else { &z };
        assert_eq!(&v.arrays["height"], up);
        assert_eq!(v.arrays["radius"], f.column(4));
        assert_eq!(v.arrays["fixed"], f.column(8));
        assert_eq!(v.arrays["id"], f.column(9));
        let (vx, vy, vz) = (f.column(5), f.column(6), f.column(7));
        for i in 0..f.count {
            assert_eq!(v.velocity[i], [vx[i], vy[i], vz[i]]);
        }
    }
    assert!(!vtk_dir.join(vtk_frame_name(frames as u64 + 1)).exists());
    let series: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(vtk_dir.join(TRAJECTORY_SERIES)).unwrap())
            .unwrap();
    assert_eq!(series["file-series-version"], "1.0");
    let files = series["files"].as_array().unwrap();
    assert_eq!(files.len(), frames);
    for (i, f) in files.iter().enumerate() {
        assert_eq!(f["name"], vtk_frame_name(i as u64 + 1));
        assert_eq!(f["time"].as_f64(), Some(xyz[i].time()));
    }
    xyz
}

/// One frame as ASE read it: atoms, `Time`, fixed grains, the chemical symbols present.
type AseFrame = (usize, f64, usize, Vec<String>);

/// What ASE reads from `path` (`ase.io.read(index=":")`): per frame the atom count, the `Time`
/// and the number of fixed grains; None (with a note) when python3 or ASE is missing.
fn ase_read(path: &Path) -> Option<Vec<AseFrame>> {
    let script = "import sys, ase.io\n\
                  frames = ase.io.read(sys.argv[1], index=':', format='extxyz')\n\
                  for a in frames:\n    \
                  print(len(a), repr(float(a.info['Time'])), int(a.arrays['fixed'].sum()), \
                  ','.join(sorted(set(a.get_chemical_symbols()))))\n";
    let probe = Command::new("python3").args(["-c", "import ase"]).output();
    if !probe.is_ok_and(|o| o.status.success()) {
        eprintln!("note: python3 with ASE is not available; the ASE read-back is skipped");
        return None;
    }
    let o = Command::new("python3")
        .args(["-c", script, path.to_str().unwrap()])
        .output()
        .unwrap();
    assert!(
        o.status.success(),
        "ASE cannot read {}: {}",
        path.display(),
        String::from_utf8_lossy(&o.stderr)
    );
    Some(
        String::from_utf8(o.stdout)
            .unwrap()
            .lines()
            .map(|l| {
                let f: Vec<&str> = l.split(' ').collect();
                (
                    f[0].parse().unwrap(),
                    f[1].parse().unwrap(),
                    f[2].parse().unwrap(),
                    f[3].split(',').map(str::to_string).collect(),
                )
            })
            .collect(),
    )
}

/// ASE reads every frame with its atom count, Time and fixed grains, as the Rust reader does.
fn check_with_ase(out: &Path, xyz: &[XyzFrame]) {
    let Some(frames) = ase_read(&out.join(TRAJECTORY_XYZ)) else {
        return;
    };
    assert_eq!(frames.len(), xyz.len());
    for (a, f) in frames.iter().zip(xyz) {
        let fixed = f.rows.iter().filter(|r| r[8] == "1").count();
        assert_eq!((a.0, a.1, a.2), (f.count, f.time(), fixed));
        assert_eq!(a.3, [SPECIES_MOBILE, SPECIES_FIXED]);
    }
}

const SCENE_2D: &str = "width = 8\nrelease_height = 4\nfeed_interval = 1\nwarmup = 1\n\
                        duration = 6\nsample_dt = 0.5\nseed = 3\nke_bin_width = 0\n\
                        [pile]\nsettle_max_time = 5\n";

/// 2D: a frame every 2 time units of a 6-unit run (sample_dt = 0.5): 3 frames at t = 2, 4, 6;
/// heights are y. A later run without `dump_every` in the same folder removes the trajectory.
#[test]
fn trajectory_2d() {
    let dir = temp_dir("2d");
    let out = simulate_lib(&dir, &format!("dump_every = 2\n{SCENE_2D}"));
    let xyz = check_trajectory(&out, 2, 4, 3);
    for f in &xyz {
        assert_eq!(f.lattice()[8], 1.0);
        assert_eq!(f.origin()[2], -0.5);
    }
    check_with_ase(&out, &xyz);

    let (cfg, output) = parse(SCENE_2D);
    assert_eq!(output, OutputConfig::default());
    run_in_dir(&cfg, &dir.join("state"), &out).unwrap();
    assert!(!out.join(TRAJECTORY_XYZ).exists());
    assert!(!out.join(TRAJECTORY_VTK_DIR).exists());
    let summary = std::fs::read_to_string(out.join("summary.json")).unwrap();
    assert!(!summary.contains("trajectory_frames"), "{summary}");
    std::fs::remove_dir_all(&dir).unwrap();
}

/// 3D: a frame every time unit of a 4-unit run: 4 frames; heights are z.
#[test]
fn trajectory_3d() {
    let dir = temp_dir("3d");
    let out = simulate_lib(
        &dir,
        "dim = 3\nwidth = 6\nrelease_height = 6\nfeed_interval = 1\nrelease = \"above_table\"\n\
         warmup = 1\nduration = 4\nsample_dt = 0.5\nseed = 5\nke_bin_width = 0\n\
         dump_every = 1.0\n[pile]\nfill_angle_deg = 25\nsettle_max_time = 5\n",
    );
    let xyz = check_trajectory(&out, 3, 2, 4);
    check_with_ase(&out, &xyz);
    std::fs::remove_dir_all(&dir).unwrap();
}

fn simulate_bin(cfg: &Path, out: &Path, state: &Path) -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_sandpile"));
    c.args(["simulate", cfg.to_str().unwrap(), "--out"])
        .arg(out)
        .arg("--state-dir")
        .arg(state);
    c
}

/// The files of a trajectory, by name, with their sha256.
fn trajectory_hashes(out: &Path) -> BTreeMap<String, String> {
    let mut h = BTreeMap::new();
    h.insert(
        TRAJECTORY_XYZ.to_string(),
        sha256_file(&out.join(TRAJECTORY_XYZ)).unwrap().0,
    );
    for e in std::fs::read_dir(out.join(TRAJECTORY_VTK_DIR)).unwrap() {
        let p = e.unwrap().path();
        h.insert(
            p.file_name().unwrap().to_string_lossy().into_owned(),
            sha256_file(&p).unwrap().0,
        );
    }
    h
}

/// `sandpile simulate` with checkpoints and a trajectory, killed with SIGKILL mid-run (a torn
/// frame appended to the partial file for good measure) and run again: it resumes and leaves the
/// same trajectory files, byte for byte, as a run never stopped.
#[test]
fn killed_and_resumed_run_writes_the_same_trajectory() {
    let dir = temp_dir("resume");
    let state = dir.join("state");
    let cfg = dir.join("scene.toml");
    std::fs::write(
        &cfg,
        "width = 8\nrelease_height = 4\nfeed_interval = 1\nduration = 150\nsample_dt = 0.5\n\
         seed = 4\nke_bin_width = 0\ncheckpoint_every = 5\ndump_every = 1.5\n\
         [pile]\nsettle_max_time = 5\n",
    )
    .unwrap();
    let (whole, killed) = (dir.join("whole"), dir.join("killed"));
    let o = simulate_bin(&cfg, &whole, &state).output().unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let want = trajectory_hashes(&whole);
    assert_eq!(want.len(), 2 + 100, "{want:?}");

    let mut child = simulate_bin(&cfg, &killed, &state)
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let chunk = killed.join(CHECKPOINT_DIR).join("rows-000002.f64");
    let t0 = Instant::now();
    while !chunk.exists() {
        assert!(
            child.try_wait().unwrap().is_none(),
            "the run ended before it could be killed"
        );
        assert!(t0.elapsed() < Duration::from_secs(300), "no checkpoint");
        std::thread::sleep(Duration::from_millis(5));
    }
    child.kill().unwrap();
    child.wait().unwrap();
    let partial = killed.join(TRAJECTORY_PARTIAL);
    assert!(partial.exists() && !killed.join(TRAJECTORY_XYZ).exists());
    // A torn frame after the checkpoint's bytes: the resumed run cuts it off.
    {
        use std::io::Write;
        let mut f = std::fs::OpenOptions::new()
            .append(true)
            .open(&partial)
            .unwrap();
        f.write_all(b"12\nLattice=\"1 0 0").unwrap();
    }
    let o = simulate_bin(&cfg, &killed, &state).output().unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let summary: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(summary["resumed"], 1);
    assert_eq!(trajectory_hashes(&killed), want);
    check_trajectory(&killed, 2, 3, 100);
    std::fs::remove_dir_all(&dir).unwrap();
}

/// Bad `dump_every` values are refused before anything runs, with the file, the field, the value
/// and the allowed range; `sandpile simulate` exits 2 with that line. A misspelt key is told the
/// key exists.
#[test]
fn bad_dump_every_is_refused_naming_file_field_value_and_range() {
    let base = "width = 8\nduration = 10\nsample_dt = 0.5\n";
    let err = |line: &str| {
        SceneConfig::from_toml_with_output(&format!("{base}{line}\n"), Path::new("my.toml"))
            .unwrap_err()
    };
    for (line, value) in [
        ("dump_every = 0.1", "0.1"),
        ("dump_every = 0", "0"),
        ("dump_every = -2", "-2"),
        ("dump_every = 11", "11"),
        ("dump_every = nan", "NaN"),
        ("dump_every = inf", "inf"),
        ("dump_every = \"5\"", "\"5\""),
        ("dump_every = [1, 2]", "[1, 2]"),
        ("dump_every = true", "true"),
    ] {
        let e = err(line);
        let m = e.to_string();
        assert_eq!(e.field(), Some("dump_every"), "{line}: {m}");
        assert_eq!(e.exit_code(), 2, "{line}: {m}");
        for part in ["my.toml", "`dump_every`", value, "sample_dt", "duration"] {
            assert!(m.contains(part), "{line}: {m} lacks {part}");
        }
        assert!(!m.contains('\n'), "{m}");
    }
    // Too many frames: at most 1e5.
    let many = SceneConfig::from_toml_with_output(
        "width = 8\nduration = 1e6\nsample_dt = 1\ndump_every = 1\n",
        Path::new("my.toml"),
    )
    .unwrap_err()
    .to_string();
    assert!(
        many.contains("1e5 frames") && many.contains("dump_every >= 10"),
        "{many}"
    );
    // A misspelt key: the list of allowed keys names dump_every.
    let typo = err("dump_evry = 2").to_string();
    assert!(
        typo.contains("dump_evry") && typo.contains("`dump_every`"),
        "{typo}"
    );
    // Under a table it is not an output setting.
    let nested = SceneConfig::from_toml_with_output(
        &format!("{base}[pile]\ndump_every = 2\n"),
        Path::new("my.toml"),
    )
    .unwrap_err();
    assert_eq!(nested.field(), Some("pile.dump_every"), "{nested}");
    // The line numbers of other errors are those of the file as written.
    let e = SceneConfig::from_toml_with_output(
        "dump_every = 2\nwidth = \"wide\"\nduration = 10\n",
        Path::new("my.toml"),
    )
    .unwrap_err()
    .to_string();
    assert!(e.contains("`width`") && e.contains("line 2"), "{e}");
    // Valid: a number (integer or float) in range; rounded to whole samples; plain loading keeps
    // the scene.
    let (cfg, out) = parse(&format!("{base}dump_every = 2 # frames\n"));
    assert_eq!(out.dump_every, Some(2.0));
    assert_eq!(out.samples_per_frame(&cfg), Some(4));
    assert_eq!(
        SceneConfig::from_toml(&format!("{base}dump_every = 2\n"), Path::new("x")).unwrap(),
        cfg
    );

    let dir = temp_dir("bad");
    let path = dir.join("bad.toml");
    std::fs::write(&path, format!("{base}dump_every = 0.1\n")).unwrap();
    let o = simulate_bin(&path, &dir.join("out"), &dir.join("state"))
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{stderr}");
    assert!(
        stderr.contains("bad.toml") && stderr.contains("`dump_every` = 0.1"),
        "{stderr}"
    );
    assert!(!dir.join("out").exists(), "ran before refusing");
    std::fs::remove_dir_all(&dir).unwrap();
}

/// `sandpile spectrum` on a missing file exits 1 (a failed read, docs/guide.md), naming it;
/// `collide --help` states the default time step the code uses (t_c / 50).
#[test]
fn spectrum_missing_file_exits_1_and_collide_help_states_dt() {
    let bin = env!("CARGO_BIN_EXE_sandpile");
    let o = Command::new(bin)
        .args(["spectrum", "/nonexistent/obs.csv", "--column", "x_top"])
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{stderr}");
    assert!(stderr.contains("/nonexistent/obs.csv"), "{stderr}");

    let o = Command::new(bin)
        .args(["collide", "--help"])
        .output()
        .unwrap();
    let help = String::from_utf8_lossy(&o.stdout);
    assert!(o.status.success());
    assert!(help.contains("/ 50") && !help.contains("/ 20"), "{help}");
    assert_eq!(sandpile::dem::integrate::STEPS_PER_COLLISION, 50.0);
}

/// The missing-dependency error suggests what fixes it: `--with-deps`, a run of the dependency
/// into the directory it is read from, or `--deps-dir`.
#[test]
fn missing_dependency_suggests_a_fix() {
    let e = ExperimentError::MissingDependency {
        experiment: "fig03_apex_series".into(),
        dependency: "fig04_spectra".into(),
        profile: "ci".into(),
        path: PathBuf::from("/tmp/x/fig04_spectra/manifest.json"),
        reason: "absent".into(),
    };
    let m = e.to_string();
    for part in [
        "--with-deps",
        "sandpile run fig04_spectra --profile ci --out /tmp/x/fig04_spectra",
        "--deps-dir",
    ] {
        assert!(m.contains(part), "{m} lacks {part}");
    }
    assert_eq!(e.exit_code(), 4);
}
