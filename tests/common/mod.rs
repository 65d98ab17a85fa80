//! A small demo experiment and scratch-directory helpers shared by the framework's tests.
//!
//! `DemoWalk` runs seeded random walks (ChaCha8 from each task's derived seed), one task per
//! (feed period T, replica), and writes a table, two plots and a result with comparisons against
//! `[paper_values]`. Its counters let tests see how many tasks were actually computed, and
//! `fail_index` / `panic_index` make one task fail to exercise resume; with `resume_marker` every
//! task leaves a file in its resume directory first and counts the markers it finds there.
#![allow(dead_code)]

use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};

use rand::{Rng, SeedableRng};
use serde::Deserialize;

use sandpile::experiment::plot::{self, Axis, Group, Scale, ScatterPlot, Series, TimeSeriesPlot};
use sandpile::experiment::*;

/// The demo's parameters.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DemoParams {
    /// Feed periods, one parameter point each. Default: none. Unit: sqrt(d/g).
    pub periods: Vec<f64>,
    /// Replicas per point. Default: none. Unit: 1.
    pub replicas: u64,
    /// Steps per walk. Default: none. Unit: 1.
    pub n_steps: usize,
}

/// The demo experiment.
pub struct DemoWalk {
    pub name: &'static str,
    pub calls: AtomicUsize,
    pub fail_index: Option<usize>,
    pub panic_index: Option<usize>,
    pub nan_index: Option<usize>,
    pub resume_marker: bool,
    pub markers_found: AtomicUsize,
}

impl DemoWalk {
    pub fn new(name: &'static str) -> Self {
        DemoWalk {
            name,
            calls: AtomicUsize::new(0),
            fail_index: None,
            panic_index: None,
            nan_index: None,
            resume_marker: false,
            markers_found: AtomicUsize::new(0),
        }
    }

    pub fn calls(&self) -> usize {
        self.calls.load(Ordering::SeqCst)
    }

    pub fn leak(self) -> &'static DemoWalk {
        Box::leak(Box::new(self))
    }
}

impl Experiment for DemoWalk {
    fn name(&self) -> &'static str {
        self.name
    }
    fn target(&self) -> &'static str {
        "demo"
    }
    fn title(&self) -> &'static str {
        "Demo: random walks <fed> every T"
    }
    fn run(&self, ctx: &mut RunContext) -> Result<(), ExperimentError> {
        let p: DemoParams = ctx.params()?;
        let paper_slope = ctx
            .paper_values()
            .get("slope")
            .and_then(|v| v.as_float())
            .ok_or_else(|| ExperimentError::Usage("paper_values.slope missing".into()))?;
        let mut tasks = Vec::new();
        for &period in &p.periods {
            for r in 0..p.replicas {
                tasks.push(Task::with_data(format!("T={period}"), r, period));
            }
        }
        let n_steps = p.n_steps;
        let tables = ctx.run_tasks(tasks, |t| {
            self.calls.fetch_add(1, Ordering::SeqCst);
            if self.resume_marker {
                let marker = t.resume_dir.join("marker");
                if marker.exists() {
                    self.markers_found.fetch_add(1, Ordering::SeqCst);
                }
                std::fs::create_dir_all(t.resume_dir).map_err(|e| e.to_string())?;
                std::fs::write(&marker, t.key).map_err(|e| e.to_string())?;
            }
            if Some(t.index) == self.fail_index {
                return Err(format!("simulated engine failure in task {}", t.index));
            }
            if Some(t.index) == self.panic_index {
                panic!("simulated panic in task {}", t.index);
            }
            let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(t.seed);
            let scale = t.data.sqrt();
            let mut x = 0.0f64;
            let mut xs = Vec::with_capacity(n_steps);
            for _ in 0..n_steps {
                x += scale * (rng.random::<f64>() - 0.5);
                xs.push(x);
            }
            let ts = (0..n_steps).map(|i| i as f64 * t.data).collect();
            // -0.0 and a subnormal survive the cache round trip.
            xs[0] = -0.0;
            if n_steps > 1 {
                xs[1] = 5e-324;
            }
            if Some(t.index) == self.nan_index {
                xs[n_steps / 2] = f64::NAN;
            }
            Ok(Table::new().with("t", "sqrt(d/g)", ts).with("x", "d", xs))
        })?;

        // Mean squared end displacement per period, over replicas.
        let per = p.replicas as usize;
        let mut msd = Vec::new();
        let mut msd_err = Vec::new();
        for (k, &period) in p.periods.iter().enumerate() {
            let ends: Vec<f64> = tables[k * per..(k + 1) * per]
                .iter()
                .map(|t| {
                    let x = t.values("x").unwrap();
                    x[x.len() - 1].powi(2) / (n_steps as f64 * period / 12.0)
                })
                .collect();
            let m = ends.iter().sum::<f64>() / ends.len() as f64;
            let var =
                ends.iter().map(|e| (e - m).powi(2)).sum::<f64>() / (ends.len().max(2) - 1) as f64;
            msd.push(m);
            msd_err.push((var / ends.len() as f64).sqrt());
        }
        let summary = Table::new()
            .with("T", "sqrt(d/g)", p.periods.clone())
            .with("msd_ratio", "", msd.clone())
            .with("msd_ratio_err", "", msd_err.clone());
        ctx.write_table("msd.csv", &summary)?;

        let first = &tables[0];
        let series = TimeSeriesPlot {
            title: "First walk".into(),
            y: Axis::linear("x [d]"),
            series: vec![Series {
                label: "x".into(),
                x: first.values("t")?.to_vec(),
                y: first.values("x")?.to_vec(),
            }],
            ..Default::default()
        };
        ctx.write_svg("walk.svg", plot::time_series_svg(&series)?)?;
        let scatter = ScatterPlot {
            title: "MSD ratio against T".into(),
            x: Axis {
                label: "T [sqrt(d/g)]".into(),
                scale: Scale::Log,
                range: None,
            },
            y: Axis::linear("msd / (n T / 12)"),
            groups: vec![Group {
                label: "demo".into(),
                x: p.periods.clone(),
                y: msd.clone(),
                y_err: Some(msd_err.clone()),
            }],
            ..Default::default()
        };
        ctx.write_svg("msd.svg", plot::scatter_svg(&scatter)?)?;

        let mean = msd.iter().sum::<f64>() / msd.len() as f64;
        let err = (msd_err.iter().map(|e| e * e).sum::<f64>()).sqrt() / msd.len() as f64;
        let mut doc = ResultDoc::new();
        doc.summary = "Random walks diffuse with the expected variance.".into();
        doc.compare(
            Comparison::value("msd ratio", "", mean, Some(err), paper_slope, 0.5)
                .with_note("mean over periods"),
        );
        doc.compare(Comparison::claim(
            "msd ratio independent of T",
            "",
            msd[msd.len() - 1] - msd[0],
            Some(msd_err[msd.len() - 1].hypot(msd_err[0])),
            "independent of T",
            Rule::near(0.0, 0.5, "independent of T: |difference| < 0.5"),
        ));
        doc.number("msd_ratio.mean", mean);
        for (period, m) in p.periods.iter().zip(&msd) {
            doc.number(format!("msd_ratio.T={period}"), *m);
        }
        ctx.write_result(&doc)?;
        Ok(())
    }
}

