//! The command-line functions end to end, with the reports root and experiments dir taken from
//! the environment (a separate test binary, one test, so setting the variables races nothing).

mod common;

use std::fs;

use clap::Parser;
use common::*;
use sandpile::experiment::cli::{self, Cli, ListArgs, RunArgs, VerifyArgs};
use sandpile::experiment::*;

#[test]
fn run_list_verify_report_through_the_cli() {
    let (root, exps) = setup("cli");
    let reports = root.join("reports");
    std::env::set_var("SANDPILE_EXPERIMENTS_DIR", &exps);
    std::env::set_var("SANDPILE_REPORTS_DIR", &reports);
    assert_eq!(experiments_dir(), exps);
    assert_eq!(reports_root(), reports);

    let walk: &'static DemoWalk = DemoWalk::new("demo_walk").leak();
    let reg = Registry::new(vec![walk, &DemoSummary]).unwrap();

    // Nothing run yet.
    let listing = cli::list(
        &ListArgs {
            profile: Profile::Ci,
        },
        &reg,
    );
    assert!(
        listing.contains("demo") && listing.contains("not run"),
        "{listing}"
    );

    // `run summary --with-deps` runs demo_walk first, into the default directories.
    let args = Cli::try_parse_from([
        "sandpile",
        "run",
        "summary",
        "--profile",
        "ci",
        "--threads",
        "2",
        "--with-deps",
        "--no-progress",
    ])
    .unwrap();
    let out = cli::dispatch(&args, &reg).unwrap();
    assert!(
        out.contains("demo_walk:") && out.contains("demo_summary:"),
        "{out}"
    );
    assert_eq!(walk.calls(), 6);
    assert!(reports.join("ci/demo_walk/manifest.json").is_file());
    assert!(reports.join("ci/demo_summary/manifest.json").is_file());

    // Again: the dependency is up to date and is not re-run.
    let run_args = RunArgs {
        name: "demo_summary".into(),
        profile: Profile::Ci,
        out: None,
        threads: Some(1),
        fresh: false,
        with_deps: true,
        shard: None,
        deps_dir: None,
        no_progress: true,
        config: None,
    };
    let manifests = cli::run(&run_args, &reg).unwrap();
    assert_eq!(manifests.len(), 1);
    assert_eq!(manifests[0].experiment, "demo_summary");

    let listing = cli::list(
        &ListArgs {
            profile: Profile::Ci,
        },
        &reg,
    );
    assert_eq!(listing.matches("done").count(), 2, "{listing}");

    // verify one directory, and the whole profile directory.
    let one = cli::verify(&VerifyArgs {
        dir: reports.join("ci/demo_walk"),
    })
    .unwrap();
    assert_eq!(one.len(), 1);
    let all = cli::verify(&VerifyArgs {
        dir: reports.join("ci"),
    })
    .unwrap();
    assert_eq!(all.len(), 2);
    fs::write(reports.join("ci/demo_walk/msd.csv"), "x\n1\n").unwrap();
    let err = cli::verify(&VerifyArgs {
        dir: reports.join("ci"),
    })
    .unwrap_err();
    assert_eq!(err.exit_code(), 3);
    assert!(err.to_string().contains("msd.csv"), "{err}");
    let err = cli::verify(&VerifyArgs { dir: root.clone() }).unwrap_err();
    assert!(err.to_string().contains("no manifest.json"), "{err}");

    // --with-deps re-runs the modified dependency (from its caches: no task recomputed).
    let manifests = cli::run(&run_args, &reg).unwrap();
    assert_eq!(manifests.len(), 2);
    assert_eq!(walk.calls(), 6);
    assert!(verify(&reports.join("ci/demo_walk")).unwrap().ok);

    // report.
    let args = Cli::try_parse_from(["sandpile", "report", "--profile", "ci"]).unwrap();
    let out = cli::dispatch(&args, &reg).unwrap();
    assert!(out.contains("index.html"), "{out}");
    let html = fs::read_to_string(reports.join("ci/index.html")).unwrap();
    assert!(html.contains("msd ratio") && html.contains("<svg"));

    // A variation: an edited copy of the config, run with --config into its own directory; the
    // manifest records the file and its profile, the standard run is untouched.
    let variant = root.join("my_walk.toml");
    fs::write(&variant, DEMO_TOML.replace("replicas = 3", "replicas = 2")).unwrap();
    let standard = fs::read(reports.join("ci/demo_walk/manifest.json")).unwrap();
    let mine = root.join("mine");
    let with_config = |file: &str| {
        let out = mine.to_str().unwrap();
        let argv = [
            "sandpile",
            "run",
            "demo_walk",
            "--profile",
            "ci",
            "--config",
            file,
        ];
        Cli::try_parse_from(argv.into_iter().chain(["--out", out, "--no-progress"])).unwrap()
    };
    let args = with_config(variant.to_str().unwrap());
    cli::dispatch(&args, &reg).unwrap();
    let m: Manifest =
        serde_json::from_slice(&fs::read(mine.join("manifest.json")).unwrap()).unwrap();
    assert!(m.config_file.ends_with("my_walk.toml"), "{}", m.config_file);
    assert!(
        m.config_profile_text.contains("replicas = 2"),
        "{}",
        m.config_profile_text
    );
    assert_eq!(
        fs::read(reports.join("ci/demo_walk/manifest.json")).unwrap(),
        standard
    );
    // --config without --out is refused (it would overwrite the standard run).
    assert!(Cli::try_parse_from(["sandpile", "run", "demo_walk", "--config", "x.toml"]).is_err());
    // A missing file names itself.
    let args = with_config("/nonexistent/v.toml");
    let err = cli::dispatch(&args, &reg).unwrap_err();
    assert_eq!(err.exit_code(), 2);
    assert!(err.to_string().contains("/nonexistent/v.toml"), "{err}");

    // An unknown experiment is a usage error naming the known ones.
    let args = Cli::try_parse_from(["sandpile", "run", "fig99", "--profile", "ci"]).unwrap();
    let err = cli::dispatch(&args, &reg).unwrap_err();
    assert_eq!(err.exit_code(), 2);
    assert!(err.to_string().contains("summary (demo_summary)"), "{err}");
    fs::remove_dir_all(&root).unwrap();
}
