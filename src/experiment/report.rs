//! The report: `reports/<profile>/index.html` and `index.md` from every experiment's outputs.
//!
//! [`build_report`] reads, for each experiment of the registry in order, its directory
//! `reports/<profile>/<name>/`: the manifest (wall time, threads, commit, files), `result.toml`
//! (comparisons, numbers, summary, notes) and the SVGs the manifest lists, and re-verifies the
//! files' hashes. It writes one self-contained HTML page (SVGs inlined, CSS inline, no scripts,
//! readable when opened from disk) and a Markdown page with relative image links for browsing
//! the committed report on a forge. The report contains nothing that changes when nothing was
//! re-run (no generation time), so regenerating it leaves it byte-identical.
//!
//! The page opens with how to regenerate everything, then a "paper vs this run" table of every
//! comparison of every experiment, then one section per experiment. Experiments without outputs
//! are listed as not run, with the command that runs them. Artefact checks found under
//! `reports/<profile>/checks/` ([`checks`]) get a table beside the claims they test: each
//! variant's headline numbers against its base run's, with the shift and its error.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use super::atomic::write_atomic;
use super::checks::{self, CheckRow};
use super::cost::{reference_cpu_hours, REFERENCE_THROUGHPUT};
use super::error::{ExperimentError, Result};
use super::manifest::{verify, Manifest, VerifyReport, MANIFEST_FILE};
use super::profile::Profile;
use super::result::{
    format_number, Comparison, ResultDoc, DISAGREES, REPRODUCED, RESULT_FILE, UNDECIDED,
};
use super::runner::{Experiment, Registry};

/// The paper the report reproduces.
pub const PAPER_TITLE: &str =
    "Sandpile formation process and changes of the flow state on its slopes";

/// The paper's author.
pub const PAPER_AUTHOR: &str = "C. Urabe";

/// The root of the reports tree: `$SANDPILE_REPORTS_DIR` if set and non-empty, else
/// `<crate dir>/reports` (the crate dir fixed at compile time) if the crate dir exists, else
/// `./reports`.
pub fn reports_root() -> PathBuf {
    if let Some(d) = std::env::var_os("SANDPILE_REPORTS_DIR") {
        if !d.is_empty() {
            return PathBuf::from(d);
        }
    }
    let crate_dir = Path::new(env!("CARGO_MANIFEST_DIR"));
    if crate_dir.is_dir() {
        crate_dir.join("reports")
    } else {
        PathBuf::from("reports")
    }
}

/// The output directory of experiment `name` at `profile` under `root`:
/// `<root>/<profile>/<name>`.
pub fn experiment_dir(root: &Path, profile: Profile, name: &str) -> PathBuf {
    root.join(profile.as_str()).join(name)
}

/// The files [`build_report`] wrote.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ReportPaths {
    /// `<root>/<profile>/index.html`.
    pub html: PathBuf,
    /// `<root>/<profile>/index.md`.
    pub markdown: PathBuf,
}

enum Status {
    NotRun,
    Incomplete,
    Done(Box<Done>),
    /// In the decide report: no complete decide run of the current profile, so the claims come
    /// from the quick run, marked as such; `why` says why ([`from_quick_text`]), `running` if a
    /// decide run was started.
    FromQuick {
        done: Box<Done>,
        why: String,
        running: bool,
    },
}

/// The mark a claim taken from the quick run carries in the decide report.
const FROM_QUICK: &str = " [quick run]";

struct Done {
    manifest: Manifest,
    /// Why the run no longer answers for its experiment, if it does not: it was made with
    /// another profile than `experiments/` holds now, or read outputs replaced since
    /// ([`stale_reason`]).
    stale: Option<String>,
    result: std::result::Result<Option<ResultDoc>, String>,
    verify: std::result::Result<VerifyReport, String>,
    svgs: Vec<(String, String)>,
}

struct Entry {
    exp: &'static dyn Experiment,
    status: Status,
    /// The profile's artefact checks of this experiment beside its numbers ([`checks`]).
    checks: Vec<CheckRow>,
}

/// The checks of claim `quantity` of experiment `name`, in one line; empty if none.
fn check_line(entries: &[Entry], name: &str, quantity: &str) -> String {
    entries
        .iter()
        .find(|e| e.exp.name() == name)
        .map(|e| checks::summary_line(&e.checks, quantity))
        .unwrap_or_default()
}

/// Why a decide-report section shows the quick run's claims: its decide run is in progress
/// (`in_progress`), or made with an earlier profile (`stale`, why), or queued, or there is no
/// decide profile.
fn from_quick_text(
    exp: &dyn Experiment,
    in_progress: bool,
    stale: Option<&str>,
    has_decide: bool,
) -> String {
    let resume = command_for(exp, Profile::Decide);
    if let Some(why) = stale {
        return format!(
            "Its decide run {why}, so its claims no longer count; the current profile's run \
             is in progress or queued (`{resume}`)."
        );
    }
    match (in_progress, has_decide) {
        (true, _) => format!("Its decide run is in progress (`{resume}` resumes it)."),
        (false, true) => format!("Its decide run is queued, not started (`{resume}`)."),
        (false, false) => "It has no `[decide]` profile: quick decides what it can, and the \
                           rest costs more than this machine's budget or needs an error \
                           estimate first (its costs to decide are in the summary)."
            .to_string(),
    }
}

fn command_for(exp: &dyn Experiment, profile: Profile) -> String {
    format!("make {} PROFILE={profile}", exp.target())
}

