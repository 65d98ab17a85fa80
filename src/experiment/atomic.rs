//! Atomic file writes and SHA-256 digests.
//!
//! [`write_atomic`] writes to a temporary file in the destination's own directory, fsyncs it,
//! renames it over the destination and fsyncs the directory, so a reader (or a killed run) sees
//! either the old file or the complete new one, never a torn one. Temporary files carry the
//! marker [`TEMP_MARKER`] in their name so a later run can recognise and remove the leftovers of a
//! killed one ([`remove_stale_temp_files`]) and so manifests and `verify` ignore them.
//! [`sha256_hex`] and [`sha256_file`] give lowercase hex digests.

use std::fs::{self, File};
use std::io::{Read, Write};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};

use sha2::{Digest, Sha256};

use super::error::{ExperimentError, Result};

/// The marker in the name of every temporary file `write_atomic` creates:
/// `.<file name>.sandpile-tmp-<pid>-<n>`.
pub const TEMP_MARKER: &str = ".sandpile-tmp-";

static TEMP_COUNTER: AtomicU64 = AtomicU64::new(0);

/// Writes `bytes` to `path` atomically, creating missing parent directories.
///
/// The data goes to a temporary file beside `path`, which is fsynced and renamed over `path`;
/// then the directory is fsynced (where the platform allows) so the rename itself is durable.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<()> {
    let dir = match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
        _ => PathBuf::from("."),
    };
    let file_name = path
        .file_name()
        .ok_or_else(|| ExperimentError::InvalidPath {
            path: path.display().to_string(),
            reason: "has no file name".into(),
        })?
        .to_string_lossy()
        .into_owned();
    fs::create_dir_all(&dir).map_err(|e| ExperimentError::io(&dir, e))?;
    let n = TEMP_COUNTER.fetch_add(1, Ordering::Relaxed);
    let tmp = dir.join(format!(
        ".{file_name}{TEMP_MARKER}{}-{n}",
        std::process::id()
    ));
    let result = (|| -> std::io::Result<()> {
        let mut f = File::create(&tmp)?;
        f.write_all(bytes)?;
        f.sync_all()?;
        drop(f);
        fs::rename(&tmp, path)?;
        Ok(())
    })();
    if let Err(e) = result {
        let _ = fs::remove_file(&tmp);
        return Err(ExperimentError::io(path, e));
    }
    // Make the rename durable. Opening a directory for fsync is not possible everywhere
    // (Windows); a failure here does not undo the write, so it is not an error.
    if let Ok(d) = File::open(&dir) {
        let _ = d.sync_all();
    }
    Ok(())
}

/// Writes `value` to `path` as pretty JSON with a final newline, atomically ([`write_atomic`]).
pub fn write_json(path: &Path, value: &impl serde::Serialize) -> Result<()> {
    let mut text = serde_json::to_string_pretty(value).map_err(|e| ExperimentError::Serde {
        action: "serialise",
        what: path.display().to_string(),
        message: e.to_string(),
    })?;
    text.push('\n');
    write_atomic(path, text.as_bytes())
}

/// True if `name` (a file name, not a path) is a temporary file of [`write_atomic`].
pub fn is_temp_file_name(name: &str) -> bool {
    name.starts_with('.') && name.contains(TEMP_MARKER)
}

/// Removes the temporary files a killed `write_atomic` left anywhere under `dir`; returns how
/// many were removed. Only files whose name carries [`TEMP_MARKER`] are touched.
pub fn remove_stale_temp_files(dir: &Path) -> Result<usize> {
    let mut removed = 0;
    if !dir.is_dir() {
        return Ok(0);
    }
    for entry in fs::read_dir(dir).map_err(|e| ExperimentError::io(dir, e))? {
        let entry = entry.map_err(|e| ExperimentError::io(dir, e))?;
        let path = entry.path();
        let ft = entry
            .file_type()
            .map_err(|e| ExperimentError::io(&path, e))?;
        if ft.is_dir() {
            removed += remove_stale_temp_files(&path)?;
        } else if is_temp_file_name(&entry.file_name().to_string_lossy()) {
            fs::remove_file(&path).map_err(|e| ExperimentError::io(&path, e))?;
            removed += 1;
        }
    }
    Ok(removed)
}

