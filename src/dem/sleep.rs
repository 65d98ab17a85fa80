//! Resting grains cost nothing: grains that have stayed still are put to sleep, skipped by the
//! integrator and (mostly) by the force loop, and woken when something touches them.
//!
//! # The criterion (all thresholds in [`SleepConfig`], off by default)
//! - **Falling asleep**: an awake mobile grain whose speed |v| < `speed`, whose rim speed
//!   r |w| < `speed`, and whose net force (gravity included) |F| < `force` m_i g and net torque
//!   |tau| < `force` m_i g r_i, at every step for `time` [sqrt(d/g)] in a row, is put to sleep: its
//!   velocity and spin are set to zero and it is no longer integrated (its position is frozen).
//! - **While asleep**: its contacts with awake grains are still evaluated every step (with its
//!   velocity zero), so a sleeping grain supports the awake grains on it exactly like a grain at
//!   rest. Its contacts with other sleeping grains or fixed grains are not evaluated and their
//!   stored history (Psi, touching) is left untouched; they still count in `n_contacts`.
//!   A sleeping grain that touched an awake grain at the last evaluation is a *boundary* sleeper:
//!   all its contacts are evaluated (those with sleepers and fixed grains at zero velocity), so its
//!   net force is known.
//! - **Waking**: a sleeping grain is woken when (a) a contact with an awake grain begins or ends
//!   (a grain lands on it, or a supporting grain moves away), or (b) as a boundary sleeper, its net
//!   force exceeds `wake_force` m_i g or its net torque `wake_force` m_i g r_i (the load on it
//!   changed: it would accelerate). The feeder adds awake grains, so a fed grain wakes what it
//!   lands on by (a). A woken grain resumes from rest (zero velocity, forces re-evaluated before
//!   it moves) and must be still for `time` again before it sleeps.
//! - **A fully still scene** (every mobile grain asleep) does not step: [`crate::dem::scene::Scene`]
//!   advances time and the step count to the next feed event (or sample) directly, with the same
//!   repeated additions of dt as stepping, so feed and sample times stay exact.
//! - **A lone grain in free flight** (the fed grain falling onto a sleeping pile: the only awake
//!   grain, touching nothing, no boundary sleeper) is advanced alone by
//!   [`crate::dem::integrate::World::fly`], with a full step's arithmetic for it and none of the
//!   passes over the sleeping grains, until it comes within a margin of anything or a feed,
//!   sample, guard, removal or freeze check is due: the same bits as stepping.
//!
//!
//! # Freezing of long-buried grains (the paper's 3D cost saving; [`FreezeConfig`], off by default)
//! The paper fixes "the positions of grains that stayed inside the pile for a long time" in its 3D
//! runs. Here a frozen grain is a sleeping grain that its contacts never wake:
//! - **Burial**: the *local surface* above a grain is the highest top (centre height + radius) of
//!   the pile's grains (fixed grains, and mobile grains with a contact) whose centres lie within
//!   [`SURFACE_PROBE_RADIUS`] = 1 d horizontally of the grain's centre; the grain's *depth* is that
//!   height minus its centre's height ([`burial_depths`]).
//! - **Checks**: every `freeze.check_interval` (at the steps whose index is a multiple of that
//!   interval in steps) each mobile grain, awake or asleep, is tested: it is *buried and still*
//!   if its depth exceeds `freeze.depth` and its speed |v| and rim speed r |w| are below
//!   `freeze.speed` (a sleeper's are zero). A grain found buried and still at every check for
//!   `freeze.time` in a row freezes: its velocity and spin are set to zero and it sleeps. (Unlike
//!   falling asleep, this needs no balance of forces: in a fed pile the pressure waves of the
//!   impacts keep the deep grains' net forces fluctuating above the sleep thresholds, so that they
//!   are woken again and again, but they do not move.)
//! - **While frozen**: it is a plain sleeper (flag 0: its contacts with other sleepers, frozen and
//!   fixed grains are not evaluated, those with awake grains are, with its velocity zero), but the
//!   wake rules (a) and (b) do not apply to it: it acts as a fixed grain.
//! - **Thawing**: at a check, a frozen grain whose depth is no longer above `freeze.depth` (an
//!   avalanche eroded the surface above it) becomes a plain sleeper again, which the wake rules
//!   then govern; it must be buried and still for `freeze.time` again to refreeze.
//!
//! A fully still scene skips its steps and with them the checks: nothing moves then.
//!
//! Everything here is a deterministic function of the state: the same inputs give the same bits.

