//! Speed against error: the time step dt = t_c / k swept from k = 5 (the coarsest the engine
//! accepts) to k = 200, with sleeping off and on, and what each choice costs in wall time and
//! changes in (a) the restitution e of head-on collisions against the exact solution of the
//! contact ODE, (b) a fed pile's slope angle and mean N_l, N_r against the finest run, (c) the
//! alpha of Fig. 4's x_top spectrum against the finest run of its own sweep (where the profile
//! has a `[<profile>.spectrum]` table; its `steps_per_collision` and `with_sleep` may choose a
//! shorter sweep than (b)'s, since every point of it is a Fig. 4 run). t_c is the
//! shortest collision time (two free 0.8 d grains) of the dimension's parameter set; the engine's
//! default is k = 50 ([`STEPS_PER_COLLISION`]). Sleeping thresholds are the engine's defaults,
//! plus, at the default dt, every threshold (speed, force, wake force) scaled by each of the
//! profile's `sleep_factors`.
//!
//! Tasks (one list): per k the collisions (2D and 3D sets, immovable and free partner, d = 0.8
//! and 1, several touching phases within a step); per (k, sleep setting, replica) a pile run
//! sampling N_l, N_r and the slope angles of both flanks ([`slope_angles`]); per (k, sleep
//! setting, replica) of part (c)'s sweep a Fig. 4 run (x_top). Replica r uses the same seed at
//! every k and sleep setting (common random numbers: the same grain sizes, initial lattice and
//! feed sequence), so differences between settings are not blurred by different initial piles.
//!
//! Reduction: per setting and replica, the time average of the pile observables; across the
//! replicas their mean and standard error, and the difference from the finest run (largest k,
//! sleeping off) and, for sleeping runs, from the same dt without sleeping, each paired replica
//! by replica (mean and standard error of the per-replica differences: the pairing removes what
//! the settings share, the errors keep the scatter between independent piles, slow pile
//! relaxation included); alpha with its fit error and its difference from the finest run's (the
//! two errors combined). A setting agrees with the finest run when every difference is within two
//! standard errors. Wall time is measured in the reduction, not in the
//! tasks (task data must be bit-reproducible): for each setting a probe runs replica 0's
//! prepared pile, untimed for `probe.warmup` then timed for `probe.duration`, on one thread,
//! `probe.repeats` rounds over all settings taking each setting's fastest round (the machine is
//! shared); the cost of a setting is its probe's wall seconds per 1000 time units. `timing.csv`
//! and the text of `result.toml`'s summary therefore change from run to run; the task data, the
//! error tables and the numbers do not.

use super::common::{mean_sem, run_resumable, FittedSpectrum, PileRun};
use crate::bench::time_run;
use crate::dem::collision::{run_collision, Partner};
use crate::dem::config::{FeedPoint, SceneConfig};
use crate::dem::integrate::{
    floor_significant, shortest_collision_time, D_MIN, MAX_DT_FRACTION, STEPS_PER_COLLISION,
};
use crate::dem::sleep::SleepConfig;
use crate::dem::state::SceneState;
use crate::dem::{ContactParams, D2, D3};
use crate::experiment::{
    plot, Comparison, Experiment, ExperimentError, ResultDoc, RunContext, Table, Task,
};
use crate::observe::{sample, slope_angles};
use crate::simulate::{pile_cache_dir, prepared_scene_2d};
use serde::Deserialize;

/// The experiment.
pub struct SpeedVsError;

/// Profile parameters (`experiments/speed_vs_error.toml`).
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct Params {
    /// The sweep: dt = t_c / k for each k, k >= 5 (t_c / 5 is the coarsest dt the engine
    /// accepts). Default: none. Unit: 1.
    steps_per_collision: Vec<f64>,
    /// Where in a step the colliding grains touch, fractions of dt in [0, 1); part (a) takes the
    /// worst. Default: none. Unit: 1.
    onset_phases: Vec<f64>,
    /// Extra sleep settings at the default dt (k = 50): every threshold times each factor (> 0).
    /// Default: none (empty list: only the default thresholds). Unit: 1.
    #[serde(default)]
    sleep_factors: Vec<f64>,
    /// The largest acceptable worst-case relative error of e, for the suggested dt: the
    /// coarsest k of the sweep with its e error at most this and its pile (and alpha) agreeing
    /// with the finest run. Default: none. Unit: 1.
    e_max_error: f64,
    /// Part (b): the pile.
    pile: Scene,
    /// Part (c): Fig. 4's setting; absent: part (c) is not run.
    #[serde(default)]
    spectrum: Option<Spectrum>,
    /// The wall-time probe.
    probe: Probe,
}

/// A fed 2D pile.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
struct Scene {
    /// Table width w [d].
    width: f64,
    /// Release height H above the surface [d].
    release_height: f64,
    /// Feed interval T [sqrt(d/g)].
    feed_interval: f64,
    /// Replicas per setting (>= 2: the standard errors come from their scatter) [1].
    replicas: u64,
    /// Feeding before sampling [sqrt(d/g)].
    warmup: f64,
    /// Sampled time per replica [sqrt(d/g)].
    duration: f64,
    /// Sample interval [sqrt(d/g)].
    sample_dt: f64,
}

/// Fig. 4's run and fit.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
struct Spectrum {
    /// Table width w [d]. Fig. 4: 80.
    width: f64,
    /// Release height H [d]. Fig. 4: 20.
    release_height: f64,
    /// Feed interval T [sqrt(d/g)]. Fig. 4: 2.
    feed_interval: f64,
    /// Replicas per setting [1].
    replicas: u64,
    /// Feeding before sampling [sqrt(d/g)].
    warmup: f64,
    /// Sampled time per replica [sqrt(d/g)].
    duration: f64,
    /// Sample interval [sqrt(d/g)].
    sample_dt: f64,
    /// Fit window [f_lo, f_hi] [1/sqrt(d/g)].
    fit: [f64; 2],
    /// Part (c)'s own sweep, dt = t_c / k (at least two values, each >= 5, strictly
    /// increasing; the largest is its reference). Default: the sweep's `steps_per_collision`.
    /// Unit: 1.
    #[serde(default)]
    steps_per_collision: Option<Vec<f64>>,
    /// Whether part (c) runs each k with sleeping on too, and the `sleep_factors` at the default
    /// k, as part (b) does. Default true. With false, sleeping off only (`sleep_effect` compares
    /// this alpha with and without sleeping at the default dt).
    #[serde(default = "default_true")]
    with_sleep: bool,
}

