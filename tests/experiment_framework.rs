//! End-to-end tests of the experiment framework with a demo experiment: manifests and verify,
//! determinism across runs and thread counts, kill-and-resume, config errors, dependencies,
//! shards, the report and the golden summary.

mod common;

use std::collections::BTreeSet;
use std::fs;
use std::sync::atomic::Ordering;

use common::*;
use sandpile::experiment::atomic::{sha256_file, TEMP_MARKER};
use sandpile::experiment::manifest::list_files;
use sandpile::experiment::*;

#[test]
fn manifest_lists_every_file_with_correct_hashes() {
    let (root, exps) = setup("manifest");
    let exp = DemoWalk::new("demo_walk");
    let opts = options(&root, &exps, "demo_walk", 2);
    let m = run_experiment_with(&exp, &opts).unwrap();
    let dir = &opts.out_dir;

    let on_disk: BTreeSet<String> = list_files(dir).unwrap().into_iter().collect();
    let listed: BTreeSet<String> = m.files.iter().map(|f| f.path.clone()).collect();
    assert_eq!(
        on_disk, listed,
        "manifest lists exactly the files in the directory"
    );
    for expected in [
        "msd.csv",
        "walk.svg",
        "msd.svg",
        "result.toml",
        "tasks/cache-stamp.json",
        "tasks/T=1__rep=0.csv",
        "tasks/T=4__rep=2.csv",
    ] {
        assert!(listed.contains(expected), "{expected} listed: {listed:?}");
    }
    let paths: Vec<&str> = m.files.iter().map(|f| f.path.as_str()).collect();
    let mut sorted = paths.clone();
    sorted.sort();
    assert_eq!(paths, sorted, "files sorted by path");
    for f in &m.files {
        let (sha, bytes) = sha256_file(&dir.join(&f.path)).unwrap();
        assert_eq!(
            (sha.as_str(), bytes),
            (f.sha256.as_str(), f.bytes),
            "{}",
            f.path
        );
    }
    // What the manifest records.
    let read_back = Manifest::read(dir).unwrap();
    assert_eq!(read_back, m);
    assert_eq!(m.experiment, "demo_walk");
    assert_eq!(m.profile, Profile::Ci);
    assert_eq!(m.package_version, env!("CARGO_PKG_VERSION"));
    assert_eq!(m.threads, 2);
    assert_eq!((m.tasks_total, m.tasks_computed, m.tasks_cached), (6, 6, 0));
    assert_eq!(m.seeds.len(), 6);
    assert_eq!(m.seeds[0].point, "T=1");
    assert_eq!(m.seeds[0].seed, derive_seed("demo_walk", "T=1", 0));
    assert!(
        m.config_profile_text.starts_with("[ci]\n"),
        "{}",
        m.config_profile_text
    );
    assert!(m.config_file.ends_with("demo_walk.toml"));
    assert!(m.wall_time_s >= 0.0 && m.started_utc.is_some());
    assert_eq!(exp.calls(), 6);
    // The manifest is pretty JSON.
    let text = fs::read_to_string(dir.join("manifest.json")).unwrap();
    assert!(text.contains("\n  \"experiment\": \"demo_walk\""), "{text}");
    // Task caches hold exactly what the task returned: -0.0 and the subnormal survive.
    let t = Table::read_csv(&dir.join("tasks/T=1__rep=0.csv")).unwrap();
    assert_eq!(t.values("x").unwrap()[0].to_bits(), (-0.0f64).to_bits());
    assert_eq!(t.values("x").unwrap()[1], 5e-324);
    assert_eq!(t.column("t").unwrap().unit, "sqrt(d/g)");
    fs::remove_dir_all(&root).unwrap();
}

#[test]
fn verify_detects_changed_and_missing_files() {
    let (root, exps) = setup("verify");
    let exp = DemoWalk::new("demo_walk");
    let opts = options(&root, &exps, "demo_walk", 1);
    run_experiment_with(&exp, &opts).unwrap();
    let dir = &opts.out_dir;

    let ok = verify(dir).unwrap();
    assert!(ok.ok && ok.missing.is_empty() && ok.changed.is_empty() && ok.unlisted.is_empty());
    assert!(ok.matched >= 10);

    // One data byte changed.
    let data = dir.join("tasks/T=4__rep=1.csv");
    let original = fs::read(&data).unwrap();
    let mut altered = original.clone();
    let pos = altered.len() - 2;
    altered[pos] = if altered[pos] == b'1' { b'2' } else { b'1' };
    fs::write(&data, &altered).unwrap();
    let bad = verify(dir).unwrap();
    assert!(!bad.ok);
    assert_eq!(bad.changed.len(), 1);
    assert_eq!(bad.changed[0].path, "tasks/T=4__rep=1.csv");
    assert_ne!(bad.changed[0].expected, bad.changed[0].actual);
    let err = bad.clone().into_result().unwrap_err();
    assert_eq!(err.exit_code(), 3);
    assert!(err.to_string().contains("T=4__rep=1.csv"), "{err}");
    fs::write(&data, &original).unwrap();
    assert!(verify(dir).unwrap().ok);

    // A file deleted.
    fs::remove_file(dir.join("msd.csv")).unwrap();
    let missing = verify(dir).unwrap();
    assert!(!missing.ok);
    assert_eq!(missing.missing, vec!["msd.csv".to_string()]);

    // An extra data file fails verification too (issue 8: nothing unlisted may creep in).
    run_experiment_with(&exp, &opts).unwrap();
    fs::write(dir.join("notes.txt"), "by hand").unwrap();
    let extra = verify(dir).unwrap();
    assert!(!extra.ok);
    assert_eq!(extra.unlisted, vec!["notes.txt".to_string()]);
    fs::remove_dir_all(&root).unwrap();
}