use super::dim::{Dim, Linear};
use super::error::DemError;
use super::grain::{Clear, Grains, Permute, PushDefault, Retain, SlotArrayOp};
use serde::{Deserialize, Serialize};

/// The `[sleep]` section of a scene config.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SleepConfig {
    /// Whether grains may sleep. Default false (the physics tests run without).
    pub enabled: bool,
    /// Speed below which a grain counts as still, for |v| and for the rim speed r |w|
    /// [sqrt(g d)]. Default 0.01.
    pub speed: f64,
    /// Net force (and net torque / r) below which a grain counts as still [m_i g]. Default 0.1.
    pub force: f64,
    /// How long a grain must stay still before it sleeps [sqrt(d/g)]. Default 1.0 (about 100
    /// collision times; the damping time of a contact, 2 m / eta_n, is 0.02).
    pub time: f64,
    /// Net force (and net torque / r) on a boundary sleeper above which it wakes [m_i g]. Default
    /// 0.3; must be >= `force`.
    pub wake_force: f64,
    /// Freezing of long-buried sleepers (the `[sleep.freeze]` table). Default: off.
    pub freeze: FreezeConfig,
}

/// The `[sleep.freeze]` section of a scene config: when a grain is frozen (see the module doc).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct FreezeConfig {
    /// Whether buried, still grains freeze. Default false (the physics tests run without); needs
    /// `sleep.enabled`.
    pub enabled: bool,
    /// Depth below the local surface beyond which a grain counts as buried [d]. Default 2 (the
    /// grain's centre more than two grain layers below the top of its column; the 3D pile of
    /// w = 30 is only about four layers high, and its avalanches move the top layer).
    pub depth: f64,
    /// Speed below which a buried grain counts as still, for |v| and for the rim speed r |w|
    /// [sqrt(g d)]. Default 0.01 (as `sleep.speed`).
    pub speed: f64,
    /// How long a grain must be found buried and still, at every check, before it freezes
    /// [sqrt(d/g)]. Default 20 (ten feed intervals at T = 2).
    pub time: f64,
    /// Interval between checks [sqrt(d/g)]. Default 0.5 (a check costs one pass over the grains;
    /// a grain eroded free stays frozen at most this long).
    pub check_interval: f64,
}

impl Default for FreezeConfig {
    fn default() -> Self {
        FreezeConfig {
            enabled: false,
            depth: 2.0,
            speed: 0.01,
            time: 20.0,
            check_interval: 0.5,
        }
    }
}

/// Horizontal radius of the column whose highest grain is a grain's local surface [d].
pub const SURFACE_PROBE_RADIUS: f64 = 1.0;

impl Default for SleepConfig {
    fn default() -> Self {
        SleepConfig {
            enabled: false,
            speed: 0.01,
            force: 0.1,
            time: 1.0,
            wake_force: 0.3,
            freeze: FreezeConfig::default(),
        }
    }
}

impl SleepConfig {
    /// Checks the thresholds.
    pub fn validate(&self) -> Result<(), DemError> {
        let pos = |field: &str, v: f64| {
            if v.is_finite() && v > 0.0 {
                Ok(())
            } else {
                Err(DemError::config(field, v, "a finite number > 0"))
            }
        };
        pos("sleep.speed", self.speed)?;
        pos("sleep.force", self.force)?;
        pos("sleep.time", self.time)?;
        pos("sleep.wake_force", self.wake_force)?;
        if self.wake_force < self.force {
            return Err(DemError::config(
                "sleep.wake_force",
                self.wake_force,
                format!(">= sleep.force = {}", self.force),
            ));
        }
        let f = &self.freeze;
        pos("sleep.freeze.depth", f.depth)?;
        pos("sleep.freeze.speed", f.speed)?;
        pos("sleep.freeze.time", f.time)?;
        pos("sleep.freeze.check_interval", f.check_interval)?;
        if f.enabled && !self.enabled {
            return Err(DemError::config(
                "sleep.freeze.enabled",
                f.enabled,
                "false unless sleep.enabled = true (a frozen grain is a sleeping grain)",
            ));
        }
        Ok(())
    }
}

