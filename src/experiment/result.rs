//! `result.toml`: an experiment's numbers beside the paper's, each claim with its decision rule
//! and a verdict.
//!
//! A [`ResultDoc`] holds a list of [`Comparison`]s (one quantity, our value with its one-sigma
//! error, what the paper says, the [`Rule`] that decides the claim, the verdict) and a free-form
//! `[numbers]` table of derived values (fit intercepts, counts, per-point exponents) that goldens
//! snapshot and the report lists.
//!
//! # Verdicts
//! A claim of the paper is a region of the quantity's values where it holds ([`Rule`]: e.g.
//! "alpha rises as T falls: rise > 0.3", "T_a independent of w: |difference| < 0.5"); the rule's
//! edges are the effect size that separates the claim from its failure. With our 95% interval
//! ([`Z95`] errors either side, or an interval given directly, e.g. a Wilson interval):
//!
//! - [`REPRODUCED`]: the whole interval lies inside the claim's region;
//! - [`DISAGREES`]: the whole interval lies outside it;
//! - [`UNDECIDED`]: the interval holds both the claim and its failure, or there is no error
//!   estimate for a quantity that has one (a stochastic number without replicas), or no value;
//! - [`NOT_APPLICABLE`]: the paper gives nothing to compare with ([`Comparison::info`]).
//!
//! A value without an error (`None`) is exact (a deterministic computation such as a two-grain
//! collision); a stochastic value whose error is not known passes `Some(f64::NAN)` and stays
//! undecided. For an undecided claim, [`Comparison::scale_to_decide`] says by how much the
//! replicas x length behind the number must grow for the interval to clear the rule's nearer
//! edge, assuming the error falls as 1/sqrt(replicas x length) and the value stays; with the
//! grain-steps of the runs behind it ([`Comparison::grain_steps`], filled in by the framework)
//! the report prices it in CPU-hours.

use std::collections::BTreeMap;
use std::path::Path;

use serde::{Deserialize, Serialize};

use super::atomic::write_atomic;
use super::error::{ExperimentError, Result};

/// The file name of the result document in an experiment directory.
pub const RESULT_FILE: &str = "result.toml";

/// Verdict: our 95% interval lies inside the claim's region.
pub const REPRODUCED: &str = "reproduced";
/// Verdict: our 95% interval lies outside the claim's region.
pub const DISAGREES: &str = "disagrees";
/// Verdict: our 95% interval holds both the claim and its failure (or there is no error).
pub const UNDECIDED: &str = "undecided";
/// Verdict: nothing to compare with.
pub const NOT_APPLICABLE: &str = "n/a";

/// The two-sided 95% quantile of the normal distribution: a 95% interval is ours +- Z95 errors.
pub const Z95: f64 = 1.959_963_984_540_054;

/// The largest [`Comparison::scale_to_decide`] recorded; beyond it (or with the value on the
/// rule's edge) more of the same runs would not decide the claim in any affordable time.
pub const MAX_SCALE: f64 = 1e6;

/// A claim's decision rule: the region `lo <= x <= hi` of the quantity where the claim holds
/// (an absent edge is unbounded), and the rule in words a reader can check.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Rule {
    /// The claim and its threshold in words, e.g. `alpha rises as T falls: rise > 0.3`.
    pub text: String,
    /// Lower edge of the claim's region (absent: unbounded below).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub lo: Option<f64>,
    /// Upper edge of the claim's region (absent: unbounded above).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub hi: Option<f64>,
}

impl Rule {
    /// The claim holds for x > `threshold`.
    pub fn above(threshold: f64, text: impl Into<String>) -> Self {
        Rule {
            text: text.into(),
            lo: Some(threshold),
            hi: None,
        }
    }

    /// The claim holds for x < `threshold`.
    pub fn below(threshold: f64, text: impl Into<String>) -> Self {
        Rule {
            text: text.into(),
            lo: None,
            hi: Some(threshold),
        }
    }

