//! Standard benchmark scenes (what `make bench` runs): prepared piles, timed runs of our engine,
//! and the same grains written out for LAMMPS (`pair_style granular`), so that the two codes can be
//! compared on the same scene in the same run.
//!
//! Speeds are measured as particle-steps per second: the number of mobile grains summed over the
//! steps the scene advanced (a step skipped by a sleeping scene counts as taken: it is the work a
//! code without sleeping would have done), over the wall time. For the scene at rest this makes the
//! ratio to LAMMPS the ratio of time-to-solution.

use crate::dem::config::SceneConfig;
use crate::dem::dim::{Dim, D2, D3};
use crate::dem::error::DemError;
use crate::dem::scene::Scene;
use crate::dem::scene::TableDim;
use crate::dem::state::SceneState;
use crate::experiment::atomic::write_atomic;
use crate::experiments::pile3d::Pile3dRun;
use crate::simulate::{pile_key, prepared_scene};
use std::fmt::Write as _;
use std::path::Path;
use std::time::Instant;

/// One timed run.
#[derive(Clone, Copy, Debug, Default)]
pub struct Measure {
    /// Mobile grains at the end.
    pub grains: usize,
    /// Steps advanced (taken or skipped by a still scene).
    pub steps: u64,
    /// Steps actually integrated.
    pub steps_taken: u64,
    /// Wall time [s].
    pub wall_s: f64,
    /// Mobile grains summed over the steps advanced.
    pub particle_steps: f64,
}

impl Measure {
    /// Particle-steps per second of wall time.
    pub fn rate(&self) -> f64 {
        self.particle_steps / self.wall_s.max(1e-9)
    }

    /// This run followed by `next` (a later slice of the same scene): the sums of their steps,
    /// wall times and particle-steps, and `next`'s grains at the end.
    pub fn then(self, next: Measure) -> Measure {
        Measure {
            grains: next.grains,
            steps: self.steps + next.steps,
            steps_taken: self.steps_taken + next.steps_taken,
            wall_s: self.wall_s + next.wall_s,
            particle_steps: self.particle_steps + next.particle_steps,
        }
    }
}

/// The 2D scene config of a benchmark: table width `width`, feed interval `interval`.
pub fn config_2d(width: f64, interval: f64) -> SceneConfig {
    let text =
        format!("width = {width}\nfeed_interval = {interval}\nduration = 1.0\nke_bin_width = 0\n");
    SceneConfig::from_toml(&text, Path::new("bench.toml")).expect("bench config is valid")
}

/// The prepared pile of `cfg` fed for `warmup` [sqrt(d/g)] (the state cached in `cache_dir`).
pub fn warmed_scene<D: TableDim>(
    cfg: &SceneConfig,
    warmup: f64,
    cache_dir: &Path,
) -> Result<Scene<D>, DemError> {
    let path = cache_dir.join(format!(
        "{}-bench-T{}-warm{}.json",
        pile_key(cfg),
        cfg.feed_interval,
        warmup
    ));
    if path.exists() {
        let text = std::fs::read_to_string(&path).map_err(|e| DemError::io(&path, e))?;
        return Ok(SceneState::<D>::from_json(&text, &path)?.restore());
    }
    let mut scene = prepared_scene::<D>(cfg, cache_dir)?;
    scene.run(warmup, 1.0, |_| {})?;
    let text = SceneState::capture(&scene, cfg).to_json();
    write_atomic(&path, text.as_bytes()).map_err(|e| DemError::State {
        path: path.clone(),
        message: e.to_string(),
    })?;
    Ok(scene)
}

/// [`warmed_scene`] in 2D.
pub fn warmed_scene_2d(
    cfg: &SceneConfig,
    warmup: f64,
    cache_dir: &Path,
) -> Result<Scene<D2>, DemError> {
    warmed_scene::<D2>(cfg, warmup, cache_dir)
}

/// The 3D scene config of a benchmark: the 3D experiments' pile (Figs. 1, 6, 7: table diameter
/// `width` [d], released H = 30 above the table at its centre, fed every `interval`
/// [sqrt(d/g)], the shared prepared pile settled for at most 500 time units), sleeping and
/// freezing off.
pub fn config_3d(
    width: f64,
    interval: f64,
) -> Result<SceneConfig, crate::experiment::ExperimentError> {
    Pile3dRun {
        width,
        release_height: 30.0,
        feed_interval: interval,
        warmup: 0.0,
        duration: 1.0,
        sample_dt: 1.0,
        dt: None,
        settle_max_time: 500.0,
        sleep: false,
        freeze: false,
    }
    .config()
}

/// Sleeping on with the default thresholds (`crate::dem::sleep`); `freeze` also turns on the
/// paper's freezing of long-buried grains with its default criterion.
fn sleeping(freeze: bool) -> crate::dem::sleep::SleepConfig {
    crate::dem::sleep::SleepConfig {
        enabled: true,
        freeze: crate::dem::sleep::FreezeConfig {
            enabled: freeze,
            ..Default::default()
        },
        ..Default::default()
    }
}

/// Runs `scene` for `duration` [sqrt(d/g)] and times it.
pub fn time_run<D: Dim>(scene: &mut Scene<D>, duration: f64) -> Result<Measure, DemError> {
    let n_fixed = scene.world.grains.len() - scene.mobile_count();
    let steps = (duration / scene.world.dt).round() as u64;
    let taken0 = scene.world.steps - scene.world.skipped;
    let start = Instant::now();
    let mut particle_steps = 0.0;
    let mut s = 0;
    while s < steps {
        let k = scene.advance(steps - s);
        s += k;
        particle_steps += ((scene.world.grains.len() - n_fixed) as u64 * k) as f64;
    }
    scene.world.check_finite()?;
    let wall_s = start.elapsed().as_secs_f64();
    Ok(Measure {
        grains: scene.mobile_count(),
        steps,
        steps_taken: scene.world.steps - scene.world.skipped - taken0,
        wall_s,
        particle_steps,
    })
}