/// The SHA-256 of `bytes` as 64 lowercase hex digits.
pub fn sha256_hex(bytes: &[u8]) -> String {
    hex(&Sha256::digest(bytes))
}

/// The SHA-256 of the file at `path` and its size in bytes, read in a streaming fashion.
pub fn sha256_file(path: &Path) -> Result<(String, u64)> {
    let mut f = File::open(path).map_err(|e| ExperimentError::io(path, e))?;
    let mut hasher = Sha256::new();
    let mut buf = vec![0u8; 1 << 16];
    let mut total = 0u64;
    loop {
        let n = f.read(&mut buf).map_err(|e| ExperimentError::io(path, e))?;
        if n == 0 {
            break;
        }
        total += n as u64;
        hasher.update(&buf[..n]);
    }
    Ok((hex(&hasher.finalize()), total))
}

/// Lowercase hex of a byte slice.
pub fn hex(bytes: &[u8]) -> String {
    const DIGITS: &[u8; 16] = b"0123456789abcdef";
    let mut s = String::with_capacity(bytes.len() * 2);
    for b in bytes {
        s.push(DIGITS[(b >> 4) as usize] as char);
        s.push(DIGITS[(b & 15) as usize] as char);
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    fn temp_dir(tag: &str) -> PathBuf {
        let d = std::env::temp_dir().join(format!(
            "sandpile-atomic-{tag}-{}-{}",
            std::process::id(),
            TEMP_COUNTER.fetch_add(1, Ordering::Relaxed)
        ));
        let _ = fs::remove_dir_all(&d);
        d
    }

    #[test]
    fn sha256_known_vectors() {
        assert_eq!(
            sha256_hex(b""),
            "e3b0c44298fc1c149afbf4c8996fb92427ae41e4649b934ca495991b7852b855"
        );
        assert_eq!(
            sha256_hex(b"abc"),
            "ba7816bf8f01cfea414140de5dae2223b00361a396177a9cb410ff61f20015ad"
        );
    }

    #[test]
    fn write_atomic_creates_dirs_replaces_and_leaves_no_temp() {
        let d = temp_dir("write");
        let p = d.join("a/b/c.txt");
        write_atomic(&p, b"first").unwrap();
        write_atomic(&p, b"second").unwrap();
        assert_eq!(fs::read(&p).unwrap(), b"second");
        let (h, n) = sha256_file(&p).unwrap();
        assert_eq!(h, sha256_hex(b"second"));
        assert_eq!(n, 6);
        let names: Vec<String> = fs::read_dir(d.join("a/b"))
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .collect();
        assert_eq!(names, vec!["c.txt".to_string()]);
        fs::remove_dir_all(&d).unwrap();
    }

    #[test]
    fn stale_temp_files_are_recognised_and_removed() {
        let d = temp_dir("stale");
        fs::create_dir_all(d.join("tasks")).unwrap();
        let stale = d.join(format!("tasks/.x.csv{TEMP_MARKER}1-2"));
        fs::write(&stale, b"partial").unwrap();
        fs::write(d.join("keep.csv"), b"kept").unwrap();
        assert!(is_temp_file_name(
            &stale.file_name().unwrap().to_string_lossy()
        ));
        assert!(!is_temp_file_name("keep.csv"));
        assert_eq!(remove_stale_temp_files(&d).unwrap(), 1);
        assert!(!stale.exists());
        assert!(d.join("keep.csv").exists());
        fs::remove_dir_all(&d).unwrap();
    }

    #[test]
    fn write_atomic_reports_path_on_failure() {
        let d = temp_dir("fail");
        fs::create_dir_all(&d).unwrap();
        // A directory where the file should go: rename onto a non-empty dir fails.
        fs::create_dir_all(d.join("x/inner")).unwrap();
        let err = write_atomic(&d.join("x"), b"data").unwrap_err();
        assert!(err.to_string().contains(&d.join("x").display().to_string()));
        fs::remove_dir_all(&d).unwrap();
    }
}
