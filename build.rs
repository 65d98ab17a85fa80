//! Embeds the git commit and dirty flag of the source tree in the binary
//! (`SANDPILE_GIT_COMMIT`, `SANDPILE_GIT_DIRTY`), so that every manifest records the commit the
//! program was built from, not whatever repository it happens to run in.

include!("build/git_info.rs");

fn main() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR"));
    let (commit, dirty) = git_info(dir, &CODE_PATHS);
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
    // Rerun when the commit or the index moves, or when a file that makes the program changes
    // (not for reports/, docs or tests: editing them must not rebuild the program).
    for p in git_watch_paths(dir) {
        println!("cargo:rerun-if-changed={}", p.display());
    }
    for p in CODE_PATHS {
        println!("cargo:rerun-if-changed={p}");
    }
}
