// The repository's commit and dirty flag, read by `build.rs` at build time (so that a binary
// records the commit it was built from, wherever it runs) and included by the crate's tests.
// Dirty means a change in the files that make the program ([`CODE_PATHS`]): not in reports/,
// which runs write to, nor in the docs or tests.

/// The tracked paths (from the repository's top) that make the program and its default configs.
pub const CODE_PATHS: [&str; 6] = [
    "build.rs",
    "build",
    "src",
    "experiments",
    "Cargo.toml",
    "Cargo.lock",
];

use std::path::{Path, PathBuf};
use std::process::Command;

/// Runs `git -C dir ARGS`; its trimmed stdout if it succeeded. `--no-optional-locks` keeps
/// `git status` from rewriting the index, which the build script watches: without it, the first
/// build of a fresh clone touched the index and the next `cargo run` built the crate again.
fn git(dir: &Path, args: &[&str]) -> Option<String> {
    let out = Command::new("git")
        .arg("--no-optional-locks")
        .arg("-C")
        .arg(dir)
        .args(args)
        .output()
        .ok()?;
    out.status
        .success()
        .then(|| String::from_utf8_lossy(&out.stdout).trim().to_string())
}

/// The commit checked out in the repository holding `dir` and whether tracked files under
/// `paths` (from the repository's top, whatever folder `dir` is) differ from it; `(None, None)`
/// outside a repository or without git.
pub fn git_info(dir: &Path, paths: &[&str]) -> (Option<String>, Option<bool>) {
    let Some(commit) = git(dir, &["rev-parse", "HEAD"]) else {
        return (None, None);
    };
    let specs: Vec<String> = paths.iter().map(|p| format!(":(top){p}")).collect();
    let mut args = vec!["status", "--porcelain", "--untracked-files=no", "--"];
    args.extend(specs.iter().map(String::as_str));
    let dirty = git(dir, &args).map(|s| !s.is_empty());
    (Some(commit), dirty)
}

/// The git files whose change means another commit or another index: HEAD, the branch it
/// names, packed refs and the index (a build script reruns when one changes).
pub fn git_watch_paths(dir: &Path) -> Vec<PathBuf> {
    let Some(git_dir) = git(dir, &["rev-parse", "--absolute-git-dir"]) else {
        return Vec::new();
    };
    let git_dir = PathBuf::from(git_dir);
    let mut paths = vec![
        git_dir.join("HEAD"),
        git_dir.join("index"),
        git_dir.join("packed-refs"),
    ];
    if let Some(head_ref) = git(dir, &["symbolic-ref", "-q", "HEAD"]) {
        paths.push(git_dir.join(head_ref));
    }
    paths
}