/// Why the run behind `manifest` no longer answers for its experiment at `profile`: it was
/// made with a profile table other than the one `experiments/<name>.toml` holds now (a rerun
/// would not reuse its tasks), or it read a dependency whose outputs have changed since, or
/// whose own run is stale. None if it is current, or if the current config cannot be read (an
/// experiment outside `experiments`, a test's): then there is nothing to tell it by. `root` is
/// `reports/<profile>`.
fn stale_reason(
    experiments: &Path,
    root: &Path,
    profile: Profile,
    manifest: &Manifest,
    depth: usize,
) -> Option<String> {
    let name = &manifest.experiment;
    let short = |h: &str| h[..h.len().min(12)].to_string();
    let now = super::profile::ExperimentConfig::load(experiments, name, profile).ok()?;
    if now.profile_sha256 != manifest.config_sha256 {
        return Some(format!(
            "was made with an earlier [{profile}] profile of {} (config {}, now {})",
            now.file
                .file_name()
                .map_or_else(String::new, |f| f.to_string_lossy().into_owned()),
            short(&manifest.config_sha256),
            short(&now.profile_sha256)
        ));
    }
    // Dependencies form a short chain (Fig. 14 reads three runs); the bound only guards
    // against a manifest naming itself.
    if depth > 8 {
        return None;
    }
    for dep in &manifest.dependencies {
        let read = match Manifest::read(&root.join(&dep.experiment)) {
            Err(_) => {
                return Some(format!(
                    "read {}, which has no complete run now",
                    dep.experiment
                ))
            }
            Ok(m) => m,
        };
        if read.content_fingerprint() != dep.content_fingerprint {
            return Some(format!(
                "read outputs of {} that have been replaced since",
                dep.experiment
            ));
        }
        if let Some(why) = stale_reason(experiments, root, profile, &read, depth + 1) {
            return Some(format!("read {}, whose run {why}", dep.experiment));
        }
    }
    None
}

/// Appends `mark` ([`FROM_QUICK`], [`STALE`]) to the quantity of each of `comparisons`.
fn mark<'a>(comparisons: impl IntoIterator<Item = &'a mut Comparison>, mark: &str) {
    for c in comparisons {
        c.quantity.push_str(mark);
    }
}

/// The mark of a claim whose run no longer answers for its experiment ([`stale_reason`]).
const STALE: &str = " [out of date]";

fn collect(
    root: &Path,
    experiments: &Path,
    profile: Profile,
    exp: &'static dyn Experiment,
) -> Entry {
    let dir = experiment_dir(root, profile, exp.name());
    let mut status = if !dir.join(MANIFEST_FILE).is_file() {
        if dir.is_dir() {
            Status::Incomplete
        } else {
            Status::NotRun
        }
    } else {
        match Manifest::read(&dir) {
            Err(_) => Status::Incomplete,
            Ok(manifest) => {
                let stale = stale_reason(
                    experiments,
                    &root.join(profile.as_str()),
                    profile,
                    &manifest,
                    0,
                );
                let mut result = if manifest.file(RESULT_FILE).is_some() {
                    ResultDoc::read(&dir.join(RESULT_FILE))
                        .map(Some)
                        .map_err(|e| e.to_string())
                } else {
                    Ok(None)
                };
                if let (Some(_), Ok(Some(r))) = (&stale, &mut result) {
                    mark(&mut r.comparisons, STALE);
                }
                let verify = verify(&dir).map_err(|e| e.to_string());
                let svgs = manifest
                    .files
                    .iter()
                    .filter(|f| f.path.ends_with(".svg"))
                    .filter_map(|f| {
                        std::fs::read_to_string(dir.join(&f.path))
                            .ok()
                            .map(|s| (f.path.clone(), s))
                    })
                    .collect();
                Status::Done(Box::new(Done {
                    manifest,
                    stale,
                    result,
                    verify,
                    svgs,
                }))
            }
        }
    };
    let checks = match &mut status {
        Status::Done(d) => match &mut d.result {
            Ok(Some(r)) => {
                let rows = checks::rows(
                    r,
                    &d.manifest.config_profile_text,
                    &checks::collect(&root.join(profile.as_str()), exp.name()),
                );
                // A disagreement that a check moves, and does not confirm, is not decided.
                for c in &mut r.comparisons {
                    if c.verdict == DISAGREES {
                        if let Some(why) = checks::undermines(&c.quantity, &rows) {
                            c.verdict = UNDECIDED.to_string();
                            c.scale_to_decide = None;
                            c.artefact = Some(why);
                            c.note.push_str(
                                "; disagreed, but not beyond its artefact checks (this \
                                 section's check table)",
                            );
                        }
                    }
                }
                rows
            }
            _ => Vec::new(),
        },
        _ => Vec::new(),
    };
    Entry {
        exp,
        status,
        checks,
    }
}

/// Regenerates `<reports_root>/<profile>/index.html` and `index.md`. See the module docs.
pub fn build_report(
    reports_root: &Path,
    profile: Profile,
    registry: &Registry,
) -> Result<ReportPaths> {
    build_report_with(
        reports_root,
        &super::profile::experiments_dir(),
        profile,
        registry,
    )
}

/// [`build_report`] with the experiments' configs read from `experiments` (to tell a run made
/// with an earlier profile, [`stale_reason`]).
pub fn build_report_with(
    reports_root: &Path,
    experiments: &Path,
    profile: Profile,
    registry: &Registry,
) -> Result<ReportPaths> {
    let entries: Vec<Entry> = registry
        .iter()
        .map(|e| {
            let mut entry = collect(reports_root, experiments, profile, e);
            if profile != Profile::Decide {
                return entry;
            }
            let stale = match &entry.status {
                Status::Done(d) => d.stale.clone(),
                _ => None,
            };
            if let (Status::Done(d), None) = (&mut entry.status, &stale) {
                // A decide run may cover only some of the experiment's claims (Fig. 10: T = 80);
                // the rest keep the quick run's verdicts and costs, marked.
                if let Ok(Some(r)) = &mut d.result {
                    let quick = experiment_dir(reports_root, Profile::Quick, e.name());
                    if let Ok(mut q) = ResultDoc::read(&quick.join(RESULT_FILE)) {
                        let have: Vec<String> =
                            r.comparisons.iter().map(|c| c.quantity.clone()).collect();
                        q.comparisons.retain(|c| !have.contains(&c.quantity));
                        mark(&mut q.comparisons, FROM_QUICK);
                        r.comparisons.append(&mut q.comparisons);
                    }
                }
                return entry;
            }
            // The decide report answers for every claim: one without a decide run of the
            // current profile keeps the quick run's verdict and cost to decide, marked.
            let running = matches!(entry.status, Status::Incomplete) || stale.is_some();
            let has_decide = super::profile::has_profile(experiments, e.name(), Profile::Decide);
            match collect(reports_root, experiments, Profile::Quick, e).status {
                Status::Done(mut done) => {
                    if let Ok(Some(r)) = &mut done.result {
                        mark(&mut r.comparisons, FROM_QUICK);
                    }
                    let why = from_quick_text(
                        e,
                        matches!(entry.status, Status::Incomplete),
                        stale.as_deref(),
                        has_decide,
                    );
                    Entry {
                        exp: e,
                        status: Status::FromQuick { done, why, running },
                        checks: Vec::new(),
                    }
                }
                _ => entry,
            }
        })
        .collect();
    let dir = reports_root.join(profile.as_str());
    std::fs::create_dir_all(&dir).map_err(|e| ExperimentError::io(&dir, e))?;
    let html = dir.join("index.html");
    let markdown = dir.join("index.md");
    write_atomic(&html, render_html(&entries, profile).as_bytes())?;
    write_atomic(&markdown, render_markdown(&entries, profile).as_bytes())?;
    Ok(ReportPaths { html, markdown })
}