    /// The claim holds for `lo <= x <= hi`.
    pub fn within(lo: f64, hi: f64, text: impl Into<String>) -> Self {
        let (lo, hi) = if lo <= hi { (lo, hi) } else { (hi, lo) };
        Rule {
            text: text.into(),
            lo: Some(lo),
            hi: Some(hi),
        }
    }

    /// The claim holds for |x - value| <= `tolerance`.
    pub fn near(value: f64, tolerance: f64, text: impl Into<String>) -> Self {
        Rule::within(value - tolerance.abs(), value + tolerance.abs(), text)
    }

    /// A spectrum "like 1/f^a" (a = 1, 2; alpha = -a): alpha within 0.5 of -a, i.e. nearer to
    /// -a than to the neighbouring integer exponents (white noise 0, 1/f, 1/f^2, 1/f^3).
    pub fn exponent(a: f64) -> Self {
        Rule::near(
            -a,
            EXPONENT_TOLERANCE,
            format!(
                "1/f^{a}-like: alpha within {EXPONENT_TOLERANCE} of {} (nearer it than the \
                 neighbouring integer exponents)",
                -a
            ),
        )
    }

    /// Whether x lies in the claim's region.
    pub fn holds(&self, x: f64) -> bool {
        self.lo.is_none_or(|lo| x >= lo) && self.hi.is_none_or(|hi| x <= hi)
    }
}

/// Half the distance between neighbouring integer exponents: how far alpha may lie from -a and
/// still read as 1/f^a ([`Rule::exponent`]).
pub const EXPONENT_TOLERANCE: f64 = 0.5;

/// The verdict of a 95% interval `[ci_lo, ci_hi]` under `rule` (module docs).
pub fn decide(interval: [f64; 2], rule: &Rule) -> &'static str {
    let [a, b] = interval;
    if !(a.is_finite() && b.is_finite()) {
        return UNDECIDED;
    }
    if rule.holds(a) && rule.holds(b) {
        REPRODUCED
    } else if rule.hi.is_some_and(|hi| a > hi) || rule.lo.is_some_and(|lo| b < lo) {
        DISAGREES
    } else {
        UNDECIDED
    }
}

/// By how much the replicas x length behind `x` (95% interval `interval`) must grow for the
/// interval to clear the rule's edges it crosses, the error falling as 1/sqrt(replicas x length)
/// and `x` staying; `None` if that is infinite (x on an edge) or the interval is not finite.
pub fn scale_to_decide(x: f64, interval: [f64; 2], rule: &Rule) -> Option<f64> {
    let [a, b] = interval;
    if !(x.is_finite() && a.is_finite() && b.is_finite()) {
        return None;
    }
    let mut need: f64 = 1.0;
    // Each edge the interval crosses: its half-width on that side against x's distance to it.
    for edge in [rule.lo, rule.hi].into_iter().flatten() {
        let (half, room) = if edge >= x {
            (b - x, edge - x)
        } else {
            (x - a, x - edge)
        };
        let crosses = if edge >= x { b > edge } else { a < edge };
        if crosses {
            if room <= 0.0 {
                return None;
            }
            need = need.max((half / room).powi(2));
        }
    }
    Some(need).filter(|s| *s <= MAX_SCALE)
}

fn is_false(b: &bool) -> bool {
    !*b
}

