//! `result.toml`: an experiment's numbers beside the paper's, with a verdict for each.
//!
//! A [`ResultDoc`] holds a list of [`Comparison`]s (one quantity, our value with its uncertainty,
//! what the paper says, a verdict) and a free-form `[numbers]` table of derived values (fit
//! intercepts, counts, per-point exponents) that goldens snapshot and the report lists. The
//! verdict helpers make verdicts uniform across experiments:
//!
//! - [`verdict_value`]: our `x ± e` against a paper value `p` with a tolerance `tol`: "agrees" if
//!   `|x - p| <= tol + 2 e`, else "disagrees by +0.12 (3.1 sigma)";
//! - [`verdict_range`]: against a reported range (`T_a` "about 3 to 4"): "agrees" if
//!   `[x - 2e, x + 2e]` meets `[lo, hi]`, else "disagrees by" the distance to the nearer end;
//! - [`Comparison::trend`]: "trend reproduced" / "trend not reproduced" for a qualitative claim,
//!   decided by the experiment from its own numbers;
//! - "n/a" where the paper gives nothing to compare with.

use std::collections::BTreeMap;
use std::path::Path;

use serde::{Deserialize, Serialize};

use super::atomic::write_atomic;
use super::error::{ExperimentError, Result};

/// The file name of the result document in an experiment directory.
pub const RESULT_FILE: &str = "result.toml";

/// Verdict: our value is consistent with the paper's.
pub const AGREES: &str = "agrees";
/// Verdict: the paper's qualitative claim holds in our data.
pub const TREND_REPRODUCED: &str = "trend reproduced";
/// Verdict: the paper's qualitative claim does not hold in our data.
pub const TREND_NOT_REPRODUCED: &str = "trend not reproduced";
/// Verdict: nothing to compare with.
pub const NOT_APPLICABLE: &str = "n/a";

/// One quantity compared with the paper.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Comparison {
    /// What is compared, e.g. `alpha of x_top (T=2)`.
    pub quantity: String,
    /// Our value (NaN if it could not be computed).
    pub ours: f64,
    /// Our one-sigma uncertainty, if known.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub ours_err: Option<f64>,
    /// The unit of `ours`, empty if dimensionless.
    #[serde(default)]
    pub unit: String,
    /// What the paper reports, as text: `-0.96`, `about 3 to 4`, `rises towards -1`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub paper: Option<String>,
    /// The paper's number, when it gives one.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub paper_value: Option<f64>,
    /// `agrees`, `disagrees by X`, `trend reproduced`, `trend not reproduced` or `n/a`.
    pub verdict: String,
    /// Anything a reader needs to judge the verdict (fit range, number of series).
    #[serde(default)]
    pub note: String,
}

impl Comparison {
    /// Our `ours ± ours_err` against the paper's number `paper_value`, within `tolerance`
    /// (see [`verdict_value`]). The paper text is the number itself.
    pub fn value(
        quantity: impl Into<String>,
        unit: impl Into<String>,
        ours: f64,
        ours_err: Option<f64>,
        paper_value: f64,
        tolerance: f64,
    ) -> Self {
        Comparison {
            quantity: quantity.into(),
            ours,
            ours_err,
            unit: unit.into(),
            paper: Some(format_number(paper_value)),
            paper_value: Some(paper_value),
            verdict: verdict_value(ours, ours_err, paper_value, tolerance),
            note: String::new(),
        }
    }

    /// Our value against a range `[lo, hi]` the paper reports (see [`verdict_range`]);
    /// `paper_text` is how the paper says it, e.g. `about 3 to 4`.
    pub fn range(
        quantity: impl Into<String>,
        unit: impl Into<String>,
        ours: f64,
        ours_err: Option<f64>,
        (lo, hi): (f64, f64),
        paper_text: impl Into<String>,
    ) -> Self {
        Comparison {
            quantity: quantity.into(),
            ours,
            ours_err,
            unit: unit.into(),
            paper: Some(paper_text.into()),
            paper_value: Some(0.5 * (lo + hi)),
            verdict: verdict_range(ours, ours_err, lo, hi),
            note: String::new(),
        }
    }

