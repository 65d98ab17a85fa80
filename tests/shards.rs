//! Shards: `sandpile plan` lists an experiment's tasks without running them, the shards run as
//! separate processes (GNU parallel, make -j, the Slurm array script), and `sandpile merge`
//! assembles the same outputs as a single-process run. End to end through the `sandpile` binary
//! on the real experiments' ci profiles, and through the library on the demo experiment for the
//! refusals (missing, stale and conflicting shard outputs).

mod common;

use std::collections::BTreeMap;
use std::fs;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};

use common::*;
use sandpile::experiment::shard::{shards_root, PlanEnd};
use sandpile::experiment::*;

/// Runs the `sandpile` binary with `args` (and stdin `input`), a throughput given by hand (no
/// calibration run) and the reports root `reports`.
fn sandpile(reports: &Path, args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_sandpile"))
        .args(args)
        .env("SANDPILE_THROUGHPUT", "1e7")
        .env("SANDPILE_REPORTS_DIR", reports)
        .output()
        .expect("the sandpile binary runs")
}

fn ok(out: &Output, what: &str) -> String {
    assert!(
        out.status.success(),
        "{what} failed ({}):\nstdout:\n{}\nstderr:\n{}",
        out.status,
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8(out.stdout.clone()).unwrap()
}

fn has(program: &str) -> bool {
    Command::new("sh")
        .args(["-c", &format!("command -v {program}")])
        .output()
        .map(|o| o.status.success())
        .unwrap_or(false)
}

/// Every file of an experiment directory (relative path -> bytes), the manifest excluded.
fn files(dir: &Path) -> BTreeMap<String, Vec<u8>> {
    sandpile::experiment::manifest::list_files(dir)
        .unwrap()
        .into_iter()
        .filter(|p| p != "manifest.json")
        .map(|p| {
            let bytes = fs::read(dir.join(&p)).unwrap();
            (p, bytes)
        })
        .collect()
}

/// The manifest with the run's own record (wall and start time, threads, cached/computed counts)
/// blanked: what must be equal between a single-process run and a merge.
fn normalised(m: &Manifest) -> Manifest {
    let mut m = m.clone();
    m.wall_time_s = 0.0;
    m.started_utc = None;
    m.threads = 0;
    m.tasks_cached = 0;
    m.tasks_computed = 0;
    // Compute times differ between runs; which tasks have one must not.
    if let Some(c) = m.compute.as_mut() {
        c.wall_s = 0.0;
        c.cpu_s = 0.0;
    }
    m
}

/// Checks that `merged` holds the same outputs and manifest as `single`.
fn assert_same_run(single: &Path, merged: &Path) {
    let (a, b) = (files(single), files(merged));
    assert_eq!(
        a.keys().collect::<Vec<_>>(),
        b.keys().collect::<Vec<_>>(),
        "same files"
    );
    for (path, bytes) in &a {
        assert!(&b[path] == bytes, "{path} differs between the runs");
    }
    let (ma, mb) = (
        Manifest::read(single).unwrap(),
        Manifest::read(merged).unwrap(),
    );
    assert_eq!(ma.content_fingerprint(), mb.content_fingerprint());
    assert_eq!(normalised(&ma), normalised(&mb));
    assert_eq!(mb.tasks_computed, 0, "the merge only reduces");
    assert_eq!(mb.tasks_cached, ma.tasks_total);
}

/// The command lines of a plan (its non-comment lines).
fn command_lines(plan: &str) -> Vec<&str> {
    plan.lines().filter(|l| !l.starts_with('#')).collect()
}

/// The must-show: Fig. 10's ci profile through `plan`, GNU parallel with 2 jobs and `merge`
/// gives the same bytes as one process.
#[test]
fn fig10_ci_through_plan_gnu_parallel_and_merge_equals_one_process() {
    if !has("parallel") {
        eprintln!(
            "SKIPPED: GNU parallel is not installed (apt-get install parallel; .ci/run installs \
             it); the make and Slurm-script variants below still run"
        );
        return;
    }
    let root = scratch("shards-parallel");
    let reports = root.join("reports");
    let single = root.join("single").join("fig10_random_feed");
    let merged = root.join("sharded").join("fig10_random_feed");
    let s = single.to_str().unwrap();
    let m = merged.to_str().unwrap();
    ok(
        &sandpile(
            &reports,
            &[
                "run",
                "fig10",
                "--profile",
                "ci",
                "--out",
                s,
                "--no-progress",
            ],
        ),
        "single-process run",
    );

    let plan = ok(
        &sandpile(&reports, &["plan", "fig10", "--profile", "ci", "--out", m]),
        "plan",
    );
    let lines = command_lines(&plan);
    assert_eq!(lines.len(), 4, "one shard per (case, T, replica):\n{plan}");
    for (i, line) in lines.iter().enumerate() {
        assert!(line.contains(&format!("--shard {i}/4")), "{line}");
    }
    assert!(plan.contains("# estimated cost: 4 task(s)"), "{plan}");
    assert!(
        !merged.exists(),
        "planning writes nothing into the output directory"
    );

    let mut child = Command::new("parallel")
        .args(["-j", "2"])
        .env("SANDPILE_REPORTS_DIR", &reports)
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    child
        .stdin
        .take()
        .unwrap()
        .write_all(plan.as_bytes())
        .unwrap();
    let out = child.wait_with_output().unwrap();
    let stdout = ok(&out, "parallel -j 2");
    assert_eq!(stdout.matches("done: 1 task(s)").count(), 4, "{stdout}");
    assert!(
        !merged.join("manifest.json").exists(),
        "shards write no manifest"
    );

    let report = ok(
        &sandpile(&reports, &["merge", "fig10", "--profile", "ci", "--out", m]),
        "merge",
    );
    assert!(
        report.contains("4 copied from 4 shard directories"),
        "{report}"
    );
    assert_same_run(&single, &merged);
    fs::remove_dir_all(&root).unwrap();
}

/// The makefile form with every shard in the output directory itself (`--shared`): `make -j 2`
/// runs the shards two at a time and then the merge.
#[test]
fn fig2_ci_through_a_plan_makefile_with_a_shared_directory_equals_one_process() {
    let root = scratch("shards-make");
    let reports = root.join("reports");
    let single = root.join("single").join("fig02_parameters");
    let merged = root.join("sharded").join("fig02_parameters");
    let (s, m) = (single.to_str().unwrap(), merged.to_str().unwrap());
    ok(
        &sandpile(
            &reports,
            &[
                "run",
                "fig2",
                "--profile",
                "ci",
                "--out",
                s,
                "--no-progress",
            ],
        ),
        "single-process run",
    );
    let plan = ok(
        &sandpile(
            &reports,
            &[
                "plan",
                "fig2",
                "--profile",
                "ci",
                "--out",
                m,
                "--shared",
                "--format",
                "make",
            ],
        ),
        "plan --format make",
    );
    // Fig. 2's collisions declare no sizes: the plan says so instead of guessing.
    assert!(plan.contains("unknown: none of the 4 task(s)"), "{plan}");
    let makefile = root.join("plan.mk");
    fs::write(&makefile, &plan).unwrap();
    let out = Command::new("make")
        .args(["-j", "2", "-f", makefile.to_str().unwrap()])
        .env("SANDPILE_REPORTS_DIR", &reports)
        .output()
        .unwrap();
    let stdout = ok(&out, "make -j 2 -f plan.mk");
    assert!(
        stdout.contains("merged 4 task(s) (0 copied from 0 shard directories, 4 already in place)"),
        "{stdout}"
    );
    assert!(!shards_root(&merged).exists());
    assert_same_run(&single, &merged);
    fs::remove_dir_all(&root).unwrap();
}

/// `experiments/slurm.sbatch` runs the plan's I-th command line as array element I (run here
/// without Slurm, with SLURM_ARRAY_TASK_ID set as Slurm sets it), and refuses an index past the
/// plan's end.
#[test]
fn the_slurm_array_script_runs_one_plan_line_per_array_element() {
    let root = scratch("shards-slurm");
    let reports = root.join("reports");
    let single = root.join("single").join("fig02_parameters");
    let merged = root.join("sharded").join("fig02_parameters");
    let (s, m) = (single.to_str().unwrap(), merged.to_str().unwrap());
    ok(
        &sandpile(
            &reports,
            &[
                "run",
                "fig2",
                "--profile",
                "ci",
                "--out",
                s,
                "--no-progress",
            ],
        ),
        "single-process run",
    );
    let plan = ok(
        &sandpile(&reports, &["plan", "fig2", "--profile", "ci", "--out", m]),
        "plan",
    );
    let plan_file = root.join("fig2.plan");
    fs::write(&plan_file, &plan).unwrap();
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("experiments/slurm.sbatch");
    let element = |i: usize| {
        Command::new("bash")
            .arg(&script)
            .arg(&plan_file)
            .env("SLURM_ARRAY_TASK_ID", i.to_string())
            .env("SANDPILE_REPORTS_DIR", &reports)
            .output()
            .unwrap()
    };
    for i in 0..4 {
        let stdout = ok(&element(i), &format!("array element {i}"));
        assert!(stdout.contains(&format!("shard {i}/4")), "{stdout}");
    }
    let past = element(4);
    assert_eq!(past.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&past.stderr).contains("has no command line 4"));
    // The merge line the script's usage takes from the plan.
    let merge_line = plan
        .lines()
        .find_map(|l| l.strip_prefix("# when every shard has finished: "))
        .unwrap();
    let out = Command::new("sh")
        .args(["-c", merge_line])
        .env("SANDPILE_REPORTS_DIR", &reports)
        .output()
        .unwrap();
    ok(&out, "the plan's merge line");
    assert_same_run(&single, &merged);
    fs::remove_dir_all(&root).unwrap();
}

