//! `make bench`: see [`sandpile::bench`].
fn main() {
    if let Err(e) = sandpile::bench::main() {
        eprintln!("bench: error: {e}");
        std::process::exit(1);
    }
}