/// The grains of a 2D scene as a LAMMPS data file (`atom_style sphere`, type 1 mobile, type 2
/// the table): positions, diameters, velocities and spins. The density is 6 / pi, so that the mass
/// is d^3 as ours: Debian's LAMMPS (29 Sep 2021) computes a sphere's mass (pi/6) d^3 rho from the
/// data file in 2D too (checked: two grains of d = 1 and 0.8 at rho = 1 weigh 0.79168 = pi/6 x
/// 1.512, not a disc's pi/4 x 1.64). `fix nve/sphere` uses the sphere's inertia (2/5) m r^2, as
/// ours.
pub fn lammps_data_2d(scene: &Scene<D2>) -> String {
    let g = &scene.world.grains;
    let (mut xlo, mut xhi, mut ylo, mut yhi) = (f64::MAX, f64::MIN, f64::MAX, f64::MIN);
    for i in 0..g.len() {
        xlo = xlo.min(g.x[i].x - 1.0);
        xhi = xhi.max(g.x[i].x + 1.0);
        ylo = ylo.min(g.x[i].y - 1.0);
        yhi = yhi.max(g.x[i].y + 1.0);
    }
    // Room for grains falling off the table (removed by our scene below y = -1).
    let (xlo, xhi, ylo, yhi) = (xlo - 20.0, xhi + 20.0, ylo.min(-5.0) - 5.0, yhi + 30.0);
    let mut s = String::new();
    let _ = writeln!(s, "sandpile bench state, t = {}\n", scene.world.t);
    let _ = writeln!(s, "{} atoms\n2 atom types\n", g.len());
    let _ = writeln!(
        s,
        "{xlo:.6} {xhi:.6} xlo xhi\n{ylo:.6} {yhi:.6} ylo yhi\n-0.5 0.5 zlo zhi\n"
    );
    let _ = writeln!(s, "Atoms # sphere\n");
    for i in 0..g.len() {
        let r = g.r[i];
        let rho = 6.0 / std::f64::consts::PI;
        let ty = if g.is_fixed(i) { 2 } else { 1 };
        let _ = writeln!(
            s,
            "{} {ty} {:.17e} {rho:.17e} {:.17e} {:.17e} 0.0",
            i + 1,
            2.0 * r,
            g.x[i].x,
            g.x[i].y
        );
    }
    let _ = writeln!(s, "\nVelocities\n");
    for i in 0..g.len() {
        let _ = writeln!(
            s,
            "{} {:.17e} {:.17e} 0.0 0.0 0.0 {:.17e}",
            i + 1,
            g.v[i].x,
            g.v[i].y,
            g.w[i]
        );
    }
    s
}

/// The LAMMPS input script for a 2D scene written by [`lammps_data_2d`] to `data`: the paper's
/// 2D law as `pair_style granular` (hooke normal with velocity damping, linear_history tangential
/// with zero tangential damping, limit_damping), gravity, `fix enforce2d`, the table frozen (type
/// 2 is not integrated and its pairs are excluded), `steps` steps of `dt`.
pub fn lammps_input_2d(data: &str, dt: f64, steps: u64, p: &crate::dem::ContactParams) -> String {
    format!(
        "units lj\ndimension 2\natom_style sphere\nboundary f f p\ncomm_modify vel yes\n\
         newton off\nread_data {data}\n\
         group mobile type 1\ngroup table type 2\n\
         pair_style granular\n\
         pair_coeff * * hooke {kn} {en} tangential linear_history {kt} {xt} {mu} damping velocity limit_damping\n\
         neighbor 0.3 bin\nneigh_modify delay 0 every 1 check yes exclude type 2 2\n\
         fix integ mobile nve/sphere\nfix grav mobile gravity 1.0 vector 0 -1 0\n\
         fix twod all enforce2d\n\
         timestep {dt:.17e}\nthermo_modify lost ignore\nthermo {steps}\nrun {steps}\n",
        kn = p.k_n,
        en = p.eta_n,
        kt = p.k_t,
        xt = p.eta_t / p.eta_n,
        mu = p.mu,
    )
}

/// The grains of a 3D scene as a LAMMPS data file (`atom_style sphere`, type 1 mobile, type 2
/// the fixed rim grains): positions, diameters, velocities and spins, density 6 / pi (mass d^3,
/// as ours). The box leaves room around the table; the table's disc is the `zplane` wall of
/// [`lammps_input_3d`].
pub fn lammps_data_3d(scene: &Scene<D3>) -> String {
    let g = &scene.world.grains;
    let mut lo = [f64::MAX; 3];
    let mut hi = [f64::MIN; 3];
    for x in &g.x {
        for (k, c) in [x.x, x.y, x.z].into_iter().enumerate() {
            lo[k] = lo[k].min(c - 1.0);
            hi[k] = hi[k].max(c + 1.0);
        }
    }
    let (lo, hi) = (
        [lo[0] - 20.0, lo[1] - 20.0, lo[2].min(-5.0) - 5.0],
        [hi[0] + 20.0, hi[1] + 20.0, hi[2] + 40.0],
    );
    let rho = 6.0 / std::f64::consts::PI;
    let mut s = String::new();
    let _ = writeln!(s, "sandpile bench state (3D), t = {}\n", scene.world.t);
    let _ = writeln!(s, "{} atoms\n2 atom types\n", g.len());
    let _ = writeln!(
        s,
        "{:.6} {:.6} xlo xhi\n{:.6} {:.6} ylo yhi\n{:.6} {:.6} zlo zhi\n",
        lo[0], hi[0], lo[1], hi[1], lo[2], hi[2]
    );
    let _ = writeln!(s, "Atoms # sphere\n");
    for i in 0..g.len() {
        let ty = if g.is_fixed(i) { 2 } else { 1 };
        let x = g.x[i];
        let _ = writeln!(
            s,
            "{} {ty} {:.17e} {rho:.17e} {:.17e} {:.17e} {:.17e}",
            i + 1,
            2.0 * g.r[i],
            x.x,
            x.y,
            x.z
        );
    }
    let _ = writeln!(s, "\nVelocities\n");
    for i in 0..g.len() {
        let (v, w) = (g.v[i], g.w[i]);
        let _ = writeln!(
            s,
            "{} {:.17e} {:.17e} {:.17e} {:.17e} {:.17e} {:.17e}",
            i + 1,
            v.x,
            v.y,
            v.z,
            w.x,
            w.y,
            w.z
        );
    }
    s
}