// ---------------------------------------------------------------------------------------------
// Shared helpers
// ---------------------------------------------------------------------------------------------

fn esc(s: &str) -> String {
    let mut o = String::with_capacity(s.len());
    for c in s.chars() {
        match c {
            '&' => o.push_str("&amp;"),
            '<' => o.push_str("&lt;"),
            '>' => o.push_str("&gt;"),
            '"' => o.push_str("&quot;"),
            '\'' => o.push_str("&#39;"),
            c => o.push(c),
        }
    }
    o
}

fn md_cell(s: &str) -> String {
    s.replace('|', "\\|")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
        .replace('\n', " ")
}

/// `2026-05-01 12:34 UTC` from seconds since the epoch.
fn utc_text(secs: u64) -> String {
    let days = (secs / 86_400) as i64;
    let rem = secs % 86_400;
    // Civil-from-days (Howard Hinnant's algorithm).
    let z = days + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z.rem_euclid(146_097);
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let y = yoe + era * 400;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let d = doy - (153 * mp + 2) / 5 + 1;
    let m = if mp < 10 { mp + 3 } else { mp - 9 };
    let y = if m <= 2 { y + 1 } else { y };
    format!(
        "{y:04}-{m:02}-{d:02} {:02}:{:02} UTC",
        rem / 3600,
        (rem % 3600) / 60
    )
}

fn duration_text(s: f64) -> String {
    if s < 60.0 {
        format!("{s:.1} s")
    } else if s < 3600.0 {
        format!("{:.1} min", s / 60.0)
    } else {
        format!("{:.2} h", s / 3600.0)
    }
}

/// The tasks' own compute time over all their sittings (cached tasks included), from the
/// manifest's `compute`; empty for a manifest older than receipts or a run without tasks.
fn compute_text(m: &Manifest) -> String {
    match &m.compute {
        Some(c) if m.tasks_total > 0 => {
            let known = m.tasks_total.saturating_sub(c.unknown_tasks);
            let mut t = format!(
                "the tasks took {} CPU ({} wall) over all sittings",
                duration_text(c.cpu_s),
                duration_text(c.wall_s)
            );
            if c.unknown_tasks > 0 {
                t.push_str(&format!(
                    " ({known} of {} tasks; the other {} were cached before times were kept)",
                    m.tasks_total, c.unknown_tasks
                ));
            }
            t
        }
        _ => String::new(),
    }
}

fn commit_text(m: &Manifest) -> String {
    match (&m.git_commit, m.git_dirty) {
        (Some(c), Some(true)) => format!("{} (with uncommitted changes)", &c[..c.len().min(12)]),
        (Some(c), _) => c[..c.len().min(12)].to_string(),
        (None, _) => "unknown (not a git checkout)".into(),
    }
}

/// Where the sections came from: the commit(s) their manifests name, how many sections each,
/// and a warning for mixed or dirty provenance.
fn provenance(entries: &[Entry]) -> String {
    let mut by: std::collections::BTreeMap<String, usize> = std::collections::BTreeMap::new();
    for e in entries {
        if let Status::Done(d) = &e.status {
            *by.entry(commit_text(&d.manifest)).or_default() += 1;
        }
    }
    let dirty = by.keys().any(|k| k.contains("uncommitted"));
    let list: Vec<String> = by.iter().map(|(c, n)| format!("{c} ({n})")).collect();
    match (by.len(), dirty) {
        (0, _) => "no section run yet".into(),
        (1, false) => format!("every section from commit {}", list[0]),
        _ => format!(
            "sections from {} commits: {}{}",
            by.len(),
            list.join(", "),
            if dirty {
                "; WARNING: some with uncommitted changes"
            } else {
                "; WARNING: mixed provenance"
            }
        ),
    }
}

fn verdict_class(v: &str) -> &'static str {
    match v {
        REPRODUCED => "ok",
        DISAGREES => "bad",
        UNDECIDED => "warn",
        _ if v.starts_with("n/a") => "na",
        _ => "warn",
    }
}

/// One row of the summary: the experiment and one of its comparisons.
type Row<'a> = (&'static dyn Experiment, &'a Comparison);

fn all_comparisons(entries: &[Entry]) -> Vec<Row<'_>> {
    let mut out = Vec::new();
    for e in entries {
        if let Status::Done(d) | Status::FromQuick { done: d, .. } = &e.status {
            if let Ok(Some(r)) = &d.result {
                for c in &r.comparisons {
                    out.push((e.exp, c));
                }
            }
        }
    }
    out
}

