//! Sweeps of 2D pile runs over table widths w and feed intervals T: the tasks of Fig. 5 (alpha
//! against T for several w), Fig. 13 (f(w)) and T_a (avalanche lifetimes). Every run feeds at
//! x_f = 0 from H above the surface (the paper's 2D rule); one task is one replica at one
//! (w, T) point, seeded from the point's label and the replica. [`WidthSweep`] is the profile
//! that Fig. 13 and T_a share (several w at one T); Fig. 5 builds its own [`SweepPoint`]s.
//! Composition only: the runs are [`PileRun`]s, the physics is in [`crate::dem`].

use super::common::PileRun;
use crate::dem::config::FeedPoint;
use crate::experiment::{Comparison, ExperimentError, Rule, RunContext, Table, Task};
use serde::Deserialize;

/// One (w, T) point of a sweep and how much to run there.
#[derive(Clone, Debug, PartialEq)]
pub struct SweepPoint {
    /// The point's label, part of every task's seed and key, e.g. `w=20` or `w=20/T=2`.
    pub label: String,
    /// Table width w [d].
    pub width: f64,
    /// Feed interval T [sqrt(d/g)].
    pub feed_interval: f64,
    /// Independent replicas [1], at least 1.
    pub replicas: u64,
    /// Sampled time per replica [sqrt(d/g)].
    pub duration: f64,
    /// Put resting grains to sleep (pays at slow feeding, costs ~18% at T = 2).
    pub sleep: bool,
}

/// What every point of a sweep shares.
#[derive(Clone, Debug, PartialEq)]
pub struct SweepRuns {
    /// Release height H above the surface below the feed point [d].
    pub release_height: f64,
    /// Feeding before sampling [sqrt(d/g)].
    pub warmup: f64,
    /// Sample interval [sqrt(d/g)].
    pub sample_dt: f64,
    /// Grow each point's pile once for this long and branch every replica from it, the warm-up
    /// then being the replicas' decorrelation time ([`PileRun::observables_grown`]); None: each
    /// replica grows its own pile during its warm-up [sqrt(d/g)].
    pub grow: Option<f64>,
    /// Time step [sqrt(d/g)]; None: the engine's default, t_c / 50 (a check's half dt sets it).
    pub dt: Option<f64>,
}

impl SweepRuns {
    /// The pile run of `point`.
    pub fn pile(&self, point: &SweepPoint) -> PileRun {
        PileRun {
            width: point.width,
            release_height: self.release_height,
            feed_interval: point.feed_interval,
            feed: FeedPoint::Point { x: 0.0 },
            warmup: self.warmup,
            duration: point.duration,
            sample_dt: self.sample_dt,
            dt: self.dt,
            sleep: point.sleep,
        }
    }
}

/// A config error in `ctx`'s profile: `field` is wrong, `message` says how.
pub fn config_error(ctx: &RunContext, field: &str, message: impl Into<String>) -> ExperimentError {
    ExperimentError::Config {
        file: ctx.config().file.clone(),
        profile: ctx.profile().to_string(),
        field: field.into(),
        message: message.into(),
    }
}

/// Runs every replica of every point as one task, `task(run, seed, resume_dir, grow)` computing
/// a task's table (cached by the framework; `resume_dir` is the task's
/// [`crate::experiment::TaskInput::resume_dir`], `grow` the sweep's [`SweepRuns::grow`]); returns
/// per point its replicas' tables, in `points` order. Every point's scene config is checked
/// before any task runs.
pub fn run_sweep<F>(
    ctx: &mut RunContext,
    runs: &SweepRuns,
    points: &[SweepPoint],
    task: F,
) -> Result<Vec<Vec<Table>>, ExperimentError>
where
    F: Fn(&PileRun, u64, &std::path::Path, Option<f64>) -> Result<Table, ExperimentError>
        + Sync
        + Send,
{
    let mut tasks = Vec::new();
    for point in points {
        if point.replicas == 0 {
            return Err(ExperimentError::Usage(format!(
                "point {} of `{}` has 0 replicas; at least 1 is needed",
                point.label,
                ctx.name()
            )));
        }
        let run = runs.pile(point);
        run.config(0)?; // a bad profile fails before any task runs
        let size = run.size()?; // for `sandpile plan`'s cost estimate
        for r in 0..point.replicas {
            tasks.push(Task::with_data(point.label.clone(), r, run.clone()).sized(size));
        }
    }
    let mut tables = ctx
        .run_tasks(tasks, |t| task(t.data, t.seed, t.resume_dir, runs.grow))?
        .into_iter();
    Ok(points
        .iter()
        .map(|p| tables.by_ref().take(p.replicas as usize).collect())
        .collect())
}