/// The LAMMPS input script for a 3D scene written by [`lammps_data_3d`] to `data`: the paper's 3D
/// law as `pair_style granular` (hooke normal with velocity damping, linear_history tangential
/// with damping ratio eta_t / eta_n, limit_damping), the same law against the table's plane
/// z = 0 (`fix wall/gran`, unbounded: ours is a disc of radius w/2, so a grain that leaves our
/// table falls off while LAMMPS's keeps rolling; over a bench run these are a handful), gravity,
/// the rim grains (type 2) frozen (not integrated, their mutual pairs excluded), `steps` steps
/// of `dt`.
pub fn lammps_input_3d(data: &str, dt: f64, steps: u64, p: &crate::dem::ContactParams) -> String {
    let law = format!(
        "hooke {kn} {en} tangential linear_history {kt} {xt} {mu} damping velocity limit_damping",
        kn = p.k_n,
        en = p.eta_n,
        kt = p.k_t,
        xt = p.eta_t / p.eta_n,
        mu = p.mu,
    );
    format!(
        "units lj\ndimension 3\natom_style sphere\nboundary f f f\ncomm_modify vel yes\n\
         newton off\nread_data {data}\n\
         group mobile type 1\ngroup rim type 2\n\
         pair_style granular\npair_coeff * * {law}\n\
         neighbor 0.3 bin\nneigh_modify delay 0 every 1 check yes exclude type 2 2\n\
         fix integ mobile nve/sphere\nfix grav mobile gravity 1.0 vector 0 0 -1\n\
         fix table mobile wall/gran granular {law} zplane 0.0 NULL\n\
         timestep {dt:.17e}\nthermo_modify lost ignore\nthermo {steps}\nrun {steps}\n",
    )
}

/// Runs LAMMPS (`lmp`, one process) on the data file text `data` with the input script
/// `input(data path)`; returns its loop time [s] and the atom count at the end.
pub fn run_lammps(
    data: &str,
    input: impl Fn(&str) -> String,
    dir: &Path,
) -> Result<(f64, usize), Box<dyn std::error::Error>> {
    std::fs::create_dir_all(dir)?;
    let data_path = dir.join("state.data");
    std::fs::write(&data_path, data)?;
    let input_path = dir.join("in.bench");
    std::fs::write(
        &input_path,
        input(data_path.to_str().ok_or("non-UTF-8 path")?),
    )?;
    let out = std::process::Command::new("lmp")
        .args(["-nocite", "-log", "none", "-in"])
        .arg(&input_path)
        .env("OMP_NUM_THREADS", "1")
        .output()?;
    let stdout = String::from_utf8_lossy(&out.stdout);
    if !out.status.success() {
        return Err(format!(
            "lmp failed: {}{}",
            stdout,
            String::from_utf8_lossy(&out.stderr)
        )
        .into());
    }
    // "Loop time of 12.3 on 1 procs for 1000 steps with 1150 atoms"
    let line = stdout
        .lines()
        .find(|l| l.starts_with("Loop time of"))
        .ok_or("no 'Loop time' in the LAMMPS output")?;
    let words: Vec<&str> = line.split_whitespace().collect();
    let loop_time: f64 = words[3].parse()?;
    let atoms_end: usize = words[words.len() - 2].parse()?;
    Ok((loop_time, atoms_end))
}

/// Runs LAMMPS on the grains of the 2D `scene` for `steps` steps; returns its loop time [s] and
/// the mobile atom counts at the start and the end.
pub fn run_lammps_2d(
    scene: &Scene<D2>,
    steps: u64,
    dir: &Path,
) -> Result<(f64, usize, usize), Box<dyn std::error::Error>> {
    let (dt, p) = (scene.world.dt, scene.world.params);
    let (lt, atoms_end) = run_lammps(
        &lammps_data_2d(scene),
        |d| lammps_input_2d(d, dt, steps, &p),
        dir,
    )?;
    let fixed = scene.world.grains.len() - scene.mobile_count();
    Ok((lt, scene.mobile_count(), atoms_end.saturating_sub(fixed)))
}

/// Runs LAMMPS on the grains of the 3D `scene` for `steps` steps; returns its loop time [s] and
/// the mobile atom counts at the start and the end.
pub fn run_lammps_3d(
    scene: &Scene<D3>,
    steps: u64,
    dir: &Path,
) -> Result<(f64, usize, usize), Box<dyn std::error::Error>> {
    let (dt, p) = (scene.world.dt, scene.world.params);
    let (lt, atoms_end) = run_lammps(
        &lammps_data_3d(scene),
        |d| lammps_input_3d(d, dt, steps, &p),
        dir,
    )?;
    let fixed = scene.world.grains.len() - scene.mobile_count();
    Ok((lt, scene.mobile_count(), atoms_end.saturating_sub(fixed)))
}

struct Row {
    name: &'static str,
    ours: Measure,
    lammps_rate: f64,
    lammps_wall: f64,
    /// The slices' own ratios (see [`interleave`]); empty for a row that reuses another's
    /// LAMMPS measurement.
    slice_ratios: Vec<f64>,
    note: &'static str,
}

fn print_row(r: &Row) -> f64 {
    let lammps_time = r.ours.particle_steps / r.lammps_rate;
    let ratio = r.ours.rate() / r.lammps_rate;
    let slices = match r.slice_ratios.len() {
        0 => String::new(),
        n => {
            let (lo, hi) = range(&r.slice_ratios);
            format!(" over {n} alternating slices (each {lo:.2}-{hi:.2})")
        }
    };
    println!(
        "{}: grains={} steps={} (integrated {}) wall={:.2}s particle-steps/s={:.3e} | lammps: \
         particle-steps/s={:.3e} (measured over {:.1}s), time for the same work={:.1}s | \
         ratio={:.2}{slices} | {}",
        r.name,
        r.ours.grains,
        r.ours.steps,
        r.ours.steps_taken,
        r.ours.wall_s,
        r.ours.rate(),
        r.lammps_rate,
        r.lammps_wall,
        lammps_time,
        ratio,
        r.note
    );
    ratio
}