fn default_true() -> bool {
    true
}

impl Spectrum {
    /// Part (c)'s k values.
    fn ks<'a>(&'a self, p: &'a Params) -> &'a [f64] {
        self.steps_per_collision
            .as_deref()
            .unwrap_or(&p.steps_per_collision)
    }
}

/// The wall-time probe.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
struct Probe {
    /// Untimed feeding before the timed part, once per setting [sqrt(d/g)]; about the pile's
    /// warm-up, so that the probe times a fed pile, not the settled one.
    warmup: f64,
    /// Timed feeding [sqrt(d/g)].
    duration: f64,
    /// Rounds over all settings; each setting's fastest counts [1], >= 1.
    repeats: u32,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct PaperValues {
    /// The paper's restitution of a grain on an immovable grain, 2D set ("about 0.3"; `docs/model.md`, Restitution).
    e_2d: f64,
    /// The same, 3D set ("about 0.2").
    e_3d: f64,
    /// Tolerance on e read as "about".
    e_tolerance: f64,
}

/// A sleep setting: off, or on with every threshold times `factor`.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Sleep {
    Off,
    On(f64),
}

impl Sleep {
    fn label(self) -> String {
        match self {
            Sleep::Off => "off".into(),
            Sleep::On(f) => {
                if f == 1.0 {
                    "on".into()
                } else {
                    format!("on_x{f}")
                }
            }
        }
    }
    /// 0 for off, else the factor (a number for tables).
    fn code(self) -> f64 {
        match self {
            Sleep::Off => 0.0,
            Sleep::On(f) => f,
        }
    }
    fn config(self) -> SleepConfig {
        let d = SleepConfig::default();
        match self {
            Sleep::Off => d,
            Sleep::On(f) => SleepConfig {
                enabled: true,
                speed: d.speed * f,
                force: d.force * f,
                wake_force: d.wake_force * f,
                ..d
            },
        }
    }
}

/// A (k, sleep) setting of a scene.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Setting {
    k: f64,
    sleep: Sleep,
}

impl Setting {
    fn label(&self) -> String {
        format!("k={},sleep={}", self.k, self.sleep.label())
    }
}

/// What a task computes.
#[derive(Debug, Clone)]
enum Job {
    Collisions { k: f64 },
    Pile { cfg: SceneConfig },
    Spectrum { cfg: SceneConfig },
}

/// dt = t_c / k of `params`, rounded down to 5 digits as the engine's default is (so k = 50 is
/// exactly the default).
fn dt_of(params: &ContactParams, k: f64) -> f64 {
    floor_significant(shortest_collision_time(params, D_MIN) / k, 5)
}

/// The scene config of `scene` at `setting` (seed set per task).
fn scene_config(
    width: f64,
    release_height: f64,
    feed_interval: f64,
    warmup: f64,
    duration: f64,
    sample_dt: f64,
    setting: Setting,
) -> Result<SceneConfig, ExperimentError> {
    let run = PileRun {
        width,
        release_height,
        feed_interval,
        feed: FeedPoint::Point { x: 0.0 },
        warmup,
        duration,
        sample_dt,
        dt: Some(dt_of(&ContactParams::PAPER_2D, setting.k)),
        sleep: false,
    };
    let mut cfg = run.config(0)?;
    cfg.sleep = setting.sleep.config();
    cfg.ke_bin_width = 0.0;
    cfg.validate()
        .map_err(|e| ExperimentError::wrap("scene config", e))?;
    Ok(cfg)
}

/// Collisions at k: one row per (dim, partner, diameter, onset phase).
fn collisions(k: f64, phases: &[f64]) -> Result<Table, ExperimentError> {
    let mut cols: [Vec<f64>; 9] = Default::default();
    for dim in [2u8, 3] {
        let p = if dim == 2 {
            ContactParams::PAPER_2D
        } else {
            ContactParams::PAPER_3D
        };
        let dt = dt_of(&p, k);
        for partner in [Partner::Fixed, Partner::Free] {
            for diameter in [D_MIN, 1.0] {
                for &phase in phases {
                    let r = if dim == 2 {
                        run_collision::<D2>(p, partner, diameter, 1.0, dt, phase)
                    } else {
                        run_collision::<D3>(p, partner, diameter, 1.0, dt, phase)
                    }
                    .map_err(|e| ExperimentError::wrap("collision", e))?;
                    let row = [
                        f64::from(dim),
                        if partner == Partner::Fixed { 0.0 } else { 1.0 },
                        diameter,
                        phase,
                        dt,
                        r.e,
                        r.e_exact,
                        r.contact_time,
                        r.contact_time_exact,
                    ];
                    for (c, v) in cols.iter_mut().zip(row) {
                        c.push(v);
                    }
                }
            }
        }
    }
    let [dim, partner, diameter, phase, dt, e, e_exact, tc, tc_exact] = cols;
    Ok(Table::new()
        .with("dim", "1", dim)
        .with("partner_free", "1", partner)
        .with("diameter", "d", diameter)
        .with("onset_phase", "dt", phase)
        .with("dt", "sqrt(d/g)", dt)
        .with("e", "1", e)
        .with("e_exact", "1", e_exact)
        .with("contact_time", "sqrt(d/g)", tc)
        .with("contact_time_exact", "sqrt(d/g)", tc_exact))
}

