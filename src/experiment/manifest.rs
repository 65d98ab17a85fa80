//! `manifest.json`: what a run was (code, config, seeds) and what it wrote (every file's hash).
//!
//! The runner writes the manifest last, after every other file of the experiment directory, so a
//! directory with a manifest is a complete run and one without is incomplete (the runner deletes
//! an old manifest before it starts writing). [`verify`] re-hashes the files a manifest lists and
//! fails on missing and changed ones and on unlisted data files: every file in the directory but
//! the manifest, hidden files (names beginning with `.`) and the temporary files of an interrupted
//! atomic write, so a directory verifies only if it holds exactly what the run wrote. Run-specific fields (wall time, threads, start time, task counts, git state) legitimately
//! differ between runs of the same outputs; [`Manifest::content_fingerprint`] covers only what
//! must not differ: experiment, profile, config hash, seeds and every file's path and hash.

use std::fmt;
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use super::atomic::{is_temp_file_name, sha256_file, sha256_hex, write_json};
use super::error::{ExperimentError, Result};
use super::profile::Profile;
use super::receipt::ComputeTime;

/// The manifest's file name in an experiment directory.
pub const MANIFEST_FILE: &str = "manifest.json";

/// The manifest format version.
pub const MANIFEST_SCHEMA: u32 = 1;

/// A seed used by the run.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct SeedRecord {
    /// The parameter point, e.g. `T=2,w=80`.
    pub point: String,
    /// The replica index.
    pub replica: u64,
    /// `derive_seed(experiment, point, replica)`.
    pub seed: u64,
}

/// A file of the experiment directory.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct FileRecord {
    /// Relative to the experiment directory, with `/` separators.
    pub path: String,
    /// SHA-256, lowercase hex.
    pub sha256: String,
    /// Size in bytes.
    pub bytes: u64,
}

/// Another experiment whose outputs this run read.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct DependencyRecord {
    /// Its name.
    pub experiment: String,
    /// Its manifest's content fingerprint at the time it was read.
    pub content_fingerprint: String,
}

/// The record of one run of one experiment at one profile.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Manifest {
    /// Format version, [`MANIFEST_SCHEMA`].
    pub schema: u32,
    /// The experiment's name, e.g. `fig10_random_feed`.
    pub experiment: String,
    /// The experiment's title.
    pub title: String,
    /// The profile run.
    pub profile: Profile,
    /// The `sandpile` package version (`CARGO_PKG_VERSION`).
    pub package_version: String,
    /// The commit the binary was built from (embedded at build time); `None` if built outside a
    /// repository or without git.
    pub git_commit: Option<String>,
    /// Whether, at build time, the files that make the program (`src/`, `experiments/`, the build
    /// files) differed from that commit; `None` if unknown.
    pub git_dirty: Option<bool>,
    /// The config file as given to the loader.
    pub config_file: String,
    /// The profile's table as canonical TOML.
    pub config_profile_text: String,
    /// SHA-256 of `config_profile_text`.
    pub config_sha256: String,
    /// SHA-256 of the whole config file.
    pub config_file_sha256: String,
    /// Every seed the run derived, in the order first used.
    pub seeds: Vec<SeedRecord>,
    /// Experiments whose outputs were read.
    pub dependencies: Vec<DependencyRecord>,
    /// Every file the run wrote or reused, sorted by path.
    pub files: Vec<FileRecord>,
    /// Tasks given to `run_tasks`, over all calls.
    pub tasks_total: usize,
    /// Of those, read back from their cache file.
    pub tasks_cached: usize,
    /// Of those, computed in this run.
    pub tasks_computed: usize,
    /// Wall-clock duration of the run in seconds.
    pub wall_time_s: f64,
    /// The compute time of every task of the run over all its sittings, cached tasks included
    /// (from their receipts, [`super::receipt`]); absent in manifests older than receipts.
    #[serde(default)]
    pub compute: Option<ComputeTime>,
    /// Threads of the pool the tasks ran on.
    pub threads: usize,
    /// Start of the run, seconds since the Unix epoch (UTC).
    pub started_utc: Option<u64>,
}

impl Manifest {
    /// SHA-256 over experiment, profile, config hash, seeds and the sorted `(path, sha256)` list:
    /// equal for two runs exactly when they computed the same thing and wrote the same bytes,
    /// whatever their wall time, thread count or resume history.
    pub fn content_fingerprint(&self) -> String {
        let mut s = format!(
            "sandpile-manifest-fingerprint v1\nexperiment {}\nprofile {}\nconfig {}\n",
            self.experiment, self.profile, self.config_sha256
        );
        for seed in &self.seeds {
            s.push_str(&format!(
                "seed {}\t{}\t{}\n",
                seed.point, seed.replica, seed.seed
            ));
        }
        let mut files: Vec<&FileRecord> = self.files.iter().collect();
        files.sort_by(|a, b| a.path.cmp(&b.path));
        for f in files {
            s.push_str(&format!("file {}\t{}\n", f.path, f.sha256));
        }
        sha256_hex(s.as_bytes())
    }