/// Planning runs no task and writes nothing; it lists the tasks, seeds and cache files the run
/// uses, and stops at a missing dependency.
#[test]
fn a_plan_lists_the_tasks_of_a_run_without_running_them() {
    let (root, exps) = setup("shards-plan");
    let exp = DemoWalk::new("demo_walk");
    let opts = options(&root, &exps, "demo_walk", 2);
    let plan = plan_experiment(&exp, &opts).unwrap();
    assert_eq!(exp.calls(), 0);
    assert!(!opts.out_dir.exists());
    assert_eq!(plan.end, PlanEnd::TaskList);
    assert_eq!(plan.tasks.len(), 6);
    assert_eq!(plan.tasks[4].key, "T=4/rep=1");
    assert_eq!(plan.tasks[4].file, "T=4__rep=1.csv");
    assert!(plan.tasks.iter().all(|t| t.size.is_none()));

    let m = run_experiment_with(&exp, &opts).unwrap();
    let seeds: Vec<(String, u64, u64)> = plan
        .tasks
        .iter()
        .map(|t| (t.point.clone(), t.replica, t.seed))
        .collect();
    let run_seeds: Vec<(String, u64, u64)> = m
        .seeds
        .iter()
        .map(|s| (s.point.clone(), s.replica, s.seed))
        .collect();
    assert_eq!(seeds, run_seeds);
    for t in &plan.tasks {
        assert!(m.file(&format!("tasks/{}", t.file)).is_some(), "{}", t.file);
    }

    // demo_summary reads demo_walk: planned against an empty directory it stops there.
    let mut o = options(&root, &exps, "demo_summary", 1);
    o.deps_dir = Some(root.join("nowhere"));
    let plan = plan_experiment(&DemoSummary, &o).unwrap();
    assert_eq!(plan.end, PlanEnd::Dependency("demo_walk".into()));
    assert!(plan.tasks.is_empty());
    // With the dependency there it reaches its first output: no tasks of its own.
    let plan = plan_experiment(&DemoSummary, &options(&root, &exps, "demo_summary", 1)).unwrap();
    assert_eq!(plan.end, PlanEnd::Output);

    // A bad config is an error, as for a run.
    fs::write(exps.join("demo_walk.toml"), "[ci]\nperiods = 3\n").unwrap();
    let err = plan_experiment(&exp, &opts).unwrap_err();
    assert_eq!(err.exit_code(), 2, "{err}");
    fs::remove_dir_all(&root).unwrap();
}