/// Reads the demo's outputs (a dependent experiment).
pub struct DemoSummary;

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SummaryParams {
    /// Multiplier. Default: none. Unit: 1.
    pub factor: f64,
}

impl Experiment for DemoSummary {
    fn name(&self) -> &'static str {
        "demo_summary"
    }
    fn target(&self) -> &'static str {
        "summary"
    }
    fn title(&self) -> &'static str {
        "Demo summary (reads demo_walk)"
    }
    fn depends_on(&self) -> &'static [&'static str] {
        &["demo_walk"]
    }
    fn run(&self, ctx: &mut RunContext) -> Result<(), ExperimentError> {
        let p: SummaryParams = ctx.params()?;
        let dep = ctx.read_dependency_result("demo_walk")?;
        let table = ctx.read_dependency_table("demo_walk", "msd.csv")?;
        let mean = dep.numbers["msd_ratio.mean"];
        let mut doc = ResultDoc::new();
        doc.number("scaled", mean * p.factor);
        doc.number("n_points", table.n_rows() as f64);
        ctx.write_result(&doc)?;
        Ok(())
    }
}

pub const DEMO_TOML: &str = "\
# The demo experiment's profiles.
[ci]
periods = [1.0, 4.0]
replicas = 3
n_steps = 300

[quick]
periods = [1.0, 2.0, 4.0]
replicas = 6
n_steps = 1000

[paper]
periods = [1.0, 2.0, 4.0, 8.0]
replicas = 64
n_steps = 100000

[paper_values]
slope = 1.0
";

pub const SUMMARY_TOML: &str = "\
[ci]
factor = 2.0
[quick]
factor = 2.0
[paper]
factor = 2.0
[paper_values]
";

static COUNTER: AtomicUsize = AtomicUsize::new(0);

/// A fresh, empty, unique directory under the system temp dir.
pub fn scratch(tag: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!(
        "sandpile-fw-{tag}-{}-{}",
        std::process::id(),
        COUNTER.fetch_add(1, Ordering::SeqCst)
    ));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// A scratch root with `experiments/` holding the demo configs; returns (root, experiments dir).
pub fn setup(tag: &str) -> (PathBuf, PathBuf) {
    let root = scratch(tag);
    let exps = root.join("experiments");
    std::fs::create_dir_all(&exps).unwrap();
    std::fs::write(exps.join("demo_walk.toml"), DEMO_TOML).unwrap();
    std::fs::write(exps.join("demo_summary.toml"), SUMMARY_TOML).unwrap();
    (root, exps)
}

/// Options for a run into `<root>/reports/<profile>/<name>` with configs from `exps`.
pub fn options(root: &Path, exps: &Path, name: &str, threads: usize) -> RunOptions {
    let mut o = RunOptions::new(Profile::Ci, root.join("reports").join("ci").join(name));
    o.threads = Some(threads);
    o.experiments_dir = Some(exps.to_path_buf());
    o.progress = false;
    o
}