/// How many slices a goal scene's timed run is cut into ([`interleave`]): `$BENCH_SLICES`,
/// default 8 (at least 1).
fn slices() -> usize {
    std::env::var("BENCH_SLICES")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(8usize)
        .max(1)
}

/// Our timed run and LAMMPS's, each cut into the same number of slices and run alternately.
struct Paired {
    /// Our slices, summed.
    ours: Measure,
    /// LAMMPS's loop times, summed [s].
    lammps_wall: f64,
    /// LAMMPS's particle-steps, summed.
    lammps_work: f64,
    /// Each slice's ratio: our rate over LAMMPS's.
    slice_ratios: Vec<f64>,
}

impl Paired {
    /// LAMMPS's particle-steps per second over its slices.
    fn lammps_rate(&self) -> f64 {
        self.lammps_work / self.lammps_wall.max(1e-9)
    }
}

/// Times `slices` slices of our run (`ours(s)`, slice s of the same continuing run) and as many
/// of LAMMPS's (`lammps()`: loop time [s] and particle-steps of one LAMMPS process), in the
/// order ours, LAMMPS; LAMMPS, ours; ours, LAMMPS; ... so that both programs are timed within
/// seconds of each other throughout. This machine's speed changes by up to 2x within minutes:
/// one block of each, minutes apart, put such a change into the ratio (`docs/perf-notes.md`,
/// 2026-12-24); interleaved, each program's sum samples the same minutes. (The slices' own
/// ratios still spread widely: the two programs' speeds do not change alike.)
fn interleave(
    slices: usize,
    mut ours: impl FnMut(usize) -> Result<Measure, Box<dyn std::error::Error>>,
    mut lammps: impl FnMut() -> Result<(f64, f64), Box<dyn std::error::Error>>,
) -> Result<Paired, Box<dyn std::error::Error>> {
    let mut paired = Paired {
        ours: Measure::default(),
        lammps_wall: 0.0,
        lammps_work: 0.0,
        slice_ratios: Vec::with_capacity(slices),
    };
    for s in 0..slices {
        let (mine, (lt, work)) = if s % 2 == 0 {
            let mine = ours(s)?;
            (mine, lammps()?)
        } else {
            let theirs = lammps()?;
            (ours(s)?, theirs)
        };
        paired
            .slice_ratios
            .push(mine.rate() / (work / lt.max(1e-9)));
        paired.ours = paired.ours.then(mine);
        paired.lammps_wall += lt;
        paired.lammps_work += work;
    }
    Ok(paired)
}

/// [`interleave`] of one scene: `n` slices of `slice` [sqrt(d/g)] of `scene`'s continuing run,
/// and as many LAMMPS processes of `steps` steps each (`lammps(steps)`: the loop time [s] and
/// the mobile atom counts at the start and the end, as [`run_lammps_2d`] and [`run_lammps_3d`]
/// give; its work is their mean times the steps).
fn interleave_scene<D: Dim>(
    n: usize,
    scene: &mut Scene<D>,
    slice: f64,
    steps: u64,
    mut lammps: impl FnMut(u64) -> Result<(f64, usize, usize), Box<dyn std::error::Error>>,
) -> Result<Paired, Box<dyn std::error::Error>> {
    interleave(
        n,
        |_| Ok(time_run(scene, slice)?),
        || {
            let (lt, n0, n1) = lammps(steps)?;
            Ok((lt, 0.5 * (n0 + n1) as f64 * steps as f64))
        },
    )
}

/// The smallest and the largest of `v` (+inf and -inf for none).
fn range(v: &[f64]) -> (f64, f64) {
    let lo = v.iter().cloned().fold(f64::INFINITY, f64::min);
    let hi = v.iter().cloned().fold(f64::NEG_INFINITY, f64::max);
    (lo, hi)
}

/// The folder of cached bench states: `$SANDPILE_STATE_DIR`, else `state/`.
fn cache_dir() -> std::path::PathBuf {
    crate::simulate::pile_cache_dir()
}

/// Seconds of simulated time of each bench run, from `$BENCH_SCALE` (default 1).
fn scale() -> f64 {
    std::env::var("BENCH_SCALE")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(1.0)
}

/// The standard scenes (see `make bench`): each row, then the `bench:` line of the goal ratios.
pub fn run_all() -> Result<(), Box<dyn std::error::Error>> {
    let ratios: Vec<f64> = measure_all()?.iter().map(print_row).collect();
    println!("{}", goal_line("bench", &ratios));
    Ok(())
}

/// [`run_all`] `repeats` times in a row (`make bench BENCH_REPEATS=N`): each run's rows and
/// its goal line (`bench run k/N: ...`), then the spread of each goal ratio over the runs and,
/// last, the `bench:` line of their medians. Each run times our scene and LAMMPS's one after the
/// other, so its ratio pairs measurements taken close in time; the median over runs is what a
/// change of the machine's speed between the two programs' runs (up to ~20% on this machine)
/// moves least.
pub fn run_repeated(repeats: usize) -> Result<(), Box<dyn std::error::Error>> {
    if repeats == 0 {
        return Err("bench repeat: REPEATS must be at least 1".into());
    }
    let mut runs: Vec<Vec<f64>> = Vec::new();
    for r in 1..=repeats {
        let ratios: Vec<f64> = measure_all()?.iter().map(print_row).collect();
        println!(
            "{}",
            goal_line(&format!("bench run {r}/{repeats}"), &ratios)
        );
        runs.push(ratios);
    }
    let column = |c: usize| -> Vec<f64> { runs.iter().map(|run| run[c]).collect() };
    let spread = |c: usize| {
        let (lo, hi) = range(&column(c));
        format!("{lo:.2}-{hi:.2}")
    };
    println!(
        "bench spread over {repeats} runs: 2d_flow={} 2d_rest={} 3d_flow={}",
        spread(0),
        spread(2),
        spread(3)
    );
    let medians: Vec<f64> = (0..runs[0].len()).map(|c| median(column(c))).collect();
    println!("{}", goal_line("bench", &medians));
    Ok(())
}

/// The goal line `<label>: 2d_flow=.. 2d_rest=.. 3d_flow=..` of one run's ratios (in the order of
/// [`measure_all`]'s rows).
fn goal_line(label: &str, ratios: &[f64]) -> String {
    format!(
        "{label}: 2d_flow={:.2} 2d_rest={:.1} 3d_flow={:.2}",
        ratios[0], ratios[2], ratios[3]
    )
}

