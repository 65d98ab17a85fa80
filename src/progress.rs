//! Progress of the tasks in flight: simulated time done against total, rate and ETA.
//!
//! The framework opens a slot for each task it starts ([`begin`], on the task's thread) and closes
//! it when the task ends (the returned guard); the simulation loop ([`crate::simulate::run_from`],
//! and the growth of a steady pile) reports on the current thread's slot with [`report`] about
//! once per unit of simulated time. A reporter ([`Reporter`]) prints, every few seconds, one plain
//! line per running task on stderr, e.g.
//!
//! ```text
//! [fig05_alpha_vs_interval] 12/72 tasks done; w=40/T=20/rep=3 sampling 1500/5096 (29%), 3.1 per s, ETA 19 min
//! ```
//!
//! so a batch job's log (stderr to a file, `nohup`, Slurm) shows where a long run is; a terminal
//! gets the same text as the message of its progress bar instead. Rates count this sitting only
//! (a resumed task's earlier time is in its checkpoint), so the ETA is this sitting's.

use std::cell::Cell;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex, OnceLock};
use std::time::{Duration, Instant};

/// One running task's state.
#[derive(Clone, Debug)]
struct Slot {
    task: String,
    phase: &'static str,
    done: f64,
    total: f64,
    /// When the slot was opened, and the progress then (for the rate).
    since: Instant,
    done0: Option<f64>,
}

fn slots() -> &'static Mutex<Vec<Option<Slot>>> {
    static SLOTS: OnceLock<Mutex<Vec<Option<Slot>>>> = OnceLock::new();
    SLOTS.get_or_init(|| Mutex::new(Vec::new()))
}

thread_local! {
    static CURRENT: Cell<Option<usize>> = const { Cell::new(None) };
}

/// Closes its slot when dropped (see [`begin`]).
pub struct SlotGuard {
    index: usize,
}

impl Drop for SlotGuard {
    fn drop(&mut self) {
        if let Ok(mut s) = slots().lock() {
            s[self.index] = None;
        }
        CURRENT.with(|c| c.set(None));
    }
}

/// Opens a slot for task `task` on this thread; it closes when the guard drops.
pub fn begin(task: &str) -> SlotGuard {
    let mut s = slots().lock().unwrap_or_else(|e| e.into_inner());
    let slot = Slot {
        task: task.to_string(),
        phase: "starting",
        done: 0.0,
        total: 0.0,
        since: Instant::now(),
        done0: None,
    };
    let index = match s.iter().position(Option::is_none) {
        Some(i) => {
            s[i] = Some(slot);
            i
        }
        None => {
            s.push(Some(slot));
            s.len() - 1
        }
    };
    CURRENT.with(|c| c.set(Some(index)));
    SlotGuard { index }
}

/// Reports that this thread's task is in `phase` with `done` of `total` [sqrt(d/g)] simulated,
/// counted over the whole of what `total` measures (nothing if no slot is open on this thread).
pub fn report(phase: &'static str, done: f64, total: f64) {
    let Some(index) = CURRENT.with(Cell::get) else {
        return;
    };
    if let Ok(mut s) = slots().lock() {
        if let Some(Some(slot)) = s.get_mut(index) {
            // A new total (a pile's growth, then the run) restarts the rate.
            if slot.total != total {
                slot.done0 = None;
            }
            slot.phase = phase;
            if slot.done0.is_none() {
                slot.done0 = Some(done);
                slot.since = Instant::now();
            }
            slot.done = done;
            slot.total = total;
        }
    }
}

/// One line per running task: `KEY PHASE DONE/TOTAL (P%), RATE per s, ETA T`.
pub fn lines() -> Vec<String> {
    let s = slots().lock().unwrap_or_else(|e| e.into_inner());
    s.iter()
        .flatten()
        .map(|slot| {
            if slot.total <= 0.0 {
                return format!("{} {}", slot.task, slot.phase);
            }
            let secs = slot.since.elapsed().as_secs_f64();
            let gained = slot.done - slot.done0.unwrap_or(slot.done);
            let rate = if secs > 0.5 { gained / secs } else { 0.0 };
            let eta = if rate > 0.0 {
                format!("ETA {}", eta_text((slot.total - slot.done) / rate))
            } else {
                "ETA -".to_string()
            };
            format!(
                "{} {} {:.0}/{:.0} ({:.0}%), {} per s, {eta}",
                slot.task,
                slot.phase,
                slot.done,
                slot.total,
                100.0 * slot.done / slot.total,
                rate_text(rate)
            )
        })
        .collect()
}