/// Flag bit: the grain is mobile and awake (integrated, all its contacts evaluated).
pub const AWAKE: u8 = 1;
/// Flag bit: the grain sleeps but touched an awake grain at the last evaluation (all its contacts
/// are evaluated, its net force is tested).
pub const BOUNDARY: u8 = 2;

/// Per-grain sleep state, indexed by slot, kept by [`crate::dem::World`].
#[derive(Clone, Debug, Default)]
pub struct SleepState {
    /// The thresholds in force (`enabled` false: nobody sleeps).
    pub config: SleepConfig,
    /// [`AWAKE`] / [`BOUNDARY`] bits per slot, read by the force loop; 0 for fixed grains and
    /// plain sleepers.
    pub flag: Vec<u8>,
    /// Whether each grain sleeps.
    pub asleep: Vec<bool>,
    /// How long each awake grain has been still [sqrt(d/g)].
    pub still: Vec<f64>,
    /// Whether each sleeper is frozen (never woken by its contacts; only meaningful while asleep).
    pub frozen: Vec<bool>,
    /// How long each unfrozen grain has been found buried and still at the freeze checks
    /// [sqrt(d/g)].
    pub buried: Vec<f64>,
    /// Set by the force loop: the sleeper touches an awake grain now.
    pub touches_awake: Vec<bool>,
    /// Set by the force loop: the sleeper must wake.
    pub wake: Vec<bool>,
    /// Slots of the mobile awake grains, ascending: what the integrator advances.
    pub moving: Vec<u32>,
    /// Slots of the fixed grains, ascending: their (prescribed) velocities are what their
    /// contacts see, so a driven boundary grain works like a moving wall.
    pub fixed: Vec<u32>,
    /// Have the force evaluation keep its sleeper tests even when sleeping is off and every
    /// mobile grain is awake (where it otherwise runs a copy without them,
    /// [`crate::dem::force::evaluate`]): the same bits, slower; for the test that checks so.
    /// Default false.
    pub sleeper_tests_always: bool,
    /// Grains put to sleep so far.
    pub slept: u64,
    /// Grains woken so far.
    pub woken: u64,
    /// Grains frozen so far (a grain that thaws and freezes again counts twice; a frozen awake
    /// grain also counts in `slept`).
    pub froze: u64,
    /// Frozen grains thawed so far (eroded free).
    pub thawed: u64,
    /// Scratch: burial depths of the last check.
    depth: Vec<f64>,
}

/// One grain's sleep state as saved in a state file. Files written before freezing existed hold
/// `[id, asleep, still, boundary]` arrays, which read with `frozen` false and `buried` 0.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct SleepRecord {
    /// The grain's id.
    pub id: u32,
    /// Whether it sleeps.
    pub asleep: bool,
    /// Its still time [sqrt(d/g)].
    pub still: f64,
    /// Whether it is a boundary sleeper.
    pub boundary: bool,
    /// Whether it is frozen.
    #[serde(default)]
    pub frozen: bool,
    /// Its buried-and-still time [sqrt(d/g)].
    #[serde(default)]
    pub buried: f64,
}

impl SleepState {
    /// Whether sleeping is on.
    #[inline(always)]
    pub fn enabled(&self) -> bool {
        self.config.enabled
    }

    /// Appends a grain (awake).
    pub fn push(&mut self, fixed: bool) {
        self.for_each_slot_array(&mut PushDefault);
        if let Some(flag) = self.flag.last_mut() {
            *flag = if fixed { 0 } else { AWAKE };
        }
    }