/// The median of `v` (the mean of the middle two for an even count; NaN for none).
fn median(mut v: Vec<f64>) -> f64 {
    if v.is_empty() {
        return f64::NAN;
    }
    v.sort_by(f64::total_cmp);
    let m = v.len() / 2;
    if v.len() % 2 == 1 {
        v[m]
    } else {
        0.5 * (v[m - 1] + v[m])
    }
}

/// One run of the standard scenes, ours and LAMMPS's: 2d_flow, 2d_flow_sleep, 2d_rest, 3d_flow,
/// 3d_flow_freeze.
fn measure_all() -> Result<Vec<Row>, Box<dyn std::error::Error>> {
    let dir = std::env::temp_dir().join(format!("sandpile-bench-{}", std::process::id()));
    let k = scale();
    let have_lammps = std::process::Command::new("lmp")
        .arg("-h")
        .output()
        .map(|o| o.status.success())
        .unwrap_or(false);
    if !have_lammps {
        return Err("lmp (LAMMPS) not found: run scripts/bench.sh, which installs it".into());
    }
    let mut rows = Vec::new();
    // Each goal scene's run is cut into slices, ours and LAMMPS's alternating ([`interleave`]):
    // ours one continuing run, LAMMPS a process per slice, each from the same state (a slice of
    // LAMMPS is the first part of one long run; its cost per particle-step does not depend on
    // where the run is).
    // 2D flow: w = 80 fed at T = 2 after 100 time units of feeding; sleeping off (the kernel's own
    // speed). LAMMPS runs the same grains for as many steps without feeding.
    {
        let cfg = config_2d(80.0, 2.0);
        let base = warmed_scene_2d(&cfg, 100.0, &cache_dir())?;
        let duration = 40.0 * k;
        let n = slices();
        let slice = duration / n as f64;
        let steps = (slice / base.world.dt).round().max(1.0) as u64;
        let mut scene = SceneState::capture(&base, &cfg).restore();
        let flow = interleave_scene(n, &mut scene, slice, steps, |steps| {
            run_lammps_2d(&base, steps, &dir.join("flow"))
        })?;
        let (lammps_rate, lammps_wall) = (flow.lammps_rate(), flow.lammps_wall);
        rows.push(Row {
            name: "2d_flow",
            ours: flow.ours,
            lammps_rate,
            lammps_wall,
            slice_ratios: flow.slice_ratios,
            note: "w=80, T=2, sleep off; ours fed, LAMMPS unfed from the same state (feeding not matched)",
        });
        let mut sleepy = SceneState::capture(&base, &cfg).restore();
        sleepy.world.set_sleep(sleeping(false));
        let ours = time_run(&mut sleepy, duration)?;
        rows.push(Row {
            name: "2d_flow_sleep",
            ours,
            lammps_rate,
            lammps_wall,
            slice_ratios: Vec::new(),
            note: "the same with sleeping on (default thresholds)",
        });
    }
    // 2D rest: w = 80 fed at T = 80, sleeping on, 4 feed periods from a pile settled after 400
    // time units of feeding at T = 80, after one untimed period; a slice is a whole number of
    // periods where the run has as many. Time-to-solution: LAMMPS's speed measured on the same
    // grains over a shorter run (its cost per particle-step does not depend on motion), scaled to
    // the same work.
    {
        let cfg = config_2d(80.0, 80.0);
        let base = warmed_scene_2d(&cfg, 400.0, &cache_dir())?;
        let duration = 320.0 * k;
        let periods = (duration / cfg.feed_interval).floor() as usize;
        let n = slices().min(periods).max(1);
        let slice = duration / n as f64;
        let mut scene = SceneState::capture(&base, &cfg).restore();
        scene.world.set_sleep(sleeping(false));
        // A restored state has no contact counts and no sleepers: its first feed sees no pile
        // (the grain is released H above the table, not above the pile) and every grain starts
        // awake, which made the first timed period about half as long as the others
        // (`benches/rest_awake.rs`). One period untimed first, so that the timed ones are alike.
        time_run(&mut scene, cfg.feed_interval)?;
        let steps = ((20.0 * k / n as f64) / base.world.dt).round().max(1.0) as u64;
        let rest = interleave_scene(n, &mut scene, slice, steps, |steps| {
            run_lammps_2d(&base, steps, &dir.join("rest"))
        })?;
        rows.push(Row {
            name: "2d_rest",
            ours: rest.ours,
            lammps_rate: rest.lammps_rate(),
            lammps_wall: rest.lammps_wall,
            slice_ratios: rest.slice_ratios,
            note: "w=80, T=80, sleep on, 320 time units after 80 untimed; ratio = LAMMPS time / our time for the same run",
        });
    }
    // 3D flow: w = 30 fed at T = 2 (the 3D figures' pile) after 20 time units of feeding from
    // the shared prepared pile; sleeping and freezing off. LAMMPS runs the same grains (the rim
    // grains frozen, the table a plane wall) for as many steps without feeding.
    {
        let cfg = config_3d(30.0, 2.0)?;
        let base = warmed_scene::<D3>(&cfg, 20.0, &cache_dir())?;
        let duration = 10.0 * k;
        let n = slices();
        let slice = duration / n as f64;
        let steps = (slice / base.world.dt).round().max(1.0) as u64;
        let mut scene = SceneState::capture(&base, &cfg).restore();
        let flow = interleave_scene(n, &mut scene, slice, steps, |steps| {
            run_lammps_3d(&base, steps, &dir.join("flow3d"))
        })?;
        let (lammps_rate, lammps_wall) = (flow.lammps_rate(), flow.lammps_wall);
        rows.push(Row {
            name: "3d_flow",
            ours: flow.ours,
            lammps_rate,
            lammps_wall,
            slice_ratios: flow.slice_ratios,
            note:
                "w=30, H=30, T=2, sleep and freeze off; ours fed, LAMMPS unfed from the same state",
        });
        // Time-to-solution, as for 2d_rest; not a goal line.
        let mut frozen = freezing_scene_3d(&base, &cfg)?;
        let ours = time_run(&mut frozen, duration)?;
        rows.push(Row {
            name: "3d_flow_freeze",
            ours,
            lammps_rate,
            lammps_wall,
            slice_ratios: Vec::new(),
            note: "the same with sleeping and freezing on (the 3D experiments' setting), 10 time \
                   units after 30 untimed; ratio = LAMMPS time / our time for the same run",
        });
    }
    let _ = std::fs::remove_dir_all(&dir);
    Ok(rows)
}