    /// A qualitative claim of the paper (`paper_text`) and whether our data reproduce it; `ours`
    /// is the number the decision rests on (a slope, a difference, a correlation).
    pub fn trend(
        quantity: impl Into<String>,
        unit: impl Into<String>,
        ours: f64,
        paper_text: impl Into<String>,
        reproduced: bool,
    ) -> Self {
        Comparison {
            quantity: quantity.into(),
            ours,
            ours_err: None,
            unit: unit.into(),
            paper: Some(paper_text.into()),
            paper_value: None,
            verdict: if reproduced {
                TREND_REPRODUCED
            } else {
                TREND_NOT_REPRODUCED
            }
            .into(),
            note: String::new(),
        }
    }

    /// A number the paper does not report (verdict `n/a`).
    pub fn info(quantity: impl Into<String>, unit: impl Into<String>, ours: f64) -> Self {
        Comparison {
            quantity: quantity.into(),
            ours,
            ours_err: None,
            unit: unit.into(),
            paper: None,
            paper_value: None,
            verdict: NOT_APPLICABLE.into(),
            note: String::new(),
        }
    }

    /// Sets the uncertainty (builder).
    pub fn with_err(mut self, err: f64) -> Self {
        self.ours_err = Some(err);
        self
    }

    /// Sets the note (builder).
    pub fn with_note(mut self, note: impl Into<String>) -> Self {
        self.note = note.into();
        self
    }

    /// Replaces the paper text (builder), e.g. `-0.96 (Fig. 4)`.
    pub fn with_paper_text(mut self, text: impl Into<String>) -> Self {
        self.paper = Some(text.into());
        self
    }

    /// `ours ± err unit` as text for tables: the error to two significant digits and the value
    /// to the same decimal place (`-0.970 ± 0.020`), else the value to four digits.
    pub fn ours_text(&self) -> String {
        let mut s = match self.ours_err.filter(|e| e.is_finite() && *e > 0.0) {
            Some(e)
                if self.ours.is_finite() && (1e-6..1e5).contains(&e) && self.ours.abs() < 1e6 =>
            {
                let decimals = (1 - e.log10().floor() as i32).max(0) as usize;
                format!("{:.*} ± {:.*}", decimals, self.ours, decimals, e)
            }
            Some(e) => format!("{} ± {}", format_number(self.ours), format_number(e)),
            None => format_number(self.ours),
        };
        if !self.unit.is_empty() {
            s.push(' ');
            s.push_str(&self.unit);
        }
        s
    }
}

/// The verdict for `ours ± ours_err` against `paper` within `tolerance`: "agrees" if
/// `|ours - paper| <= tolerance + 2 ours_err`, else "disagrees by <ours - paper>" with the number
/// of sigmas when an uncertainty is known; "n/a (no value)" if `ours` is not finite.
pub fn verdict_value(ours: f64, ours_err: Option<f64>, paper: f64, tolerance: f64) -> String {
    if !ours.is_finite() {
        return format!("{NOT_APPLICABLE} (no value)");
    }
    let err = ours_err
        .filter(|e| e.is_finite() && *e >= 0.0)
        .unwrap_or(0.0);
    let diff = ours - paper;
    let allowed = tolerance.abs() + 2.0 * err;
    // A relative epsilon so that e.g. -1.06 against -0.96 +- 0.1 counts as the boundary it is.
    if diff.abs() <= allowed * (1.0 + 1e-9) {
        AGREES.into()
    } else {
        disagreement(diff, err)
    }
}

/// The verdict for `ours ± ours_err` against a range `[lo, hi]`: "agrees" if
/// `[ours - 2 err, ours + 2 err]` meets the range, else "disagrees by" the signed distance of
/// `ours` from the nearer end.
pub fn verdict_range(ours: f64, ours_err: Option<f64>, lo: f64, hi: f64) -> String {
    if !ours.is_finite() {
        return format!("{NOT_APPLICABLE} (no value)");
    }
    let (lo, hi) = if lo <= hi { (lo, hi) } else { (hi, lo) };
    let err = ours_err
        .filter(|e| e.is_finite() && *e >= 0.0)
        .unwrap_or(0.0);
    if ours + 2.0 * err >= lo && ours - 2.0 * err <= hi {
        AGREES.into()
    } else if ours < lo {
        disagreement(ours - lo, err)
    } else {
        disagreement(ours - hi, err)
    }
}