    /// Applies `op` to every per-slot array. The pattern names every field, so a field added
    /// later does not compile until it is placed here (a per-slot array) or skipped (`_`), and so
    /// in [`SleepState::retain`], [`SleepState::permute`], [`SleepState::reset`] and
    /// [`SleepState::push`] (every array but `flag` starts at its default: awake, not still).
    fn for_each_slot_array(&mut self, op: &mut impl SlotArrayOp) {
        let SleepState {
            config: _,
            flag,
            asleep,
            still,
            frozen,
            buried,
            touches_awake,
            wake,
            // Lists of slots, rebuilt from the flags (`rebuild_moving`).
            moving: _,
            fixed: _,
            sleeper_tests_always: _,
            slept: _,
            woken: _,
            froze: _,
            thawed: _,
            // Scratch of one freeze check.
            depth: _,
        } = self;
        op.apply(flag);
        op.apply(asleep);
        op.apply(still);
        op.apply(frozen);
        op.apply(buried);
        op.apply(touches_awake);
        op.apply(wake);
    }

    /// Resets to `n` awake grains with the given fixedness.
    pub fn reset(&mut self, fixed: impl Iterator<Item = bool>) {
        self.for_each_slot_array(&mut Clear);
        for f in fixed {
            self.push(f);
        }
    }

    /// Keeps the states of the slots with `keep[i]` true, in their order (as
    /// [`crate::dem::grain::Grains::retain`] keeps the grains).
    pub fn retain(&mut self, keep: &[bool]) {
        self.for_each_slot_array(&mut Retain(keep));
    }

    /// Reorders the per-grain states with the grains ([`crate::dem::grain::Grains::permute`]:
    /// slot k takes the state of slot `order[k]`) and recomputes the lists of moving and fixed
    /// grains.
    pub fn permute(&mut self, order: &[usize]) {
        self.for_each_slot_array(&mut Permute(order));
        self.rebuild_moving();
    }

    /// Recomputes the lists of moving and of fixed grains from the flags.
    pub fn rebuild_moving(&mut self) {
        self.moving.clear();
        self.fixed.clear();
        for (i, &f) in self.flag.iter().enumerate() {
            if f & AWAKE != 0 {
                self.moving.push(i as u32);
            } else if f == 0 && !self.asleep[i] {
                self.fixed.push(i as u32);
            }
        }
    }

    /// Whether some grain sleeps: the grains are neither all moving nor fixed (the lists are
    /// rebuilt at every change of the flags, see [`SleepState::rebuild_moving`]).
    pub fn any_asleep(&self) -> bool {
        self.moving.len() + self.fixed.len() != self.flag.len()
    }

    /// Whether sleeping is off and no grain sleeps: every mobile grain is awake, which is what
    /// the force evaluation's copy without sleeper tests needs ([`crate::dem::force::evaluate`]).
    pub fn sleeper_free(&self) -> bool {
        !self.config.enabled && !self.any_asleep()
    }

    /// Number of sleeping grains.
    pub fn sleeping_count(&self) -> usize {
        self.asleep.iter().filter(|&&a| a).count()
    }

    /// Number of frozen grains.
    pub fn frozen_count(&self) -> usize {
        (0..self.asleep.len())
            .filter(|&i| self.asleep[i] && self.frozen[i])
            .count()
    }

    /// The state of the sleeping, partly still or partly buried grains, for state files.
    pub fn records(&self, ids: &[u32]) -> Vec<SleepRecord> {
        (0..self.flag.len())
            .filter(|&i| self.asleep[i] || self.still[i] > 0.0 || self.buried[i] > 0.0)
            .map(|i| SleepRecord {
                id: ids[i],
                asleep: self.asleep[i],
                still: self.still[i],
                boundary: self.flag[i] & BOUNDARY != 0,
                frozen: self.asleep[i] && self.frozen[i],
                buried: self.buried[i],
            })
            .collect()
    }

    /// Restores slot `i` from its record (the grain's velocities are the caller's).
    pub fn restore(&mut self, i: usize, r: &SleepRecord) {
        self.asleep[i] = r.asleep;
        self.still[i] = r.still;
        self.frozen[i] = r.asleep && r.frozen;
        self.buried[i] = r.buried;
        self.flag[i] = match (r.asleep, r.boundary) {
            (false, _) => AWAKE,
            (true, true) => BOUNDARY,
            (true, false) => 0,
        };
    }
}