/// The bench's 3D pile `base` (made from `cfg`) as the 3D experiments run it (Figs. 1, 6, 7:
/// sleeping and the paper's freezing of long-buried grains on), after 30 untimed time units, so
/// that grains still for the freeze time (20) are frozen: the 3d_flow_freeze row's scene.
fn freezing_scene_3d(base: &Scene<D3>, cfg: &SceneConfig) -> Result<Scene<D3>, DemError> {
    let mut scene = SceneState::capture(base, cfg).restore();
    scene.world.set_sleep(sleeping(true));
    time_run(&mut scene, 30.0)?;
    Ok(scene)
}

/// Times `duration` [sqrt(d/g)] from state `a` and from state `b`, `repeats` times each in the
/// order a b, b a, a b, ... (so that a drift of the machine's load hits both alike), and prints
/// each rate and the ratio of the summed wall times (a over b: above 1, b is faster). `prepare`
/// runs, untimed, on each restored scene before its timed run (with 0 for a, 1 for b).
fn time_pair<D: TableDim>(
    name: &str,
    a: (&str, &SceneState<D>),
    b: (&str, &SceneState<D>),
    duration: f64,
    repeats: usize,
    prepare: impl Fn(&mut Scene<D>, usize) -> Result<(), DemError>,
) -> Result<f64, DemError> {
    let mut wall = [0.0f64; 2];
    for r in 0..repeats {
        let order = if r % 2 == 0 { [0, 1] } else { [1, 0] };
        for which in order {
            let (label, st) = if which == 0 { a } else { b };
            let mut scene = st.restore();
            prepare(&mut scene, which)?;
            let m = time_run(&mut scene, duration)?;
            wall[which] += m.wall_s;
            println!(
                "{name} {label}: wall={:.3}s integrated={} of {} steps rate={:.3e}",
                m.wall_s,
                m.steps_taken,
                m.steps,
                m.rate()
            );
        }
    }
    let ratio = wall[0] / wall[1].max(1e-9);
    println!(
        "{name}: {} {:.2}s, {} {:.2}s summed over {repeats}: {} / {} = {ratio:.3}",
        a.0, wall[0], b.0, wall[1], a.0, b.0
    );
    Ok(ratio)
}

/// `bench locality [REPEATS]`: the flowing scenes (2D w = 80 at T = 2 for 10 time units, 3D
/// w = 30 at T = 2 for 2, sleeping off) from the bench's cached states, with the grains left in
/// feeding order and with them reordered by cell every [`SORT_EVERY`] steps
/// ([`crate::dem::World::sort_by_cell`], the config's `sort_steps`), alternated: what sorting
/// grains by cell buys, its own cost included (issue 7's "grains sorted by cell").
fn locality(repeats: usize) -> Result<(), Box<dyn std::error::Error>> {
    let cfg = config_2d(80.0, 2.0);
    let base = warmed_scene_2d(&cfg, 100.0, &cache_dir())?;
    let a = SceneState::capture(&base, &cfg);
    let once = |s: &mut Scene<D2>, which: usize| {
        if which == 1 {
            s.world.sort_by_cell();
        }
        Ok(())
    };
    let r2_once = time_pair(
        "2d_flow",
        ("fed-order", &a),
        ("sorted-once", &a),
        10.0,
        repeats,
        once,
    )?;
    let mut b = a.clone();
    b.config.sort_steps = SORT_EVERY;
    let label = format!("sorted-every-{SORT_EVERY}");
    let r2 = time_pair(
        "2d_flow",
        ("fed-order", &a),
        (&label, &b),
        10.0,
        repeats,
        |_, _| Ok(()),
    )?;
    let cfg = config_3d(30.0, 2.0)?;
    let base = warmed_scene::<D3>(&cfg, 20.0, &cache_dir())?;
    let a = SceneState::capture(&base, &cfg);
    let mut b = a.clone();
    b.config.sort_steps = SORT_EVERY;
    let r3 = time_pair(
        "3d_flow",
        ("fed-order", &a),
        (&label, &b),
        2.0,
        repeats,
        |_, _| Ok(()),
    )?;
    println!(
        "locality: 2d_flow={r2:.3} 3d_flow={r3:.3} (wall fed-order / {label}); 2d_flow sorted \
         once at the start: {r2_once:.3}"
    );
    Ok(())
}

/// Steps between two cell sorts in `bench locality` (LAMMPS's `atom_modify sort` default).
const SORT_EVERY: u64 = 1000;

/// `bench rest-variants TIME WAKE_FORCE [REPEATS]`: the 2d_rest scene (one untimed feed period,
/// then 320 time units, as in the bench) with the default sleep thresholds and with `sleep.time`
/// = TIME [sqrt(d/g)] and `sleep.wake_force` = WAKE_FORCE [m g], alternated: what a change of the
/// criterion would buy in time-to-solution (a physics choice, to be checked by `make
/// sleep-effect` before it becomes a default).
fn rest_variants(
    time: f64,
    wake_force: f64,
    repeats: usize,
) -> Result<(), Box<dyn std::error::Error>> {
    use crate::dem::sleep::SleepConfig;
    let default = sleeping(false);
    let variant = SleepConfig {
        time,
        wake_force,
        ..default
    };
    variant.validate().map_err(|e| e.to_string())?;
    let cfg = config_2d(80.0, 80.0);
    let base = warmed_scene_2d(&cfg, 400.0, &cache_dir())?;
    let st = SceneState::capture(&base, &cfg);
    let mut a = st.clone();
    a.config.sleep = default;
    let mut b = st;
    b.config.sleep = variant;
    let period = cfg.feed_interval;
    let untimed = |scene: &mut Scene<D2>, _: usize| time_run(scene, period).map(|_| ());
    let label = format!("time={time},wake_force={wake_force}");
    let r = time_pair(
        "2d_rest",
        ("default", &a),
        (&label, &b),
        320.0,
        repeats,
        untimed,
    )?;
    println!("rest-variants: default / {label} = {r:.3} (time-to-solution)");
    Ok(())
}