fn disagreement(diff: f64, err: f64) -> String {
    let mut s = format!(
        "disagrees by {}{}",
        if diff > 0.0 { "+" } else { "" },
        format_number(diff)
    );
    if err > 0.0 {
        s.push_str(&format!(" ({:.1} sigma)", diff.abs() / err));
    }
    s
}

/// True if a verdict counts as a success (agrees or trend reproduced).
pub fn verdict_is_success(verdict: &str) -> bool {
    verdict == AGREES || verdict == TREND_REPRODUCED
}

/// A number for humans: 4 significant digits, trailing zeros dropped, scientific notation for
/// magnitudes outside [1e-3, 1e5); `nan`/`inf` spelled out.
pub fn format_number(x: f64) -> String {
    if x.is_nan() {
        return "nan".into();
    }
    if x.is_infinite() {
        return if x > 0.0 { "inf".into() } else { "-inf".into() };
    }
    if x == 0.0 {
        return "0".into();
    }
    let a = x.abs();
    if (1e-3..1e5).contains(&a) {
        let decimals = (3 - a.log10().floor() as i32).max(0) as usize;
        let s = format!("{x:.decimals$}");
        trim_zeros(&s)
    } else {
        let s = format!("{x:.3e}");
        let (mant, exp) = s.split_once('e').unwrap_or((&s, "0"));
        format!("{}e{exp}", trim_zeros(mant))
    }
}

fn trim_zeros(s: &str) -> String {
    if s.contains('.') {
        s.trim_end_matches('0').trim_end_matches('.').to_string()
    } else {
        s.to_string()
    }
}

/// The contents of `result.toml`.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ResultDoc {
    /// The experiment's name (filled in by `RunContext::write_result`).
    #[serde(default)]
    pub experiment: String,
    /// The profile (filled in by `RunContext::write_result`).
    #[serde(default)]
    pub profile: String,
    /// One or two sentences on what the run found, for the report.
    #[serde(default)]
    pub summary: String,
    /// Caveats and remarks, one per entry.
    #[serde(default)]
    pub notes: Vec<String>,
    /// The paper-vs-ours rows.
    #[serde(default)]
    pub comparisons: Vec<Comparison>,
    /// Derived numbers by name, e.g. `alpha.T=2` = -0.97.
    #[serde(default)]
    pub numbers: BTreeMap<String, f64>,
}

impl ResultDoc {
    /// An empty document.
    pub fn new() -> Self {
        ResultDoc::default()
    }

    /// Adds a comparison.
    pub fn compare(&mut self, c: Comparison) -> &mut Self {
        self.comparisons.push(c);
        self
    }

    /// Sets a derived number.
    pub fn number(&mut self, name: impl Into<String>, value: f64) -> &mut Self {
        self.numbers.insert(name.into(), value);
        self
    }

    /// The TOML text.
    pub fn to_toml_string(&self) -> Result<String> {
        toml::to_string(self).map_err(|e| ExperimentError::Serde {
            action: "serialise",
            what: format!("{RESULT_FILE} of {}", self.experiment),
            message: e.to_string(),
        })
    }

    /// Parses TOML text; `origin` names the source in errors.
    pub fn from_toml_str(text: &str, origin: &Path) -> Result<Self> {
        toml::from_str(text).map_err(|e| ExperimentError::Serde {
            action: "parse",
            what: origin.display().to_string(),
            message: e.message().to_string(),
        })
    }

    /// Writes the document to `path` atomically.
    pub fn write(&self, path: &Path) -> Result<()> {
        write_atomic(path, self.to_toml_string()?.as_bytes())
    }