#[test]
fn outputs_identical_across_runs_and_thread_counts() {
    let (root, exps) = setup("determinism");
    let exp = DemoWalk::new("demo_walk");
    let mut fingerprints = Vec::new();
    let mut dirs = Vec::new();
    for (i, threads) in [1usize, 2, 2].into_iter().enumerate() {
        let mut opts = options(&root, &exps, "demo_walk", threads);
        opts.out_dir = root.join(format!("run{i}")).join("demo_walk");
        let m = run_experiment_with(&exp, &opts).unwrap();
        assert_eq!(m.threads, threads);
        fingerprints.push(m.content_fingerprint());
        dirs.push(opts.out_dir);
    }
    assert_eq!(fingerprints[0], fingerprints[1], "1 vs 2 threads");
    assert_eq!(fingerprints[1], fingerprints[2], "run twice");
    for f in list_files(&dirs[0]).unwrap() {
        assert_eq!(
            fs::read(dirs[0].join(&f)).unwrap(),
            fs::read(dirs[1].join(&f)).unwrap(),
            "{f} differs between 1 and 2 threads"
        );
    }
    // A different config gives a different fingerprint (the test can fail).
    fs::write(
        exps.join("demo_walk.toml"),
        DEMO_TOML.replace("n_steps = 300", "n_steps = 301"),
    )
    .unwrap();
    let mut opts = options(&root, &exps, "demo_walk", 2);
    opts.out_dir = root.join("run3").join("demo_walk");
    let m = run_experiment_with(&exp, &opts).unwrap();
    assert_ne!(m.content_fingerprint(), fingerprints[0]);
    fs::remove_dir_all(&root).unwrap();
}

#[test]
fn failed_task_keeps_finished_caches_and_resume_recomputes_only_missing() {
    let (root, exps) = setup("resume");
    // The reference: a clean run elsewhere.
    let clean = DemoWalk::new("demo_walk");
    let mut ref_opts = options(&root, &exps, "demo_walk", 2);
    ref_opts.out_dir = root.join("clean").join("demo_walk");
    let reference = run_experiment_with(&clean, &ref_opts).unwrap();

    // Task 3 of 6 fails.
    let mut failing = DemoWalk::new("demo_walk");
    failing.fail_index = Some(3);
    let opts = options(&root, &exps, "demo_walk", 2);
    let err = run_experiment_with(&failing, &opts).unwrap_err();
    match &err {
        ExperimentError::TaskFailed { key, source } => {
            assert_eq!(key, "T=4/rep=0");
            assert!(source.to_string().contains("simulated engine failure"));
        }
        other => panic!("expected TaskFailed, got {other}"),
    }
    assert!(err.to_string().contains("T=4/rep=0"));
    let dir = &opts.out_dir;
    assert!(
        !dir.join("manifest.json").exists(),
        "no manifest after a failed run"
    );
    let cached: Vec<String> = list_files(&dir.join("tasks")).unwrap();
    assert_eq!(
        cached.len(),
        5 + 1,
        "five finished tasks and the stamp: {cached:?}"
    );
    assert!(!dir.join("tasks/T=4__rep=0.csv").exists());

    // Resume: only the failed task is computed.
    let resumed_exp = DemoWalk::new("demo_walk");
    let resumed = run_experiment_with(&resumed_exp, &opts).unwrap();
    assert_eq!(resumed_exp.calls(), 1, "only the missing task recomputed");
    assert_eq!((resumed.tasks_cached, resumed.tasks_computed), (5, 1));
    assert_eq!(
        resumed.content_fingerprint(),
        reference.content_fingerprint()
    );

    // A hard kill: manifest gone, two caches gone, a half-written temp file left behind.
    fs::remove_file(dir.join("manifest.json")).unwrap();
    fs::remove_file(dir.join("tasks/T=1__rep=1.csv")).unwrap();
    fs::remove_file(dir.join("tasks/T=4__rep=2.csv")).unwrap();
    let temp = dir.join(format!("tasks/.T=1__rep=1.csv{TEMP_MARKER}999-0"));
    fs::write(&temp, "t [sqrt(d/g)],x [d]\n0,").unwrap();
    let after_kill = DemoWalk::new("demo_walk");
    let m = run_experiment_with(&after_kill, &opts).unwrap();
    assert_eq!(after_kill.calls(), 2);
    assert!(!temp.exists(), "stale temp file removed");
    assert_eq!(m.content_fingerprint(), reference.content_fingerprint());
    assert!(verify(dir).unwrap().ok);

    // A run with everything cached computes nothing.
    let warm = DemoWalk::new("demo_walk");
    run_experiment_with(&warm, &opts).unwrap();
    assert_eq!(warm.calls(), 0);

    // --fresh recomputes everything.
    let fresh = DemoWalk::new("demo_walk");
    let mut fresh_opts = opts.clone();
    fresh_opts.fresh = true;
    let m = run_experiment_with(&fresh, &fresh_opts).unwrap();
    assert_eq!(fresh.calls(), 6);
    assert_eq!(m.content_fingerprint(), reference.content_fingerprint());
    fs::remove_dir_all(&root).unwrap();
}