fn rate_text(r: f64) -> String {
    if r >= 10.0 {
        format!("{r:.0}")
    } else if r >= 0.1 {
        format!("{r:.2}")
    } else {
        format!("{r:.3}")
    }
}

/// A duration in words: `42 s`, `12 min`, `3.4 h`.
pub fn eta_text(s: f64) -> String {
    if !s.is_finite() {
        "-".into()
    } else if s < 90.0 {
        format!("{s:.0} s")
    } else if s < 5400.0 {
        format!("{:.0} min", s / 60.0)
    } else {
        format!("{:.1} h", s / 3600.0)
    }
}

/// A thread that prints the running tasks' progress every `every` until dropped: plain lines on
/// stderr, or (with `bar`) as the message of a terminal progress bar.
pub struct Reporter {
    stop: Arc<AtomicBool>,
    handle: Option<std::thread::JoinHandle<()>>,
}

impl Reporter {
    /// Starts reporting for `experiment`; `counts` gives (tasks done, tasks to do) each time.
    pub fn start(
        experiment: &str,
        every: Duration,
        bar: Option<indicatif::ProgressBar>,
        counts: impl Fn() -> (u64, u64) + Send + 'static,
    ) -> Self {
        let stop = Arc::new(AtomicBool::new(false));
        let flag = Arc::clone(&stop);
        let name = experiment.to_string();
        let handle = std::thread::spawn(move || {
            let tick = Duration::from_millis(200);
            let mut last = Instant::now();
            while !flag.load(Ordering::Relaxed) {
                std::thread::sleep(tick);
                let due = if bar.is_some() { tick } else { every };
                if last.elapsed() < due {
                    continue;
                }
                last = Instant::now();
                let (done, n) = counts();
                let running = lines();
                match &bar {
                    Some(b) => b.set_message(running.first().cloned().unwrap_or_default()),
                    None if running.is_empty() => {}
                    None => {
                        for l in running {
                            eprintln!("[{name}] {done}/{n} tasks done; {l}");
                        }
                    }
                }
            }
        });
        Reporter {
            stop,
            handle: Some(handle),
        }
    }
}

impl Drop for Reporter {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
        if let Some(h) = self.handle.take() {
            let _ = h.join();
        }
    }
}

/// The interval between plain progress lines: `$SANDPILE_PROGRESS_EVERY` seconds, default 10.
pub fn interval() -> Duration {
    let s = std::env::var("SANDPILE_PROGRESS_EVERY")
        .ok()
        .and_then(|v| v.parse::<f64>().ok())
        .filter(|s| s.is_finite() && *s > 0.0)
        .unwrap_or(10.0);
    Duration::from_secs_f64(s)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_slot_reports_its_fraction_and_closes() {
        let g = begin("T=2/rep=0");
        report("sampling", 10.0, 40.0);
        std::thread::sleep(Duration::from_millis(600));
        report("sampling", 20.0, 40.0);
        let mine: Vec<String> = lines()
            .into_iter()
            .filter(|l| l.starts_with("T=2/rep=0 "))
            .collect();
        assert_eq!(mine.len(), 1, "{mine:?}");
        // 10 time units in about 0.6 s: about 17 per s, ETA about 1 s.
        assert!(mine[0].contains("sampling 20/40 (50%)"), "{}", mine[0]);
        assert!(mine[0].contains("per s, ETA"), "{}", mine[0]);
        drop(g);
        assert!(!lines().iter().any(|l| l.starts_with("T=2/rep=0 ")));
        // No slot on this thread now: a report goes nowhere.
        report("sampling", 1.0, 2.0);
    }

    #[test]
    fn eta_in_words() {
        assert_eq!(eta_text(42.0), "42 s");
        assert_eq!(eta_text(720.0), "12 min");
        assert_eq!(eta_text(12240.0), "3.4 h");
    }
}
