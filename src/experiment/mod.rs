//! The experiment framework: turns "an experiment" into reproducible, hashed, resumable outputs
//! and a report.
//!
//! An experiment (one figure or table of the paper) implements [`Experiment`]. It reads its
//! parameters from `experiments/<name>.toml` (tables `[ci]`, `[quick]`, `[paper]`,
//! `[paper_values]`; see [`profile`]), splits its work into independent [`Task`]s that
//! [`RunContext::run_tasks`] runs in parallel and caches, and writes tables ([`Table`], exact
//! CSV), plots ([`plot`], SVG) and a [`ResultDoc`] (`result.toml`, its numbers beside the
//! paper's) through the [`RunContext`]. [`run_experiment`] then writes `manifest.json` ([`manifest`]):
//! code version, config hash, seeds and the SHA-256 of every file. [`report::build_report`]
//! gathers all experiments of a profile into `reports/<profile>/index.html` and `index.md`;
//! [`cli`] is the command line; [`golden`] condenses a run for insta snapshot tests;
//! [`shard`] plans an experiment's tasks as independent shard commands and merges their outputs;
//! [`cost`] estimates a run's cost from its tasks' sizes and a measured throughput; [`checks`]
//! compares the artefact-check variants (`experiments/checks/`) with the runs they vary.
//!
//! Guarantees:
//! - **Deterministic**: seeds come from [`derive_seed`]`(experiment, point, replica)`; tasks run
//!   in parallel but results are returned in task order, so outputs are bit-identical for any
//!   thread count.
//! - **Atomic and resumable**: every file is written with [`atomic::write_atomic`]; each task's
//!   table is cached in `tasks/<key>.csv` when it finishes and read back on the next run, so a
//!   killed run loses only the tasks in flight. The manifest is written last: a directory
//!   without one is an incomplete run.
//! - **Bounded memory when needed**: [`RunContext::run_tasks_streamed`] hands tables to a
//!   consumer in task order a few pool-widths at a time instead of collecting them all.
//! - **Checkable**: `sandpile verify DIR` re-hashes the files; [`Manifest::content_fingerprint`]
//!   compares two runs' outputs ignoring wall time and thread count.
//!
//! Layout of one run: `reports/<profile>/<name>/{manifest.json, result.toml, *.csv, *.svg,
//! tasks/*.csv, tasks/cache-stamp.json}`.
//!
//! A complete experiment:
//!
//! ```no_run
//! use rand::{Rng, SeedableRng};
//! use sandpile::experiment::*;
//! use serde::Deserialize;
//!
//! #[derive(Deserialize)]
//! #[serde(deny_unknown_fields)]
//! struct Params {
//!     /// Steps per walk. Default: none (required). Unit: 1.
//!     n_steps: usize,
//!     /// Walks to average. Default: none (required). Unit: 1.
//!     n_walks: u64,
//! }
//!
//! struct Walks;
//! impl Experiment for Walks {
//!     fn name(&self) -> &'static str { "walks" }
//!     fn target(&self) -> &'static str { "walks" }
//!     fn title(&self) -> &'static str { "Random walks" }
//!     fn run(&self, ctx: &mut RunContext) -> Result<(), ExperimentError> {
//!         let p: Params = ctx.params()?;
//!         let tasks = (0..p.n_walks).map(|r| Task::new("step=1", r)).collect();
//!         let tables = ctx.run_tasks(tasks, |t| {
//!             let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(t.seed);
//!             let mut x = 0.0;
//!             let xs = (0..p.n_steps).map(|_| { x += rng.random::<f64>() - 0.5; x }).collect();
//!             Ok::<_, ExperimentError>(Table::new().with("x", "d", xs))
//!         })?;
//!         let ends: Vec<f64> = tables.iter().map(|t| *t.values("x").unwrap().last().unwrap()).collect();
//!         let msd = ends.iter().map(|e| e * e).sum::<f64>() / ends.len() as f64;
//!         ctx.write_table("ends.csv", &Table::new().with("x_end", "d", ends))?;
//!         let mut doc = ResultDoc::new();
//!         doc.compare(Comparison::value("msd / n", "d^2", msd / p.n_steps as f64, None, 1.0 / 12.0, 0.02));
//!         ctx.write_result(&doc)?;
//!         Ok(())
//!     }
//! }
//!
//! run_experiment(&Walks, Profile::Ci, std::path::Path::new("reports/ci/walks"), None).unwrap();
//! ```

pub mod atomic;
pub mod checks;
pub mod cli;
pub mod context;
pub mod cost;
pub mod error;
pub mod golden;
pub mod lock;
pub mod manifest;
pub mod plot;
pub mod profile;
pub mod receipt;
pub mod report;
pub mod result;
pub mod runner;
pub mod seed;
pub mod shard;
pub mod table;

pub use context::{RunContext, Shard, Task, TaskInput};
pub use cost::{scene_size, Estimate, TaskSize, Throughput, Throughputs};
pub use error::ExperimentError;
pub use manifest::{verify, Manifest, VerifyReport};
pub use profile::{experiments_dir, ExperimentConfig, Profile};
pub use report::{build_report, build_report_with, reports_root};
pub use result::{Comparison, ResultDoc, Rule, EXPONENT_TOLERANCE};
pub use runner::{run_experiment, run_experiment_with, Experiment, Registry, RunOptions};
pub use seed::derive_seed;
pub use shard::{merge, plan_experiment, Plan, PlannedTask};
pub use table::{Column, Table};