/// A task's resume directory (`tasks/<key>.resume/`): left by a failed task for its next
/// attempt, which finds what it wrote there; removed once a task is cached, and by `--fresh`.
#[test]
fn task_resume_dirs_survive_a_failure_and_go_once_cached() {
    let (root, exps) = setup("resume-dirs");
    let opts = options(&root, &exps, "demo_walk", 2);
    let tasks = opts.out_dir.join("tasks");
    let resume_dirs = || -> Vec<String> {
        let mut v: Vec<String> = fs::read_dir(&tasks)
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .filter(|n| n.ends_with(".resume"))
            .collect();
        v.sort();
        v
    };
    let mut failing = DemoWalk::new("demo_walk");
    failing.resume_marker = true;
    failing.fail_index = Some(3);
    run_experiment_with(&failing, &opts).unwrap_err();
    assert_eq!(
        resume_dirs(),
        ["T=4__rep=0.resume"],
        "only the failed task's is left"
    );
    assert_eq!(failing.markers_found.load(Ordering::SeqCst), 0);

    let mut resumed = DemoWalk::new("demo_walk");
    resumed.resume_marker = true;
    let m = run_experiment_with(&resumed, &opts).unwrap();
    assert_eq!(resumed.calls(), 1);
    assert_eq!(
        resumed.markers_found.load(Ordering::SeqCst),
        1,
        "the retry found its marker"
    );
    assert!(resume_dirs().is_empty(), "{:?}", resume_dirs());
    assert!(verify(&opts.out_dir).unwrap().ok);
    assert!(!m.files.iter().any(|f| f.path.contains(".resume")));

    // A leftover directory (a kill between caching and removing) goes on the next run, and
    // --fresh removes any.
    fs::create_dir_all(tasks.join("T=1__rep=0.resume")).unwrap();
    run_experiment_with(&DemoWalk::new("demo_walk"), &opts).unwrap();
    assert!(resume_dirs().is_empty());
    fs::create_dir_all(tasks.join("T=9__rep=0.resume")).unwrap();
    let mut fresh = opts.clone();
    fresh.fresh = true;
    run_experiment_with(&DemoWalk::new("demo_walk"), &fresh).unwrap();
    assert!(resume_dirs().is_empty());
    fs::remove_dir_all(&root).unwrap();
}

#[test]
fn panicking_task_is_reported_and_others_are_cached() {
    let (root, exps) = setup("panic");
    let mut exp = DemoWalk::new("demo_walk");
    exp.panic_index = Some(0);
    let opts = options(&root, &exps, "demo_walk", 2);
    let err = run_experiment_with(&exp, &opts).unwrap_err();
    let text = err.to_string();
    assert!(
        text.contains("T=1/rep=0") && text.contains("panicked"),
        "{text}"
    );
    assert_eq!(exp.calls(), 6, "the other tasks still ran");
    assert_eq!(
        list_files(&opts.out_dir.join("tasks")).unwrap().len(),
        5 + 1
    );
    fs::remove_dir_all(&root).unwrap();
}

#[test]
fn non_finite_task_output_is_refused_naming_task_and_column() {
    let (root, exps) = setup("nan");
    let mut exp = DemoWalk::new("demo_walk");
    exp.nan_index = Some(4);
    let opts = options(&root, &exps, "demo_walk", 2);
    let err = run_experiment_with(&exp, &opts).unwrap_err();
    let text = err.to_string();
    assert!(matches!(err, ExperimentError::TaskFailed { .. }), "{text}");
    assert!(
        text.contains("T=4/rep=1") && text.contains("`x`") && text.contains("row 150"),
        "{text}"
    );
    assert!(!opts.out_dir.join("tasks/T=4__rep=1.csv").exists());
    fs::remove_dir_all(&root).unwrap();
}