/// The sleep bookkeeping after a step's final kick (see the module doc): wakes the sleepers the
/// force loop marked or whose net force is unbalanced, puts still grains to sleep, freezes and
/// thaws buried grains at the check steps, and sets the flags the next force evaluation reads.
/// `vp`, `wp` are the integrator's predicted velocities (zeroed for new sleepers, which the force
/// loop must see at rest); `step` is the index of the step just taken (0 for the first).
/// Always inlined into the integrator's step, which is compiled for SSE2 and for AVX.
#[inline(always)]
pub fn update<D: Dim>(
    sleep: &mut SleepState,
    grains: &mut Grains<D>,
    vp: &mut [D::Vector],
    wp: &mut [D::AngVector],
    dt: f64,
    step: u64,
) {
    let cfg = sleep.config;
    let freezing = cfg.freeze.enabled;
    let n = grains.len();
    let mut changed = false;
    // Plain slices throughout (the compiler otherwise reloads every Vec's pointer and length
    // per grain); the same tests and assignments in the same order as indexing the Vecs.
    {
        let (asleep, still, frozen, wake_s, flag) = (
            &mut sleep.asleep[..n],
            &mut sleep.still[..n],
            &sleep.frozen[..n],
            &sleep.wake[..n],
            &sleep.flag[..n],
        );
        let (m, r) = (&grains.m[..n], &grains.r[..n]);
        let (f, tau, v, w) = (
            &mut grains.f[..n],
            &mut grains.tau[..n],
            &mut grains.v[..n],
            &mut grains.w[..n],
        );
        for i in 0..n {
            // Only a sleeper marked for waking or on the boundary can wake (a boundary grain is
            // asleep), so most grains of a sleeping pile are passed over by this one test.
            if !wake_s[i] && flag[i] & BOUNDARY == 0 {
                continue;
            }
            if !asleep[i] {
                continue;
            }
            if freezing && frozen[i] {
                continue;
            }
            let mut wake = wake_s[i];
            if !wake && flag[i] & BOUNDARY != 0 {
                let fw = cfg.wake_force * m[i];
                let tw = fw * r[i];
                wake = f[i].norm2() > fw * fw || tau[i].norm2() > tw * tw;
            }
            if wake {
                asleep[i] = false;
                still[i] = 0.0;
                // Resume from rest: no force until the next evaluation sees all its contacts.
                f[i] = D::Vector::zero();
                tau[i] = D::AngVector::zero();
                v[i] = D::Vector::zero();
                w[i] = D::AngVector::zero();
                sleep.woken += 1;
                changed = true;
            }
        }
    }
    let s2 = cfg.speed * cfg.speed;
    {
        let (asleep, still, frozen) = (
            &mut sleep.asleep[..n],
            &mut sleep.still[..n],
            &mut sleep.frozen[..n],
        );
        let (m, r) = (&grains.m[..n], &grains.r[..n]);
        let (f, tau, v, w) = (
            &grains.f[..n],
            &grains.tau[..n],
            &mut grains.v[..n],
            &mut grains.w[..n],
        );
        let (vp, wp) = (&mut vp[..n], &mut wp[..n]);
        for &i in &sleep.moving {
            let i = i as usize;
            let (m, r) = (m[i], r[i]);
            let is_still = v[i].norm2() < s2
                && w[i].norm2() * (r * r) < s2
                && balanced::<D>(&cfg, m, r, f[i], tau[i]);
            if !is_still {
                still[i] = 0.0;
                continue;
            }
            still[i] += dt;
            if still[i] >= cfg.time {
                asleep[i] = true;
                frozen[i] = false;
                v[i] = D::Vector::zero();
                w[i] = D::AngVector::zero();
                vp[i] = D::Vector::zero();
                wp[i] = D::AngVector::zero();
                sleep.slept += 1;
                changed = true;
            }
        }
    }
    if freezing && freeze_check_due(&cfg, dt, step) {
        let every = freeze_check_steps(&cfg, dt);
        changed |= freeze_check(sleep, grains, vp, wp, every as f64 * dt);
    }
    {
        let (flag, asleep, touches_awake, wake, frozen) = (
            &mut sleep.flag[..n],
            &sleep.asleep[..n],
            &mut sleep.touches_awake[..n],
            &mut sleep.wake[..n],
            &sleep.frozen[..n],
        );
        let inv_m = &grains.inv_m[..n];
        for i in 0..n {
            // Fixed (inv_m = 0, as `Grains::is_fixed`): 0; awake: AWAKE; a sleeper touching an
            // awake grain (not frozen): BOUNDARY; else 0. In arithmetic, not branches, so that
            // the loop over every grain compiles to vector instructions.
            let mobile = (inv_m[i] != 0.0) as u8;
            let awake = !asleep[i] as u8;
            let boundary = (touches_awake[i] & !(freezing & frozen[i])) as u8;
            flag[i] = mobile * (awake * AWAKE + (1 - awake) * boundary * BOUNDARY);
        }
        touches_awake.fill(false);
        wake.fill(false);
    }
    if changed {
        sleep.rebuild_moving();
    }
}

