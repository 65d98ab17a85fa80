//! Task receipts: what a task cache held when it was written, and what it cost.
//!
//! Beside every task cache `tasks/<name>` (a `.csv` or `.csv.gz`) the runner writes
//! `tasks/<name>.receipt.json` once the cache is on disk: the cache's SHA-256 and size, and the
//! wall and CPU seconds the task took over all its sittings (a task that resumed a checkpoint
//! counts the sittings before, see [`crate::interrupt`]). Before a cached task is reused, its bytes
//! are hashed and compared with the receipt; a cache that differs (edited, damaged, replaced) is
//! reported, naming the file and both hashes, and the task is recomputed, never reused.
//!
//! Receipts are bookkeeping of the cache, not outputs: manifests do not list them (so a run's
//! content fingerprint does not depend on its timings) and `verify` ignores them. A cache written
//! before receipts were kept has none: its expected hash is then the one the directory's previous
//! manifest recorded, and without a manifest the cache is trusted once and given a receipt (its
//! compute time unknown), the only case where a hash is not checked against an earlier record.

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use super::atomic::write_json;
use super::error::Result;

/// The suffix of a receipt's file name, after the cache's own name.
pub const RECEIPT_SUFFIX: &str = ".receipt.json";

/// A task cache's receipt (module documentation).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Receipt {
    /// SHA-256 of the cache file as stored (lowercase hex).
    pub sha256: String,
    /// The cache file's size [bytes].
    pub bytes: u64,
    /// Wall time the task took, all sittings [s]; `None` if not known (a cache older than
    /// receipts).
    pub wall_s: Option<f64>,
    /// CPU time of the task's thread, all sittings [s]; `None` if not known.
    pub cpu_s: Option<f64>,
}

/// The receipt file of the cache at `cache`.
pub fn receipt_path(cache: &Path) -> PathBuf {
    let mut name = cache
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    name.push_str(RECEIPT_SUFFIX);
    cache.with_file_name(name)
}

/// True if `name` (a file name) is a receipt.
pub fn is_receipt_name(name: &str) -> bool {
    name.ends_with(RECEIPT_SUFFIX)
}

/// The receipt of the cache at `cache`, if one is there and readable.
pub fn read_receipt(cache: &Path) -> Option<Receipt> {
    receipt_of(cache).ok().flatten()
}

/// The receipt of the cache at `cache`: `Ok(None)` if there is none, an error (saying why) if
/// one is there but cannot be read, which counts as a mismatch, not as a missing receipt.
pub fn receipt_of(cache: &Path) -> std::result::Result<Option<Receipt>, String> {
    let path = receipt_path(cache);
    match std::fs::read_to_string(&path) {
        Ok(text) => serde_json::from_str(&text)
            .map(Some)
            .map_err(|e| format!("its receipt {} is unreadable: {e}", path.display())),
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(None),
        Err(e) => Err(format!("its receipt {} is unreadable: {e}", path.display())),
    }
}

/// Writes the receipt of the cache at `cache` atomically.
pub fn write_receipt(cache: &Path, receipt: &Receipt) -> Result<()> {
    write_json(&receipt_path(cache), receipt)
}

/// The summed compute time of a run's tasks (the manifest's `compute`).
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct ComputeTime {
    /// Wall time [s], summed over tasks and sittings.
    pub wall_s: f64,
    /// CPU time of the tasks' threads [s], summed over tasks and sittings.
    pub cpu_s: f64,
    /// Tasks whose time is not known (caches written before receipts were kept).
    pub unknown_tasks: usize,
}

impl ComputeTime {
    /// Adds one task's receipt.
    pub fn add(&mut self, r: &Receipt) {
        match (r.wall_s, r.cpu_s) {
            (Some(w), Some(c)) => {
                self.wall_s += w;
                self.cpu_s += c;
            }
            _ => self.unknown_tasks += 1,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn receipt_sits_beside_its_cache_and_round_trips() {
        let dir = std::env::temp_dir().join(format!("sandpile-receipt-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        let cache = dir.join("tasks").join("T=2__rep=0.csv.gz");
        assert_eq!(
            receipt_path(&cache),
            dir.join("tasks").join("T=2__rep=0.csv.gz.receipt.json")
        );
        assert!(is_receipt_name("T=2__rep=0.csv.gz.receipt.json"));
        assert!(!is_receipt_name("T=2__rep=0.csv.gz"));
        assert_eq!(read_receipt(&cache), None);
        let r = Receipt {
            sha256: "ab".repeat(32),
            bytes: 12,
            wall_s: Some(1.5),
            cpu_s: None,
        };
        write_receipt(&cache, &r).unwrap();
        assert_eq!(read_receipt(&cache), Some(r));
        let _ = std::fs::remove_dir_all(&dir);
    }
}