/// Runs shard `index` of `count` of the demo walk into `dir`.
fn run_shard(exps: &Path, dir: &Path, index: usize, count: usize) {
    let mut o = RunOptions::new(Profile::Ci, dir);
    o.experiments_dir = Some(exps.to_path_buf());
    o.progress = false;
    o.threads = Some(1);
    o.shard = Some(Shard { index, count });
    let err = run_experiment_with(&DemoWalk::new("demo_walk"), &o).unwrap_err();
    assert!(matches!(err, ExperimentError::ShardDone { .. }), "{err}");
}

/// A merge refuses to run the reduction while a task is missing, when a shard was computed with
/// another config, or when two copies of a task differ; then it completes once they are fixed.
#[test]
fn a_merge_refuses_missing_stale_and_conflicting_shards() {
    let (root, exps) = setup("shards-merge");
    let reference = {
        let mut o = options(&root, &exps, "demo_walk", 2);
        o.out_dir = root.join("single").join("demo_walk");
        run_experiment_with(&DemoWalk::new("demo_walk"), &o).unwrap();
        o.out_dir
    };
    let opts = options(&root, &exps, "demo_walk", 2);
    let shards = shards_root(&opts.out_dir);
    let dir = |i: usize| shards.join(i.to_string());
    for i in [0, 2] {
        run_shard(&exps, &dir(i), i, 3);
    }
    // Shard 1 has not run: its two tasks are named and nothing is reduced.
    let exp = DemoWalk::new("demo_walk");
    let err = merge(&exp, &opts, &[]).unwrap_err().to_string();
    assert!(
        err.contains("2 of 6 task(s)") && err.contains("T=1/rep=1") && err.contains("T=4/rep=1"),
        "{err}"
    );
    assert!(!opts.out_dir.join("manifest.json").exists());

    // Shard 1 computed with another config: refused by its cache stamp.
    let other = root.join("other-experiments");
    fs::create_dir_all(&other).unwrap();
    fs::write(
        other.join("demo_walk.toml"),
        DEMO_TOML.replace("n_steps = 300", "n_steps = 301"),
    )
    .unwrap();
    run_shard(&other, &dir(1), 1, 3);
    let err = merge(&exp, &opts, &[]).unwrap_err().to_string();
    assert!(
        err.contains(&dir(1).display().to_string()) && err.contains("cache-stamp.json differs"),
        "{err}"
    );
    fs::remove_dir_all(dir(1)).unwrap();
    run_shard(&exps, &dir(1), 1, 3);

    // A second copy of a task that differs from the first: refused, naming both.
    let copy = root.join("copy");
    run_shard(&exps, &copy, 0, 3);
    let tampered = copy.join("tasks").join("T=1__rep=0.csv");
    let mut text = fs::read_to_string(&tampered).unwrap();
    text.push('\n');
    fs::write(&tampered, text).unwrap();
    let err = merge(&exp, &opts, &[shards.clone(), copy.clone()])
        .unwrap_err()
        .to_string();
    assert!(
        err.contains("T=1/rep=0") && err.contains("different outputs"),
        "{err}"
    );

    // All there: the merge runs only the reduction and matches the single-process run.
    let report = merge(&exp, &opts, &[]).unwrap();
    assert_eq!((report.tasks, report.copied, report.in_place), (6, 6, 0));
    assert_eq!(exp.calls(), 0, "no task is computed by the merge");
    assert_eq!(
        report.manifest.content_fingerprint(),
        Manifest::read(&reference).unwrap().content_fingerprint()
    );
    assert_same_run(&reference, &opts.out_dir);
    // Merging again finds everything in place.
    let again = merge(&DemoWalk::new("demo_walk"), &opts, &[]).unwrap();
    assert_eq!((again.copied, again.in_place), (0, 6));
    fs::remove_dir_all(&root).unwrap();
}

/// Shards sharing one output directory, started together, leave every task in place (no shard
/// clears another's results or removes its temporary files).
#[test]
fn shards_started_together_in_one_directory_keep_each_others_results() {
    let (root, exps) = setup("shards-shared");
    let opts = options(&root, &exps, "demo_walk", 1);
    let dir: PathBuf = opts.out_dir.clone();
    std::thread::scope(|s| {
        for i in 0..6 {
            let (exps, dir) = (&exps, &dir);
            s.spawn(move || run_shard(exps, dir, i, 6));
        }
    });
    let exp = DemoWalk::new("demo_walk");
    let report = merge(&exp, &opts, &[]).unwrap();
    assert_eq!((report.copied, report.in_place), (0, 6));
    assert_eq!(exp.calls(), 0);
    fs::remove_dir_all(&root).unwrap();
}