/// Consumes tasks in order with `run_tasks_streamed`; `stop_at` makes the consumer fail.
struct Streamed {
    stop_at: Option<u64>,
    consumed: std::sync::Mutex<Vec<u64>>,
}

impl Experiment for Streamed {
    fn name(&self) -> &'static str {
        "demo_stream"
    }
    fn target(&self) -> &'static str {
        "stream"
    }
    fn title(&self) -> &'static str {
        "streamed"
    }
    fn run(&self, ctx: &mut RunContext) -> Result<(), ExperimentError> {
        let tasks: Vec<Task> = (0..25).map(|r| Task::new("p", r)).collect();
        let mut sums = Vec::new();
        ctx.run_tasks_streamed(
            tasks,
            |t| {
                let v: Vec<f64> = (0..50).map(|i| (t.seed % 1000) as f64 + i as f64).collect();
                Ok::<_, String>(Table::new().with("v", "", v))
            },
            |task, table| {
                if Some(task.replica) == self.stop_at {
                    return Err(ExperimentError::Usage("consumer gave up".into()));
                }
                self.consumed.lock().unwrap().push(task.replica);
                sums.push(table.values("v")?.iter().sum::<f64>());
                Ok(())
            },
        )?;
        ctx.write_table("sums.csv", &Table::new().with("sum", "", sums))?;
        Ok(())
    }
}

#[test]
fn streamed_tasks_are_consumed_in_order() {
    let (root, exps) = setup("stream");
    fs::write(exps.join("demo_stream.toml"), "[ci]\n[quick]\n[paper]\n").unwrap();
    let opts = options(&root, &exps, "demo_stream", 2);
    let failing = Streamed {
        stop_at: Some(7),
        consumed: Default::default(),
    };
    let err = run_experiment_with(&failing, &opts).unwrap_err();
    assert!(err.to_string().contains("consumer gave up"), "{err}");
    assert_eq!(
        *failing.consumed.lock().unwrap(),
        (0..7).collect::<Vec<u64>>()
    );
    let cached = list_files(&opts.out_dir.join("tasks")).unwrap();
    assert_eq!(cached.len(), 25 + 1, "every task still computed and cached");

    let ok = Streamed {
        stop_at: None,
        consumed: Default::default(),
    };
    let mut single = opts.clone();
    single.threads = Some(1);
    let m1 = run_experiment_with(&ok, &single).unwrap();
    assert_eq!(*ok.consumed.lock().unwrap(), (0..25).collect::<Vec<u64>>());
    assert_eq!(m1.tasks_cached, 25);
    let mut fresh = opts.clone();
    fresh.fresh = true;
    let m2 = run_experiment_with(
        &Streamed {
            stop_at: None,
            consumed: Default::default(),
        },
        &fresh,
    )
    .unwrap();
    assert_eq!(m2.tasks_computed, 25);
    assert_eq!(m1.content_fingerprint(), m2.content_fingerprint());
    fs::remove_dir_all(&root).unwrap();
}

#[test]
fn config_change_invalidates_task_caches() {
    let (root, exps) = setup("stamp");
    let exp = DemoWalk::new("demo_walk");
    let opts = options(&root, &exps, "demo_walk", 2);
    run_experiment_with(&exp, &opts).unwrap();
    assert_eq!(exp.calls(), 6);
    // A comment-only edit keeps the caches.
    fs::write(
        exps.join("demo_walk.toml"),
        format!("# edited\n{DEMO_TOML}"),
    )
    .unwrap();
    let same = DemoWalk::new("demo_walk");
    run_experiment_with(&same, &opts).unwrap();
    assert_eq!(same.calls(), 0);
    // A value change in [ci] recomputes; one in [quick] does not matter for ci.
    fs::write(
        exps.join("demo_walk.toml"),
        DEMO_TOML.replace("n_steps = 300", "n_steps = 200"),
    )
    .unwrap();
    let changed = DemoWalk::new("demo_walk");
    let m = run_experiment_with(&changed, &opts).unwrap();
    assert_eq!(changed.calls(), 6);
    assert_eq!(
        Table::read_csv(&opts.out_dir.join("tasks/T=1__rep=0.csv"))
            .unwrap()
            .n_rows(),
        200
    );
    assert!(verify(&opts.out_dir).unwrap().ok);
    assert_eq!(m.tasks_cached, 0);
    fs::remove_dir_all(&root).unwrap();
}