/// The profile keys Fig. 13 and T_a share: several table widths at one H and T, replicas per
/// width. Meant to be `#[serde(flatten)]`ed into an experiment's parameter struct, which carries
/// `#[serde(deny_unknown_fields)]` (this one cannot: it would refuse the other struct's keys).
#[derive(Debug, Deserialize)]
pub struct WidthSweep {
    /// Table widths w [d]. Required. Paper: 20, 40, 80, 160.
    pub widths: Vec<f64>,
    /// Independent replicas [1], one entry per width (each >= 1). Required.
    pub replicas: Vec<u64>,
    /// Release height H [d]. Required. Paper: 20.
    pub release_height: f64,
    /// Feed interval T [sqrt(d/g)]. Required. Paper: 80.
    pub feed_interval: f64,
    /// Feeding before sampling [sqrt(d/g)]. Required.
    pub warmup: f64,
    /// Sampled time per replica [sqrt(d/g)]. Required.
    pub duration: f64,
    /// Sample interval [sqrt(d/g)]. Required.
    pub sample_dt: f64,
    /// Put resting grains to sleep (a speed-up for slow feeding). Default false.
    #[serde(default)]
    pub sleep: bool,
    /// Grow each width's pile once for this long, then branch the replicas from it, the warm-up
    /// being their decorrelation time ([`SweepRuns::grow`]) [sqrt(d/g)]. Default: none.
    #[serde(default)]
    pub grow: Option<f64>,
    /// Time step [sqrt(d/g)]; must resolve a collision (the engine rejects a dt above its
    /// stability limit). Default: the engine's t_c / 50, 2.0315e-4. An artefact check halves it.
    #[serde(default)]
    pub dt: Option<f64>,
}

impl WidthSweep {
    /// A claim on how a quantity changes with w, read as its value at the largest width minus
    /// the smallest (the sweep's last and first): `values[k]` and `errors[k]` per width, the
    /// difference's error the two combined as independent, its degrees of freedom those of the
    /// smaller replica count. None with fewer than two widths (an artefact check's single w).
    pub fn largest_minus_smallest(
        &self,
        quantity: impl Into<String>,
        unit: &str,
        values: &[f64],
        errors: &[f64],
        paper_text: &str,
        rule: Rule,
    ) -> Option<Comparison> {
        let last = values.len().checked_sub(1).filter(|&l| l > 0)?;
        Some(
            Comparison::claim(
                quantity,
                unit,
                values[last] - values[0],
                Some(errors[last].hypot(errors[0])),
                paper_text,
                rule,
            )
            .from_points([
                format!("w={}", self.widths[last]),
                format!("w={}", self.widths[0]),
            ])
            .with_dof(self.replicas[last].min(self.replicas[0]).saturating_sub(1) as usize),
        )
    }

