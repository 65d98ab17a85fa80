//! The instruction sets the engine's hot loops are compiled for, and which one this CPU runs.
//!
//! The time step ([`crate::dem::World::step`]) and the contact batches' lane loops
//! ([`crate::dem::lanes`]) are each compiled three times from one source: for x86-64's baseline
//! (SSE2), for AVX, and for AVX-512 (F, DQ and VL), and the widest the CPU has is chosen at run
//! time. Every copy does the same IEEE operations in the same order: packed and scalar adds,
//! multiplies, divides and square roots round alike whatever the register width, and Rust never
//! fuses a multiply and an add (AVX-512 makes FMA instructions available to the compiler; it may
//! not use them for `a * b + c`). So all copies give the same bits, on every x86-64 machine;
//! `tests/step_copies.rs` and the lanes' tests check it for every copy the CPU can run.
//!
//! AVX's three-operand instructions save SSE2's register copies; AVX-512's 32 vector registers
//! and mask registers save spills and blends: on the bench's 2D and 3D piles (an AMD EPYC with
//! AVX-512) the AVX-512 copies took about 0.87 of the AVX copies' time (`docs/perf-notes.md`).

use std::sync::atomic::{AtomicU8, Ordering};

/// [`Isa::best`] once detected, as its discriminant (`u8::MAX`: not yet detected).
static BEST: AtomicU8 = AtomicU8::new(u8::MAX);

/// An instruction set a hot loop is compiled for, narrowest first (so `a <= b` when a CPU that
/// runs `b` runs `a`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum Isa {
    /// The target's baseline (on x86-64: SSE2).
    Baseline = 0,
    /// AVX (x86-64).
    Avx = 1,
    /// AVX-512 F, DQ and VL (x86-64).
    Avx512 = 2,
}

impl Isa {
    /// The widest instruction set this CPU has, detected at the first call and then read from a
    /// static: one load, as the lanes' dispatch asks for it at every batch (std caches each
    /// feature's detection too, but three features and the checks cost about 0.5% of a 3D step).
    #[inline]
    pub fn best() -> Isa {
        match BEST.load(Ordering::Relaxed) {
            0 => Isa::Baseline,
            1 => Isa::Avx,
            2 => Isa::Avx512,
            _ => {
                let best = Isa::detect();
                BEST.store(best as u8, Ordering::Relaxed);
                best
            }
        }
    }

    /// The widest instruction set this CPU has, asked of the CPU.
    fn detect() -> Isa {
        #[cfg(target_arch = "x86_64")]
        {
            if std::arch::is_x86_feature_detected!("avx512f")
                && std::arch::is_x86_feature_detected!("avx512dq")
                && std::arch::is_x86_feature_detected!("avx512vl")
            {
                return Isa::Avx512;
            }
            if std::arch::is_x86_feature_detected!("avx") {
                return Isa::Avx;
            }
        }
        Isa::Baseline
    }

    /// Every instruction set this CPU runs, narrowest first.
    pub fn available() -> Vec<Isa> {
        let best = Isa::best();
        [Isa::Baseline, Isa::Avx, Isa::Avx512]
            .into_iter()
            .filter(|&isa| isa <= best)
            .collect()
    }

    /// Panics unless this CPU runs `self`: what makes calling a copy compiled for it safe.
    #[inline]
    pub fn assert_available(self) {
        let best = Isa::best();
        assert!(
            self <= best,
            "this CPU has no {self:?} (the widest it has is {best:?})"
        );
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The stored answer is the CPU's.
    #[test]
    fn best_is_what_the_cpu_has() {
        assert_eq!(Isa::best(), Isa::detect());
        assert_eq!(Isa::best(), Isa::detect());
    }

    /// The copies this CPU runs start with the baseline and end with the widest, in order.
    #[test]
    fn available_is_ordered_and_ends_with_the_best() {
        let all = Isa::available();
        assert_eq!(all.first(), Some(&Isa::Baseline));
        assert_eq!(all.last(), Some(&Isa::best()));
        assert!(all.windows(2).all(|w| w[0] < w[1]), "{all:?}");
    }

    /// Asking for a copy the CPU does not have panics (where there is one).
    #[test]
    fn a_missing_copy_is_refused() {
        Isa::best().assert_available();
        if Isa::best() < Isa::Avx512 {
            let r = std::panic::catch_unwind(|| Isa::Avx512.assert_available());
            assert!(r.is_err(), "no panic for a missing AVX-512");
        }
    }
}