    /// Writes `<dir>/manifest.json` (pretty JSON) atomically.
    pub fn write(&self, dir: &Path) -> Result<()> {
        let path = dir.join(MANIFEST_FILE);
        write_json(&path, self)
    }

    /// Reads `<dir>/manifest.json`.
    pub fn read(dir: &Path) -> Result<Manifest> {
        let path = dir.join(MANIFEST_FILE);
        let text = std::fs::read_to_string(&path).map_err(|e| ExperimentError::io(&path, e))?;
        serde_json::from_str(&text).map_err(|e| ExperimentError::Serde {
            action: "parse",
            what: path.display().to_string(),
            message: e.to_string(),
        })
    }

    /// The record of `path` (relative, `/` separators), if listed.
    pub fn file(&self, path: &str) -> Option<&FileRecord> {
        self.files.iter().find(|f| f.path == path)
    }
}

/// Hashes the files `rel_paths` (relative to `dir`) into sorted [`FileRecord`]s.
pub fn file_records<'a>(
    dir: &Path,
    rel_paths: impl IntoIterator<Item = &'a str>,
) -> Result<Vec<FileRecord>> {
    let mut out = Vec::new();
    for rel in rel_paths {
        let (sha256, bytes) = sha256_file(&dir.join(rel))?;
        out.push(FileRecord {
            path: rel.to_string(),
            sha256,
            bytes,
        });
    }
    out.sort_by(|a, b| a.path.cmp(&b.path));
    out.dedup_by(|a, b| a.path == b.path);
    Ok(out)
}

/// Every regular file under `dir`, relative with `/` separators, sorted; without
/// `manifest.json` at the top and without temporary files of `write_atomic`.
pub fn list_files(dir: &Path) -> Result<Vec<String>> {
    fn walk(dir: &Path, prefix: &str, out: &mut Vec<String>) -> Result<()> {
        for entry in std::fs::read_dir(dir).map_err(|e| ExperimentError::io(dir, e))? {
            let entry = entry.map_err(|e| ExperimentError::io(dir, e))?;
            let name = entry.file_name().to_string_lossy().into_owned();
            let ft = entry
                .file_type()
                .map_err(|e| ExperimentError::io(entry.path(), e))?;
            let rel = if prefix.is_empty() {
                name.clone()
            } else {
                format!("{prefix}/{name}")
            };
            if ft.is_dir() {
                walk(&entry.path(), &rel, out)?;
            } else if !is_temp_file_name(&name)
                && !super::receipt::is_receipt_name(&name)
                && rel != MANIFEST_FILE
            {
                out.push(rel);
            }
        }
        Ok(())
    }
    let mut out = Vec::new();
    if dir.is_dir() {
        walk(dir, "", &mut out)?;
    }
    out.sort();
    Ok(out)
}

/// The git commit and dirty flag of the source tree this binary was built from, embedded by
/// `build.rs` (`build/git_info.rs`): `(None, None)` if it was built outside a repository or
/// without git. Dirty means the files that make the program (`src/`, `experiments/`, the build
/// files) differed from the commit; reports, docs and tests do not count.
pub fn build_git_info() -> (Option<String>, Option<bool>) {
    let commit = Some(env!("SANDPILE_GIT_COMMIT")).filter(|c| !c.is_empty());
    let dirty = match env!("SANDPILE_GIT_DIRTY") {
        "true" => Some(true),
        "false" => Some(false),
        _ => None,
    };
    (
        commit.map(str::to_string),
        dirty.filter(|_| commit.is_some()),
    )
}

/// True if a relative path names a hidden file or lies in a hidden folder (a component beginning
/// with `.`): not a data file of the run.
fn is_hidden(rel: &str) -> bool {
    rel.split('/').any(|c| c.starts_with('.'))
}

/// A changed file found by [`verify`].
#[derive(Debug, Clone, PartialEq, Eq, Serialize)]
pub struct ChangedFile {
    /// Relative path.
    pub path: String,
    /// The hash the manifest lists.
    pub expected: String,
    /// The hash of the file on disk.
    pub actual: String,
}

/// The outcome of [`verify`].
#[derive(Debug, Clone, PartialEq, Eq, Serialize)]
pub struct VerifyReport {
    /// The directory verified.
    pub dir: PathBuf,
    /// True when nothing is missing, changed or unlisted.
    pub ok: bool,
    /// Files the manifest lists that are not there.
    pub missing: Vec<String>,
    /// Files whose hash differs from the manifest.
    pub changed: Vec<ChangedFile>,
    /// Data files present but not listed (hidden files and temporary files are not counted).
    pub unlisted: Vec<String>,
    /// How many listed files matched.
    pub matched: usize,
}

