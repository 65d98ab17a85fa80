//! Golden snapshots of every experiment's `ci` profile (in `golden/`, reviewed with
//! `cargo insta review`): the sha256 of the raw simulation data (task caches), which pins the
//! engine bit for bit, and the derived numbers rounded to 2 decimals (the ci profiles are tiny, so
//! their alphas carry no physics; their digits beyond that carry nothing at all). Under CI=true a
//! mismatch fails without writing anything. Also: the outputs do not depend on the thread count.

use sandpile::experiment::golden::golden_summary;
use sandpile::experiment::{run_experiment_with, Profile, RunOptions};
use std::path::PathBuf;

fn root(test: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("sandpile-golden-{test}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    d
}

fn run(name: &str, root: &std::path::Path, threads: usize) -> sandpile::experiment::Manifest {
    let registry = sandpile::experiments::registry();
    let exp = registry.get(name).unwrap();
    let mut opts = RunOptions::new(Profile::Ci, root.join("ci").join(exp.name()));
    opts.threads = Some(threads);
    opts.progress = false;
    run_experiment_with(exp, &opts).unwrap()
}

/// Every experiment of the registry, in dependency order, against its snapshot.
#[test]
fn ci_profiles_match_goldens() {
    let root = root("ci");
    let registry = sandpile::experiments::registry();
    let mut names: Vec<&str> = registry.iter().map(|e| e.name()).collect();
    // Dependencies first.
    names.sort_by_key(|n| registry.get(n).unwrap().depends_on().len());
    for name in names {
        run(name, &root, 2);
        let summary = golden_summary(&root.join("ci").join(name)).unwrap();
        let mut settings = insta::Settings::clone_current();
        settings.set_snapshot_path(concat!(env!("CARGO_MANIFEST_DIR"), "/golden"));
        settings.set_prepend_module_to_snapshot(false);
        settings.bind(|| {
            insta::assert_json_snapshot!(name, summary, {
                ".numbers.*" => insta::rounded_redaction(2),
                ".comparisons[].ours" => insta::rounded_redaction(2),
            });
        });
    }
    std::fs::remove_dir_all(&root).unwrap();
}

/// Running an experiment with 1 and with 2 threads, and twice, gives identical outputs
/// (manifest content fingerprints: every file's hash, the config hash and the seeds).
#[test]
fn outputs_do_not_depend_on_threads() {
    let base = root("threads");
    let (a, b) = (base.join("t1"), base.join("t2"));
    let one = run("fig10", &a, 1);
    let two = run("fig10", &b, 2);
    assert_eq!(one.content_fingerprint(), two.content_fingerprint());
    let _ = std::fs::remove_dir_all(&b);
    let again = run("fig10", &b, 2);
    assert_eq!(two.content_fingerprint(), again.content_fingerprint());
    std::fs::remove_dir_all(&base).unwrap();
}