#[test]
fn bad_configs_give_clear_errors_and_touch_nothing() {
    let (root, exps) = setup("config");
    let exp = DemoWalk::new("demo_walk");
    let opts = options(&root, &exps, "demo_walk", 1);
    let good = run_experiment_with(&exp, &opts).unwrap();

    let cases = [
        (
            DEMO_TOML.replace("replicas = 3", "replicas = 3\nreplicaz = 4"),
            "replicaz",
            "unknown field",
        ),
        (
            DEMO_TOML.replace("replicas = 3", "replicas = \"three\""),
            "replicas",
            "invalid type",
        ),
        (
            DEMO_TOML.replace("replicas = 3\n", ""),
            "replicas",
            "missing field",
        ),
    ];
    for (text, field, what) in cases {
        fs::write(exps.join("demo_walk.toml"), &text).unwrap();
        let err = run_experiment_with(&exp, &opts).unwrap_err();
        let msg = err.to_string();
        match &err {
            ExperimentError::Config {
                file,
                profile,
                field: f,
                message,
            } => {
                assert!(file.ends_with("demo_walk.toml"));
                assert_eq!(profile, "ci");
                assert_eq!(f, field, "{msg}");
                assert!(message.contains(what), "{msg}");
            }
            other => panic!("expected a config error, got {other}"),
        }
        assert!(
            msg.contains("demo_walk.toml") && msg.contains("[ci]"),
            "{msg}"
        );
        assert_eq!(err.exit_code(), 2);
        // The earlier complete run is untouched.
        assert_eq!(Manifest::read(&opts.out_dir).unwrap(), good);
    }
    // Unknown key lists what is allowed.
    fs::write(
        exps.join("demo_walk.toml"),
        DEMO_TOML.replace("replicas = 3", "replicas = 3\nreplicaz = 4"),
    )
    .unwrap();
    let msg = run_experiment_with(&exp, &opts).unwrap_err().to_string();
    assert!(msg.contains("periods") && msg.contains("n_steps"), "{msg}");

    // A missing profile.
    let no_ci = DEMO_TOML.replace(
        "[ci]\nperiods = [1.0, 4.0]\nreplicas = 3\nn_steps = 300\n",
        "",
    );
    fs::write(exps.join("demo_walk.toml"), no_ci).unwrap();
    let msg = run_experiment_with(&exp, &opts).unwrap_err().to_string();
    assert!(
        msg.contains("no [ci] table") && msg.contains("[quick], [paper]"),
        "{msg}"
    );

    // A missing file.
    fs::remove_file(exps.join("demo_walk.toml")).unwrap();
    let msg = run_experiment_with(&exp, &opts).unwrap_err().to_string();
    assert!(
        msg.contains("demo_walk.toml") && msg.contains("SANDPILE_EXPERIMENTS_DIR"),
        "{msg}"
    );
    fs::remove_dir_all(&root).unwrap();
}

#[test]
fn dependencies_are_checked_and_recorded() {
    let (root, exps) = setup("deps");
    let summary = DemoSummary;
    let opts = options(&root, &exps, "demo_summary", 1);
    let err = run_experiment_with(&summary, &opts).unwrap_err();
    let msg = err.to_string();
    assert!(
        matches!(err, ExperimentError::MissingDependency { .. }),
        "{msg}"
    );
    assert!(msg.contains("sandpile run demo_walk --profile ci"), "{msg}");
    assert_eq!(err.exit_code(), 4);

    let walk = DemoWalk::new("demo_walk");
    let dep = run_experiment_with(&walk, &options(&root, &exps, "demo_walk", 1)).unwrap();
    let m = run_experiment_with(&summary, &opts).unwrap();
    assert_eq!(m.dependencies.len(), 1);
    assert_eq!(m.dependencies[0].experiment, "demo_walk");
    assert_eq!(
        m.dependencies[0].content_fingerprint,
        dep.content_fingerprint()
    );
    let r = ResultDoc::read(&opts.out_dir.join("result.toml")).unwrap();
    assert_eq!(r.numbers["n_points"], 2.0);
    assert_eq!(r.experiment, "demo_summary");
    assert_eq!(r.profile, "ci");

    // A modified dependency output is refused.
    let msd = root.join("reports/ci/demo_walk/msd.csv");
    let mut text = fs::read_to_string(&msd).unwrap();
    text.push_str("8,1,0\n");
    fs::write(&msd, text).unwrap();
    let msg = run_experiment_with(&summary, &opts)
        .unwrap_err()
        .to_string();
    assert!(msg.contains("modified"), "{msg}");
    fs::remove_dir_all(&root).unwrap();
}