/// The bench program's entry point: `bench` (all scenes, with LAMMPS), `bench repeat N` (all
/// scenes N times, ending with the medians, [`run_repeated`]), `bench profile STEPS`,
/// `bench profile3d STEPS` (only our 2D or 3D flowing scene, for a profiler), `bench
/// profile-rest DURATION` (the 2D rest scene with sleeping, from its start), `bench
/// profile3d-freeze DURATION` (the bench's 3d_flow_freeze scene alone, [`freezing_scene_3d`]),
/// or `bench
/// fingerprint` (hashes of short runs, to check that an optimisation changed no bit).
pub fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    if args.is_empty() {
        return run_all();
    }
    if args.first().map(String::as_str) == Some("repeat") {
        let text = args
            .get(1)
            .ok_or("bench repeat needs REPEATS (a count, at least 1)")?;
        let repeats: usize = text
            .parse()
            .map_err(|e| format!("bench repeat: REPEATS {text:?}: {e} (a count, at least 1)"))?;
        return run_repeated(repeats);
    }
    if args.first().map(String::as_str) == Some("profile") {
        let steps: u64 = args.get(1).map(|s| s.parse()).transpose()?.unwrap_or(5000);
        let cfg = config_2d(80.0, 2.0);
        let mut scene = warmed_scene_2d(&cfg, 100.0, &cache_dir())?;
        let duration = steps as f64 * scene.world.dt;
        let d0 = scene.stats.delayed;
        let m = time_run(&mut scene, duration)?;
        println!(
            "profile: grains={} steps={} wall={:.3}s rate={:.3e} delayed={} pairs={} builds={}",
            m.grains,
            m.steps,
            m.wall_s,
            m.rate(),
            scene.stats.delayed - d0,
            scene.world.neighbors.len(),
            scene.world.neighbors.builds
        );
        return Ok(());
    }
    if args.first().map(String::as_str) == Some("profile3d") {
        let steps: u64 = args.get(1).map(|s| s.parse()).transpose()?.unwrap_or(1000);
        let cfg = config_3d(30.0, 2.0)?;
        let mut scene = warmed_scene::<D3>(&cfg, 20.0, &cache_dir())?;
        let duration = steps as f64 * scene.world.dt;
        let m = time_run(&mut scene, duration)?;
        println!(
            "profile3d: grains={} steps={} wall={:.3}s rate={:.3e} pairs={} builds={}",
            m.grains,
            m.steps,
            m.wall_s,
            m.rate(),
            scene.world.neighbors.len(),
            scene.world.neighbors.builds
        );
        return Ok(());
    }
    if args.first().map(String::as_str) == Some("profile-build3d") {
        // The neighbour build alone, on the bench's warmed 3D pile (its slots unchanged since the
        // last build, as in nearly every build of a run).
        let builds: u64 = args.get(1).map(|s| s.parse()).transpose()?.unwrap_or(100);
        let cfg = config_3d(30.0, 2.0)?;
        let mut scene = warmed_scene::<D3>(&cfg, 20.0, &cache_dir())?;
        scene.advance(1);
        let w = &mut scene.world;
        let start = Instant::now();
        for _ in 0..builds {
            w.neighbors.build(&w.grains);
        }
        let wall_s = start.elapsed().as_secs_f64();
        println!(
            "profile-build3d: grains={} builds={builds} wall={wall_s:.3}s per_build={:.1}us pairs={}",
            w.grains.len(),
            wall_s / builds as f64 * 1e6,
            w.neighbors.len()
        );
        return Ok(());
    }
    if args.first().map(String::as_str) == Some("profile3d-freeze") {
        let duration: f64 = args.get(1).map(|s| s.parse()).transpose()?.unwrap_or(10.0);
        let cfg = config_3d(30.0, 2.0)?;
        let base = warmed_scene::<D3>(&cfg, 20.0, &cache_dir())?;
        let mut scene = freezing_scene_3d(&base, &cfg)?;
        let m = time_run(&mut scene, duration)?;
        println!(
            "profile3d-freeze: grains={} steps={} integrated={} wall={:.3}s rate={:.3e} \
             awake={} frozen={}",
            m.grains,
            m.steps,
            m.steps_taken,
            m.wall_s,
            m.rate(),
            scene.world.sleep.moving.len(),
            scene.world.sleep.frozen_count()
        );
        return Ok(());
    }
    if args.first().map(String::as_str) == Some("profile-rest") {
        let duration: f64 = args.get(1).map(|s| s.parse()).transpose()?.unwrap_or(40.0);
        let cfg = config_2d(80.0, 80.0);
        let mut scene = warmed_scene_2d(&cfg, 400.0, &cache_dir())?;
        scene.world.set_sleep(sleeping(false));
        let m = time_run(&mut scene, duration)?;
        println!(
            "profile-rest: grains={} steps={} integrated={} flown={} wall={:.3}s rate={:.3e} \
             pairs={} builds={}",
            m.grains,
            m.steps,
            m.steps_taken,
            scene.world.flown,
            m.wall_s,
            m.rate(),
            scene.world.neighbors.len(),
            scene.world.neighbors.builds
        );
        return Ok(());
    }
    if args.first().map(String::as_str) == Some("fingerprint") {
        return fingerprint();
    }
    if args.first().map(String::as_str) == Some("locality") {
        let repeats: usize = args.get(1).map(|s| s.parse()).transpose()?.unwrap_or(3);
        return locality(repeats);
    }
    if args.first().map(String::as_str) == Some("rest-variants") {
        let num = |k: usize, name: &str| -> Result<f64, Box<dyn std::error::Error>> {
            let text = args.get(k).ok_or(format!("rest-variants needs {name}"))?;
            Ok(text.parse().map_err(|e| format!("{name} {text:?}: {e}"))?)
        };
        let repeats: usize = args.get(3).map(|s| s.parse()).transpose()?.unwrap_or(2);
        return rest_variants(num(1, "TIME")?, num(2, "WAKE_FORCE")?, repeats);
    }
    Err(
        "usage: bench [repeat REPEATS | profile STEPS | profile3d STEPS | profile-build3d BUILDS | \
         profile3d-freeze DURATION | \
         profile-rest DURATION | fingerprint | \
         locality [REPEATS] | rest-variants TIME WAKE_FORCE [REPEATS]]"
            .into(),
    )
}

