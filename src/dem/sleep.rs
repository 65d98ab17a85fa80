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
//!
//! Everything here is a deterministic function of the state: the same inputs give the same bits.

use super::dim::{Dim, Linear};
use super::error::DemError;
use super::grain::Grains;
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
}

impl Default for SleepConfig {
    fn default() -> Self {
        SleepConfig {
            enabled: false,
            speed: 0.01,
            force: 0.1,
            time: 1.0,
            wake_force: 0.3,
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
    /// Set by the force loop: the sleeper touches an awake grain now.
    pub touches_awake: Vec<bool>,
    /// Set by the force loop: the sleeper must wake.
    pub wake: Vec<bool>,
    /// Slots of the mobile awake grains, ascending: what the integrator advances.
    pub moving: Vec<u32>,
    /// Slots of the fixed grains, ascending: their (prescribed) velocities are what their
    /// contacts see, so a driven boundary grain works like a moving wall.
    pub fixed: Vec<u32>,
    /// Grains put to sleep so far.
    pub slept: u64,
    /// Grains woken so far.
    pub woken: u64,
}

/// One grain's sleep state as saved in a state file: (id, asleep, still time, boundary).
pub type SleepRecord = (u32, bool, f64, bool);

impl SleepState {
    /// Whether sleeping is on.
    #[inline(always)]
    pub fn enabled(&self) -> bool {
        self.config.enabled
    }

    /// Appends a grain (awake).
    pub fn push(&mut self, fixed: bool) {
        self.flag.push(if fixed { 0 } else { AWAKE });
        self.asleep.push(false);
        self.still.push(0.0);
        self.touches_awake.push(false);
        self.wake.push(false);
    }

    /// Resets to `n` awake grains with the given fixedness.
    pub fn reset(&mut self, fixed: impl Iterator<Item = bool>) {
        self.flag.clear();
        self.asleep.clear();
        self.still.clear();
        self.touches_awake.clear();
        self.wake.clear();
        for f in fixed {
            self.push(f);
        }
    }

    /// Applies a slot map from [`crate::dem::grain::Grains::retain`].
    pub fn retain(&mut self, map: &[Option<usize>]) {
        for (old, new) in map.iter().enumerate() {
            if let Some(new) = *new {
                self.flag[new] = self.flag[old];
                self.asleep[new] = self.asleep[old];
                self.still[new] = self.still[old];
                self.touches_awake[new] = self.touches_awake[old];
                self.wake[new] = self.wake[old];
            }
        }
        let n = map.iter().filter(|m| m.is_some()).count();
        self.flag.truncate(n);
        self.asleep.truncate(n);
        self.still.truncate(n);
        self.touches_awake.truncate(n);
        self.wake.truncate(n);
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

    /// Number of sleeping grains.
    pub fn sleeping_count(&self) -> usize {
        self.asleep.iter().filter(|&&a| a).count()
    }

    /// The state of the sleeping or partly still grains, for state files.
    pub fn records(&self, ids: &[u32]) -> Vec<SleepRecord> {
        (0..self.flag.len())
            .filter(|&i| self.asleep[i] || self.still[i] > 0.0)
            .map(|i| {
                (
                    ids[i],
                    self.asleep[i],
                    self.still[i],
                    self.flag[i] & BOUNDARY != 0,
                )
            })
            .collect()
    }
}

/// The sleep bookkeeping after a step's final kick (see the module doc): wakes the sleepers the
/// force loop marked or whose net force is unbalanced, puts still grains to sleep, and sets the
/// flags the next force evaluation reads. `vp`, `wp` are the integrator's predicted velocities
/// (zeroed for new sleepers, which the force loop must see at rest).
pub fn update<D: Dim>(
    sleep: &mut SleepState,
    grains: &mut Grains<D>,
    vp: &mut [D::Vector],
    wp: &mut [D::AngVector],
    dt: f64,
) {
    let cfg = sleep.config;
    let n = grains.len();
    let mut changed = false;
    for i in 0..n {
        if !sleep.asleep[i] {
            continue;
        }
        let mut wake = sleep.wake[i];
        if !wake && sleep.flag[i] & BOUNDARY != 0 {
            let fw = cfg.wake_force * grains.m[i];
            let tw = fw * grains.r[i];
            wake = grains.f[i].norm2() > fw * fw || grains.tau[i].norm2() > tw * tw;
        }
        if wake {
            sleep.asleep[i] = false;
            sleep.still[i] = 0.0;
            // Resume from rest: no force until the next evaluation sees all its contacts.
            grains.f[i] = D::Vector::zero();
            grains.tau[i] = D::AngVector::zero();
            grains.v[i] = D::Vector::zero();
            grains.w[i] = D::AngVector::zero();
            sleep.woken += 1;
            changed = true;
        }
    }
    let s2 = cfg.speed * cfg.speed;
    for &i in &sleep.moving {
        let i = i as usize;
        let (m, r) = (grains.m[i], grains.r[i]);
        let fs = cfg.force * m;
        let still = grains.v[i].norm2() < s2
            && grains.w[i].norm2() * (r * r) < s2
            && grains.f[i].norm2() < fs * fs
            && grains.tau[i].norm2() < fs * fs * (r * r);
        if !still {
            sleep.still[i] = 0.0;
            continue;
        }
        sleep.still[i] += dt;
        if sleep.still[i] >= cfg.time {
            sleep.asleep[i] = true;
            grains.v[i] = D::Vector::zero();
            grains.w[i] = D::AngVector::zero();
            vp[i] = D::Vector::zero();
            wp[i] = D::AngVector::zero();
            sleep.slept += 1;
            changed = true;
        }
    }
    for i in 0..n {
        sleep.flag[i] = if grains.is_fixed(i) {
            0
        } else if !sleep.asleep[i] {
            AWAKE
        } else if sleep.touches_awake[i] {
            BOUNDARY
        } else {
            0
        };
        sleep.touches_awake[i] = false;
        sleep.wake[i] = false;
    }
    if changed {
        sleep.rebuild_moving();
    }
}