/// One quantity compared with the paper.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Comparison {
    /// What is compared, e.g. `alpha of x_top (T=2)`.
    pub quantity: String,
    /// Our value (NaN if it could not be computed).
    pub ours: f64,
    /// Our one-sigma uncertainty: absent for an exact value, NaN where it is not known.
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
    /// The rule that decides the claim (absent for `n/a` rows).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub rule: Option<Rule>,
    /// Our 95% interval (absent for `n/a` rows and where no error is known).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub interval: Option<[f64; 2]>,
    /// `reproduced`, `disagrees`, `undecided` or `n/a` (module docs).
    pub verdict: String,
    /// For an undecided claim: how many times the replicas x length behind the number would
    /// decide it ([`scale_to_decide`]); absent when decided or when no amount would.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub scale_to_decide: Option<f64>,
    /// The grain-steps of the runs behind the number (upper bound of their work), filled in by
    /// the framework from the task points named with [`Comparison::from_points`], else the whole
    /// experiment's; with `scale_to_decide` it prices the decision.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub grain_steps: Option<f64>,
    /// The grain-steps' dimension (2 or 3), for the throughput that prices them.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub dim: Option<usize>,
    /// The degrees of freedom of a Student-t error (replicas or blocks less one), whose 95%
    /// interval is wider than the normal one: the cost to decide then scales the normal
    /// half-width, since more replicas also shrink the t factor.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub dof: Option<usize>,
    /// A check of the package's own (an engine shortcut's effect), not a claim of the paper.
    #[serde(default, skip_serializing_if = "is_false")]
    pub check: bool,
    /// The task points (labels of [`crate::experiment::Task::point`]) the number rests on.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub points: Vec<String>,
    /// Anything a reader needs to judge the verdict (fit range, number of series).
    #[serde(default)]
    pub note: String,
    /// Set by the report, never by an experiment: why an artefact check leaves a disagreement
    /// undecided (a check that shifts the experiment's numbers beyond their errors and does not
    /// disagree itself; [`crate::experiment::checks::undermines`]).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub artefact: Option<String>,
}

impl Comparison {
    /// A claim of the paper (`paper_text`) decided by `rule` from `ours` with one-sigma error
    /// `ours_err` (None: exact; NaN: not known, so undecided).
    pub fn claim(
        quantity: impl Into<String>,
        unit: impl Into<String>,
        ours: f64,
        ours_err: Option<f64>,
        paper_text: impl Into<String>,
        rule: Rule,
    ) -> Self {
        let mut c = Comparison {
            quantity: quantity.into(),
            ours,
            ours_err,
            unit: unit.into(),
            paper: Some(paper_text.into()),
            paper_value: None,
            rule: Some(rule),
            interval: None,
            verdict: String::new(),
            scale_to_decide: None,
            grain_steps: None,
            dim: None,
            dof: None,
            check: false,
            points: Vec::new(),
            note: String::new(),
            artefact: None,
        };
        c.interval = c.default_interval();
        c.redecide();
        c
    }

    /// Our `ours ± ours_err` against the paper's number `paper_value`: the claim holds within
    /// `tolerance` of it ([`Rule::near`]). The paper text is the number itself.
    pub fn value(
        quantity: impl Into<String>,
        unit: impl Into<String>,
        ours: f64,
        ours_err: Option<f64>,
        paper_value: f64,
        tolerance: f64,
    ) -> Self {
        let rule = Rule::near(
            paper_value,
            tolerance,
            format!(
                "within {} of the paper's {}",
                format_number(tolerance.abs()),
                format_number(paper_value)
            ),
        );
        let mut c = Comparison::claim(
            quantity,
            unit,
            ours,
            ours_err,
            format_number(paper_value),
            rule,
        );
        c.paper_value = Some(paper_value);
        c
    }

