//! `sandpile`: a reproduction, from first principles, of C. Urabe, "Sandpile formation process
//! and changes of the flow state on its slopes" — 2D and 3D discrete element simulations of a
//! pile fed one grain at a time, and every figure and table computed from them.
//!
//! Data flows one way: config -> scene -> simulation -> time series -> analysis -> data, plots,
//! manifest -> report.
//! - [`dem`]: the engine (grains, contact law, neighbour list, integrator, scenes, state files),
//!   generic over the dimension.
//! - [`analysis`]: pure functions on plain series: spectra, exponent fits, modes, avalanche
//!   lifetimes, f(w), angles; no dependency on the engine.
//! - [`observe`]: what is sampled from a running scene (apex, k_l, k_r, N_l, N_r, KE map).
//! - [`experiment`]: the framework: profiles, seeds, parallel cached tasks, manifests, plots,
//!   results beside the paper's numbers, the report, goldens.
//! - [`experiments`]: one module per figure or table of the paper, composed from the parts above.
//! - [`simulate`]: a free scene from a config: prepared (cached) pile, warm-up, sampled series.
//! - [`interrupt`]: stop requests (SIGTERM, SIGINT) that the simulation loop turns into a
//!   checkpoint, and the per-task clock that counts a resumed task's earlier sittings.
//! - [`progress`]: the running tasks' simulated time, rate and ETA, printed every few seconds.
//! - [`bench`]: `make bench`, our engine against LAMMPS on the same scenes, timed interleaved
//!   (its binary is `src/bin/bench.rs`; probes of its scenes are in `benches/`).
//!
//! Around the crate: `src/main.rs` is the `sandpile` command line; `experiments/<name>.toml`
//! holds each experiment's profiles (ci, quick, decide, paper) and the paper's numbers it is
//! compared with, and `experiments/checks/` the artefact-check variants; `golden/` the insta
//! snapshots of the ci profiles (`tests/golden.rs`); `reports/<profile>/` the generated output;
//! `examples/` short uses of the library (a scene of one's own, the spectrum of a CSV column);
//! `docs/model.md` the model with the paper's equation numbers and where each lives in the code,
//! `docs/guide.md` the rest (including adding a figure: one module, one toml, one registry line).
//!
//! Units are the paper's: length d (the largest grain diameter), time sqrt(d/g), mass m (a grain
//! of diameter d); energies in m g d.

// The engine stores grains as a structure of arrays: one slot index reads several arrays at once,
// which is what clippy's `needless_range_loop` would have rewritten into nested iterators.
#![allow(clippy::needless_range_loop)]

pub mod analysis;
pub mod bench;
pub mod dem;
pub mod experiment;
pub mod experiments;
pub mod interrupt;
pub mod observe;
pub mod progress;
pub mod simulate;