/// The counts of reproduced, disagrees and undecided among `rows`.
fn counts(rows: &[(&'static dyn Experiment, &Comparison)]) -> [usize; 3] {
    let mut n = [0; 3];
    for (_, c) in rows {
        match c.verdict.as_str() {
            REPRODUCED => n[0] += 1,
            DISAGREES => n[1] += 1,
            UNDECIDED => n[2] += 1,
            _ => {}
        }
    }
    n
}

/// What deciding an undecided claim would take, in words: the growth of its runs and, with
/// their grain-steps, the CPU-hours at [`REFERENCE_THROUGHPUT`].
pub fn cost_to_decide(c: &Comparison) -> String {
    if c.verdict != UNDECIDED {
        return String::new();
    }
    if let Some(why) = &c.artefact {
        return format!(
            "disagreed, but an artefact check leaves it open: {why}; a decide run with the \
             check's setting decides it"
        );
    }
    match (c.scale_to_decide, c.interval) {
        (Some(s), _) => {
            let mut t = format!("{}x the replicas x length", format_number(s));
            if let Some(g) = c.grain_steps {
                let h = s * reference_cpu_hours(g, c.dim.unwrap_or(2));
                let _ = write!(t, " (~{} CPU-h)", format_number(h));
            }
            t
        }
        (None, None) if c.ours.is_finite() => {
            "independent replicas (no error estimate yet)".to_string()
        }
        (None, None) => "a value (none computed)".to_string(),
        (None, Some(_)) => "not more of the same: the value sits on the rule's edge".to_string(),
    }
}

/// How a claim is decided and priced, under the summary's counts.
fn decision_text() -> String {
    format!(
        "A claim is decided when our 95% interval lies wholly inside its rule's region \
         (reproduced) or wholly outside it (disagrees); an interval that holds both is undecided, \
         and so is a disagreement that an artefact check moves without disagreeing itself. Costs \
         to decide assume the error falls as 1/sqrt(replicas x length), at {:.2e} (2D) and \
         {:.2e} (3D) grain-steps per core-second (an upper bound: sleeping grains cost less).",
        REFERENCE_THROUGHPUT[0], REFERENCE_THROUGHPUT[1]
    )
}

/// The summary's lead: the counts of the paper's claims and of our own checks.
fn tally(rows: &[(&'static dyn Experiment, &Comparison)]) -> String {
    let claims: Vec<_> = rows
        .iter()
        .filter(|(_, c)| c.rule.is_some() && !c.check)
        .copied()
        .collect();
    let checks: Vec<_> = rows
        .iter()
        .filter(|(_, c)| c.rule.is_some() && c.check)
        .copied()
        .collect();
    let [r, d, u] = counts(&claims);
    let [cr, cd, cu] = counts(&checks);
    let na = rows.iter().filter(|(_, c)| c.rule.is_none()).count();
    format!(
        "{} claims of the paper: **{r} reproduced, {d} disagree, {u} undecided**; {} checks of \
         our own (engine shortcuts, steady piles, convergence): {cr} hold, {cd} fail, {cu} \
         undecided; {na} further numbers have nothing in the paper to compare with (in each \
         experiment's section)",
        claims.len(),
        checks.len()
    )
}

/// The summary's tables: (heading, rows) for the disagreements, the undecided claims with their
/// cost to decide, the reproduced claims and our own checks, in that order; `n/a` rows are left
/// to the experiments' sections.
fn summary_groups<'a>(rows: &[Row<'a>]) -> Vec<(&'static str, Vec<Row<'a>>)> {
    let pick = |verdict: &str, check: bool| -> Vec<Row<'a>> {
        rows.iter()
            .filter(|(_, c)| c.rule.is_some() && c.check == check && c.verdict == verdict)
            .copied()
            .collect()
    };
    let mut checks: Vec<_> = rows
        .iter()
        .filter(|(_, c)| c.rule.is_some() && c.check)
        .copied()
        .collect();
    checks.sort_by_key(|(_, c)| match c.verdict.as_str() {
        DISAGREES => 0,
        UNDECIDED => 1,
        _ => 2,
    });
    vec![
        ("Claims that disagree", pick(DISAGREES, false)),
        (
            "Undecided claims, and what would decide them",
            pick(UNDECIDED, false),
        ),
        ("Reproduced claims", pick(REPRODUCED, false)),
        ("Checks of our own", checks),
    ]
}

fn verify_text(v: &std::result::Result<VerifyReport, String>) -> (bool, String) {
    match v {
        Ok(r) if r.ok => (
            true,
            format!("all {} listed files match their hashes", r.matched),
        ),
        Ok(r) => (
            false,
            format!(
                "MODIFIED since the run: {} missing, {} changed (run `sandpile verify {}`)",
                r.missing.len(),
                r.changed.len(),
                r.dir.display()
            ),
        ),
        Err(e) => (false, format!("cannot verify: {e}")),
    }
}

fn strip_xml_prolog(svg: &str) -> &str {
    match (svg.find("<?xml"), svg.find("<svg")) {
        (Some(_), Some(i)) => &svg[i..],
        _ => svg,
    }
}

// ---------------------------------------------------------------------------------------------
// HTML
// ---------------------------------------------------------------------------------------------

const CSS: &str = r#"
:root { --fg:#1d2125; --muted:#5f6b76; --line:#dde2e6; --bg:#ffffff; --panel:#f6f8fa;
        --ok:#1a7f37; --okbg:#dafbe1; --bad:#b42318; --badbg:#fee4e2; --warn:#9a6700;
        --warnbg:#fff8c5; --na:#57606a; --nabg:#eef1f4; }
* { box-sizing: border-box; }
body { margin:0; background:var(--bg); color:var(--fg);
       font:16px/1.55 -apple-system,"Segoe UI",Helvetica,Arial,sans-serif; }
main { max-width: 1080px; margin: 0 auto; padding: 28px 24px 80px; }
h1 { font-size: 1.75rem; line-height:1.25; margin: 0 0 4px; }
h2 { font-size: 1.35rem; margin: 44px 0 10px; padding-bottom: 6px; border-bottom: 1px solid var(--line); }
h3 { font-size: 1.05rem; margin: 22px 0 8px; }
p.sub, p.meta { color: var(--muted); margin: 4px 0 12px; }
a { color:#0969da; text-decoration:none; } a:hover { text-decoration:underline; }
code, pre { font-family: ui-monospace,SFMono-Regular,Menlo,Consolas,monospace; font-size: .88em; }
pre { background: var(--panel); border:1px solid var(--line); border-radius:6px; padding:10px 12px; overflow-x:auto; }
table { border-collapse: collapse; width: 100%; margin: 8px 0 16px; font-size: .94rem; }
th, td { text-align:left; padding: 6px 10px; border-bottom: 1px solid var(--line); vertical-align: top; }
th { background: var(--panel); font-weight: 600; }
td.num { font-variant-numeric: tabular-nums; white-space: nowrap; }
.badge { display:inline-block; padding: 1px 8px; border-radius: 10px; font-size:.85rem; white-space:nowrap; }
.badge.ok { color:var(--ok); background:var(--okbg); } .badge.bad { color:var(--bad); background:var(--badbg); }
.badge.warn { color:var(--warn); background:var(--warnbg); } .badge.na { color:var(--na); background:var(--nabg); }
nav ol { columns: 2; padding-left: 20px; } nav li { margin: 2px 0; }
figure { margin: 14px 0 20px; } figure svg { width: 100%; height: auto; max-width: 860px; display:block;
         border:1px solid var(--line); border-radius:6px; }
figcaption { color: var(--muted); font-size: .85rem; margin-top: 4px; }
.notrun { background: var(--panel); border:1px dashed var(--line); border-radius:6px; padding: 10px 14px; }
details { margin: 8px 0; } summary { cursor: pointer; color: var(--muted); }
ul.files { padding-left: 20px; } ul.files li { margin: 1px 0; }
"#;

fn render_html(entries: &[Entry], profile: Profile) -> String {
    let mut h = String::new();
    let title = format!("{PAPER_TITLE}: reproduction report ({profile} profile)");
    let _ = write!(
        h,
        "<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n\
         <meta name=\"viewport\" content=\"width=device-width, initial-scale=1\">\n\
         <title>{}</title>\n<style>{CSS}</style>\n</head>\n<body>\n<main>\n",
        esc(&title)
    );
    let _ = writeln!(h, "<h1>{}</h1>", esc(PAPER_TITLE));
    let n_done = entries
        .iter()
        .filter(|e| matches!(e.status, Status::Done(_)))
        .count();
    let _ = writeln!(
        h,
        "<p class=\"sub\">Reproduction of {} &middot; profile <b>{profile}</b> &middot; {n_done} of {} \
         experiments run &middot; <code>sandpile</code> {} &middot; {}</p>",
        esc(PAPER_AUTHOR),
        entries.len(),
        env!("CARGO_PKG_VERSION"),
        esc(&provenance(entries))
    );

    // How to regenerate.
    let _ = writeln!(h, "<h2 id=\"regenerate\">How to regenerate</h2>");
    let _ = writeln!(
        h,
        "<p>Everything on this page is produced by the commands below, run from the crate \
         directory. Runs are deterministic (seeds derive from experiment, parameter point and \
         replica) and resumable (finished tasks are cached). Profiles: <code>ci</code> (seconds), \
         <code>quick</code> (the paper's qualitative results in under 30 minutes on 2 cores), \
         <code>decide</code> (the least computation that decides each claim, run here over \
         several sittings), <code>paper</code> (the paper's sizes).</p>"
    );
    let _ = writeln!(
        h,
        "<pre>make all PROFILE={profile}      # every experiment, then this report\n\
         make report PROFILE={profile}   # only this page, from existing outputs\n\
         sandpile verify reports/{profile}   # re-check every output against its manifest</pre>"
    );
    let _ = writeln!(
        h,
        "<table><tr><th>experiment</th><th>command</th><th>reads</th></tr>"
    );
    for e in entries {
        let deps = e.exp.depends_on().join(", ");
        let _ = writeln!(
            h,
            "<tr><td><a href=\"#exp-{}\">{}</a></td><td><code>{}</code></td><td>{}</td></tr>",
            esc(e.exp.name()),
            esc(e.exp.title()),
            esc(&command_for(e.exp, profile)),
            esc(&deps)
        );
    }
    let _ = writeln!(h, "</table>");

    // Paper vs this run.
    let rows = all_comparisons(entries);
    let _ = writeln!(h, "<h2 id=\"summary\">Paper vs this run</h2>");
    if rows.is_empty() {
        let _ = writeln!(h, "<p class=\"notrun\">No experiment has results yet.</p>");
    } else {
        let lead = tally(&rows).replace("**", "");
        let _ = writeln!(h, "<p class=\"meta\">{}.</p>", esc(&lead));
        let _ = writeln!(h, "<p>{}</p>", esc(&decision_text()));
        for (heading, group) in summary_groups(&rows) {
            if group.is_empty() {
                continue;
            }
            let undecided = heading.starts_with("Undecided");
            let _ = writeln!(h, "<h3>{}</h3>", esc(heading));
            let _ = writeln!(
                h,
                "<table><tr><th>item</th><th>quantity</th><th>paper</th><th>this run</th>\
                 <th>rule</th><th>verdict</th>{}</tr>",
                if undecided { "<th>to decide</th>" } else { "" }
            );
            for (exp, c) in group {
                let mut verdict = format!(
                    "<span class=\"badge {}\">{}</span>",
                    verdict_class(&c.verdict),
                    esc(&c.verdict)
                );
                if !c.note.is_empty() {
                    let _ = write!(verdict, "<br><small>{}</small>", esc(&c.note));
                }
                let line = check_line(entries, exp.name(), &c.quantity);
                if !line.is_empty() {
                    let _ = write!(
                        verdict,
                        "<br><small><b>artefact checks</b> (check minus run): {}</small>",
                        esc(&line)
                    );
                }
                let _ = write!(
                    h,
                    "<tr><td><a href=\"#exp-{}\">{}</a></td><td>{}</td><td>{}</td>\
                     <td class=\"num\">{}</td><td><small>{}</small></td><td>{}</td>",
                    esc(exp.name()),
                    esc(exp.target()),
                    esc(&c.quantity),
                    esc(c.paper.as_deref().unwrap_or("—")),
                    esc(&c.ours_text()),
                    esc(&c.rule_text()),
                    verdict
                );
                if undecided {
                    let _ = write!(h, "<td>{}</td>", esc(&cost_to_decide(c)));
                }
                let _ = writeln!(h, "</tr>");
            }
            let _ = writeln!(h, "</table>");
        }
    }

    // Contents.
    let _ = writeln!(h, "<nav><h3>Contents</h3><ol>");
    for e in entries {
        let state = match e.status {
            Status::Done(_) => "",
            Status::Incomplete => " (incomplete)",
            Status::NotRun => " (not run)",
            Status::FromQuick { running: true, .. } => " (running; quick's claims meanwhile)",
            Status::FromQuick { .. } => " (no decide run; quick's claims)",
        };
        let _ = writeln!(
            h,
            "<li><a href=\"#exp-{}\">{}</a>{state}</li>",
            esc(e.exp.name()),
            esc(e.exp.title())
        );
    }
    let _ = writeln!(h, "</ol></nav>");

    // One section per experiment.
    for e in entries {
        let name = e.exp.name();
        let _ = writeln!(
            h,
            "<section id=\"exp-{}\">\n<h2>{}</h2>",
            esc(name),
            esc(e.exp.title())
        );
        match &e.status {
            Status::NotRun | Status::Incomplete => {
                let what = if matches!(e.status, Status::NotRun) {
                    "Not run yet at this profile."
                } else {
                    "Started but not completed (no manifest): re-run to resume it."
                };
                let _ = writeln!(
                    h,
                    "<p class=\"notrun\">{what} Run it with <code>{}</code> (or <code>sandpile run {} \
                     --profile {profile}</code>).</p>",
                    esc(&command_for(e.exp, profile)),
                    esc(name)
                );
            }
            Status::Done(d) => html_section(&mut h, e.exp, d, &e.checks, profile),
            Status::FromQuick { why, .. } => {
                let _ = writeln!(
                    h,
                    "<p class=\"notrun\">{} Its claims in the summary are the quick run's, marked \
                     <i>{}</i>: see <a href=\"../quick/index.html#exp-{}\">the quick report</a>.</p>",
                    esc(why),
                    esc(FROM_QUICK.trim()),
                    esc(name)
                );
            }
        }
        let _ = writeln!(h, "</section>");
    }
    let _ = writeln!(h, "</main>\n</body>\n</html>");
    h
}

/// The section's artefact checks: each check's number beside the run's and the shift.
fn html_checks(h: &mut String, rows: &[CheckRow]) {
    if rows.is_empty() {
        return;
    }
    let _ = writeln!(
        h,
        "<h3>Artefact checks</h3>\n<p class=\"meta\">{}</p>\n<table><tr><th>check</th>\
         <th>changes</th><th>quantity</th><th>check</th><th>this run</th><th>shift</th>\
         <th>verdict</th></tr>",
        esc(CHECKS_TEXT)
    );
    for r in rows {
        let _ = writeln!(
            h,
            "<tr><td>{}{}</td><td><small>{}</small></td><td>{}</td><td class=\"num\">{}</td>\
             <td class=\"num\">{}</td><td class=\"num\">{}</td><td><span class=\"badge {}\">{}\
             </span></td></tr>",
            esc(&r.check),
            if r.verified { "" } else { " (MODIFIED)" },
            esc(&r.changes),
            esc(&r.quantity),
            esc(&r.check_value),
            esc(&r.run_value),
            esc(&r.shift_text()),
            if r.shifts() { "bad" } else { "ok" },
            r.verdict()
        );
    }
    let _ = writeln!(h, "</table>");
}

/// What the artefact-check tables show.
const CHECKS_TEXT: &str = "The same experiment run again under a variant of this profile \
     (`experiments/checks/<check>.toml`, output in `checks/<check>/`): shift = check minus this \
     run, errors added in quadrature (the two runs' trajectories part within a few collisions); \
     'shifts' when its 95% interval (1.96 sigma) excludes zero.";

/// The markdown table of [`html_checks`].
fn md_checks(md: &mut String, rows: &[CheckRow]) {
    if rows.is_empty() {
        return;
    }
    let _ = writeln!(
        md,
        "**Artefact checks.** {CHECKS_TEXT}\n\n| check | changes | quantity | check | this run | \
         shift | verdict |\n| --- | --- | --- | --- | --- | --- | --- |"
    );
    for r in rows {
        let _ = writeln!(
            md,
            "| {}{} | {} | {} | {} | {} | {} | {} |",
            md_cell(&r.check),
            if r.verified { "" } else { " (MODIFIED)" },
            md_cell(&r.changes),
            md_cell(&r.quantity),
            md_cell(&r.check_value),
            md_cell(&r.run_value),
            md_cell(&r.shift_text()),
            r.verdict()
        );
    }
    md.push('\n');
}

fn html_section(
    h: &mut String,
    exp: &dyn Experiment,
    d: &Done,
    checks: &[CheckRow],
    profile: Profile,
) {
    let m = &d.manifest;
    let name = exp.name();
    let (verified, vtext) = verify_text(&d.verify);
    let _ = writeln!(
        h,
        "<p class=\"meta\">Last run {} on {} thread(s){} &middot; commit {} &middot; {} tasks ({} \
         reused from cache{}) &middot; <span class=\"badge {}\">{}</span></p>",
        duration_text(m.wall_time_s),
        m.threads,
        m.started_utc
            .map(|s| format!(", started {}", utc_text(s)))
            .unwrap_or_default(),
        esc(&commit_text(m)),
        m.tasks_total,
        m.tasks_cached,
        match compute_text(m) {
            t if t.is_empty() => t,
            t => format!("; {}", esc(&t)),
        },
        if verified { "ok" } else { "bad" },
        esc(&vtext)
    );
    if let Some(why) = &d.stale {
        let _ = writeln!(
            h,
            "<p class=\"notrun\">This run {}: its claims, marked <i>{}</i>, no longer answer for \
             the experiment. Rerun with <code>{}</code>.</p>",
            esc(why),
            esc(STALE.trim()),
            esc(&command_for(exp, profile))
        );
    }
    let _ = writeln!(
        h,
        "<p class=\"meta\">Regenerate: <code>{}</code></p>",
        esc(&command_for(exp, profile))
    );
    match &d.result {
        Ok(Some(r)) => {
            if !r.summary.is_empty() {
                let _ = writeln!(h, "<p>{}</p>", esc(&r.summary));
            }
            for (path, svg) in &d.svgs {
                let _ = writeln!(
                    h,
                    "<figure>\n{}\n<figcaption><a href=\"{}/{}\">{}</a></figcaption>\n</figure>",
                    strip_xml_prolog(svg),
                    esc(name),
                    esc(path),
                    esc(path)
                );
            }
            if !r.comparisons.is_empty() {
                let _ = writeln!(
                    h,
                    "<h3>Paper vs this run</h3>\n<table><tr><th>quantity</th><th>paper</th>\
                     <th>this run</th><th>verdict</th><th>note</th></tr>"
                );
                for c in &r.comparisons {
                    let _ = writeln!(
                        h,
                        "<tr><td>{}</td><td>{}</td><td class=\"num\">{}</td><td><span class=\"badge \
                         {}\">{}</span></td><td>{}</td></tr>",
                        esc(&c.quantity),
                        esc(c.paper.as_deref().unwrap_or("—")),
                        esc(&c.ours_text()),
                        verdict_class(&c.verdict),
                        esc(&c.verdict),
                        esc(&c.note)
                    );
                }
                let _ = writeln!(h, "</table>");
            }
            html_checks(h, checks);
            if !r.numbers.is_empty() {
                let _ = writeln!(
                    h,
                    "<details><summary>Derived numbers ({})</summary>\n<table><tr><th>name</th>\
                     <th>value</th></tr>",
                    r.numbers.len()
                );
                for (k, v) in &r.numbers {
                    let _ = writeln!(
                        h,
                        "<tr><td><code>{}</code></td><td class=\"num\">{}</td></tr>",
                        esc(k),
                        esc(&format_number(*v))
                    );
                }
                let _ = writeln!(h, "</table></details>");
            }
            if !r.notes.is_empty() {
                let _ = writeln!(h, "<h3>Notes</h3><ul>");
                for n in &r.notes {
                    let _ = writeln!(h, "<li>{}</li>", esc(n));
                }
                let _ = writeln!(h, "</ul>");
            }
        }
        Ok(None) => {
            for (path, svg) in &d.svgs {
                let _ = writeln!(
                    h,
                    "<figure>\n{}\n<figcaption>{}</figcaption>\n</figure>",
                    strip_xml_prolog(svg),
                    esc(path)
                );
            }
            let _ = writeln!(
                h,
                "<p class=\"meta\">This experiment writes no result.toml.</p>"
            );
        }
        Err(e) => {
            let _ = writeln!(
                h,
                "<p class=\"notrun\">result.toml unreadable: {}</p>",
                esc(e)
            );
        }
    }
    // Data files.
    let data: Vec<_> = m
        .files
        .iter()
        .filter(|f| !f.path.starts_with("tasks/") && !f.path.ends_with(".svg"))
        .collect();
    let n_tasks = m
        .files
        .iter()
        .filter(|f| f.path.starts_with("tasks/"))
        .count();
    let _ = writeln!(h, "<h3>Data</h3><ul class=\"files\">");
    for f in data {
        let _ = writeln!(
            h,
            "<li><a href=\"{0}/{1}\">{1}</a> <small>({2} bytes)</small></li>",
            esc(name),
            esc(&f.path),
            f.bytes
        );
    }
    let _ = writeln!(
        h,
        "<li><a href=\"{0}/{MANIFEST_FILE}\">{MANIFEST_FILE}</a> <small>(hashes of every file, \
         seeds, config)</small></li>",
        esc(name)
    );
    if n_tasks > 0 {
        let _ = writeln!(
            h,
            "<li><a href=\"{}/tasks/\">tasks/</a> <small>({n_tasks} cached task files)</small></li>",
            esc(name)
        );
    }
    let _ = writeln!(h, "</ul>");
    let _ = writeln!(
        h,
        "<details><summary>Configuration ({}, profile [{profile}], sha256 {})</summary>\
         <pre>{}</pre></details>",
        esc(&m.config_file),
        esc(&m.config_sha256[..m.config_sha256.len().min(12)]),
        esc(&m.config_profile_text)
    );
}

// ---------------------------------------------------------------------------------------------
// Markdown
// ---------------------------------------------------------------------------------------------

fn render_markdown(entries: &[Entry], profile: Profile) -> String {
    let mut md = String::new();
    let _ = writeln!(md, "# {PAPER_TITLE}\n");
    let n_done = entries
        .iter()
        .filter(|e| matches!(e.status, Status::Done(_)))
        .count();
    let _ = writeln!(
        md,
        "Reproduction of {PAPER_AUTHOR}. Profile **{profile}**; {n_done} of {} experiments run; \
         `sandpile` {}; {}. The HTML version of this page (`index.html`) has the plots inline.\n",
        entries.len(),
        env!("CARGO_PKG_VERSION"),
        provenance(entries)
    );
    let _ = writeln!(md, "## How to regenerate\n");
    let _ = writeln!(
        md,
        "```sh\nmake all PROFILE={profile}      # every experiment, then this report\n\
         make report PROFILE={profile}   # only the report, from existing outputs\n\
         sandpile verify reports/{profile}   # re-check every output against its manifest\n```\n"
    );
    let _ = writeln!(md, "| experiment | command | reads |\n| --- | --- | --- |");
    for e in entries {
        let _ = writeln!(
            md,
            "| [{}](#{}) | `{}` | {} |",
            md_cell(e.exp.title()),
            e.exp.name(),
            command_for(e.exp, profile),
            md_cell(&e.exp.depends_on().join(", "))
        );
    }
    let rows = all_comparisons(entries);
    let _ = writeln!(md, "\n## Paper vs this run\n");
    if rows.is_empty() {
        let _ = writeln!(md, "No experiment has results yet.");
    } else {
        let _ = writeln!(md, "{}.\n", tally(&rows));
        let _ = writeln!(md, "{}\n", decision_text());
        for (heading, group) in summary_groups(&rows) {
            if group.is_empty() {
                continue;
            }
            let undecided = heading.starts_with("Undecided");
            let _ = writeln!(md, "### {heading}\n");
            let _ = writeln!(
                md,
                "| item | quantity | paper | this run | rule | verdict |{}\n| --- | --- | --- | --- | --- | --- |{}",
                if undecided { " to decide |" } else { "" },
                if undecided { " --- |" } else { "" }
            );
            for (exp, c) in group {
                let _ = write!(
                    md,
                    "| [{}](#{}) | {} | {} | {} | {} | {} |",
                    exp.target(),
                    exp.name(),
                    md_cell(&c.quantity),
                    md_cell(c.paper.as_deref().unwrap_or("—")),
                    md_cell(&c.ours_text()),
                    md_cell(&c.rule_text()),
                    md_cell(&match check_line(entries, exp.name(), &c.quantity) {
                        l if l.is_empty() => c.verdict.clone(),
                        l => format!("{}; artefact checks (check minus run): {l}", c.verdict),
                    })
                );
                if undecided {
                    let _ = write!(md, " {} |", md_cell(&cost_to_decide(c)));
                }
                let _ = writeln!(md);
            }
            let _ = writeln!(md);
        }
    }
    for e in entries {
        let name = e.exp.name();
        let _ = writeln!(
            md,
            "\n<a id=\"{name}\"></a>\n## {}\n",
            md_cell(e.exp.title())
        );
        match &e.status {
            Status::NotRun => {
                let _ = writeln!(
                    md,
                    "Not run yet at this profile: `{}`.",
                    command_for(e.exp, profile)
                );
            }
            Status::Incomplete => {
                let _ = writeln!(
                    md,
                    "Started but not completed; resume with `{}`.",
                    command_for(e.exp, profile)
                );
            }
            Status::FromQuick { why, .. } => {
                let _ = writeln!(
                    md,
                    "{} Its claims in the summary are the quick run's, marked *{}*: see [the \
                     quick report](../quick/index.md#{name}).",
                    why,
                    FROM_QUICK.trim()
                );
            }
            Status::Done(d) => {
                let m = &d.manifest;
                let (_, vtext) = verify_text(&d.verify);
                let _ = writeln!(
                    md,
                    "Last run {} on {} thread(s){}; commit {}; {} tasks ({} from cache{}); {}. \
                     Regenerate: `{}`.\n",
                    duration_text(m.wall_time_s),
                    m.threads,
                    m.started_utc
                        .map(|s| format!(", started {}", utc_text(s)))
                        .unwrap_or_default(),
                    commit_text(m),
                    m.tasks_total,
                    m.tasks_cached,
                    match compute_text(m) {
                        t if t.is_empty() => t,
                        t => format!("; {t}"),
                    },
                    vtext,
                    command_for(e.exp, profile)
                );
                if let Some(why) = &d.stale {
                    let _ = writeln!(
                        md,
                        "**This run {why}**: its claims, marked *{}*, no longer answer for the \
                         experiment. Rerun with `{}`.\n",
                        STALE.trim(),
                        command_for(e.exp, profile)
                    );
                }
                if let Ok(Some(r)) = &d.result {
                    if !r.summary.is_empty() {
                        let _ = writeln!(md, "{}\n", r.summary);
                    }
                }
                for (path, _) in &d.svgs {
                    let _ = writeln!(md, "![{path}]({name}/{path})\n");
                }
                match &d.result {
                    Ok(Some(r)) => {
                        if !r.comparisons.is_empty() {
                            let _ = writeln!(
                                md,
                                "| quantity | paper | this run | verdict | note |\n\
                                 | --- | --- | --- | --- | --- |"
                            );
                            for c in &r.comparisons {
                                let _ = writeln!(
                                    md,
                                    "| {} | {} | {} | {} | {} |",
                                    md_cell(&c.quantity),
                                    md_cell(c.paper.as_deref().unwrap_or("—")),
                                    md_cell(&c.ours_text()),
                                    md_cell(&c.verdict),
                                    md_cell(&c.note)
                                );
                            }
                            md.push('\n');
                        }
                        md_checks(&mut md, &e.checks);
                        if !r.numbers.is_empty() {
                            let _ = writeln!(md, "| number | value |\n| --- | --- |");
                            for (k, v) in &r.numbers {
                                let _ =
                                    writeln!(md, "| `{}` | {} |", md_cell(k), format_number(*v));
                            }
                            md.push('\n');
                        }
                        for n in &r.notes {
                            let _ = writeln!(md, "- {n}");
                        }
                    }
                    Ok(None) => {}
                    Err(e) => {
                        let _ = writeln!(md, "result.toml unreadable: {e}");
                    }
                }
                let data: Vec<String> = m
                    .files
                    .iter()
                    .filter(|f| !f.path.starts_with("tasks/") && !f.path.ends_with(".svg"))
                    .map(|f| format!("[{0}]({name}/{0})", f.path))
                    .collect();
                let _ = writeln!(
                    md,
                    "\nData: {}{}[{MANIFEST_FILE}]({name}/{MANIFEST_FILE}).",
                    data.join(", "),
                    if data.is_empty() { "" } else { ", " }
                );
            }
        }
    }
    md
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn utc_dates() {
        assert_eq!(utc_text(0), "1970-01-01 00:00 UTC");
        assert_eq!(utc_text(951_782_400), "2000-02-29 00:00 UTC");
        assert_eq!(utc_text(1_700_000_000), "2023-11-14 22:13 UTC");
    }

    #[test]
    fn escaping_and_classes() {
        assert_eq!(esc("<a & \"b\">"), "&lt;a &amp; &quot;b&quot;&gt;");
        assert_eq!(md_cell("a|b <c>"), "a\\|b &lt;c&gt;");
        assert_eq!(verdict_class("reproduced"), "ok");
        assert_eq!(verdict_class("disagrees"), "bad");
        assert_eq!(verdict_class("undecided"), "warn");
        assert_eq!(verdict_class("n/a (no value)"), "na");
        assert_eq!(verdict_class("unclear"), "warn");
        assert_eq!(
            strip_xml_prolog("<?xml version=\"1.0\"?>\n<svg/>"),
            "<svg/>"
        );
        assert_eq!(duration_text(90.0), "1.5 min");
    }
}