    /// The sweep's points (label `w=<w>`, one per width) and shared settings. Errors (the
    /// message for field `replicas`) if `replicas` does not have one entry per width, or an
    /// entry is 0.
    pub fn split(&self) -> Result<(SweepRuns, Vec<SweepPoint>), String> {
        if self.replicas.len() != self.widths.len() {
            return Err(format!(
                "{} entries for {} widths; give one replica count per width",
                self.replicas.len(),
                self.widths.len()
            ));
        }
        if self.replicas.contains(&0) {
            return Err("every replica count must be at least 1".into());
        }
        let points = self
            .widths
            .iter()
            .zip(&self.replicas)
            .map(|(&w, &replicas)| SweepPoint {
                label: format!("w={w}"),
                width: w,
                feed_interval: self.feed_interval,
                replicas,
                duration: self.duration,
                sleep: self.sleep,
            })
            .collect();
        let runs = SweepRuns {
            release_height: self.release_height,
            warmup: self.warmup,
            sample_dt: self.sample_dt,
            grow: self.grow,
            dt: self.dt,
        };
        Ok((runs, points))
    }

    /// A note for results: what was run per width.
    pub fn note(&self) -> String {
        let reps: Vec<String> = self
            .widths
            .iter()
            .zip(&self.replicas)
            .map(|(w, r)| format!("w = {w}: {r}"))
            .collect();
        format!(
            "replicas ({}) x {} sampled time units (after {} of warm-up{}) per width{}; sleeping {}",
            reps.join(", "),
            self.duration,
            self.warmup,
            self.grow.map_or(String::new(), |g| format!(
                ", branched from one pile grown for {g}"
            )),
            self.dt
                .map_or(String::new(), |dt| format!(", time step {dt}")),
            if self.sleep {
                "on (resting grains put to sleep)"
            } else {
                "off"
            }
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// An experiment's parameters: the shared keys flattened in, plus one of its own.
    #[derive(Debug, Deserialize)]
    #[serde(deny_unknown_fields)]
    struct WithThreshold {
        #[serde(flatten)]
        sweep: WidthSweep,
        threshold: f64,
    }

    const KEYS: &str = "widths = [20.0, 40.0]\nreplicas = [3, 1]\nrelease_height = 20.0\n\
                        feed_interval = 80.0\nwarmup = 200.0\nduration = 3000.0\n\
                        sample_dt = 2.0\n";

    /// The shared keys and the experiment's own parse; an unknown key is still refused through
    /// the flattening (the framework's own probe refuses parameter types that accept one).
    #[test]
    fn flattened_keys_parse_and_unknown_keys_fail() {
        let p: WithThreshold = toml::from_str(&format!("{KEYS}threshold = 1.0\n")).unwrap();
        assert_eq!(p.threshold, 1.0);
        assert_eq!(p.sweep.widths, vec![20.0, 40.0]);
        assert!(!p.sweep.sleep, "sleep defaults to false");
        let e =
            toml::from_str::<WithThreshold>(&format!("{KEYS}threshold = 1.0\nthreshhold = 2\n"))
                .unwrap_err();
        assert!(e.to_string().contains("threshhold"), "{e}");
    }

    /// One point per width at the sweep's T, with that width's replicas; a replica list of the
    /// wrong length or with a 0 is refused.
    #[test]
    fn split_gives_one_point_per_width() {
        let p: WithThreshold = toml::from_str(&format!("{KEYS}threshold = 1.0\n")).unwrap();
        let (runs, points) = p.sweep.split().unwrap();
        assert_eq!(runs.sample_dt, 2.0);
        assert_eq!(points.len(), 2);
        assert_eq!((points[0].label.as_str(), points[0].replicas), ("w=20", 3));
        assert_eq!((points[1].width, points[1].feed_interval), (40.0, 80.0));
        let pile = runs.pile(&points[1]);
        assert_eq!(
            (pile.width, pile.duration, pile.warmup),
            (40.0, 3000.0, 200.0)
        );
        let mut bad = p.sweep;
        bad.replicas = vec![1];
        assert!(bad.split().unwrap_err().contains("2 widths"));
        bad.replicas = vec![1, 0];
        assert!(bad.split().unwrap_err().contains("at least 1"));
    }
}