/// Whether a net force `f` [m g] and torque `tau` [m g d] on a grain of mass `m` [m] and radius
/// `r` [d] are small enough for it to count as still (the force half of the sleep criterion).
#[inline(always)]
pub fn balanced<D: Dim>(
    cfg: &SleepConfig,
    m: f64,
    r: f64,
    f: D::Vector,
    tau: D::AngVector,
) -> bool {
    let fs = cfg.force * m;
    f.norm2() < fs * fs && tau.norm2() < fs * fs * (r * r)
}

/// Steps between two freeze checks at time step `dt`: `freeze.check_interval / dt`, rounded,
/// at least 1.
#[inline(always)]
pub fn freeze_check_steps(cfg: &SleepConfig, dt: f64) -> u64 {
    ((cfg.freeze.check_interval / dt).round() as u64).max(1)
}

/// Whether the step whose index is `step` (0 for the first) ends with a freeze check (freezing
/// on or not).
#[inline(always)]
pub fn freeze_check_due(cfg: &SleepConfig, dt: f64, step: u64) -> bool {
    step.is_multiple_of(freeze_check_steps(cfg, dt))
}

/// The freeze check (see the module doc), `interval` [sqrt(d/g)] after the previous one: freezes
/// the grains found buried and still for `freeze.time`, thaws the frozen grains no longer buried.
/// Returns whether an awake grain froze (the list of moving grains must be rebuilt).
fn freeze_check<D: Dim>(
    sleep: &mut SleepState,
    grains: &mut Grains<D>,
    vp: &mut [D::Vector],
    wp: &mut [D::AngVector],
    interval: f64,
) -> bool {
    let cfg = sleep.config.freeze;
    let mut depth = std::mem::take(&mut sleep.depth);
    burial_depths(grains, SURFACE_PROBE_RADIUS, &mut depth);
    let s2 = cfg.speed * cfg.speed;
    let mut changed = false;
    for i in 0..grains.len() {
        if grains.is_fixed(i) {
            continue;
        }
        let deep = depth[i] > cfg.depth;
        if sleep.asleep[i] && sleep.frozen[i] {
            if !deep {
                sleep.frozen[i] = false;
                sleep.buried[i] = 0.0;
                sleep.thawed += 1;
            }
            continue;
        }
        let r = grains.r[i];
        let still = grains.v[i].norm2() < s2 && grains.w[i].norm2() * (r * r) < s2;
        if !(deep && still) {
            sleep.buried[i] = 0.0;
            continue;
        }
        sleep.buried[i] += interval;
        if sleep.buried[i] >= cfg.time {
            if !sleep.asleep[i] {
                sleep.asleep[i] = true;
                sleep.slept += 1;
                changed = true;
            }
            sleep.frozen[i] = true;
            sleep.buried[i] = 0.0;
            sleep.froze += 1;
            grains.v[i] = D::Vector::zero();
            grains.w[i] = D::AngVector::zero();
            vp[i] = D::Vector::zero();
            wp[i] = D::AngVector::zero();
        }
    }
    sleep.depth = depth;
    changed
}