    /// Our value against a range `[lo, hi]` the paper reports ([`Rule::within`]); `paper_text`
    /// is how the paper says it, e.g. `about 3 to 4`.
    pub fn range(
        quantity: impl Into<String>,
        unit: impl Into<String>,
        ours: f64,
        ours_err: Option<f64>,
        (lo, hi): (f64, f64),
        paper_text: impl Into<String>,
    ) -> Self {
        let rule = Rule::within(
            lo,
            hi,
            format!(
                "in [{}, {}]",
                format_number(lo.min(hi)),
                format_number(lo.max(hi))
            ),
        );
        let mut c = Comparison::claim(quantity, unit, ours, ours_err, paper_text, rule);
        c.paper_value = Some(0.5 * (lo + hi));
        c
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
            rule: None,
            interval: None,
            verdict: NOT_APPLICABLE.into(),
            scale_to_decide: None,
            grain_steps: None,
            dim: None,
            dof: None,
            check: false,
            points: Vec::new(),
            note: String::new(),
            artefact: None,
        }
    }

    /// The 95% interval from `ours` and `ours_err` (None where either is not finite).
    fn default_interval(&self) -> Option<[f64; 2]> {
        if !self.ours.is_finite() {
            return None;
        }
        match self.ours_err {
            None => Some([self.ours, self.ours]),
            Some(e) if e.is_finite() && e >= 0.0 => {
                Some([self.ours - Z95 * e, self.ours + Z95 * e])
            }
            Some(_) => None,
        }
    }

    /// Recomputes the verdict and the scale to decide from the interval and the rule.
    fn redecide(&mut self) {
        let Some(rule) = &self.rule else {
            self.verdict = NOT_APPLICABLE.into();
            self.scale_to_decide = None;
            return;
        };
        self.verdict = match self.interval {
            Some(ci) => decide(ci, rule),
            None => UNDECIDED,
        }
        .into();
        // With a Student-t error the half-widths shrink faster than 1/sqrt(n) at first: scale
        // the normal ones (z / t of the half-widths).
        let normal = self
            .dof
            .map_or(1.0, |k| Z95 / crate::analysis::blocks::student_t95(k));
        self.scale_to_decide = match self.interval {
            Some([a, b]) if self.verdict == UNDECIDED => {
                let x = self.ours;
                scale_to_decide(x, [x - (x - a) * normal, x + (b - x) * normal], rule)
            }
            _ => None,
        };
    }

    /// Sets the uncertainty (builder) and decides again.
    pub fn with_err(mut self, err: f64) -> Self {
        self.ours_err = Some(err);
        if self.rule.is_some() {
            self.interval = self.default_interval();
            self.redecide();
        }
        self
    }

    /// Sets the 95% interval directly (builder; e.g. a Wilson interval of a proportion) and
    /// decides again.
    pub fn with_interval(mut self, lo: f64, hi: f64) -> Self {
        self.interval = Some([lo.min(hi), lo.max(hi)]);
        self.redecide();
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

    /// Says the error is Student's with `dof` degrees of freedom (builder; see [`Comparison::dof`]).
    pub fn with_dof(mut self, dof: usize) -> Self {
        self.dof = Some(dof.max(1));
        self.redecide();
        self
    }

    /// Marks the row as a check of the package's own, not a claim of the paper (builder).
    pub fn as_check(mut self) -> Self {
        self.check = true;
        self
    }

    /// Names the task points the number rests on (builder), for its cost to decide.
    pub fn from_points<S: Into<String>>(mut self, points: impl IntoIterator<Item = S>) -> Self {
        self.points = points.into_iter().map(Into::into).collect();
        self
    }

    /// The decision rule in words, with the 95% interval: for tables.
    pub fn rule_text(&self) -> String {
        match (&self.rule, self.interval) {
            (Some(r), Some([a, b])) if a != b => format!(
                "{}; 95% interval [{}, {}]",
                r.text,
                format_number(a),
                format_number(b)
            ),
            (Some(r), Some(_)) => format!("{} (exact value)", r.text),
            (Some(r), None) => format!("{}; no error estimate", r.text),
            (None, _) => String::new(),
        }
    }

    /// `ours ± err unit` as text for tables: the error to two significant digits and the value
    /// to the same decimal place (`-0.970 ± 0.020`), else the value to four digits.
    pub fn ours_text(&self) -> String {
        let mut s = value_with_error(self.ours, self.ours_err);
        if !self.unit.is_empty() {
            s.push(' ');
            s.push_str(&self.unit);
        }
        s
    }
}

