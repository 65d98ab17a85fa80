//! Embeds the git commit and dirty flag of the source tree in the binary
//! (`SANDPILE_GIT_COMMIT`, `SANDPILE_GIT_DIRTY`), so that every manifest records the commit the
//! program was built from, not whatever repository it happens to run in.

include!("build/git_info.rs");

fn main() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR"));
    let (commit, dirty) = git_info(dir);
    println!(
        "cargo:rustc-env=SANDPILE_GIT_COMMIT={}",
        commit.unwrap_or_default()
    );
    let dirty = match dirty {
        Some(true) => "true",
        Some(false) => "false",
        None => "",
    };
    println!("cargo:rustc-env=SANDPILE_GIT_DIRTY={dirty}");
    // Rerun when the commit or the index moves, or when a tracked source could have changed
    // (cargo rebuilds the crate for those anyway); not for reports/, which runs write to.
    for p in git_watch_paths(dir) {
        println!("cargo:rerun-if-changed={}", p.display());
    }
    for p in [
        "build.rs",
        "build",
        "src",
        "experiments",
        "tests",
        "examples",
        "golden",
        "docs",
        "scripts",
        "Cargo.toml",
        "Cargo.lock",
        "Makefile",
        "README.md",
        ".ci",
        ".gitignore",
    ] {
        println!("cargo:rerun-if-changed={p}");
    }
}
