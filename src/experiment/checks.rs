//! Artefact checks: an experiment re-run under a variant of its profile (half the time step,
//! sleeping off, a longer warm-up), to see whether a number that disagrees with the paper moves
//! when a modelling shortcut or a run length changes.
//!
//! A check is a profile file `experiments/checks/<experiment>__<variant>.toml` holding the one
//! profile it varies, run with `sandpile run <experiment> --profile P --config
//! experiments/checks/<check>.toml --out reports/P/checks/<check>` (`make checks PROFILE=P`;
//! the decide campaign queues them as `checks/<check>`). Its output is an ordinary experiment
//! directory with its own manifest, so `sandpile verify reports/P` verifies it too. Its seeds
//! are the experiment's own, from (experiment, point, replica): a check's replica r starts from
//! the same seed as the run's, but a changed time step, sleeping rule or warm-up makes the
//! trajectories part within a few collisions, so the two are treated as independent.
//!
//! [`collect`] reads a profile's checks of one experiment; [`rows`] pairs each check's numbers
//! with the run's by quantity and gives the shift, check minus run, with the two errors added
//! in quadrature and a 95% (1.96 sigma) test; [`changes`] says in words what the check changed.
//!
//! A disagreement stands only if it survives its experiment's checks ([`undermines`]): every
//! check that shifts any of the experiment's numbers beyond their errors must measure the
//! disagreeing quantity too and disagree there as well. Otherwise the report calls the claim
//! undecided and names the check: the run that disagrees rests on a setting that moves it, and
//! the run without that setting does not decide.

use std::path::Path;

use super::manifest::{verify, Manifest, MANIFEST_FILE};
use super::result::{value_with_error, ResultDoc, DISAGREES, RESULT_FILE};

/// The directory below a profile's report directory that holds its checks.
pub const CHECKS_DIR: &str = "checks";

/// One check's run, as read back from `reports/<profile>/checks/<name>/`.
pub struct CheckRun {
    /// The check's name (its directory and its profile file's stem).
    pub name: String,
    /// Its profile's canonical TOML, from its manifest.
    pub profile_text: String,
    /// Its result (comparisons).
    pub result: ResultDoc,
    /// Whether every file matches its manifest hash.
    pub verified: bool,
}

/// The checks of experiment `experiment` under `profile_dir` (`reports/<profile>`), sorted by
/// name; directories without a readable manifest or result are skipped (an unfinished check).
pub fn collect(profile_dir: &Path, experiment: &str) -> Vec<CheckRun> {
    let dir = profile_dir.join(CHECKS_DIR);
    let Ok(entries) = std::fs::read_dir(&dir) else {
        return Vec::new();
    };
    let mut dirs: Vec<_> = entries
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.join(MANIFEST_FILE).is_file())
        .collect();
    dirs.sort();
    dirs.iter()
        .filter_map(|d| {
            let manifest = Manifest::read(d).ok()?;
            if manifest.experiment != experiment {
                return None;
            }
            let result = ResultDoc::read(&d.join(RESULT_FILE)).ok()?;
            let verified = verify(d).map(|v| v.ok).unwrap_or(false);
            Some(CheckRun {
                name: d.file_name()?.to_string_lossy().into_owned(),
                profile_text: manifest.config_profile_text,
                result,
                verified,
            })
        })
        .collect()
}

/// What `check` (a profile's canonical TOML, as in a manifest) changes from `base`: every key
/// whose value differs, `key = check value (run: base value)`, and the keys one has and the
/// other lacks; "nothing" when they are equal. Both texts hold one table, `[profile]`.
pub fn changes(base: &str, check: &str) -> String {
    let table = |text: &str| -> toml::Table {
        let doc: toml::Table = text.parse().unwrap_or_default();
        doc.into_iter()
            .next()
            .and_then(|(_, v)| v.as_table().cloned())
            .unwrap_or_default()
    };
    let (b, c) = (table(base), table(check));
    let mut out = Vec::new();
    for (k, v) in &c {
        match b.get(k) {
            Some(bv) if bv == v => {}
            Some(bv) => out.push(format!("{k} = {v} (run: {bv})")),
            None => out.push(format!("{k} = {v} (run: default)")),
        }
    }
    for (k, bv) in &b {
        if !c.contains_key(k) {
            out.push(format!("{k} = default (run: {bv})"));
        }
    }
    if out.is_empty() {
        "nothing".into()
    } else {
        out.join("; ")
    }
}

