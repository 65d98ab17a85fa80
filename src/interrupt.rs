//! Stop requests (SIGTERM, SIGINT) and the task clock: two small process-wide facilities the
//! simulation loop and the experiment framework share.
//!
//! # Stop requests
//! A batch scheduler ends a job with SIGTERM and, after a grace time, SIGKILL (Slurm's `--signal`
//! can send it earlier); a user presses Ctrl-C. [`install`] (called by the `sandpile` binary)
//! turns the first SIGTERM or SIGINT into a request that [`requested`] reports; it does not stop
//! the process. The simulation loop ([`crate::simulate::run_from`]) polls it about once per unit of
//! simulated time, writes a checkpoint of its run where it has a checkpoint folder, and returns
//! [`crate::dem::error::DemError::Interrupted`]; the framework starts no further task and the
//! command exits with 128 + the signal's number (143 for SIGTERM, 130 for SIGINT) within a few
//! seconds. The same command then resumes with the bits of an uninterrupted run. A second signal
//! while the first is being handled exits at once (status 128 + signal), as one expects of a
//! second Ctrl-C.
//!
//! # Task clock
//! A task that resumes a checkpoint ran partly in earlier sittings. The simulation loop adds the
//! wall and CPU time those sittings spent (kept in the checkpoint) to a per-thread account with
//! [`add_prior_time`]; the framework resets it before a task ([`take_prior_time`]) and reads it
//! after, so a task's recorded compute time covers all its sittings. Tasks run on one thread each,
//! so a thread-local account belongs to the task in flight on it.

use std::cell::Cell;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::{Arc, OnceLock};

/// The signal of the latest stop request (0: none), written by the signal handler.
fn cell() -> &'static Arc<AtomicUsize> {
    static CELL: OnceLock<Arc<AtomicUsize>> = OnceLock::new();
    CELL.get_or_init(|| Arc::new(AtomicUsize::new(0)))
}

/// Registers SIGTERM and SIGINT as stop requests (idempotent). A second one exits at once with
/// status 128 + its number.
pub fn install() -> std::io::Result<()> {
    static INSTALLED: OnceLock<()> = OnceLock::new();
    if INSTALLED.get().is_some() {
        return Ok(());
    }
    #[cfg(unix)]
    {
        use signal_hook::consts::signal::{SIGINT, SIGTERM};
        use signal_hook::flag;
        let seen = Arc::new(AtomicBool::new(false));
        for sig in [SIGTERM, SIGINT] {
            // Order matters: the conditional exit is checked before this signal sets the flag,
            // so it fires only on the second signal.
            flag::register_conditional_shutdown(sig, 128 + sig, Arc::clone(&seen))?;
            flag::register(sig, Arc::clone(&seen))?;
            flag::register_usize(sig, Arc::clone(cell()), sig as usize)?;
        }
    }
    let _ = INSTALLED.set(());
    Ok(())
}

/// The signal number of the stop request, if one arrived.
pub fn requested() -> Option<i32> {
    match cell().load(Ordering::Relaxed) {
        0 => None,
        s => Some(s as i32),
    }
}

thread_local! {
    static PRIOR: Cell<(f64, f64)> = const { Cell::new((0.0, 0.0)) };
}

/// Adds `wall_s` and `cpu_s` [s] spent in earlier sittings to this thread's task account.
pub fn add_prior_time(wall_s: f64, cpu_s: f64) {
    PRIOR.with(|p| {
        let (w, c) = p.get();
        p.set((w + wall_s, c + cpu_s));
    });
}

/// This thread's task account (wall, CPU) [s], reset to zero.
pub fn take_prior_time() -> (f64, f64) {
    PRIOR.with(|p| p.replace((0.0, 0.0)))
}

/// CPU time [s] this thread has used (0 where the platform does not say).
pub fn thread_cpu_time() -> f64 {
    #[cfg(unix)]
    {
        let mut ts = libc::timespec {
            tv_sec: 0,
            tv_nsec: 0,
        };
        // SAFETY: clock_gettime writes one timespec through a valid pointer.
        let rc = unsafe { libc::clock_gettime(libc::CLOCK_THREAD_CPUTIME_ID, &mut ts) };
        if rc == 0 {
            return ts.tv_sec as f64 + 1e-9 * ts.tv_nsec as f64;
        }
    }
    0.0
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn prior_time_accumulates_per_thread_and_resets() {
        take_prior_time();
        add_prior_time(1.5, 1.0);
        add_prior_time(0.5, 0.25);
        assert_eq!(take_prior_time(), (2.0, 1.25));
        assert_eq!(take_prior_time(), (0.0, 0.0));
        std::thread::spawn(|| assert_eq!(take_prior_time(), (0.0, 0.0)))
            .join()
            .unwrap();
    }

    #[test]
    fn thread_cpu_time_grows_with_work() {
        let t0 = thread_cpu_time();
        let mut x = 0u64;
        for i in 0..20_000_000u64 {
            x = x.wrapping_mul(6364136223846793005).wrapping_add(i);
        }
        std::hint::black_box(x);
        assert!(thread_cpu_time() > t0);
    }
}