/// A pile run: after the warm-up, per sample t, N_l, N_r, the mobile grains, both flanks' slope
/// angles, and the steps integrated so far (steps a fully asleep scene skipped not counted). A
/// flank too flat or too short for an angle (fewer than 3 surface bins: a pile that has run flat,
/// as at coarse dt on small tables) is stored as 0 with `slope_valid` = 0.
fn pile_series(cfg: &SceneConfig) -> Result<Table, ExperimentError> {
    let wrap = |e| ExperimentError::wrap("pile run", e);
    let mut scene = prepared_scene_2d(cfg, &pile_cache_dir()).map_err(wrap)?;
    if cfg.warmup > 0.0 {
        scene.run(cfg.warmup, cfg.sample_dt, |_| {}).map_err(wrap)?;
    }
    let t0 = scene.world.t;
    let taken0 = scene.world.steps - scene.world.skipped;
    let mut cols: [Vec<f64>; 8] = Default::default();
    scene
        .run(cfg.duration, cfg.sample_dt, |s| {
            let t = s.world.t - t0;
            let smp = sample(&s.world.grains, t);
            let (left, right) = slope_angles(&s.world.grains, cfg.width);
            let valid = left.is_finite() && right.is_finite();
            let (left, right) = if valid { (left, right) } else { (0.0, 0.0) };
            let taken = (s.world.steps - s.world.skipped - taken0) as f64;
            let row = [
                t,
                smp.n_l,
                smp.n_r,
                smp.n_grains,
                left,
                right,
                if valid { 1.0 } else { 0.0 },
                taken,
            ];
            for (c, v) in cols.iter_mut().zip(row) {
                c.push(v);
            }
        })
        .map_err(wrap)?;
    let [t, n_l, n_r, n, left, right, valid, taken] = cols;
    let rows = t.len();
    Ok(Table::new()
        .with("t", "sqrt(d/g)", t)
        .with("n_l", "1", n_l)
        .with("n_r", "1", n_r)
        .with("n_grains", "1", n)
        .with("slope_left", "deg", left)
        .with("slope_right", "deg", right)
        .with("slope_valid", "1", valid)
        .with("steps_integrated", "1", taken)
        .with("dt", "sqrt(d/g)", vec![cfg.time_step(); rows]))
}

/// Checks the parameters; errors name the field and the allowed range.
fn check(p: &Params) -> Result<(), ExperimentError> {
    let bad = |field: &str, v: String, allowed: &str| {
        Err(ExperimentError::Usage(format!(
            "speed_vs_error: {field} = {v}; allowed: {allowed}"
        )))
    };
    let k_min = 1.0 / MAX_DT_FRACTION;
    let check_ks = |field: &str, ks: &[f64]| {
        if ks.len() < 2 {
            return bad(
                field,
                format!("{ks:?}"),
                "at least two values (the largest is the reference)",
            );
        }
        for &k in ks {
            if !(k.is_finite() && k >= k_min) {
                return bad(field, k.to_string(), "numbers >= 5");
            }
        }
        if !crate::experiments::common::increasing(ks) {
            return bad(field, format!("{ks:?}"), "strictly increasing");
        }
        Ok(())
    };
    check_ks("steps_per_collision", &p.steps_per_collision)?;
    if let Some(ks) = p
        .spectrum
        .as_ref()
        .and_then(|c| c.steps_per_collision.as_deref())
    {
        check_ks("spectrum.steps_per_collision", ks)?;
    }
    if p.onset_phases.is_empty() || p.onset_phases.iter().any(|&f| !(0.0..1.0).contains(&f)) {
        return bad(
            "onset_phases",
            format!("{:?}", p.onset_phases),
            "a non-empty list of numbers in [0, 1)",
        );
    }
    if p.sleep_factors.iter().any(|&f| !(f.is_finite() && f > 0.0)) {
        return bad(
            "sleep_factors",
            format!("{:?}", p.sleep_factors),
            "numbers > 0",
        );
    }
    if !(p.e_max_error.is_finite() && p.e_max_error > 0.0) {
        return bad("e_max_error", p.e_max_error.to_string(), "a number > 0");
    }
    if p.pile.replicas < 2 {
        return bad(
            "pile.replicas",
            p.pile.replicas.to_string(),
            ">= 2 (the standard errors come from the replicas' scatter)",
        );
    }
    if let Some(c) = &p.spectrum {
        if c.replicas == 0 {
            return bad("spectrum.replicas", "0".into(), ">= 1");
        }
    }
    let q = &p.probe;
    let probe_ok = q.repeats >= 1
        && q.duration.is_finite()
        && q.duration > 0.0
        && q.warmup.is_finite()
        && q.warmup >= 0.0;
    if !probe_ok {
        return bad(
            "probe",
            format!("{:?}", p.probe),
            "repeats >= 1, duration > 0, warmup >= 0",
        );
    }
    Ok(())
}

/// The (k, sleep) settings of a scene: every k of `ks` with sleeping off and (if `with_sleep`)
/// on, then (if `with_sleep`) the sleep `factors` at the default k.
fn settings_of(ks: &[f64], with_sleep: bool, factors: &[f64]) -> Vec<Setting> {
    let mut v = Vec::new();
    for &k in ks {
        v.push(Setting {
            k,
            sleep: Sleep::Off,
        });
        if with_sleep {
            v.push(Setting {
                k,
                sleep: Sleep::On(1.0),
            });
        }
    }
    if with_sleep {
        for &f in factors {
            if f != 1.0 {
                v.push(Setting {
                    k: STEPS_PER_COLLISION,
                    sleep: Sleep::On(f),
                });
            }
        }
    }
    v
}

/// Seconds of wall time per 1000 time units of each setting's scene (`configs`, one per
/// setting): the fastest of `probe.repeats` rounds.
fn probe_wall(configs: &[SceneConfig], probe: &Probe) -> Result<Vec<f64>, ExperimentError> {
    let wrap = |e| ExperimentError::wrap("timing probe", e);
    // Each setting's pile fed for the warm-up once (a settled pile starts at rest, asleep where
    // sleeping is on: timing it there would flatter sleeping), then timed from that state.
    let mut warmed = Vec::with_capacity(configs.len());
    for cfg in configs {
        let mut scene = prepared_scene_2d(cfg, &pile_cache_dir()).map_err(wrap)?;
        if probe.warmup > 0.0 {
            scene
                .run(probe.warmup, probe.warmup, |_| {})
                .map_err(wrap)?;
        }
        warmed.push(SceneState::capture(&scene, cfg));
    }
    let mut best = vec![f64::INFINITY; configs.len()];
    for _ in 0..probe.repeats {
        for (state, b) in warmed.iter().zip(best.iter_mut()) {
            let mut scene = state.restore();
            let m = time_run(&mut scene, probe.duration).map_err(wrap)?;
            *b = b.min(m.wall_s / probe.duration * 1000.0);
        }
    }
    Ok(best)
}