/// The sha256 of a scene's positions, velocities, spins and forces (bit patterns, slot order),
/// its time and step count.
fn state_hash<D: Dim>(scene: &Scene<D>) -> String {
    use sha2::{Digest, Sha256};
    let g = &scene.world.grains;
    let text = format!(
        "{} {} {} {:?} {:?} {:?} {:?} {:?}",
        scene.world.t.to_bits(),
        scene.world.steps,
        g.len(),
        g.x,
        g.v,
        g.w,
        g.f,
        g.n_contacts
    );
    let h = Sha256::digest(text.as_bytes());
    h.iter().take(12).map(|b| format!("{b:02x}")).collect()
}

/// Short runs of the bench scenes (2D flowing with sleeping off and on, 2D at rest with
/// sleeping, 3D flowing with sleeping and freezing) and the hashes of their final states: an
/// optimisation that keeps every golden must leave these unchanged (`{:?}` of f64 prints the
/// shortest text that reads back to the same bits).
fn fingerprint() -> Result<(), Box<dyn std::error::Error>> {
    let cfg = config_2d(80.0, 2.0);
    let base = warmed_scene_2d(&cfg, 100.0, &cache_dir())?;
    for sleep in [false, true] {
        let mut scene = SceneState::capture(&base, &cfg).restore();
        if sleep {
            scene.world.set_sleep(sleeping(false));
        }
        time_run(&mut scene, 2.0)?;
        println!("2d_flow sleep={sleep}: {}", state_hash(&scene));
    }
    let cfg = config_2d(80.0, 80.0);
    let base = warmed_scene_2d(&cfg, 400.0, &cache_dir())?;
    let mut scene = SceneState::capture(&base, &cfg).restore();
    scene.world.set_sleep(sleeping(false));
    time_run(&mut scene, 100.0)?;
    println!("2d_rest sleep=true: {}", state_hash(&scene));
    let cfg = config_3d(30.0, 2.0)?;
    let base = warmed_scene::<D3>(&cfg, 20.0, &cache_dir())?;
    for sleep in [false, true] {
        let mut scene = SceneState::capture(&base, &cfg).restore();
        if sleep {
            scene.world.set_sleep(sleeping(true));
        }
        time_run(&mut scene, if sleep { 25.0 } else { 0.5 })?;
        println!("3d_flow sleep+freeze={sleep}: {}", state_hash(&scene));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The median of an odd count is the middle value, of an even count the mean of the middle
    /// two, whatever the order given; of none, NaN.
    #[test]
    fn median_of_odd_and_even_counts() {
        assert_eq!(median(vec![3.17, 2.56, 3.02, 2.98, 3.02]), 3.02);
        assert_eq!(median(vec![4.0, 1.0, 3.0, 2.0]), 2.5);
        assert!(median(Vec::new()).is_nan());
    }

    /// The goal line takes 2d_flow, 2d_rest and 3d_flow from the rows' order (skipping
    /// 2d_flow_sleep and 3d_flow_freeze), with the digits the line has.
    #[test]
    fn goal_line_picks_the_goal_rows() {
        let line = goal_line("bench", &[5.016, 3.0, 32.34, 3.174, 5.4]);
        assert_eq!(line, "bench: 2d_flow=5.02 2d_rest=32.3 3d_flow=3.17");
    }

    /// `interleave` runs the two programs' slices in the order o l, l o, o l, ... (each program's
    /// s-th slice next to the other's), hands our closure the slice index, and sums each
    /// program's work and time: the row's ratio is (sum of our work / sum of our time) over
    /// (sum of LAMMPS's work / sum of its time), and each slice's ratio is its own rates'.
    #[test]
    fn interleave_alternates_and_sums_each_program() {
        let order = std::cell::RefCell::new(String::new());
        let paired = interleave(
            3,
            |s| {
                order.borrow_mut().push_str(&format!("o{s} "));
                Ok(Measure {
                    grains: 10 + s,
                    steps: 100,
                    steps_taken: 50,
                    wall_s: 1.0 + s as f64,
                    particle_steps: 1000.0,
                })
            },
            || {
                order.borrow_mut().push_str("l ");
                Ok((2.0, 500.0))
            },
        )
        .expect("no slice fails");
        assert_eq!(order.into_inner(), "o0 l l o1 o2 l ");
        let m = paired.ours;
        assert_eq!((m.grains, m.steps, m.steps_taken), (12, 300, 150));
        assert_eq!((m.wall_s, m.particle_steps), (6.0, 3000.0));
        assert_eq!((paired.lammps_wall, paired.lammps_work), (6.0, 1500.0));
        assert_eq!(paired.lammps_rate(), 250.0);
        // Our rates 1000, 500, 333.3 over LAMMPS's 250.
        let want = [4.0, 2.0, 1000.0 / 3.0 / 250.0];
        for (got, want) in paired.slice_ratios.iter().zip(want) {
            assert!((got - want).abs() <= 1e-12 * want, "{got} != {want}");
        }
        assert_eq!(paired.slice_ratios.len(), 3);
    }

    /// The range of a list is its smallest and largest value, whatever the order.
    #[test]
    fn range_is_the_smallest_and_largest() {
        assert_eq!(range(&[3.02, 2.56, 3.22, 2.98]), (2.56, 3.22));
        assert_eq!(range(&[4.0]), (4.0, 4.0));
    }

    /// A slice that fails ends the measurement with its error.
    #[test]
    fn interleave_passes_a_failing_slice_on() {
        let err = interleave(
            4,
            |_| Ok(Measure::default()),
            || Err("lmp failed: no such file".into()),
        )
        .err()
        .expect("the LAMMPS slice fails");
        assert_eq!(err.to_string(), "lmp failed: no such file");
    }
}