/// One quantity of one check beside the run's.
#[derive(Clone, Debug, PartialEq)]
pub struct CheckRow {
    /// The check's name.
    pub check: String,
    /// What the check changed ([`changes`]).
    pub changes: String,
    /// The quantity, as both results name it.
    pub quantity: String,
    /// The check's value with its error and unit.
    pub check_value: String,
    /// The run's value with its error and unit.
    pub run_value: String,
    /// Check minus run, with the errors added in quadrature.
    pub shift: f64,
    /// The shift's one-sigma error.
    pub shift_err: f64,
    /// The check's own verdict on the quantity (`reproduced`, `disagrees`, ...).
    pub check_verdict: String,
    /// Whether every file of the check matches its manifest.
    pub verified: bool,
}

impl CheckRow {
    /// The shift as text, `+0.12 ± 0.10`.
    pub fn shift_text(&self) -> String {
        let s = value_with_error(self.shift, Some(self.shift_err));
        if self.shift >= 0.0 {
            format!("+{s}")
        } else {
            s
        }
    }

    /// Whether the shift's 95% interval (1.96 sigma) excludes zero.
    pub fn shifts(&self) -> bool {
        self.shift.abs() > 1.96 * self.shift_err
    }

    /// The verdict in words: `shifts` or `no shift beyond error`.
    pub fn verdict(&self) -> &'static str {
        if self.shifts() {
            "shifts"
        } else {
            "no shift beyond error"
        }
    }
}

/// The rows of `checks` against the run (`base`, with its manifest's profile text
/// `base_profile`): one per quantity that both name with a finite value and error, in the
/// run's order, check by check.
pub fn rows(base: &ResultDoc, base_profile: &str, checks: &[CheckRun]) -> Vec<CheckRow> {
    let mut out = Vec::new();
    for ch in checks {
        let what = changes(base_profile, &ch.profile_text);
        for b in &base.comparisons {
            let Some(c) = ch
                .result
                .comparisons
                .iter()
                .find(|c| c.quantity == b.quantity)
            else {
                continue;
            };
            let (Some(be), Some(ce)) = (b.ours_err, c.ours_err) else {
                continue;
            };
            if !(b.ours.is_finite() && c.ours.is_finite() && be.is_finite() && ce.is_finite()) {
                continue;
            }
            out.push(CheckRow {
                check: ch.name.clone(),
                changes: what.clone(),
                quantity: b.quantity.clone(),
                check_value: c.ours_text(),
                run_value: b.ours_text(),
                shift: c.ours - b.ours,
                shift_err: be.hypot(ce),
                check_verdict: c.verdict.clone(),
                verified: ch.verified,
            });
        }
    }
    out
}

/// Why the disagreement on `quantity` does not survive the checks in `rows` (all of one
/// experiment), or `None` if it does: for each check that shifts some quantity beyond its error
/// (in check order), the claim needs that check's own verdict on `quantity` to be `disagrees`;
/// where it is not, or the check does not measure `quantity`, the reason names the check, what
/// it changed and its shift.
pub fn undermines(quantity: &str, rows: &[CheckRow]) -> Option<String> {
    let mut names: Vec<&str> = rows.iter().map(|r| r.check.as_str()).collect();
    names.dedup();
    let mut reasons = Vec::new();
    for name in names {
        let of_check: Vec<&CheckRow> = rows.iter().filter(|r| r.check == name).collect();
        let Some(moved) = of_check.iter().find(|r| r.shifts()) else {
            continue;
        };
        match of_check.iter().find(|r| r.quantity == quantity) {
            Some(r) if r.check_verdict == DISAGREES => {}
            Some(r) => reasons.push(format!(
                "{name} ({}) shifts it by {} to {}, where it is {}",
                r.changes,
                r.shift_text(),
                r.check_value,
                r.check_verdict
            )),
            None => reasons.push(format!(
                "{name} ({}) shifts {} by {} and does not measure this claim",
                moved.changes,
                moved.quantity,
                moved.shift_text()
            )),
        }
    }
    (!reasons.is_empty()).then(|| reasons.join("; "))
}