/// The depth [d] of every grain below its local surface: the highest top (centre height +
/// radius) of the pile's grains (fixed grains and mobile grains with a contact) whose centres lie
/// within `probe` [d] horizontally of the grain's centre, minus the grain's centre height. A pile
/// grain's own top counts, so its depth is at least its radius; a grain with no pile grain in its
/// column (one in flight off the pile's edge) gets -inf. Cost: one pass over the grains through
/// a horizontal grid of `probe`-sized cells.
pub fn burial_depths<D: Dim>(grains: &Grains<D>, probe: f64, out: &mut Vec<f64>) {
    let n = grains.len();
    out.clear();
    out.resize(n, f64::NEG_INFINITY);
    let horizontal = D::D - 1;
    let coord = |i: usize, k: usize| -> f64 {
        if k < horizontal {
            D::get(grains.x[i], k)
        } else {
            0.0
        }
    };
    let pile: Vec<usize> = (0..n)
        .filter(|&i| grains.is_fixed(i) || grains.n_contacts[i] > 0)
        .collect();
    if pile.is_empty() || probe.is_nan() || probe <= 0.0 {
        return;
    }
    // Grid over the pile grains' horizontal bounding box (the second axis is one cell in 2D).
    let (mut lo, mut hi) = ([f64::INFINITY; 2], [f64::NEG_INFINITY; 2]);
    for &i in &pile {
        for k in 0..2 {
            lo[k] = lo[k].min(coord(i, k));
            hi[k] = hi[k].max(coord(i, k));
        }
    }
    // Cells at least `probe` wide (the 3 x 3 block around a grain's cell then holds its whole
    // column), coarsened if stray grains stretch the box (the result does not depend on it).
    let mut size = probe;
    let cells = |k: usize, size: f64| ((hi[k] - lo[k]) / size).floor() as usize + 1;
    while cells(0, size) * cells(1, size) > 4 * pile.len() + 64 {
        size *= 2.0;
    }
    let (nx, ny) = (cells(0, size), cells(1, size));
    let cell_of = |i: usize| -> Option<(usize, usize)> {
        let cx = ((coord(i, 0) - lo[0]) / size).floor();
        let cy = ((coord(i, 1) - lo[1]) / size).floor();
        (cx >= 0.0 && cy >= 0.0 && (cx as usize) < nx && (cy as usize) < ny)
            .then_some((cx as usize, cy as usize))
    };
    // Counting sort of the pile grains into cells (CSR), ascending slots within a cell.
    let mut start = vec![0u32; nx * ny + 1];
    for &i in &pile {
        if let Some((cx, cy)) = cell_of(i) {
            start[cy * nx + cx + 1] += 1;
        }
    }
    for c in 0..nx * ny {
        start[c + 1] += start[c];
    }
    let mut fill = start.clone();
    let mut members = vec![0u32; start[nx * ny] as usize];
    for &i in &pile {
        if let Some((cx, cy)) = cell_of(i) {
            let c = cy * nx + cx;
            members[fill[c] as usize] = i as u32;
            fill[c] += 1;
        }
    }
    let p2 = probe * probe;
    for i in 0..n {
        let (xi, yi) = (coord(i, 0), coord(i, 1));
        let cx = ((xi - lo[0]) / size).floor();
        let cy = ((yi - lo[1]) / size).floor();
        let mut top = f64::NEG_INFINITY;
        for gy in [cy - 1.0, cy, cy + 1.0] {
            if gy < 0.0 || gy >= ny as f64 {
                continue;
            }
            for gx in [cx - 1.0, cx, cx + 1.0] {
                if gx < 0.0 || gx >= nx as f64 {
                    continue;
                }
                let c = gy as usize * nx + gx as usize;
                for &j in &members[start[c] as usize..start[c + 1] as usize] {
                    let j = j as usize;
                    let (dx, dy) = (coord(j, 0) - xi, coord(j, 1) - yi);
                    if dx * dx + dy * dy <= p2 {
                        top = top.max(D::height(grains.x[j]) + grains.r[j]);
                    }
                }
            }
        }
        out[i] = top - D::height(grains.x[i]);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::dem::dim::{Vec2, Vec3, D2, D3};

    /// The depth below the local surface of a vertical stack of five touching diameter-1 grains
    /// is, for the k-th from the bottom, (top of the stack) - (its centre) = 5 - (k + 0.5); a pile
    /// grain 1.5 d to the side does not count (outside the 1 d column), one 0.9 d to the side
    /// does, and a grain in flight above the stack is not part of the surface.
    #[test]
    fn burial_depth_of_a_stack() {
        let mut g = Grains::<D2>::default();
        for k in 0..5 {
            g.push(Vec2::new(0.0, k as f64 + 0.5), Vec2::zero(), 1.0, false);
        }
        let side = g.push(Vec2::new(1.5, 9.5), Vec2::zero(), 1.0, false);
        let flying = g.push(Vec2::new(0.0, 20.0), Vec2::zero(), 1.0, false);
        for i in 0..g.len() {
            g.n_contacts[i] = if i == flying { 0 } else { 1 };
        }
        let mut d = Vec::new();
        burial_depths(&g, SURFACE_PROBE_RADIUS, &mut d);
        for k in 0..5 {
            assert_eq!(d[k], 5.0 - (k as f64 + 0.5), "grain {k}");
        }
        assert_eq!(d[side], 0.5);
        assert_eq!(d[flying], 5.0 - 20.0);

        let mut g3 = Grains::<D3>::default();
        for k in 0..4 {
            g3.push(
                Vec3::new(2.0, -1.0, k as f64 + 0.5),
                Vec3::zero(),
                1.0,
                false,
            );
        }
        // 0.9 d away diagonally in the horizontal plane, higher: it is the local surface.
        let h = 0.9 / 2f64.sqrt();
        g3.push(Vec3::new(2.0 + h, -1.0 + h, 6.0), Vec3::zero(), 0.8, false);
        g3.push(Vec3::new(2.0, 0.2, 9.0), Vec3::zero(), 0.8, true);
        for i in 0..g3.len() {
            g3.n_contacts[i] = 1;
        }
        burial_depths(&g3, SURFACE_PROBE_RADIUS, &mut d);
        for k in 0..4 {
            assert!((d[k] - (6.4 - (k as f64 + 0.5))).abs() < 1e-12, "{:?}", d);
        }
    }

    /// Freezing is off by default, needs sleeping, and bad thresholds name their field.
    #[test]
    fn freeze_config_checks() {
        let d = SleepConfig::default();
        assert!(!d.enabled && !d.freeze.enabled);
        assert!(d.validate().is_ok());
        let mut c = d;
        c.freeze.enabled = true;
        assert!(c
            .validate()
            .unwrap_err()
            .to_string()
            .contains("sleep.freeze.enabled"));
        c.enabled = true;
        assert!(c.validate().is_ok());
        for (field, set) in [
            ("sleep.freeze.depth", 0usize),
            ("sleep.freeze.speed", 1),
            ("sleep.freeze.time", 2),
            ("sleep.freeze.check_interval", 3),
        ] {
            let mut b = c;
            let v = [
                &mut b.freeze.depth,
                &mut b.freeze.speed,
                &mut b.freeze.time,
                &mut b.freeze.check_interval,
            ];
            *v[set] = if set == 0 { f64::NAN } else { -1.0 };
            let msg = b.validate().unwrap_err().to_string();
            assert!(msg.contains(field), "{msg}");
        }
    }

    /// State files written before freezing existed hold 4-element arrays; they still read.
    #[test]
    fn old_sleep_records_read() {
        let old: Vec<SleepRecord> = serde_json::from_str("[[7, true, 1.5, false]]").unwrap();
        assert_eq!(
            old[0],
            SleepRecord {
                id: 7,
                asleep: true,
                still: 1.5,
                boundary: false,
                frozen: false,
                buried: 0.0
            }
        );
        let new = SleepRecord {
            frozen: true,
            buried: 2.5,
            ..old[0]
        };
        let text = serde_json::to_string(&[new]).unwrap();
        let back: Vec<SleepRecord> = serde_json::from_str(&text).unwrap();
        assert_eq!(back[0], new);
    }
}
