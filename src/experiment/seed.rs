//! Seeds derived from what a run computes, never from time or threads.
//!
//! A seed is a pure function of the experiment's name, the parameter point and the replica:
//! the first 8 bytes, read as a little-endian `u64`, of
//! `sha256("sandpile/<experiment>/<point>/<replica>")`, with `<replica>` in decimal. So the seed
//! of `("fig10_random_feed", "T=2", 3)` is the hash of the 32 bytes
//! `sandpile/fig10_random_feed/T=2/3` and equals 5914862202820616705 on every machine, in every
//! thread, in every run. Independent replicas of a point differ only in `replica`; points differ in
//! `point`, which the experiment spells canonically (e.g. `T=2,w=80`). Avoid `/` inside names and
//! points: `("a/b", "c")` and `("a", "b/c")` give the same string and thus the same seed.
//!
//! Feed the seed to a counter-based generator such as `rand_chacha::ChaCha8Rng::seed_from_u64`.

use sha2::{Digest, Sha256};

/// The seed of replica `replica` at parameter point `point` of experiment `experiment`:
/// the first 8 bytes of `sha256("sandpile/<experiment>/<point>/<replica>")` as a little-endian
/// `u64`. See the module documentation.
pub fn derive_seed(experiment: &str, point: &str, replica: u64) -> u64 {
    let digest = Sha256::digest(seed_string(experiment, point, replica).as_bytes());
    let mut first = [0u8; 8];
    first.copy_from_slice(&digest[..8]);
    u64::from_le_bytes(first)
}

/// The string that [`derive_seed`] hashes, for documentation and manifests.
pub fn seed_string(experiment: &str, point: &str, replica: u64) -> String {
    format!("sandpile/{experiment}/{point}/{replica}")
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::collections::HashSet;

    #[test]
    fn pinned_values() {
        // Cross-checked with `printf 'sandpile/fig10_random_feed/T=2/3' | sha256sum`:
        // 01e281ced5cf1552... read little-endian.
        assert_eq!(
            derive_seed("fig10_random_feed", "T=2", 3),
            5_914_862_202_820_616_705
        );
        assert_eq!(derive_seed("demo", "", 0), 6_245_145_097_582_186_592);
        assert_eq!(
            seed_string("fig10_random_feed", "T=2", 3),
            "sandpile/fig10_random_feed/T=2/3"
        );
    }

    #[test]
    fn distinct_across_inputs() {
        let mut seen = HashSet::new();
        for exp in ["fig05_alpha_vs_t", "fig07_alpha_phi"] {
            for point in ["T=2,w=20", "T=2,w=40", "T=20,w=20", ""] {
                for rep in 0..50 {
                    assert!(seen.insert(derive_seed(exp, point, rep)));
                }
            }
        }
        assert_eq!(seen.len(), 2 * 4 * 50);
    }

    #[test]
    fn stable_across_calls() {
        let a = derive_seed("x", "p", 7);
        let b = std::thread::spawn(|| derive_seed("x", "p", 7))
            .join()
            .unwrap();
        assert_eq!(a, b);
    }
}