/// The checks of `quantity` among `rows`, in one line for the summary: `no_sleep: +0.05 ±
/// 0.13 (no shift beyond error); ...`; empty if none.
pub fn summary_line(rows: &[CheckRow], quantity: &str) -> String {
    rows.iter()
        .filter(|r| r.quantity == quantity)
        .map(|r| format!("{}: {} ({})", r.check, r.shift_text(), r.verdict()))
        .collect::<Vec<_>>()
        .join("; ")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn changes_names_every_differing_key() {
        let base = "[decide]\nwidths = [20.0, 40.0]\nsleep = true\nwarmup = 1000.0\n";
        let check = "[decide]\nwidths = [20.0]\nsleep = false\nwarmup = 1000.0\ndt = 0.0001\n";
        assert_eq!(
            changes(base, check),
            "dt = 0.0001 (run: default); sleep = false (run: true); widths = [20.0] (run: \
             [20.0, 40.0])"
        );
        assert_eq!(changes(base, base), "nothing");
        assert_eq!(
            changes(base, "[decide]\nwidths = [20.0, 40.0]\nsleep = true\n"),
            "warmup = default (run: 1000.0)"
        );
    }

    fn doc(quantities: &[(&str, f64, Option<f64>)]) -> ResultDoc {
        let mut text = String::from("experiment = \"x\"\nprofile = \"decide\"\n");
        for (q, v, e) in quantities {
            text.push_str(&format!(
                "[[comparisons]]\nquantity = \"{q}\"\nours = {v}\nverdict = \"n/a\"\n"
            ));
            if let Some(e) = e {
                text.push_str(&format!("ours_err = {e}\n"));
            }
        }
        ResultDoc::from_toml_str(&text, Path::new("result.toml")).unwrap()
    }

    #[test]
    fn a_shift_is_check_minus_run_with_errors_in_quadrature() {
        let base = doc(&[("T_a", 2.0, Some(0.3)), ("no error", 1.0, None)]);
        let check = CheckRun {
            name: "half_dt".into(),
            profile_text: String::new(),
            result: doc(&[("T_a", 2.5, Some(0.4)), ("no error", 1.0, Some(0.1))]),
            verified: true,
        };
        let r = rows(&base, "", &[check]);
        assert_eq!(r.len(), 1, "a quantity without the run's error has no row");
        assert_eq!(r[0].quantity, "T_a");
        assert!((r[0].shift - 0.5).abs() < 1e-12);
        assert!((r[0].shift_err - 0.5).abs() < 1e-12); // hypot(0.3, 0.4)
        assert!(
            !r[0].shifts(),
            "0.5 +- 0.5 is within 1.96 sigma of no shift"
        );
        assert_eq!(r[0].shift_text(), "+0.50 ± 0.50");
        assert_eq!(
            summary_line(&r, "T_a"),
            "half_dt: +0.50 ± 0.50 (no shift beyond error)"
        );
        let big = CheckRow {
            shift: 1.0,
            shift_err: 0.5,
            ..r[0].clone()
        };
        assert!(big.shifts(), "1.0 +- 0.5 is 2 sigma away");
    }

    /// A disagreement stands only if every check that moves the experiment's numbers disagrees
    /// on it too; a check that moves nothing leaves it alone.
    #[test]
    fn a_disagreement_survives_only_checks_that_disagree_too() {
        let row = |check: &str, quantity: &str, shift: f64, verdict: &str| CheckRow {
            check: check.into(),
            changes: "sleep = false (run: true)".into(),
            quantity: quantity.into(),
            check_value: "2.7 ± 0.2".into(),
            run_value: "2.1 ± 0.1".into(),
            shift,
            shift_err: 0.2,
            check_verdict: verdict.into(),
            verified: true,
        };
        let still = [row("long_warmup", "T_a", 0.1, "undecided")];
        assert_eq!(undermines("T_a", &still), None, "0.1 +- 0.2 moves nothing");
        let agrees = [row("no_sleep", "T_a", 0.6, DISAGREES)];
        assert_eq!(
            undermines("T_a", &agrees),
            None,
            "moved, but disagrees there too"
        );
        let moved = [
            row("long_warmup", "T_a", 0.1, "undecided"),
            row("no_sleep", "T_a", 0.6, "undecided"),
        ];
        let why = undermines("T_a", &moved).expect("moved to an undecided value");
        assert!(why.starts_with("no_sleep (sleep = false (run: true)) shifts it by +0.60"));
        assert!(why.ends_with("where it is undecided"), "{why}");
        let other = [row("no_sleep", "T_a, w = 20", 0.6, "undecided")];
        let why = undermines("T_a(80) - T_a(20)", &other).expect("unmeasured by the check");
        assert!(
            why.contains("shifts T_a, w = 20 by +0.60 ± 0.20 and does not measure"),
            "{why}"
        );
    }
}