#[test]
fn shards_compute_their_share_then_a_plain_run_completes() {
    let (root, exps) = setup("shard");
    let clean = DemoWalk::new("demo_walk");
    let mut ref_opts = options(&root, &exps, "demo_walk", 2);
    ref_opts.out_dir = root.join("clean").join("demo_walk");
    let reference = run_experiment_with(&clean, &ref_opts).unwrap();

    let opts = options(&root, &exps, "demo_walk", 2);
    let mut total = 0;
    for index in 0..2 {
        let exp = DemoWalk::new("demo_walk");
        let mut o = opts.clone();
        o.shard = Some(Shard { index, count: 2 });
        let err = run_experiment_with(&exp, &o).unwrap_err();
        assert!(matches!(err, ExperimentError::ShardDone { .. }), "{err}");
        assert_eq!(err.exit_code(), 0);
        assert_eq!(exp.calls(), 3);
        total += exp.calls();
        assert!(!o.out_dir.join("manifest.json").exists());
    }
    assert_eq!(total, 6);
    let last = DemoWalk::new("demo_walk");
    let m = run_experiment_with(&last, &opts).unwrap();
    assert_eq!(last.calls(), 0);
    assert_eq!(m.content_fingerprint(), reference.content_fingerprint());
    fs::remove_dir_all(&root).unwrap();
}

#[test]
fn output_paths_are_checked() {
    struct Writer(&'static str);
    impl Experiment for Writer {
        fn name(&self) -> &'static str {
            "demo_walk"
        }
        fn target(&self) -> &'static str {
            "w"
        }
        fn title(&self) -> &'static str {
            "w"
        }
        fn run(&self, ctx: &mut RunContext) -> Result<(), ExperimentError> {
            ctx.write_text(self.0, "x")?;
            Ok(())
        }
    }
    let (root, exps) = setup("paths");
    let opts = options(&root, &exps, "demo_walk", 1);
    for bad in [
        "../escape.txt",
        "/abs.txt",
        "tasks/x.csv",
        "manifest.json",
        "result.toml",
        "a//b",
    ] {
        let err = run_experiment_with(&Writer(bad), &opts).unwrap_err();
        assert!(
            matches!(err, ExperimentError::InvalidPath { .. }),
            "{bad}: {err}"
        );
    }
    assert!(!root.join("reports/ci/escape.txt").exists());
    let m = run_experiment_with(&Writer("sub/dir/ok.txt"), &opts).unwrap();
    assert!(m.file("sub/dir/ok.txt").is_some());
    fs::remove_dir_all(&root).unwrap();
}

#[test]
fn registry_lookup_and_validation() {
    let walk: &'static dyn Experiment = DemoWalk::new("demo_walk").leak();
    let summary: &'static dyn Experiment = &DemoSummary;
    let reg = Registry::new(vec![walk, summary]).unwrap();
    assert_eq!(reg.get("demo").unwrap().name(), "demo_walk");
    assert_eq!(reg.get("demo_summary").unwrap().target(), "summary");
    let err = reg.get("fig99").err().expect("unknown name").to_string();
    assert!(
        err.contains("fig99") && err.contains("demo (demo_walk)"),
        "{err}"
    );
    let order: Vec<&str> = reg
        .dependency_order("summary")
        .unwrap()
        .iter()
        .map(|e| e.name())
        .collect();
    assert_eq!(order, vec!["demo_walk", "demo_summary"]);
    // Duplicates and unknown dependencies are refused.
    let twin: &'static dyn Experiment = DemoWalk::new("demo_walk").leak();
    assert!(Registry::new(vec![walk, twin]).is_err());
    assert!(Registry::new(vec![summary])
        .unwrap_err()
        .to_string()
        .contains("unknown"));
    let bad_name: &'static dyn Experiment = DemoWalk::new("Demo-Walk").leak();
    assert!(Registry::new(vec![bad_name]).is_err());
}

