//! Golden summaries of an experiment run, for insta snapshot tests of the `ci` profiles.
//!
//! [`golden_summary`] verifies an experiment directory against its manifest and condenses it
//! into a JSON value: the SHA-256 of every raw data file (the task caches under `tasks/`; not derived CSVs, the
//! SVGs, whose bytes depend on the plotting library, nor the manifest or `result.toml`), the
//! result's `[numbers]`, and each comparison's value and verdict. Hashes pin the raw data
//! bit-for-bit; the numbers are for humans reading a snapshot diff and are rounded by an insta
//! redaction so the snapshot states what matters.
//!
//! Intended use, in `tests/golden.rs` of the crate (snapshots live in `<crate>/golden/`):
//!
//! ```ignore
//! use sandpile::experiment::{golden::golden_summary, run_experiment, Profile};
//!
//! #[test]
//! fn fig10_ci_golden() {
//!     let dir = std::env::temp_dir().join(format!("sandpile-golden-fig10-{}", std::process::id()));
//!     let _ = std::fs::remove_dir_all(&dir);
//!     run_experiment(&sandpile::experiments::FIG10, Profile::Ci, &dir, Some(2)).unwrap();
//!     let summary = golden_summary(&dir).unwrap();
//!     let mut settings = insta::Settings::clone_current();
//!     settings.set_snapshot_path(concat!(env!("CARGO_MANIFEST_DIR"), "/golden"));
//!     settings.set_prepend_module_to_snapshot(false);
//!     settings.bind(|| {
//!         insta::assert_json_snapshot!("fig10_random_feed", summary, {
//!             ".numbers.*" => insta::rounded_redaction(3),
//!             ".comparisons[].ours" => insta::rounded_redaction(3),
//!         });
//!     });
//! }
//! ```
//!
//! How insta behaves (checked against insta 1.x's source): `set_snapshot_path` takes a path
//! that, if relative, is relative to the test file's directory, so an absolute
//! `CARGO_MANIFEST_DIR` path is the robust choice; the snapshot file is then
//! `golden/fig10_random_feed.snap`. `rounded_redaction(n)` replaces every float matched by the
//! selector with `(x * 10^n).round() / 10^n` (integers and strings pass through): decimals, not
//! significant digits, so give very small quantities a scaled name in `[numbers]`. On a
//! mismatch the assertion fails; outside CI insta also writes `golden/<name>.snap.new`, which
//! `cargo insta review` (or `cargo insta accept`) turns into the new snapshot. With `CI=true`
//! insta writes nothing and only fails, so a changed golden must be reviewed and committed.
//! A new snapshot is accepted in place with `INSTA_UPDATE=always cargo test`.
//!
//! Raw-data hashes assume bit-identical floating point: the same results on every x86-64 and
//! aarch64 machine as long as the code uses only IEEE operations, but transcendental functions
//! from the platform's libm may differ between operating systems.

use std::collections::BTreeMap;
use std::path::Path;

use serde_json::{json, Map, Value};

use super::error::Result;
use super::manifest::{verify, Manifest};
use super::result::{ResultDoc, RESULT_FILE};

/// True for the files whose hashes a golden pins: the raw simulation outputs, i.e. the task caches
/// (`tasks/*.csv`). Derived CSVs (spectra, fits) are not hashed: they pass through libm functions
/// (the FFT's twiddle factors) that may differ in the last bit between platforms; their meaningful
/// digits are pinned through the rounded numbers instead.
pub fn is_raw_data(path: &str) -> bool {
    path.starts_with("tasks/") && (path.ends_with(".csv") || path.ends_with(".csv.gz"))
}

/// The golden summary of the experiment directory `out_dir`. Fails if the directory does not
/// verify against its manifest. See the module documentation.
pub fn golden_summary(out_dir: &Path) -> Result<Value> {
    verify(out_dir)?.into_result()?;
    let manifest = Manifest::read(out_dir)?;
    let files: BTreeMap<String, Value> = manifest
        .files
        .iter()
        .filter(|f| is_raw_data(&f.path))
        .map(|f| (f.path.clone(), Value::String(f.sha256.clone())))
        .collect();
    let result = if manifest.file(RESULT_FILE).is_some() {
        Some(ResultDoc::read(&out_dir.join(RESULT_FILE))?)
    } else {
        None
    };
    let mut numbers = Map::new();
    let mut comparisons = Vec::new();
    if let Some(r) = &result {
        for (k, v) in &r.numbers {
            numbers.insert(k.clone(), json!(v));
        }
        for c in &r.comparisons {
            comparisons.push(json!({
                "quantity": c.quantity,
                "ours": c.ours,
                "verdict": c.verdict,
            }));
        }
    }
    Ok(json!({
        "experiment": manifest.experiment,
        "profile": manifest.profile,
        "config_sha256": manifest.config_sha256,
        "n_seeds": manifest.seeds.len(),
        "files": files,
        "numbers": numbers,
        "comparisons": comparisons,
    }))
}