/// A value minus the reference's, with the two standard errors combined.
fn diff(v: (f64, f64), reference: (f64, f64)) -> (f64, f64) {
    (v.0 - reference.0, v.1.hypot(reference.1))
}

impl Experiment for SpeedVsError {
    fn name(&self) -> &'static str {
        "speed_vs_error"
    }
    fn target(&self) -> &'static str {
        "speed-vs-error"
    }
    fn title(&self) -> &'static str {
        "Speed against error: dt from t_c/5 to t_c/200, sleeping off and on"
    }

    fn run(&self, ctx: &mut RunContext) -> Result<(), ExperimentError> {
        let p: Params = ctx.params()?;
        let paper: PaperValues = ctx.paper_values_as()?;
        check(&p)?;
        let ks = &p.steps_per_collision;
        let k_ref = ks[ks.len() - 1];
        let settings = settings_of(ks, true, &p.sleep_factors);
        // Part (c)'s sweep (empty without a spectrum table).
        let spec_settings = p.spectrum.as_ref().map_or_else(Vec::new, |c| {
            settings_of(c.ks(&p), c.with_sleep, &p.sleep_factors)
        });
        let s = &p.pile;
        let pile_cfg = |set: Setting| {
            scene_config(
                s.width,
                s.release_height,
                s.feed_interval,
                s.warmup,
                s.duration,
                s.sample_dt,
                set,
            )
        };
        let spec_cfg = |c: &Spectrum, set: Setting| {
            scene_config(
                c.width,
                c.release_height,
                c.feed_interval,
                c.warmup,
                c.duration,
                c.sample_dt,
                set,
            )
        };

        // One task list: collisions, piles, spectra.
        let mut tasks = Vec::new();
        for &k in ks {
            tasks.push(Task::with_data(
                format!("e/k={k}"),
                0,
                Job::Collisions { k },
            ));
        }
        for &set in &settings {
            let base = pile_cfg(set)?;
            let size = crate::experiment::scene_size(&base)
                .map_err(|e| ExperimentError::wrap("task size", e))?;
            for r in 0..s.replicas {
                tasks.push(
                    Task::with_data("pile", r, Job::Pile { cfg: base.clone() })
                        .keyed(format!("pile/{}/rep={r}", set.label()))
                        .sized(size),
                );
            }
        }
        if let Some(c) = &p.spectrum {
            for &set in &spec_settings {
                let base = spec_cfg(c, set)?;
                let size = crate::experiment::scene_size(&base)
                    .map_err(|e| ExperimentError::wrap("task size", e))?;
                for r in 0..c.replicas {
                    tasks.push(
                        Task::with_data("spectrum", r, Job::Spectrum { cfg: base.clone() })
                            .keyed(format!("spectrum/{}/rep={r}", set.label()))
                            .sized(size),
                    );
                }
            }
        }
        let phases = p.onset_phases.clone();
        let tables = ctx.run_tasks(tasks, move |t| match &t.data {
            Job::Collisions { k } => collisions(*k, &phases),
            Job::Pile { cfg } => {
                let mut cfg = cfg.clone();
                cfg.seed = t.seed;
                pile_series(&cfg)
            }
            Job::Spectrum { cfg } => {
                let mut cfg = cfg.clone();
                cfg.seed = t.seed;
                // Hours at the finest dt: checkpointed, so a killed run resumes mid-task.
                run_resumable(cfg, t.resume_dir, "spectrum run").map(|r| r.series)
            }
        })?;
        let (e_tables, rest) = tables.split_at(ks.len());
        let reps = s.replicas as usize;
        let (pile_tables, spec_tables) = rest.split_at(settings.len() * reps);

        // Wall time per setting (pile scene, and the spectrum scene if any).
        let seeded = |mut cfg: SceneConfig, point: &str| {
            cfg.seed = crate::experiment::derive_seed(self.name(), point, 0);
            cfg
        };
        let pile_probe: Vec<SceneConfig> = settings
            .iter()
            .map(|&set| pile_cfg(set).map(|c| seeded(c, "pile")))
            .collect::<Result<_, _>>()?;
        let pile_wall = probe_wall(&pile_probe, &p.probe)?;
        let spec_wall = match &p.spectrum {
            Some(c) => {
                let cfgs: Vec<SceneConfig> = spec_settings
                    .iter()
                    .map(|&set| spec_cfg(c, set).map(|cf| seeded(cf, "spectrum")))
                    .collect::<Result<_, _>>()?;
                Some(probe_wall(&cfgs, &p.probe)?)
            }
            None => None,
        };
        let wall_of = |k: f64, sleep: Sleep| {
            settings
                .iter()
                .position(|x| x.k == k && x.sleep == sleep)
                .map(|i| pile_wall[i])
                .unwrap_or(f64::NAN)
        };
        // Part (b)'s settings; part (c)'s wall times are in alpha.csv (its sweep may differ).
        let timing = Table::new()
            .with("k", "1", settings.iter().map(|x| x.k).collect())
            .with(
                "sleep",
                "factor (0: off)",
                settings.iter().map(|x| x.sleep.code()).collect(),
            )
            .with("pile_wall_per_1000", "s", pile_wall.clone());
        ctx.write_table("timing.csv", &timing)?;

        let mut doc = ResultDoc::new();

        // (a) restitution.
        let mut a = Table::new();
        let mut a_cols: [Vec<f64>; 6] = Default::default();
        for (&k, t) in ks.iter().zip(e_tables) {
            let dim = t.values("dim")?;
            let e = t.values("e")?;
            let ex = t.values("e_exact")?;
            let dt = t.values("dt")?;
            let worst = |d: f64| {
                (0..e.len())
                    .filter(|&i| dim[i] == d)
                    .map(|i| ((e[i] - ex[i]) / ex[i]).abs())
                    .fold(0.0, f64::max)
            };
            let dt_of_dim = |d: f64| dt[dim.iter().position(|&x| x == d).unwrap_or(0)];
            let row = [
                k,
                dt_of_dim(2.0),
                dt_of_dim(3.0),
                worst(2.0),
                worst(3.0),
                wall_of(k, Sleep::Off),
            ];
            for (c, v) in a_cols.iter_mut().zip(row) {
                c.push(v);
            }
            doc.number(format!("e_max_rel_error_2d_k{k}"), worst(2.0));
            doc.number(format!("e_max_rel_error_3d_k{k}"), worst(3.0));
            if k == STEPS_PER_COLLISION {
                for (dim_v, paper_e, name) in [(2.0, paper.e_2d, "2D"), (3.0, paper.e_3d, "3D")] {
                    let i = (0..e.len())
                        .find(|&i| {
                            dim[i] == dim_v
                                && t.values("partner_free").unwrap()[i] == 0.0
                                && t.values("diameter").unwrap()[i] == 1.0
                        })
                        .unwrap_or(0);
                    doc.compare(
                        Comparison::value(
                            format!("e, {name} set, grain on an immovable grain, default dt"),
                            "1",
                            e[i],
                            None,
                            paper_e,
                            paper.e_tolerance,
                        )
                        .as_check()
                        .with_note(format!(
                            "exact solution of the contact ODE {:.4}; worst relative error over \
                             partners, sizes and touching phases at t_c/{k}: {:.2}%",
                            ex[i],
                            100.0 * worst(dim_v)
                        )),
                    );
                }
            }
        }
        let [ak, adt2, adt3, aerr2, aerr3, awall] = a_cols;
        a = a
            .with("k", "1", ak.clone())
            .with("dt_2d", "sqrt(d/g)", adt2)
            .with("dt_3d", "sqrt(d/g)", adt3)
            .with("e_max_rel_error_2d", "1", aerr2.clone())
            .with("e_max_rel_error_3d", "1", aerr3.clone())
            .with("pile_wall_per_1000", "s", awall.clone());
        ctx.write_table("restitution.csv", &a)?;
        // Second-order check: the error ratio between the two finest dt.
        let n = ak.len();
        let order = (aerr2[n - 2] / aerr2[n - 1]).ln() / (ak[n - 1] / ak[n - 2]).ln();
        doc.number("e_error_order_2d", order);
        let svg = plot::scatter_svg(&plot::ScatterPlot {
            title: "(a) restitution: worst |e - e_exact| / e_exact against the pile's wall time"
                .into(),
            x: plot::Axis::log("pile wall time per 1000 time units, one core [s]"),
            y: plot::Axis::log("max relative error of e [1]"),
            groups: vec![
                plot::Group {
                    label: "2D set".into(),
                    x: awall.clone(),
                    y: aerr2.iter().map(|v| v.max(1e-12)).collect(),
                    y_err: None,
                },
                plot::Group {
                    label: "3D set".into(),
                    x: awall,
                    y: aerr3.iter().map(|v| v.max(1e-12)).collect(),
                    y_err: None,
                },
            ],
            connect: true,
            ..Default::default()
        })?;
        ctx.write_svg("restitution.svg", svg)?;

        // (b) the pile: per replica the time average of each quantity; across replicas the mean
        // and its standard error; differences paired replica by replica (replica r has the same
        // seed in every setting).
        let quantities = ["slope", "n_l", "n_r"];
        let units = ["deg", "1", "1"];
        // means[i][r][q]: None for a slope never defined in that replica's samples.
        let mut means: Vec<Vec<[Option<f64>; 3]>> = Vec::new();
        let mut slope_valid = Vec::new();
        for i in 0..settings.len() {
            let mut per_rep = Vec::new();
            let (mut n_valid, mut n_all) = (0usize, 0usize);
            for t in &pile_tables[i * reps..(i + 1) * reps] {
                let valid = t.values("slope_valid")?;
                let l = t.values("slope_left")?;
                let r = t.values("slope_right")?;
                let ok: Vec<usize> = (0..valid.len()).filter(|&j| valid[j] == 1.0).collect();
                n_valid += ok.len();
                n_all += valid.len();
                let slope = (!ok.is_empty()).then(|| {
                    ok.iter().map(|&j| 0.5 * (l[j] + r[j])).sum::<f64>() / ok.len() as f64
                });
                let avg = |v: &[f64]| v.iter().sum::<f64>() / v.len().max(1) as f64;
                per_rep.push([
                    slope,
                    Some(avg(t.values("n_l")?)),
                    Some(avg(t.values("n_r")?)),
                ]);
            }
            slope_valid.push(n_valid as f64 / n_all.max(1) as f64);
            means.push(per_rep);
        }
        // Mean and standard error over replicas of f(replica); None if any replica lacks it.
        let over_reps = |f: &dyn Fn(usize) -> Option<f64>| -> Option<(f64, f64)> {
            let v: Option<Vec<f64>> = (0..reps).map(f).collect();
            v.map(|v| mean_sem(&v))
        };
        let stats: Vec<[Option<(f64, f64)>; 3]> = (0..settings.len())
            .map(|i| std::array::from_fn(|q| over_reps(&|r| means[i][r][q])))
            .collect();
        let ref_i = settings
            .iter()
            .position(|x| x.k == k_ref && x.sleep == Sleep::Off)
            .unwrap_or(0);
        let paired =
            |i: usize, j: usize, q: usize| over_reps(&|r| Some(means[i][r][q]? - means[j][r][q]?));
        // dref[i][q]: setting i minus the finest run; dsleep[i][q]: i minus the same k, sleep off.
        let dref: Vec<[Option<(f64, f64)>; 3]> = (0..settings.len())
            .map(|i| std::array::from_fn(|q| paired(i, ref_i, q)))
            .collect();
        let off_of = |i: usize| {
            settings
                .iter()
                .position(|x| x.k == settings[i].k && x.sleep == Sleep::Off)
                .unwrap_or(i)
        };
        let dsleep: Vec<[Option<(f64, f64)>; 3]> = (0..settings.len())
            .map(|i| std::array::from_fn(|q| paired(i, off_of(i), q)))
            .collect();
        let val = |x: Option<(f64, f64)>| x.map_or(0.0, |v| v.0);
        let err = |x: Option<(f64, f64)>| x.map_or(0.0, |v| v.1);
        let mut b = Table::new()
            .with("k", "1", settings.iter().map(|x| x.k).collect())
            .with(
                "sleep",
                "factor (0: off)",
                settings.iter().map(|x| x.sleep.code()).collect(),
            )
            .with("pile_wall_per_1000", "s", pile_wall.clone())
            .with("slope_valid_fraction", "1", slope_valid.clone());
        for (q, name) in quantities.iter().enumerate() {
            let col = |v: &[[Option<(f64, f64)>; 3]], f: &dyn Fn(Option<(f64, f64)>) -> f64| {
                v.iter().map(|x| f(x[q])).collect::<Vec<f64>>()
            };
            b = b
                .with(format!("{name}_mean"), units[q], col(&stats, &val))
                .with(format!("{name}_sem"), units[q], col(&stats, &err))
                .with(format!("{name}_minus_finest"), units[q], col(&dref, &val))
                .with(
                    format!("{name}_minus_finest_err"),
                    units[q],
                    col(&dref, &err),
                )
                .with(format!("{name}_sleep_effect"), units[q], col(&dsleep, &val))
                .with(
                    format!("{name}_sleep_effect_err"),
                    units[q],
                    col(&dsleep, &err),
                );
            for (i, set) in settings.iter().enumerate() {
                if let Some((v, e)) = dref[i][q] {
                    doc.number(format!("{name}_minus_finest_{}", set.label()), v);
                    doc.number(format!("{name}_minus_finest_err_{}", set.label()), e);
                }
            }
        }
        ctx.write_table("pile.csv", &b)?;
        let group = |d: &[[Option<(f64, f64)>; 3]],
                     q: usize,
                     pick: &dyn Fn(Sleep) -> bool,
                     label: &str,
                     x_of_k: bool| {
            let idx: Vec<usize> = (0..settings.len())
                .filter(|&i| pick(settings[i].sleep) && d[i][q].is_some())
                .collect();
            plot::Group {
                label: label.to_string(),
                x: idx
                    .iter()
                    .map(|&i| if x_of_k { settings[i].k } else { pile_wall[i] })
                    .collect(),
                y: idx.iter().map(|&i| val(d[i][q])).collect(),
                y_err: Some(idx.iter().map(|&i| err(d[i][q])).collect()),
            }
        };
        let off = |x: Sleep| x == Sleep::Off;
        let on = |x: Sleep| x == Sleep::On(1.0);
        let scaled = |x: Sleep| matches!(x, Sleep::On(f) if f != 1.0);
        let ref_label = format!("t_c/{k_ref}, sleeping off");
        let mut slope_groups = vec![
            group(&dref, 0, &off, "sleep off", false),
            group(&dref, 0, &on, "sleep on", false),
        ];
        if !p.sleep_factors.is_empty() {
            slope_groups.push(group(&dref, 0, &scaled, "sleep, thresholds scaled", false));
        }
        let zero = vec![plot::HLine {
            y: 0.0,
            label: None,
        }];
        let svg = plot::scatter_svg(&plot::ScatterPlot {
            title: format!(
                "(b) pile w = {}, T = {}: slope angle minus the finest run's ({ref_label})",
                s.width, s.feed_interval
            ),
            x: plot::Axis::log("wall time per 1000 time units, one core [s]"),
            y: plot::Axis::linear("slope angle difference [deg]"),
            groups: slope_groups,
            connect: true,
            // The finest run's own standard error, which every difference shares.
            h_lines: match stats[ref_i][0] {
                Some((_, e)) if e > 0.0 => vec![
                    plot::HLine {
                        y: 0.0,
                        label: None,
                    },
                    plot::HLine {
                        y: e,
                        label: Some("+- the finest run's standard error".into()),
                    },
                    plot::HLine { y: -e, label: None },
                ],
                _ => zero.clone(),
            },
            ..Default::default()
        })?;
        ctx.write_svg("pile_slope.svg", svg)?;
        let svg = plot::scatter_svg(&plot::ScatterPlot {
            title: format!("(b) mean N_l, N_r minus the finest run's ({ref_label})"),
            x: plot::Axis::log("wall time per 1000 time units, one core [s]"),
            y: plot::Axis::linear("difference of the mean [grains]"),
            groups: vec![
                group(&dref, 1, &off, "N_l, sleep off", false),
                group(&dref, 1, &on, "N_l, sleep on", false),
                group(&dref, 2, &off, "N_r, sleep off", false),
                group(&dref, 2, &on, "N_r, sleep on", false),
            ],
            connect: true,
            h_lines: zero.clone(),
            ..Default::default()
        })?;
        ctx.write_svg("pile_counts.svg", svg)?;
        let svg = plot::scatter_svg(&plot::ScatterPlot {
            title: "(b) what sleeping changes: sleep on minus sleep off at the same dt".into(),
            x: plot::Axis::log("k [1] (dt = t_c / k)"),
            y: plot::Axis::linear("difference [deg for the slope, grains for N]"),
            groups: vec![
                group(&dsleep, 0, &on, "slope angle", true),
                group(&dsleep, 1, &on, "N_l", true),
                group(&dsleep, 2, &on, "N_r", true),
                group(&dsleep, 0, &scaled, "slope angle, thresholds scaled", true),
            ],
            connect: false,
            h_lines: zero,
            ..Default::default()
        })?;
        ctx.write_svg("sleep_effect.svg", svg)?;

        // (c) Fig. 4's alpha.
        // alpha_ok: per (c) setting, whether its alpha agrees with (c)'s finest run.
        let mut alpha_ok: Vec<(Setting, bool)> = Vec::new();
        let mut alpha_lines: Vec<String> = Vec::new();
        if let (Some(c), Some(sw)) = (&p.spectrum, &spec_wall) {
            let creps = c.replicas as usize;
            let cks = c.ks(&p);
            let c_ref = cks[cks.len() - 1];
            let c_ref_i = spec_settings
                .iter()
                .position(|x| x.k == c_ref && x.sleep == Sleep::Off)
                .unwrap_or(0);
            let mut fits = Vec::new();
            for i in 0..spec_settings.len() {
                let series: Vec<Vec<f64>> = spec_tables[i * creps..(i + 1) * creps]
                    .iter()
                    .map(|t| t.values("x_top").map(<[f64]>::to_vec))
                    .collect::<Result<_, _>>()?;
                let fs = FittedSpectrum::of(&series, c.sample_dt, c.fit)?;
                fits.push((fs.fit.alpha, fs.alpha_err()));
            }
            let d: Vec<(f64, f64)> = fits.iter().map(|&f| diff(f, fits[c_ref_i])).collect();
            let t = Table::new()
                .with("k", "1", spec_settings.iter().map(|x| x.k).collect())
                .with(
                    "sleep",
                    "factor (0: off)",
                    spec_settings.iter().map(|x| x.sleep.code()).collect(),
                )
                .with("spectrum_wall_per_1000", "s", sw.clone())
                .with("alpha", "1", fits.iter().map(|f| f.0).collect())
                .with("alpha_err", "1", fits.iter().map(|f| f.1).collect())
                .with("alpha_diff", "1", d.iter().map(|x| x.0).collect())
                .with("alpha_diff_err", "1", d.iter().map(|x| x.1).collect());
            ctx.write_table("alpha.csv", &t)?;
            for (set, (f, dd)) in spec_settings.iter().zip(fits.iter().zip(&d)) {
                doc.number(format!("alpha_{}", set.label()), f.0);
                doc.number(format!("alpha_diff_{}", set.label()), dd.0);
            }
            let c_def = STEPS_PER_COLLISION;
            if let Some(i) = spec_settings
                .iter()
                .position(|x| x.k == c_def && x.sleep == Sleep::Off)
            {
                if i != c_ref_i {
                    doc.compare(
                        Comparison::info(
                            format!(
                                "alpha of x_top (Fig. 4 setting, w = {}): t_c/{c_def} minus \
                                 t_c/{c_ref}, sleeping off",
                                c.width
                            ),
                            "1",
                            d[i].0,
                        )
                        .with_err(d[i].1)
                        .with_note(format!(
                            "alpha {:.3} +- {:.3} at the default dt, {:.3} +- {:.3} at the finest; \
                             {} replicas of {} time units, fit {:?}",
                            fits[i].0,
                            fits[i].1,
                            fits[c_ref_i].0,
                            fits[c_ref_i].1,
                            c.replicas,
                            c.duration,
                            c.fit
                        )),
                    );
                }
            }
            alpha_ok = spec_settings
                .iter()
                .zip(&d)
                .map(|(&set, x)| (set, x.0.abs() <= 2.0 * x.1))
                .collect();
            alpha_lines.push(format!(
                "(c) Fig. 4 setting (w = {}, T = {}, {} replicas of {} time units, fit {:?}); \
                 reference t_c/{c_ref} without sleeping; wall time per 1000 time units of that \
                 scene on one core:",
                c.width, c.feed_interval, c.replicas, c.duration, c.fit
            ));
            for (i, set) in spec_settings.iter().enumerate() {
                alpha_lines.push(format!(
                    "t_c/{} sleep {}: {:.1} s; alpha {:.3} +- {:.3}, minus the finest run \
                     {:+.3} +- {:.3}: {}",
                    set.k,
                    set.sleep.label(),
                    sw[i],
                    fits[i].0,
                    fits[i].1,
                    d[i].0,
                    d[i].1,
                    if alpha_ok[i].1 { "agrees" } else { "differs" }
                ));
            }
            let grp = |sleep: Sleep, label: &str| {
                let idx: Vec<usize> = (0..spec_settings.len())
                    .filter(|&i| spec_settings[i].sleep == sleep)
                    .collect();
                plot::Group {
                    label: label.into(),
                    x: idx.iter().map(|&i| sw[i]).collect(),
                    y: idx.iter().map(|&i| d[i].0).collect(),
                    y_err: Some(idx.iter().map(|&i| d[i].1).collect()),
                }
            };
            let svg = plot::scatter_svg(&plot::ScatterPlot {
                title: format!(
                    "(c) Fig. 4 setting (w = {}, T = {}): alpha of x_top minus the finest run's",
                    c.width, c.feed_interval
                ),
                x: plot::Axis::log("wall time per 1000 time units, one core [s]"),
                y: plot::Axis::linear("alpha difference [1]"),
                groups: if c.with_sleep {
                    vec![
                        grp(Sleep::Off, "sleep off"),
                        grp(Sleep::On(1.0), "sleep on"),
                    ]
                } else {
                    vec![grp(Sleep::Off, "sleep off")]
                },
                connect: true,
                h_lines: vec![plot::HLine {
                    y: 0.0,
                    label: None,
                }],
                ..Default::default()
            })?;
            ctx.write_svg("alpha.svg", svg)?;
        }

        // Which settings agree with the finest run: every (b) difference (and (c)'s, where (c)
        // ran that setting) within two combined standard errors.
        let agrees: Vec<bool> = (0..settings.len())
            .map(|i| {
                (0..3)
                    .all(|q| dref[i][q].is_some_and(|(dv, de)| i == ref_i || dv.abs() <= 2.0 * de))
                    && alpha_ok
                        .iter()
                        .find(|(set, _)| *set == settings[i])
                        .is_none_or(|(_, ok)| *ok)
            })
            .collect();
        let coarsest_ok = settings
            .iter()
            .zip(&agrees)
            .filter(|(x, ok)| x.sleep == Sleep::Off && **ok)
            .map(|(x, _)| x.k)
            .fold(f64::INFINITY, f64::min);
        let e_err_at = |k: f64| {
            ks.iter()
                .position(|&x| x == k)
                .map(|i| aerr2[i])
                .unwrap_or(f64::NAN)
        };
        doc.compare(
            Comparison::info(
                "coarsest t_c/k whose pile (and alpha) agree with the finest run, sleeping off",
                "k",
                coarsest_ok,
            )
            .with_note(format!(
                "agree: every difference within 2 combined standard errors; worst e error there \
                 {:.2}% (2D set)",
                100.0 * e_err_at(coarsest_ok)
            )),
        );
        let def_i = settings
            .iter()
            .position(|x| x.k == STEPS_PER_COLLISION && x.sleep == Sleep::On(1.0));
        if let Some(i) = def_i {
            for (q, (name, unit)) in [("slope angle", "deg"), ("mean N_l", "1"), ("mean N_r", "1")]
                .into_iter()
                .enumerate()
            {
                if let Some((dv, de)) = dsleep[i][q] {
                    doc.compare(
                        Comparison::info(
                            format!("{name}: sleeping on minus off, default dt"),
                            unit,
                            dv,
                        )
                        .with_err(de)
                        .with_note("paired replica by replica (the same initial pile and feed)"),
                    );
                }
            }
        }
        doc.number("coarsest_agreeing_k", coarsest_ok);
        let suggested = settings
            .iter()
            .zip(&agrees)
            .filter(|(x, ok)| x.sleep == Sleep::Off && **ok && e_err_at(x.k) <= p.e_max_error)
            .map(|(x, _)| x.k)
            .fold(f64::INFINITY, f64::min);
        doc.number("suggested_k", suggested);
        doc.compare(
            Comparison::info(
                format!(
                    "suggested dt = t_c/k: coarsest k with e within {}% and the pile agreeing",
                    100.0 * p.e_max_error
                ),
                "k",
                suggested,
            )
            .with_note(format!("the engine's default is k = {STEPS_PER_COLLISION}")),
        );
        for (set, ok) in settings.iter().zip(&agrees) {
            doc.number(
                format!("agrees_{}", set.label()),
                if *ok { 1.0 } else { 0.0 },
            );
        }

        // The summary (the only text with wall times in it).
        let w_def = wall_of(STEPS_PER_COLLISION, Sleep::Off);
        let mut lines = vec![format!(
            "Wall time per 1000 time units of the w = {} pile on one core, and what it buys. \
             Reference: t_c/{k_ref} without sleeping.",
            s.width
        )];
        let pm = |x: Option<(f64, f64)>, digits: usize| match x {
            Some((v, e)) => format!("{v:+.digits$} +- {e:.digits$}"),
            None => "n/a".to_string(),
        };
        for (i, set) in settings.iter().enumerate() {
            let extra = if set.sleep == Sleep::Off {
                format!(", e error {:.3}%", 100.0 * e_err_at(set.k))
            } else {
                format!(
                    "; sleeping changed slope {} deg, N_l {}, N_r {}",
                    pm(dsleep[i][0], 2),
                    pm(dsleep[i][1], 1),
                    pm(dsleep[i][2], 1)
                )
            };
            lines.push(format!(
                "t_c/{} sleep {}: {:.1} s ({:.2}x the default's); minus the finest run: slope {} \
                 deg, N_l {}, N_r {}: {}{extra}",
                set.k,
                set.sleep.label(),
                pile_wall[i],
                pile_wall[i] / w_def,
                pm(dref[i][0], 2),
                pm(dref[i][1], 1),
                pm(dref[i][2], 1),
                if agrees[i] { "agrees" } else { "differs" }
            ));
            if slope_valid[i] < 1.0 {
                lines.push(format!(
                    "  (a slope angle on both flanks in only {:.0}% of the samples: the pile ran \
                     flat)",
                    100.0 * slope_valid[i]
                ));
            }
        }
        if suggested.is_finite() {
            let w = wall_of(suggested, Sleep::Off);
            lines.push(format!(
                "Suggested dt: t_c/{suggested} (the default is t_c/{STEPS_PER_COLLISION}): the \
                 coarsest step whose worst e error is within {}% ({:.2}%) and whose pile \
                 observables agree with the finest run's within 2 standard errors; it takes \
                 {:.2}x the default's wall time.",
                100.0 * p.e_max_error,
                100.0 * e_err_at(suggested),
                w / w_def
            ));
        }
        if let Some(i) = def_i {
            lines.push(format!(
                "Sleeping (default thresholds) at the default dt: {:.2}x the wall time without; \
                 slope {} deg, N_l {}, N_r {} (paired, sleeping minus not).",
                pile_wall[i] / w_def,
                pm(dsleep[i][0], 2),
                pm(dsleep[i][1], 1),
                pm(dsleep[i][2], 1)
            ));
        }
        lines.extend(alpha_lines);
        doc.summary = lines.join("\n");
        doc.notes.push(match &p.spectrum {
            Some(c) => format!(
                "Part (c), the alpha of Fig. 4's spectrum, is in alpha.csv and alpha.svg; its \
                 sweep is k = {:?}{}; a (b) setting outside it is judged on (b) alone.",
                c.ks(&p),
                if c.with_sleep {
                    ", with sleeping off and on"
                } else {
                    ", sleeping off only (sleep_effect compares this alpha with and without \
                     sleeping at the default dt)"
                }
            ),
            None => "Part (c), the alpha of Fig. 4's spectrum, is not in this profile.".into(),
        });
        doc.notes.push(
            "Wall times come from a probe in the reduction (timing.csv), not from the tasks, and \
             vary with the machine's load; the errors and the numbers do not."
                .into(),
        );
        ctx.write_result(&doc)?;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_default_k_gives_the_engine_default_dt() {
        let p = ContactParams::PAPER_2D;
        assert_eq!(
            dt_of(&p, STEPS_PER_COLLISION),
            crate::dem::integrate::default_dt(&p, D_MIN)
        );
        assert!(dt_of(&p, 5.0) <= MAX_DT_FRACTION * shortest_collision_time(&p, D_MIN));
    }

    #[test]
    fn a_sweep_without_sleep_has_only_the_off_settings() {
        let ks = [5.0, 50.0, 100.0];
        let off = settings_of(&ks, false, &[0.3, 3.0]);
        assert_eq!(off.len(), 3);
        assert!(off.iter().all(|x| x.sleep == Sleep::Off));
        let all = settings_of(&ks, true, &[0.3, 1.0, 3.0]);
        // off and on per k, then the factors other than 1 at the default k.
        assert_eq!(all.len(), 2 * 3 + 2);
        assert_eq!(
            all[1],
            Setting {
                k: 5.0,
                sleep: Sleep::On(1.0)
            }
        );
        assert_eq!(
            all[7],
            Setting {
                k: STEPS_PER_COLLISION,
                sleep: Sleep::On(3.0)
            }
        );
    }

    #[test]
    fn sleep_factors_scale_every_threshold() {
        let c = Sleep::On(3.0).config();
        let d = SleepConfig::default();
        assert!(c.enabled);
        assert_eq!(
            (c.speed, c.force, c.wake_force),
            (3.0 * d.speed, 3.0 * d.force, 3.0 * d.wake_force)
        );
        assert_eq!(c.time, d.time);
        assert!(!Sleep::Off.config().enabled);
    }
}