#[test]
fn report_collects_comparisons_plots_and_not_run_experiments() {
    let (root, exps) = setup("report");
    let walk: &'static DemoWalk = DemoWalk::new("demo_walk").leak();
    let reg = Registry::new(vec![walk, &DemoSummary]).unwrap();
    run_experiment_with(walk, &options(&root, &exps, "demo_walk", 2)).unwrap();
    let reports = root.join("reports");
    let paths = build_report(&reports, Profile::Ci, &reg).unwrap();
    assert_eq!(paths.html, reports.join("ci/index.html"));
    let html = fs::read_to_string(&paths.html).unwrap();
    let md = fs::read_to_string(&paths.markdown).unwrap();

    assert!(html.starts_with("<!DOCTYPE html>"));
    assert!(html.contains("Paper vs this run"));
    assert!(html.contains("<td>msd ratio</td>"), "comparison row");
    assert!(html.contains("msd ratio independent of T"));
    assert!(html.contains("claims of the paper"), "the summary's counts");
    assert!(
        html.contains("independent of T: |difference| &lt; 0.5"),
        "each claim with its rule"
    );
    assert!(
        md.contains("claims of the paper: **"),
        "counts lead the Markdown summary"
    );
    assert!(html.contains("make demo PROFILE=ci"));
    assert!(html.contains("<svg"), "SVG inlined");
    assert!(
        html.contains("MSD ratio against T"),
        "the plot's title is in the inlined SVG"
    );
    assert!(!html.contains("<?xml"));
    assert!(
        html.contains("Demo: random walks &lt;fed&gt; every T"),
        "titles escaped"
    );
    assert!(html.contains("href=\"demo_walk/msd.csv\""), "CSV linked");
    assert!(
        html.contains("href=\"demo_walk/manifest.json\""),
        "manifest linked"
    );
    assert!(
        html.contains("all ") && html.contains("files match"),
        "verification shown"
    );
    assert!(html.contains("Not run yet") && html.contains("make summary PROFILE=ci"));
    assert!(html.contains("Random walks diffuse"), "summary shown");

    assert!(md.contains("| msd ratio |"), "comparison row in markdown");
    assert!(
        md.contains("![msd.svg](demo_walk/msd.svg)"),
        "relative image link"
    );
    assert!(md.contains("[msd.csv](demo_walk/msd.csv)"));
    assert!(md.contains("Not run yet at this profile: `make summary PROFILE=ci`"));

    // Regenerating without new runs gives identical bytes.
    build_report(&reports, Profile::Ci, &reg).unwrap();
    assert_eq!(fs::read_to_string(&paths.html).unwrap(), html);

    // Tampering shows up in the report.
    fs::write(reports.join("ci/demo_walk/msd.csv"), "T [sqrt(d/g)]\n1\n").unwrap();
    build_report(&reports, Profile::Ci, &reg).unwrap();
    let html = fs::read_to_string(&paths.html).unwrap();
    assert!(html.contains("MODIFIED since the run"));
    fs::remove_dir_all(&root).unwrap();
}

/// The decide report answers for every claim: an experiment without a decide run shows its
/// quick run's claims, marked "[quick run]", and its section says so.
#[test]
fn decide_report_falls_back_to_the_quick_run() {
    let (root, exps) = setup("report-decide");
    let walk: &'static DemoWalk = DemoWalk::new("demo_walk").leak();
    let reg = Registry::new(vec![walk, &DemoSummary]).unwrap();
    let mut o = RunOptions::new(
        Profile::Quick,
        root.join("reports").join("quick").join("demo_walk"),
    );
    o.threads = Some(2);
    o.experiments_dir = Some(exps.clone());
    o.progress = false;
    run_experiment_with(walk, &o).unwrap();
    let reports = root.join("reports");
    let paths = build_report(&reports, Profile::Decide, &reg).unwrap();
    let md = fs::read_to_string(&paths.markdown).unwrap();
    assert!(md.contains("| msd ratio [quick run] |"), "{md}");
    assert!(md.contains("claims of the paper: **"), "{md}");
    assert!(
        md.contains("Its claims in the summary are the quick run's")
            && md.contains("../quick/index.md#demo_walk"),
        "{md}"
    );
    assert!(md.contains("Not run yet at this profile: `make summary PROFILE=decide`"));
    fs::remove_dir_all(&root).unwrap();
}

/// A run made with an earlier profile than `experiments/` holds no longer answers for its
/// experiment: the decide report falls back to the quick run and says why; the quick report
/// marks the claims and says so.
#[test]
fn report_tells_a_run_made_with_an_earlier_profile() {
    let (root, exps) = setup("report-stale");
    let decide = "\n[decide]\nperiods = [1.0, 4.0]\nreplicas = 3\nn_steps = 300\n";
    fs::write(exps.join("demo_walk.toml"), format!("{DEMO_TOML}{decide}")).unwrap();
    let walk: &'static DemoWalk = DemoWalk::new("demo_walk").leak();
    let reg = Registry::new(vec![walk, &DemoSummary]).unwrap();
    for profile in [Profile::Quick, Profile::Decide] {
        let mut o = options(&root, &exps, "demo_walk", 2);
        o.profile = profile;
        o.out_dir = root
            .join("reports")
            .join(profile.as_str())
            .join("demo_walk");
        run_experiment_with(walk, &o).unwrap();
    }
    // A run that reads demo_walk's quick outputs.
    let mut o = options(&root, &exps, "demo_summary", 1);
    o.profile = Profile::Quick;
    o.out_dir = root.join("reports/quick/demo_summary");
    run_experiment_with(&DemoSummary, &o).unwrap();
    let reports = root.join("reports");
    let md = |profile| {
        let paths = build_report_with(&reports, &exps, profile, &reg).unwrap();
        fs::read_to_string(paths.markdown).unwrap()
    };
    let fresh = md(Profile::Decide);
    assert!(fresh.contains("| msd ratio |"), "{fresh}");
    assert!(!fresh.contains("msd ratio [quick run]") && !fresh.contains("earlier"));
    // A comment does not change the profile; a value does.
    fs::write(
        exps.join("demo_walk.toml"),
        format!("# a comment\n{DEMO_TOML}{decide}"),
    )
    .unwrap();
    assert_eq!(md(Profile::Decide), fresh);
    fs::write(
        exps.join("demo_walk.toml"),
        format!("{DEMO_TOML}{}", decide.replace("300", "301")),
    )
    .unwrap();
    let stale = md(Profile::Decide);
    assert!(stale.contains("| msd ratio [quick run] |"), "{stale}");
    assert!(
        stale.contains("was made with an earlier [decide] profile of demo_walk.toml"),
        "{stale}"
    );
    let quick = md(Profile::Quick);
    assert!(
        quick.contains("| msd ratio |") && !quick.contains("earlier"),
        "{quick}"
    );
    fs::write(
        exps.join("demo_walk.toml"),
        format!(
            "{}{decide}",
            DEMO_TOML.replace("n_steps = 1000", "n_steps = 999")
        ),
    )
    .unwrap();
    let quick = md(Profile::Quick);
    assert!(quick.contains("| msd ratio [out of date] |"), "{quick}");
    assert!(quick.contains("**This run was made with an earlier [quick] profile"));
    assert!(
        quick.contains("**This run read demo_walk, whose run was made with an earlier [quick]"),
        "a run reading a stale one is stale too: {quick}"
    );
    fs::remove_dir_all(&root).unwrap();
}