    /// Reads a document from `path`.
    pub fn read(path: &Path) -> Result<Self> {
        let text = std::fs::read_to_string(path).map_err(|e| ExperimentError::io(path, e))?;
        Self::from_toml_str(&text, path)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn value_verdicts() {
        assert_eq!(verdict_value(-0.97, Some(0.02), -0.96, 0.05), AGREES);
        assert_eq!(verdict_value(-0.90, Some(0.04), -0.96, 0.0), AGREES); // 0.06 <= 2 * 0.04
    }

    #[test]
    fn value_verdict_boundaries() {
        // 0.16 > 0.1: disagrees, 3.2 sigma.
        assert_eq!(
            verdict_value(-0.80, Some(0.05), -0.96, 0.0),
            "disagrees by +0.16 (3.2 sigma)"
        );
        assert_eq!(verdict_value(-1.2, None, -0.96, 0.1), "disagrees by -0.24");
        assert_eq!(verdict_value(-1.06, None, -0.96, 0.1), AGREES);
        assert_eq!(verdict_value(f64::NAN, None, -0.96, 0.1), "n/a (no value)");
    }

    #[test]
    fn range_verdicts() {
        assert_eq!(verdict_range(3.5, None, 3.0, 4.0), AGREES);
        assert_eq!(verdict_range(2.8, Some(0.1), 3.0, 4.0), AGREES);
        assert_eq!(
            verdict_range(2.5, Some(0.1), 3.0, 4.0),
            "disagrees by -0.5 (5.0 sigma)"
        );
        assert_eq!(verdict_range(5.0, None, 4.0, 3.0), "disagrees by +1");
        assert!(verdict_is_success(AGREES) && verdict_is_success(TREND_REPRODUCED));
        assert!(!verdict_is_success("disagrees by +1"));
    }

    #[test]
    fn number_formatting() {
        assert_eq!(format_number(-0.96), "-0.96");
        assert_eq!(format_number(1.23456), "1.235");
        assert_eq!(format_number(1234.4), "1234");
        assert_eq!(format_number(2.0e6), "2e6");
        assert_eq!(format_number(0.0005), "5e-4");
        assert_eq!(format_number(0.0), "0");
        assert_eq!(format_number(100.0), "100");
        assert_eq!(format_number(f64::NAN), "nan");
    }

    #[test]
    fn toml_round_trip() {
        let mut doc = ResultDoc::new();
        doc.experiment = "fig04_spectra".into();
        doc.profile = "ci".into();
        doc.summary = "Both spectra are power laws.".into();
        doc.notes.push("fit over 0.0005 < f < 0.01".into());
        doc.compare(Comparison::value(
            "alpha of x_top",
            "",
            -0.97,
            Some(0.03),
            -0.96,
            0.05,
        ));
        doc.compare(
            Comparison::range("T_a", "sqrt(d/g)", 3.4, None, (3.0, 4.0), "about 3 to 4")
                .with_note("w = 20, 40, 80"),
        );
        doc.compare(Comparison::trend(
            "d alpha / d T",
            "",
            -0.01,
            "alpha falls as T grows",
            true,
        ));
        doc.compare(Comparison::info("series", "", f64::NAN));
        doc.number("alpha.T=2", -0.97).number("intercept", 1e-300);
        let text = doc.to_toml_string().unwrap();
        let back = ResultDoc::from_toml_str(&text, Path::new("result.toml")).unwrap();
        // NaN != NaN: compare the NaN row separately.
        assert!(back.comparisons[3].ours.is_nan());
        let mut a = doc.clone();
        let mut b = back.clone();
        a.comparisons[3].ours = 0.0;
        b.comparisons[3].ours = 0.0;
        assert_eq!(a, b, "{text}");
        assert_eq!(back.numbers["intercept"].to_bits(), 1e-300f64.to_bits());
        assert_eq!(doc.comparisons[0].ours_text(), "-0.970 ± 0.030");
        assert_eq!(doc.comparisons[1].ours_text(), "3.4 sqrt(d/g)");
    }

    #[test]
    fn unknown_key_in_result_is_an_error() {
        let e = ResultDoc::from_toml_str("experimnt = \"x\"\n", Path::new("r.toml")).unwrap_err();
        assert!(e.to_string().contains("experimnt"), "{e}");
    }
}