impl VerifyReport {
    /// `Ok(self)` if the report is OK, else [`ExperimentError::Verify`] with the details.
    pub fn into_result(self) -> Result<VerifyReport> {
        if self.ok {
            Ok(self)
        } else {
            Err(ExperimentError::Verify {
                dir: self.dir.clone(),
                summary: self.to_string(),
            })
        }
    }
}

impl fmt::Display for VerifyReport {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "{}: {} ({} matched, {} missing, {} changed, {} unlisted)",
            self.dir.display(),
            if self.ok { "OK" } else { "MISMATCH" },
            self.matched,
            self.missing.len(),
            self.changed.len(),
            self.unlisted.len()
        )?;
        for m in &self.missing {
            write!(f, "\n  missing   {m}")?;
        }
        for c in &self.changed {
            write!(
                f,
                "\n  changed   {} (manifest {}, file {})",
                c.path,
                &c.expected[..12.min(c.expected.len())],
                &c.actual[..12.min(c.actual.len())]
            )?;
        }
        for u in &self.unlisted {
            write!(f, "\n  unlisted  {u}")?;
        }
        Ok(())
    }
}

/// Re-hashes every file `<dir>/manifest.json` lists and looks for unlisted data files. Fails only
/// if the manifest itself cannot be read; mismatches are in the report (use
/// [`VerifyReport::into_result`] to turn them into an error).
pub fn verify(dir: &Path) -> Result<VerifyReport> {
    let manifest = Manifest::read(dir)?;
    let mut missing = Vec::new();
    let mut changed = Vec::new();
    let mut matched = 0;
    for rec in &manifest.files {
        if rec.path.starts_with('/') || rec.path.split('/').any(|c| c == ".." || c.is_empty()) {
            return Err(ExperimentError::Serde {
                action: "parse",
                what: dir.join(MANIFEST_FILE).display().to_string(),
                message: format!("listed path `{}` is not a plain relative path", rec.path),
            });
        }
        let path = dir.join(&rec.path);
        if !path.is_file() {
            missing.push(rec.path.clone());
            continue;
        }
        let (actual, _bytes) = sha256_file(&path)?;
        if actual == rec.sha256 {
            matched += 1;
        } else {
            changed.push(ChangedFile {
                path: rec.path.clone(),
                expected: rec.sha256.clone(),
                actual,
            });
        }
    }
    let unlisted: Vec<String> = list_files(dir)?
        .into_iter()
        .filter(|p| manifest.file(p).is_none() && !is_hidden(p))
        .collect();
    Ok(VerifyReport {
        dir: dir.to_path_buf(),
        ok: missing.is_empty() && changed.is_empty() && unlisted.is_empty(),
        missing,
        changed,
        unlisted,
        matched,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::process::Command;

    /// The build script's reader, tested here on a repository of its own.
    mod build_git {
        #![allow(dead_code)]
        include!(concat!(env!("CARGO_MANIFEST_DIR"), "/build/git_info.rs"));
    }
    use build_git::{git_info, git_watch_paths};

    fn sample(files: Vec<FileRecord>) -> Manifest {
        Manifest {
            schema: MANIFEST_SCHEMA,
            experiment: "demo".into(),
            title: "Demo".into(),
            profile: Profile::Ci,
            package_version: env!("CARGO_PKG_VERSION").into(),
            git_commit: None,
            git_dirty: None,
            config_file: "experiments/demo.toml".into(),
            config_profile_text: "[ci]\nn = 1\n".into(),
            config_sha256: sha256_hex(b"[ci]\nn = 1\n"),
            config_file_sha256: "x".into(),
            seeds: vec![SeedRecord {
                point: "p".into(),
                replica: 0,
                seed: 1,
            }],
            dependencies: vec![],
            files,
            tasks_total: 1,
            tasks_cached: 0,
            tasks_computed: 1,
            wall_time_s: 1.5,
            compute: None,
            threads: 2,
            started_utc: Some(1),
        }
    }

    #[test]
    fn fingerprint_ignores_run_specific_fields_but_not_content() {
        let f = |p: &str, h: &str| FileRecord {
            path: p.into(),
            sha256: h.into(),
            bytes: 1,
        };
        let a = sample(vec![f("a.csv", "11"), f("b.csv", "22")]);
        let mut b = a.clone();
        b.wall_time_s = 99.0;
        b.threads = 1;
        b.started_utc = Some(5);
        b.tasks_cached = 1;
        b.git_commit = Some("abc".into());
        b.files.reverse();
        assert_eq!(a.content_fingerprint(), b.content_fingerprint());
        let mut c = a.clone();
        c.files[1].sha256 = "23".into();
        assert_ne!(a.content_fingerprint(), c.content_fingerprint());
        let mut d = a.clone();
        d.seeds[0].seed = 2;
        assert_ne!(a.content_fingerprint(), d.content_fingerprint());
        let mut e = a.clone();
        e.config_sha256 = "other".into();
        assert_ne!(a.content_fingerprint(), e.content_fingerprint());
    }

    #[test]
    fn json_round_trip() {
        let m = sample(vec![]);
        let text = serde_json::to_string_pretty(&m).unwrap();
        assert!(text.contains("\"profile\": \"ci\""), "{text}");
        let back: Manifest = serde_json::from_str(&text).unwrap();
        assert_eq!(back, m);
    }

    /// A stray data file fails verification (exit 3), wherever it lies; hidden files and the
    /// temporary files of an interrupted atomic write do not.
    #[test]
    fn verify_fails_on_unlisted_data_files_but_not_hidden_ones() {
        let d =
            std::env::temp_dir().join(format!("sandpile-manifest-unlisted-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        std::fs::create_dir_all(d.join("tasks")).unwrap();
        std::fs::write(d.join("a.csv"), "x\n1\n").unwrap();
        sample(file_records(&d, ["a.csv"]).unwrap())
            .write(&d)
            .unwrap();
        assert!(verify(&d).unwrap().ok);
        std::fs::write(d.join(".notes"), "hidden").unwrap();
        std::fs::write(
            d.join(format!(".a.csv{}1-1", super::super::atomic::TEMP_MARKER)),
            "partial",
        )
        .unwrap();
        assert!(verify(&d).unwrap().ok);
        std::fs::write(d.join("tasks/stray.csv"), "1\n").unwrap();
        let r = verify(&d).unwrap();
        assert!(!r.ok);
        assert_eq!(r.unlisted, vec!["tasks/stray.csv".to_string()]);
        assert!(r.to_string().contains("unlisted  tasks/stray.csv"), "{r}");
        assert_eq!(r.into_result().unwrap_err().exit_code(), 3);
        std::fs::remove_dir_all(&d).unwrap();
    }

    #[test]
    fn git_info_outside_a_repository_is_none() {
        let d = std::env::temp_dir();
        let (commit, dirty) = git_info(&d.join("surely-not-a-repo-sandpile"), &["src"]);
        assert!(commit.is_none() && dirty.is_none());
    }

    /// Dirty means a change in the given code paths, seen from an output folder under reports/:
    /// a changed output is not dirty, a changed source file is.
    #[test]
    fn dirty_flag_ignores_reports_only() {
        let repo = std::env::temp_dir().join(format!("sandpile-gitinfo-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&repo);
        let out = repo.join("reports/quick/x");
        std::fs::create_dir_all(&out).unwrap();
        std::fs::write(repo.join("code.rs"), "a").unwrap();
        std::fs::write(out.join("data.csv"), "1").unwrap();
        let git = |args: &[&str]| {
            let ok = Command::new("git")
                .arg("-C")
                .arg(&repo)
                .args(["-c", "user.name=t", "-c", "user.email=t@t"])
                .args(args)
                .output()
                .map(|o| o.status.success())
                .unwrap_or(false);
            assert!(ok, "git {args:?}");
        };
        if Command::new("git").arg("--version").output().is_err() {
            return; // no git on this machine: nothing to check
        }
        git(&["init", "-q"]);
        git(&["add", "."]);
        git(&["commit", "-q", "-m", "x"]);
        assert_eq!(git_info(&out, &["code.rs", "experiments"]).1, Some(false));
        std::fs::write(out.join("data.csv"), "2").unwrap();
        assert_eq!(
            git_info(&out, &["code.rs", "experiments"]).1,
            Some(false),
            "a changed output is not dirty"
        );
        std::fs::write(repo.join("code.rs"), "b").unwrap();
        assert_eq!(
            git_info(&out, &["code.rs", "experiments"]).1,
            Some(true),
            "a changed source file is"
        );
        let watched = git_watch_paths(&out);
        assert!(
            watched.iter().any(|p| p.ends_with(".git/HEAD"))
                && watched.iter().any(|p| p.ends_with(".git/index")),
            "{watched:?}"
        );
        let _ = std::fs::remove_dir_all(&repo);
    }

    /// The binary's embedded provenance is the build-time commit: a 40-hex-digit id with a
    /// known dirty flag inside a checkout, neither outside one.
    #[test]
    fn build_time_commit_is_embedded() {
        match build_git_info() {
            (Some(c), dirty) => {
                assert!(
                    c.len() == 40 && c.bytes().all(|b| b.is_ascii_hexdigit()),
                    "{c}"
                );
                assert!(dirty.is_some());
            }
            (None, dirty) => assert_eq!(dirty, None),
        }
    }
}