/// `value ± err` for humans: the error to two significant digits and the value to the same
/// decimal place (`-0.970 ± 0.020`); without a usable error, the value to four digits.
pub fn value_with_error(value: f64, err: Option<f64>) -> String {
    match err.filter(|e| e.is_finite() && *e > 0.0) {
        Some(e) if value.is_finite() && (1e-6..1e5).contains(&e) && value.abs() < 1e6 => {
            let decimals = (1 - e.log10().floor() as i32).max(0) as usize;
            format!("{value:.decimals$} ± {e:.decimals$}")
        }
        Some(e) => format!("{} ± {}", format_number(value), format_number(e)),
        None => format_number(value),
    }
}

/// True if a verdict counts as a success (reproduced).
pub fn verdict_is_success(verdict: &str) -> bool {
    verdict == REPRODUCED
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
        // -0.97 +- 0.02 within 0.05 of -0.96: [-1.009, -0.931] inside [-1.01, -0.91].
        let c = Comparison::value("a", "", -0.97, Some(0.02), -0.96, 0.05);
        assert_eq!(c.verdict, REPRODUCED);
        // Far outside: [-0.898, -0.702] misses [-1.01, -0.91] entirely; with a tolerance of 0.1
        // the region [-1.06, -0.86] meets the interval: undecided.
        let c = Comparison::value("a", "", -0.80, Some(0.05), -0.96, 0.05);
        assert_eq!(c.verdict, DISAGREES);
        let c = Comparison::value("a", "", -0.80, Some(0.05), -0.96, 0.1);
        assert_eq!(c.verdict, UNDECIDED);
        // An exact value decides either way.
        assert_eq!(
            Comparison::value("a", "", -1.2, None, -0.96, 0.1).verdict,
            DISAGREES
        );
        assert_eq!(
            Comparison::value("a", "", -1.06, None, -0.96, 0.1).verdict,
            REPRODUCED
        );
        assert_eq!(
            Comparison::value("a", "", f64::NAN, None, -0.96, 0.1).verdict,
            UNDECIDED
        );
    }

    /// The rule of the honest-verdicts issue: an interval that holds both the claim and its
    /// failure is undecided, never a success; the examples the issue names.
    #[test]
    fn interval_holding_claim_and_failure_is_undecided() {
        // Fig. 5, w = 20, T = 1: -0.62 +- 0.28 against "1/f-like" [-1.5, -0.5].
        let c = Comparison::claim("a", "", -0.62, Some(0.28), "1/f", Rule::exponent(1.0));
        assert_eq!(c.verdict, UNDECIDED);
        // T_a 2.5 +- 0.67 against 3 to 4: [1.19, 3.81] holds both. (The issue's 1.67 +- 0.67,
        // once "agrees" by a 2-sigma overlap, has the 95% interval [0.36, 2.98]: it disagrees.)
        let c = Comparison::range("T_a", "", 2.5, Some(0.67), (3.0, 4.0), "about 3 to 4");
        assert_eq!(c.verdict, UNDECIDED);
        let c = Comparison::range("T_a", "", 1.67, Some(0.67), (3.0, 4.0), "about 3 to 4");
        assert_eq!(c.verdict, DISAGREES);
        // A stochastic number without an error is undecided whatever its value.
        let c = Comparison::claim("a", "", -1.0, Some(f64::NAN), "1/f", Rule::exponent(1.0));
        assert_eq!(c.verdict, UNDECIDED);
        assert_eq!(c.scale_to_decide, None);
        // Every interval that straddles an edge, on a grid of values and errors.
        for rule in [
            Rule::above(0.3, "rise > 0.3"),
            Rule::below(0.5, "spread < 0.5"),
            Rule::exponent(1.0),
        ] {
            for i in -40..=40 {
                for j in 1..=20 {
                    let (x, e) = (0.05 * i as f64, 0.03 * j as f64);
                    let c = Comparison::claim("q", "", x, Some(e), "p", rule.clone());
                    let (a, b) = (x - Z95 * e, x + Z95 * e);
                    // The interval meets the claim's region, and leaves it somewhere.
                    let meets =
                        rule.hi.is_none_or(|hi| a <= hi) && rule.lo.is_none_or(|lo| b >= lo);
                    let both = meets && !(rule.holds(a) && rule.holds(b));
                    if both {
                        assert_eq!(c.verdict, UNDECIDED, "{x} +- {e} under {}", rule.text);
                    } else if rule.holds(a) && rule.holds(b) {
                        assert_eq!(c.verdict, REPRODUCED, "{x} +- {e}");
                    } else {
                        assert_eq!(c.verdict, DISAGREES, "{x} +- {e}");
                    }
                }
            }
        }
    }

    #[test]
    fn scale_to_decide_clears_the_edge() {
        // rise 0.64 +- 0.40 against > 0.3: half-width 0.784, room 0.34: (0.784/0.34)^2 = 5.3.
        let c = Comparison::claim(
            "r",
            "",
            0.64,
            Some(0.40),
            "rises",
            Rule::above(0.3, "> 0.3"),
        );
        assert_eq!(c.verdict, UNDECIDED);
        let s = c.scale_to_decide.unwrap();
        assert!((s - (Z95 * 0.40 / 0.34f64).powi(2)).abs() < 1e-12, "{s}");
        // With the error shrunk by sqrt(s) the claim is decided (just).
        let c2 = Comparison::claim(
            "r",
            "",
            0.64,
            Some(0.40 / s.sqrt() * 0.999),
            "",
            Rule::above(0.3, ""),
        );
        assert_eq!(c2.verdict, REPRODUCED);
        // Outside the region: the interval must clear the nearer edge from outside.
        let c = Comparison::range("T_a", "", 2.12, Some(0.5), (3.0, 4.0), "");
        let s = c.scale_to_decide.unwrap();
        assert!((s - (Z95 * 0.5 / 0.88f64).powi(2)).abs() < 1e-12, "{s}");
        // A Student-t error with 1 degree of freedom (2 replicas): the cost scales the normal
        // half-width, t_1 = 12.706 times narrower relative to the t one.
        let t1 = Comparison::claim("r", "", 0.64, Some(2.0), "", Rule::above(0.3, "")).with_dof(1);
        let s1 = t1.scale_to_decide.unwrap();
        let expected = (Z95 * 2.0 * (Z95 / 12.706) / 0.34f64).powi(2);
        assert!((s1 - expected).abs() < 1e-12, "{s1}");
        // On the edge no amount decides.
        let c = Comparison::claim("r", "", 0.3, Some(0.1), "", Rule::above(0.3, ""));
        assert_eq!((c.verdict.as_str(), c.scale_to_decide), (UNDECIDED, None));
        // A Wilson-like asymmetric interval: the side that crosses counts.
        let c = Comparison::claim("p", "", 0.6, None, "", Rule::above(0.5, "> 0.5"))
            .with_interval(0.3, 0.8);
        let s = c.scale_to_decide.unwrap();
        assert!((s - (0.3f64 / 0.1).powi(2)).abs() < 1e-9, "{s}");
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
        doc.compare(
            Comparison::claim(
                "d alpha / d T",
                "",
                -0.01,
                Some(0.2),
                "alpha falls as T grows",
                Rule::below(0.0, "slope < 0"),
            )
            .from_points(["w=20/T=1", "w=20/T=70"]),
        );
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
        assert_eq!(doc.comparisons[2].verdict, UNDECIDED);
    }

    #[test]
    fn unknown_key_in_result_is_an_error() {
        let e = ResultDoc::from_toml_str("experimnt = \"x\"\n", Path::new("r.toml")).unwrap_err();
        assert!(e.to_string().contains("experimnt"), "{e}");
    }
}
