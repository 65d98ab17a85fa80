//! Advisory locks on experiment directories, so that runs sharing a machine and a reports
//! directory do not break each other.
//!
//! A run holds an exclusive lock on its output directory (shards of one experiment share one, so
//! theirs is shared) and a shared lock on each dependency directory it reads. The locks are
//! `flock`s on the directory itself, released by the kernel when a process dies. Within one
//! process a directory already locked is locked again for free (a merge that locks its directory
//! and then runs the reduction; a `--with-deps` run that looks at a dependency it ran): two file
//! descriptors of one process would otherwise block each other. A run that must wait says so once
//! and polls, so a stop request ([`crate::interrupt`]) still ends it within a fraction of a second.
//! On a file system without locks the run goes on unlocked, with a warning.

use std::collections::HashMap;
use std::fs::File;
use std::path::{Path, PathBuf};
use std::sync::{Mutex, OnceLock};
use std::time::Duration;

use super::error::{ExperimentError, Result};

/// The directories this process holds locks on: how many holders, and whether exclusively.
fn held() -> &'static Mutex<HashMap<PathBuf, (usize, bool)>> {
    static HELD: OnceLock<Mutex<HashMap<PathBuf, (usize, bool)>>> = OnceLock::new();
    HELD.get_or_init(|| Mutex::new(HashMap::new()))
}

/// A held lock; released when dropped.
#[derive(Debug)]
pub struct DirLock {
    key: PathBuf,
    _file: Option<File>,
}

impl Drop for DirLock {
    fn drop(&mut self) {
        let mut h = held().lock().unwrap_or_else(|e| e.into_inner());
        if let Some(entry) = h.get_mut(&self.key) {
            entry.0 -= 1;
            if entry.0 == 0 {
                h.remove(&self.key);
            }
        }
    }
}

/// Locks directory `dir` (which must exist), shared or exclusive; `what` names the holder in the
/// waiting message. See the module documentation.
pub fn lock_dir(dir: &Path, shared: bool, what: &str) -> Result<DirLock> {
    let key = dir
        .canonicalize()
        .map_err(|e| ExperimentError::io(dir, e))?;
    {
        let mut h = held().lock().unwrap_or_else(|e| e.into_inner());
        if let Some(entry) = h.get_mut(&key) {
            // Held by this process: an exclusive hold covers everything; a shared one covers a
            // shared request (an exclusive one would wait for ourselves).
            if entry.1 || shared {
                entry.0 += 1;
                return Ok(DirLock { key, _file: None });
            }
            return Err(ExperimentError::Usage(format!(
                "{what}: {} is already locked shared by this process and cannot be locked \
                 exclusively too",
                dir.display()
            )));
        }
    }
    let f = File::open(dir).map_err(|e| ExperimentError::io(dir, e))?;
    let attempt = |f: &File| {
        if shared {
            f.try_lock_shared()
        } else {
            f.try_lock()
        }
    };
    let mut said = false;
    loop {
        match attempt(&f) {
            Ok(()) => break,
            Err(std::fs::TryLockError::WouldBlock) => {
                if let Some(signal) = crate::interrupt::requested() {
                    return Err(ExperimentError::Interrupted {
                        experiment: what.replace('`', ""),
                        signal,
                    });
                }
                if !said {
                    eprintln!(
                        "[{what}] waiting: another sandpile run is using {}",
                        dir.display()
                    );
                    said = true;
                }
                std::thread::sleep(Duration::from_millis(200));
            }
            Err(std::fs::TryLockError::Error(e)) => {
                eprintln!(
                    "[{what}] warning: cannot lock {} ({e}); going on unlocked: do not run \
                     another sandpile on it at the same time",
                    dir.display()
                );
                break;
            }
        }
    }
    if said {
        eprintln!("[{what}] {} is free; going on", dir.display());
    }
    held()
        .lock()
        .unwrap_or_else(|e| e.into_inner())
        .insert(key.clone(), (1, !shared));
    Ok(DirLock {
        key,
        _file: Some(f),
    })
}

/// Locks the output directory `out` of experiment `name` for a run (created if missing):
/// exclusively, or shared for a shard.
pub fn lock_output_dir(name: &str, out: &Path, shared: bool) -> Result<DirLock> {
    std::fs::create_dir_all(out).map_err(|e| ExperimentError::io(out, e))?;
    lock_dir(out, shared, &format!("`{name}`"))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_process_relocks_what_it_holds_and_releases_on_drop() {
        let dir = std::env::temp_dir().join(format!("sandpile-lock-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        let outer = lock_dir(&dir, false, "test").unwrap();
        // Re-entrant: no self-deadlock, in either mode.
        let inner = lock_dir(&dir, true, "test").unwrap();
        let inner2 = lock_dir(&dir, false, "test").unwrap();
        drop((inner, inner2));
        // Another descriptor (as another process would) cannot take it while held.
        let other = File::open(&dir).unwrap();
        assert!(other.try_lock_shared().is_err());
        drop(outer);
        assert!(other.try_lock().is_ok());
        other.unlock().unwrap();
        // Held shared, an exclusive request from the same process is refused, not a deadlock.
        let s = lock_dir(&dir, true, "test").unwrap();
        assert!(lock_dir(&dir, false, "test").is_err());
        drop(s);
        let _ = std::fs::remove_dir_all(&dir);
    }
}