#[test]
fn golden_summary_matches_snapshot() {
    let (root, exps) = setup("golden");
    let exp = DemoWalk::new("demo_walk");
    let opts = options(&root, &exps, "demo_walk", 2);
    run_experiment_with(&exp, &opts).unwrap();
    let summary = sandpile::experiment::golden::golden_summary(&opts.out_dir).unwrap();
    // Only raw simulation data (the task caches) is pinned; derived CSVs are not.
    let files = summary["files"].as_object().unwrap();
    assert!(files.contains_key("tasks/T=1__rep=0.csv") && !files.contains_key("msd.csv"));
    assert!(!files
        .keys()
        .any(|k| k.ends_with(".svg") || k.ends_with(".json") || k.ends_with(".toml")));
    assert_eq!(summary["n_seeds"], 6);

    let mut settings = insta::Settings::clone_current();
    settings.set_snapshot_path(concat!(env!("CARGO_MANIFEST_DIR"), "/golden"));
    settings.set_prepend_module_to_snapshot(false);
    settings.bind(|| {
        insta::assert_json_snapshot!("demo_walk_ci", summary, {
            ".numbers.*" => insta::rounded_redaction(3),
            ".comparisons[].ours" => insta::rounded_redaction(3),
        });
    });

    // A tampered directory cannot produce a golden summary.
    fs::write(opts.out_dir.join("msd.csv"), "x\n1\n").unwrap();
    assert!(sandpile::experiment::golden::golden_summary(&opts.out_dir).is_err());
    fs::remove_dir_all(&root).unwrap();
}

/// The decide profile keeps its task caches gzip-compressed: the run writes `tasks/*.csv.gz`
/// (listed and hashed as stored), a second run reuses them, a plain cache left from before is
/// compressed in place and reused, and the outputs are those of the same run kept plain.
#[test]
fn decide_profile_compresses_task_caches() {
    let (root, exps) = setup("decide-gz");
    let decide =
        format!("{DEMO_TOML}\n[decide]\nperiods = [1.0, 4.0]\nreplicas = 3\nn_steps = 300\n");
    fs::write(exps.join("demo_walk.toml"), decide).unwrap();
    let walk: &'static DemoWalk = DemoWalk::new("demo_walk").leak();
    let mut opts = options(&root, &exps, "demo_walk", 2);
    opts.profile = Profile::Decide;
    opts.out_dir = root.join("reports/decide/demo_walk");
    let first = run_experiment_with(walk, &opts).unwrap();
    let tasks = opts.out_dir.join("tasks");
    let gz: Vec<String> = fs::read_dir(&tasks)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|n| n.ends_with(".csv.gz"))
        .collect();
    assert_eq!(gz.len(), 6, "{gz:?}");
    assert!(first.files.iter().any(|f| f.path.ends_with(".csv.gz")));
    assert!(sandpile::experiment::verify(&opts.out_dir).unwrap().ok);
    // Reused.
    let again = run_experiment_with(walk, &opts).unwrap();
    assert_eq!(again.content_fingerprint(), first.content_fingerprint());
    // A plain cache from before compression: compressed in place, the same table.
    let name = &gz[0];
    let path = tasks.join(name);
    let table = Table::read_csv(&path).unwrap();
    let plain = tasks.join(name.trim_end_matches(".gz"));
    table.write_csv(&plain).unwrap();
    fs::remove_file(&path).unwrap();
    let migrated = run_experiment_with(walk, &opts).unwrap();
    assert!(!plain.exists() && path.exists());
    assert_eq!(migrated.content_fingerprint(), first.content_fingerprint());
    let _ = fs::remove_dir_all(&root);
}
