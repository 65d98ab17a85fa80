//! The time step: a world of grains and walls advanced by velocity Verlet with a predicted
//! end-of-step velocity in the velocity-dependent forces.
//!
//! Plain velocity Verlet is second order for forces that depend on positions only. The contact law
//! has dashpots and a slip-driven tangential spring, which depend on velocities; LAMMPS feeds them
//! the half-step velocity, which makes the restitution first order in dt (`docs/model.md`, Time step:
//! of order 0.5% at dt = 2e-4). Here each step is
//!
//! 1. `v_half = v + a dt/2`, `x += v_half dt` (the same for spins, without orientation: spheres);
//! 2. the predicted velocity `v_pred = v_half + a dt/2 = v + a dt`, an O(dt^2) estimate of
//!    v(t + dt), is what the dashpots and the slip see when the forces are evaluated at the new
//!    positions;
//! 3. `v = v_half + a_new dt/2` plus the onset impulse corrections of contacts that began inside
//!    the step (see [`crate::dem::force`]).
//!
//! Step 3 is the trapezoid rule on the force with an O(dt^2) force error, so the velocity's local
//! error is O(dt^3) and the global error O(dt^2); the restitution tests measure the order.
//! The scheme is explicit and costs one force evaluation per step, like Verlet.
//!
//! The default time step is a fixed fraction of the shortest collision time in the scene (two
//! grains of the smallest diameter, 0.8 d), from the exact solution of the contact ODE; see
//! [`default_dt`].
//!
//! Guards: every [`GUARD_STEPS`] steps, and whenever [`World::check_guards`] is called (the
//! scene does at every sample), the world is scanned for a non-finite position, velocity or spin
//! and for a contact overlapping more than [`MAX_OVERLAP_FRACTION`] of a radius. The first
//! violation is kept with its diagnostic (grains, time, overlap, speed, dt and the dt that would
//! resolve it) and returned by [`World::check_guards`] as [`DemError::Unstable`]. The scan reads
//! the state only, so it changes no result; it costs one pass over the grains and the listed
//! pairs per [`GUARD_STEPS`] steps.

use super::contact::{exact_collision, ContactParams};
use super::dim::{Dim, Linear};
use super::error::DemError;
use super::force::{evaluate, reset_forces, Work};
use super::grain::Grains;
use super::isa::Isa;
use super::neighbor::{NeighborList, PairState};
use super::sleep::{self, SleepConfig, SleepRecord, SleepState, AWAKE, BOUNDARY};
use super::wall::Wall;

/// Time steps per shortest collision in the default dt. Measured worst relative error of e over
/// impact speeds 0.1..10 and onset phases (where in a step the grains touch), diameter-1 grains:
/// at 40 steps 0.17% (2D, free pair) and 0.19% (3D, free pair); the error falls as dt^2, so 50
/// keeps every case within 0.2% with margin (about 0.12% worst).
pub const STEPS_PER_COLLISION: f64 = 50.0;

/// The largest accepted dt, as a fraction of the shortest collision time: coarser steps do not
/// resolve a collision (the error in e exceeds several percent and piles gain energy).
pub const MAX_DT_FRACTION: f64 = 0.2;

/// Smallest grain diameter of the paper's scenes [d].
pub const D_MIN: f64 = 0.8;

/// Largest overlap a contact may reach before a guard stops the run, as a fraction of the smaller
/// radius of the pair (of the grain's radius for a wall): 0.5. The paper's impacts stay well
/// below: a 0.8 d grain falling H = 100 onto a fixed grain (speed 14.1 sqrt(g d), 2D constants)
/// overlaps it by at most 0.046 d, 12% of its radius (`sandpile collide --speed 14.1 --diameter
/// 0.8`); at half a radius the contact law no longer describes two grains. The check is
/// sampled (every [`GUARD_STEPS`] steps and at every sample), so it stops every sustained
/// excess (a blow-up, a grain sunk into another) and a transient one only if a check sees it.
pub const MAX_OVERLAP_FRACTION: f64 = 0.5;

/// Steps between two guard scans inside [`World::step`].
pub const GUARD_STEPS: u64 = 64;

/// Smallest gap [d] left between a grain in free flight and everything else ([`World::fly`]):
/// 0.05 d, far above the rounding of the gap's computation and a few steps of a fall from the
/// paper's release heights at the default dt.
pub const FLIGHT_MARGIN: f64 = 0.05;

/// Steps [`World::fly`] waits after finding a grain too close to others for a free flight before
/// it looks again (the look costs a pass over the grains): 64.
pub const FLIGHT_RETRY_STEPS: u64 = 64;

/// Velocity Verlet's first half for a velocity (or spin) `v` under acceleration `a`: the
/// half-kicked `v + a dt/2` and the predicted end-of-step `v + a dt/2 + a dt/2`; `h` = dt/2.
#[inline(always)]
fn half_kick<T: Linear>(h: f64, v: T, a: T) -> (T, T) {
    let v_half = v + a * h;
    (v_half, v_half + a * h)
}

/// The closing kick of a half-kicked velocity (or spin) `v`: `v + (F dt/2 + J) / m` with the
/// force `f` at the new positions and the onset impulse correction `j`; `h` = dt/2.
#[inline(always)]
fn closing_kick<T: Linear>(h: f64, v: T, f: T, j: T, inv_m: f64) -> T {
    v + (f * h + j) * inv_m
}

/// Contact time [sqrt(d/g)] of two free grains of diameter `d_min` under `p` (the shortest in a
/// scene whose smallest grains have that diameter): masses d^3, reduced mass d^3 / 2.
pub fn shortest_collision_time(p: &ContactParams, d_min: f64) -> f64 {
    let m = d_min * d_min * d_min;
    exact_collision(p.k_n, p.eta_n, 0.5 * m).contact_time
}

/// The default time step [sqrt(d/g)]: the shortest collision time / [`STEPS_PER_COLLISION`].
/// 2D set: t_c = 0.010158, dt = 2.0315e-4; 3D set (over-damped pair): t_c = 0.0089963,
/// dt = 1.7992e-4.
///
/// The value is rounded down to 5 significant digits with plain arithmetic: the collision time
/// comes through libm functions (atan2, exp, ln) whose last bit may differ between platforms, and
/// the raw trajectories must not.
pub fn default_dt(p: &ContactParams, d_min: f64) -> f64 {
    floor_significant(shortest_collision_time(p, d_min) / STEPS_PER_COLLISION, 5)
}

/// `x` > 0 rounded down to `digits` significant digits, by multiplications by 10 only (exactly
/// reproducible on every IEEE-754 machine, unlike log10/powf).
pub fn floor_significant(x: f64, digits: u32) -> f64 {
    if !(x.is_finite() && x > 0.0) {
        return x;
    }
    let (lo, hi) = (10f64.powi(digits as i32 - 1), 10f64.powi(digits as i32));
    let mut scale = 1.0;
    while x * scale < lo {
        scale *= 10.0;
    }
    while x * scale >= hi {
        scale /= 10.0;
    }
    (x * scale).floor() / scale
}

/// Checks a time step against the collision time: `0 < dt <= t_c / 5`.
pub fn validate_dt(p: &ContactParams, d_min: f64, dt: f64, field: &str) -> Result<(), DemError> {
    let tc = shortest_collision_time(p, d_min);
    let max = MAX_DT_FRACTION * tc;
    if !(dt.is_finite() && dt > 0.0 && dt <= max) {
        return Err(DemError::config(
            field,
            dt,
            format!(
                "0 < dt <= {max:.3e} (1/5 of the shortest collision time t_c = {tc:.4e} of two {d_min} d grains; default t_c/{STEPS_PER_COLLISION} = {:.3e})",
                tc / STEPS_PER_COLLISION
            ),
        ));
    }
    Ok(())
}

/// Energy of a world, split by kind [m g d].
#[derive(Clone, Copy, Debug, Default, PartialEq, serde::Serialize)]
pub struct Energy {
    /// Translational plus rotational kinetic energy.
    pub kinetic: f64,
    /// Gravitational potential energy, m g h.
    pub potential: f64,
    /// Energy stored in the normal springs, k_n X^2 / 2 per contact.
    pub normal_spring: f64,
    /// Energy stored in the tangential springs, k_t |Psi|^2 / 2 per contact.
    pub tangential_spring: f64,
}

impl Energy {
    /// The sum of all parts.
    pub fn total(&self) -> f64 {
        self.kinetic + self.potential + self.normal_spring + self.tangential_spring
    }
}

/// Grains, walls and their contacts, advanced in time. Knows nothing of tables or feeding.
#[derive(Clone, Debug)]
pub struct World<D: Dim> {
    /// Contact constants.
    pub params: ContactParams,
    /// Time step [sqrt(d/g)].
    pub dt: f64,
    /// Simulated time [sqrt(d/g)].
    pub t: f64,
    /// Gravitational acceleration vector [g]: -e_up, or zero.
    pub gravity: D::Vector,
    /// The grains.
    pub grains: Grains<D>,
    /// The neighbour list with the grain-grain contact histories.
    pub neighbors: NeighborList<D>,
    walls: Vec<Wall<D>>,
    wall_state: Vec<Vec<PairState<D>>>,
    work: Work<D>,
    /// Steps taken (including those a still scene skipped, see [`World::skip_still_step`]).
    pub steps: u64,
    /// Steps skipped because every mobile grain slept.
    pub skipped: u64,
    /// Who sleeps ([`crate::dem::sleep`]); also the list of grains the integrator moves.
    pub sleep: SleepState,
    /// Steps between two reorderings of the mobile grains by cell ([`World::sort_by_cell`]),
    /// done before the step whose count `steps` is a positive multiple of it; 0: never (default;
    /// the config's `sort_steps`).
    pub sort_every: u64,
    /// Steps advanced by [`World::fly`] (one grain in free flight); a diagnostic, not kept in
    /// state files.
    pub flown: u64,
    /// The step before which [`World::fly`] does not look for a free flight again.
    fly_retry: u64,
    forces_valid: bool,
    /// The first guard violation found (see the module doc).
    trip: Option<(f64, String)>,
}

/// Edge of the cells by which [`World::sort_by_cell`] orders the grains [d]: one diameter.
pub const SORT_CELL: f64 = 1.0;

/// Default neighbour-list skin [d].
pub const DEFAULT_SKIN: f64 = 0.3;

impl<D: Dim> World<D> {
    /// An empty world. `gravity` switches g on (along -e_up) or off (collision tests).
    pub fn new(params: ContactParams, dt: f64, gravity: bool) -> Self {
        World {
            params,
            dt,
            t: 0.0,
            gravity: if gravity { -D::up() } else { D::Vector::zero() },
            grains: Grains::default(),
            neighbors: NeighborList::new(DEFAULT_SKIN),
            walls: Vec::new(),
            wall_state: Vec::new(),
            work: Work::default(),
            steps: 0,
            skipped: 0,
            sleep: SleepState::default(),
            sort_every: 0,
            flown: 0,
            fly_retry: 0,
            forces_valid: false,
            trip: None,
        }
    }

    /// Adds a grain of `diameter` [d] at `x` with velocity `v`; returns its slot. A mobile grain
    /// added between steps starts with gravity as its only force, so it must not overlap others.
    pub fn add_grain(&mut self, x: D::Vector, v: D::Vector, diameter: f64, fixed: bool) -> usize {
        let i = self.grains.push(x, v, diameter, fixed);
        if !fixed {
            self.grains.f[i] = self.gravity * self.grains.m[i];
        }
        for s in &mut self.wall_state {
            s.push(PairState::default());
        }
        self.work.resize(self.grains.len());
        self.sleep.push(fixed);
        self.sleep.rebuild_moving();
        i
    }

    /// Adds a wall.
    pub fn add_wall(&mut self, wall: Wall<D>) {
        self.walls.push(wall);
        self.wall_state
            .push(vec![PairState::default(); self.grains.len()]);
        self.neighbors.narrow_allowances();
        self.work.recount_contacts();
        self.forces_valid = false;
    }

    /// The walls.
    pub fn walls(&self) -> &[Wall<D>] {
        &self.walls
    }

    /// Removes the grains with `keep[i] == false`; contact histories of the others survive.
    pub fn retain(&mut self, keep: &[bool]) {
        let map = self.grains.retain(keep);
        for states in &mut self.wall_state {
            let mut kept = vec![PairState::default(); self.grains.len()];
            for (old, new) in map.iter().enumerate() {
                if let Some(new) = *new {
                    kept[new] = states[old];
                }
            }
            *states = kept;
        }
        self.sleep.retain(keep);
        self.sleep.rebuild_moving();
        self.work.resize(self.grains.len());
        self.work.recount_contacts();
    }

    /// Replaces the grains wholesale (state files), with the grain-grain contact histories to
    /// restore at the next neighbour build; forces are re-evaluated before the next step.
    pub fn set_grains(&mut self, grains: Grains<D>, contacts: &[((u32, u32), D::Tangent)]) {
        self.grains = grains;
        self.neighbors.preload(contacts);
        for s in &mut self.wall_state {
            *s = vec![PairState::default(); self.grains.len()];
        }
        self.work.resize(self.grains.len());
        self.work.recount_contacts();
        let g = &self.grains;
        self.sleep.reset((0..g.len()).map(|i| g.is_fixed(i)));
        self.sleep.rebuild_moving();
        self.forces_valid = false;
    }

    /// Sets the sleep thresholds; turning sleeping off wakes every grain (at rest).
    pub fn set_sleep(&mut self, config: SleepConfig) {
        self.sleep.config = config;
        if !config.enabled {
            let g = &self.grains;
            for i in 0..g.len() {
                self.sleep.asleep[i] = false;
                self.sleep.still[i] = 0.0;
                self.sleep.flag[i] = if g.is_fixed(i) { 0 } else { AWAKE };
            }
            self.sleep.rebuild_moving();
        }
    }

    /// The sleep state of the grains that sleep or have started to be still (for state files).
    pub fn sleep_records(&self) -> Vec<SleepRecord> {
        self.sleep.records(&self.grains.id)
    }

    /// Restores sleep states saved by [`World::sleep_records`] (after [`World::set_grains`]).
    pub fn set_sleep_records(&mut self, records: &[SleepRecord]) {
        let slot = self.grains.slots_by_id();
        for r in records {
            if let Some(&i) = slot.get(&r.id) {
                if self.grains.is_fixed(i) {
                    continue;
                }
                self.sleep.restore(i, r);
                if r.asleep {
                    self.grains.v[i] = D::Vector::zero();
                    self.grains.w[i] = D::AngVector::zero();
                }
            }
        }
        self.sleep.rebuild_moving();
    }

    /// True when sleeping is on and every mobile grain sleeps: stepping would change nothing but
    /// the time (the caller may then use [`World::skip_still_step`]).
    pub fn is_still(&self) -> bool {
        self.sleep.enabled() && self.sleep.moving.is_empty() && self.forces_valid
    }

    /// Advances the clock by one step without computing anything (only valid when
    /// [`World::is_still`]): `t += dt` exactly as [`World::step`] does, so times stay bit-identical.
    pub fn skip_still_step(&mut self) {
        debug_assert!(self.is_still());
        self.t += self.dt;
        self.steps += 1;
        self.skipped += 1;
    }

    /// Whether the forces on the grains are those of the current state (false from a change of
    /// grains or walls until the next step).
    pub fn forces_valid(&self) -> bool {
        self.forces_valid
    }

    /// The predicted end-of-step velocities and spins the last step left: with the forces on the
    /// grains, what the next step continues from (for state files).
    pub fn predicted(&self) -> (&[D::Vector], &[D::AngVector]) {
        (&self.work.vp, &self.work.wp)
    }

    /// Continues from saved dynamics (state files), after [`World::set_grains`] and the walls,
    /// wall contacts and sleep states: the forces, torques and contact counts now on the grains
    /// are taken as those of the current state and `vp`, `wp` as the predicted velocities, and
    /// the neighbour list is built now (carrying the preloaded histories). The next step then does
    /// the same arithmetic as in the run that saved them, when that run also rebuilt its list at
    /// the save ([`World::rebuild_neighbors`]). Panics if the lengths are not the grains' (state
    /// files check them first).
    pub fn resume(&mut self, vp: &[D::Vector], wp: &[D::AngVector]) {
        let n = self.grains.len();
        assert!(
            vp.len() == n && wp.len() == n,
            "saved dynamics of another size"
        );
        self.work.resize(n);
        self.work.vp.copy_from_slice(vp);
        self.work.wp.copy_from_slice(wp);
        self.build_neighbors();
        self.forces_valid = true;
    }

    /// Reorders the mobile grains' slots by the cell of edge [`SORT_CELL`] their centres lie in
    /// (cells by height, then y, then x; grains of one cell keep their order), leaving the fixed
    /// grains in their slots, and rebuilds the neighbour list (contact histories follow the
    /// grains' ids). Grains that touch then sit in nearby slots, so the pair loop reads memory
    /// in order (LAMMPS's `atom_modify sort`). A pure relabelling: every grain keeps its state,
    /// forces and contacts; only the order of the force sums, and so their last bits, changes.
    pub fn sort_by_cell(&mut self) {
        let g = &self.grains;
        let n = g.len();
        let cell = |i: usize| -> [i64; 3] {
            let mut c = [0i64; 3];
            for (k, slot) in c.iter_mut().take(D::D).enumerate() {
                // Height first, x last.
                *slot = (D::get(g.x[i], D::D - 1 - k) / SORT_CELL).floor() as i64;
            }
            c
        };
        let mobile: Vec<usize> = (0..n).filter(|&i| !g.is_fixed(i)).collect();
        let mut sorted = mobile.clone();
        sorted.sort_by_cached_key(|&i| cell(i));
        if sorted == mobile {
            return;
        }
        let mut order: Vec<usize> = (0..n).collect();
        for (&slot, &from) in mobile.iter().zip(&sorted) {
            order[slot] = from;
        }
        self.grains.permute(&order);
        self.sleep.permute(&order);
        for states in &mut self.wall_state {
            crate::dem::grain::permute_vec(states, &order);
        }
        let w = &mut self.work;
        for v in [&mut w.vp, &mut w.dj] {
            crate::dem::grain::permute_vec(v, &order);
        }
        for v in [&mut w.wp, &mut w.dl] {
            crate::dem::grain::permute_vec(v, &order);
        }
        debug_assert!(w.onset.is_empty());
        self.build_neighbors();
    }

    /// Rebuilds the neighbour list now (carrying every contact history). The force sums do not
    /// depend on when the list was built (only touching pairs contribute, in slot order), so this
    /// changes no result; it makes the list the same as a resumed run's.
    pub fn rebuild_neighbors(&mut self) {
        self.build_neighbors();
    }

    /// Builds the neighbour list and widens the displacement allowance of grains far from
    /// everything ([`NeighborList::widen_isolated`], with the walls' plane gaps): a grain in free
    /// fall then no longer triggers a rebuild at every half skin it falls.
    fn build_neighbors(&mut self) {
        self.neighbors.build(&self.grains);
        let walls = &self.walls;
        self.neighbors.widen_isolated(&self.grains, |x, r| {
            walls
                .iter()
                .map(|w| w.distance(x).abs() - r)
                .fold(f64::INFINITY, f64::min)
        });
    }

    /// The wall contact histories, as (wall index, grain id, Psi) of touching contacts.
    pub fn wall_contacts(&self) -> Vec<(usize, u32, D::Tangent)> {
        let mut out = Vec::new();
        for (w, states) in self.wall_state.iter().enumerate() {
            for (i, s) in states.iter().enumerate() {
                if s.touching {
                    out.push((w, self.grains.id[i], s.psi));
                }
            }
        }
        out
    }

    /// Restores wall contact histories saved by [`World::wall_contacts`].
    pub fn set_wall_contacts(&mut self, contacts: &[(usize, u32, D::Tangent)]) {
        let slot = self.grains.slots_by_id();
        for &(w, id, psi) in contacts {
            if let (Some(states), Some(&i)) = (self.wall_state.get_mut(w), slot.get(&id)) {
                states[i] = PairState {
                    psi,
                    touching: true,
                };
            }
        }
        self.work.recount_contacts();
    }

    /// Evaluates the forces at the current state without advancing (dt = 0: no tangential
    /// increment, no onset impulse), so the first step starts from consistent forces. Not
    /// inlined: it runs once per restart, and its copy of [`evaluate`] need not be in the step's.
    #[inline(never)]
    fn refresh_forces(&mut self) {
        self.work.resize(self.grains.len());
        self.work.vp.copy_from_slice(&self.grains.v);
        self.work.wp.copy_from_slice(&self.grains.w);
        if self.neighbors.needs_rebuild(&self.grains) {
            self.build_neighbors();
        }
        evaluate(
            &self.params,
            0.0,
            self.gravity,
            &mut self.grains,
            &mut self.work,
            &mut self.neighbors,
            &self.walls,
            &mut self.wall_state,
            &mut self.sleep,
        );
        self.work.clear_onset();
        self.forces_valid = true;
    }

    /// Advances one time step.
    ///
    /// The step's body ([`World::advance`], with the force evaluation and the sleep update inlined
    /// into it) is compiled three times: for x86-64's baseline SSE2, for AVX and for AVX-512, and
    /// the widest the CPU has runs ([`Isa::best`], detected at run time). AVX's three-operand
    /// instructions save the register copies of SSE2's two-operand ones (about a tenth of the
    /// step's instructions); AVX-512's 32 vector registers and mask registers save spills and
    /// blends. No multiply and add is fused (Rust never contracts them), so every copy does the
    /// same IEEE operations and gives the same bits on every x86-64 machine ([`crate::dem::isa`]).
    pub fn step(&mut self) {
        self.step_in(Isa::best());
    }

    /// [`World::step`] through the copy compiled for `isa`, whatever else the CPU has (panics if
    /// it has not got `isa`): the same step, for checking that all copies give the same bits
    /// (`tests/step_copies.rs`).
    pub fn step_in(&mut self, isa: Isa) {
        isa.assert_available();
        match isa {
            Isa::Baseline => self.advance(),
            // SAFETY: the CPU has the instruction set (asserted just above), the only requirement
            // of each copy.
            #[cfg(target_arch = "x86_64")]
            Isa::Avx => unsafe { self.step_avx() },
            #[cfg(target_arch = "x86_64")]
            Isa::Avx512 => unsafe { self.step_avx512() },
            #[cfg(not(target_arch = "x86_64"))]
            _ => unreachable!("{isa:?} is x86-64's"),
        }
    }

    /// [`World::advance`] compiled for AVX (see [`World::step`]).
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx")]
    fn step_avx(&mut self) {
        self.advance();
    }

    /// [`World::advance`] compiled for AVX-512 F, DQ and VL (see [`World::step`]).
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx,avx2,avx512f,avx512dq,avx512vl")]
    fn step_avx512(&mut self) {
        self.advance();
    }

    /// One step: forces made valid if they are not (after a restart), then drift, neighbour
    /// list, forces, kick, sleep. Inlined into both copies of [`World::step`].
    #[inline(always)]
    fn advance(&mut self) {
        if !self.forces_valid {
            self.refresh_forces();
        }
        if self.sort_due() {
            self.sort_by_cell();
        }
        self.seed_fixed_velocities();
        let dt = self.dt;
        let h = 0.5 * dt;
        let g = &mut self.grains;
        let n = g.len();
        let moving = &self.sleep.moving[..];
        // Drift the moving grains, and find the
        // largest displacement since the neighbour build on the way. Plain slices, so that the
        // compiler keeps their pointers in registers.
        let (x, v, w, f, tau) = (
            &mut g.x[..n],
            &mut g.v[..n],
            &mut g.w[..n],
            &g.f[..n],
            &g.tau[..n],
        );
        let (inv_m, inv_i) = (&g.inv_m[..n], &g.inv_i[..n]);
        let (vp, wp) = (&mut self.work.vp[..n], &mut self.work.wp[..n]);
        let x0 = self.neighbors.x_at_build();
        let track = x0.len() == n;
        let allow2 = self.neighbors.allow2();
        let mut moved_out = false;
        for &i in moving {
            let i = i as usize;
            let (v_half, vpi) = half_kick(h, v[i], f[i] * inv_m[i]);
            let xi = x[i] + v_half * dt;
            x[i] = xi;
            v[i] = v_half;
            vp[i] = vpi;
            let (w_half, wpi) = half_kick(h, w[i], tau[i] * inv_i[i]);
            w[i] = w_half;
            wp[i] = wpi;
            if track {
                moved_out |= (xi - x0[i]).norm2() > allow2[i];
            }
        }
        if !track || self.neighbors.builds == 0 || moved_out {
            self.build_neighbors();
        }
        evaluate(
            &self.params,
            dt,
            self.gravity,
            &mut self.grains,
            &mut self.work,
            &mut self.neighbors,
            &self.walls,
            &mut self.wall_state,
            &mut self.sleep,
        );
        let g = &mut self.grains;
        let work = &mut self.work;
        let (v, w, f, tau) = (&mut g.v[..n], &mut g.w[..n], &g.f[..n], &g.tau[..n]);
        let (inv_m, inv_i) = (&g.inv_m[..n], &g.inv_i[..n]);
        let (dj, dl) = (&work.dj[..n], &work.dl[..n]);
        for &i in &self.sleep.moving {
            let i = i as usize;
            v[i] = closing_kick(h, v[i], f[i], dj[i], inv_m[i]);
            w[i] = closing_kick(h, w[i], tau[i], dl[i], inv_i[i]);
        }
        work.clear_onset();
        if self.sleep.enabled() {
            sleep::update(
                &mut self.sleep,
                g,
                &mut work.vp,
                &mut work.wp,
                dt,
                self.steps,
            );
        }
        self.t += dt;
        self.steps += 1;
        if self.steps.is_multiple_of(GUARD_STEPS) && self.trip.is_none() {
            self.trip = self.guard_scan();
        }
    }

    /// Whether the step about to be taken starts by sorting the grains ([`World::sort_every`]).
    #[inline(always)]
    fn sort_due(&self) -> bool {
        self.sort_every > 0 && self.steps > 0 && self.steps.is_multiple_of(self.sort_every)
    }

    /// Fixed grains are seen by their contacts with their own (usually zero, possibly prescribed)
    /// velocities; sleeping ones keep vp = wp = 0.
    #[inline(always)]
    fn seed_fixed_velocities(&mut self) {
        for &i in &self.sleep.fixed {
            let i = i as usize;
            self.work.vp[i] = self.grains.v[i];
            self.work.wp[i] = self.grains.w[i];
        }
    }

    /// Advances by at most `max` steps a world in free flight: one grain awake (every other
    /// asleep or fixed, no boundary sleeper; the neighbour list and the contact counts those of
    /// the grains as they are), touching nothing and with more than
    /// [`FLIGHT_MARGIN`] between it and every other grain and wall, as a fed grain falling onto a
    /// sleeping pile. Each step does for that grain exactly the arithmetic of a full step (half
    /// kick, drift, its weight as the evaluation would set it, closing kick, its still time), so
    /// the result is the same to the bit; what it leaves out are the passes over every grain
    /// and pair, which would find nothing to do. It stops before the grain's path would use up
    /// its clearance, before a step that the full step must take (one that sorts the grains,
    /// ends on a guard scan, or ends on a freeze check) and before a step at whose start
    /// `stop(t)` holds (the caller's own events, a feed). Returns the steps taken: 0 when the
    /// world is not in free flight (when for want of clearance, it waits [`FLIGHT_RETRY_STEPS`]
    /// before looking again).
    pub fn fly(&mut self, max: u64, stop: impl Fn(f64) -> bool) -> u64 {
        if max == 0
            || !self.forces_valid
            || self.sleep.moving.len() != 1
            || self.steps < self.fly_retry
        {
            return 0;
        }
        let i = self.sleep.moving[0] as usize;
        let g = &self.grains;
        if self.neighbors.x_at_build().len() != g.len()
            || !self.work.counts_current(&self.neighbors)
        {
            // Grains were added or removed since the list was built, or the contacts are to be
            // counted afresh: the next full step does both (and the counts are part of the state).
            return 0;
        }
        let cfg = self.sleep.config;
        let weight = self.gravity * g.m[i];
        if g.n_contacts[i] != 0
            || (cfg.enabled
                && sleep::balanced::<D>(&cfg, g.m[i], g.r[i], weight, D::AngVector::zero()))
        {
            // Touching something, or its weight alone is below the force threshold (it could
            // fall asleep in flight).
            return 0;
        }
        if self.sleep.flag.iter().any(|&f| f & BOUNDARY != 0) {
            // A boundary sleeper (it touched a grain awake at the last evaluation, which has
            // since fallen asleep): the next full step evaluates its contacts, may wake it, and
            // clears its flag (nothing awake touches it), so look again at the next step.
            return 0;
        }
        let reach = match self.clearance(i) {
            Some(c) if c > FLIGHT_MARGIN => c - FLIGHT_MARGIN,
            _ => {
                self.fly_retry = self.steps + FLIGHT_RETRY_STEPS;
                return 0;
            }
        };
        let (dt, h) = (self.dt, 0.5 * self.dt);
        let freezing = cfg.enabled && cfg.freeze.enabled;
        let x0 = g.x[i];
        let mut k = 0;
        while k < max {
            let s = self.steps;
            if self.sort_due()
                || (s + 1).is_multiple_of(GUARD_STEPS)
                || (freezing && sleep::freeze_check_due(&cfg, dt, s))
                || stop(self.t)
            {
                break;
            }
            let g = &mut self.grains;
            let (v_half, vpi) = half_kick(h, g.v[i], g.f[i] * g.inv_m[i]);
            let xi = g.x[i] + v_half * dt;
            if (xi - x0).norm2() >= reach * reach {
                break;
            }
            let (w_half, wpi) = half_kick(h, g.w[i], g.tau[i] * g.inv_i[i]);
            if k == 0 {
                // The first step's evaluation resets every force (a sleeper's may still hold a
                // contact it had as a boundary sleeper); later ones find them reset.
                self.seed_fixed_velocities();
                let g = &mut self.grains;
                reset_forces::<D>(self.gravity, &g.m, &g.inv_m, &mut g.f, &mut g.tau);
            }
            let g = &mut self.grains;
            let work = &mut self.work;
            g.x[i] = xi;
            work.vp[i] = vpi;
            work.wp[i] = wpi;
            g.v[i] = closing_kick(h, v_half, g.f[i], work.dj[i], g.inv_m[i]);
            g.w[i] = closing_kick(h, w_half, g.tau[i], work.dl[i], g.inv_i[i]);
            if cfg.enabled {
                // Not still: its weight alone exceeds the force threshold (checked above).
                self.sleep.still[i] = 0.0;
            }
            self.t += dt;
            self.steps += 1;
            k += 1;
        }
        self.flown += k;
        k
    }

    /// The gap [d] between grain `i`'s surface and the nearest other grain's or wall's (a wall
    /// taken as its whole plane); None if there is nothing else.
    fn clearance(&self, i: usize) -> Option<f64> {
        let g = &self.grains;
        let xi = g.x[i];
        let mut gap = f64::INFINITY;
        for j in 0..g.len() {
            if j != i {
                gap = gap.min((g.x[j] - xi).norm() - g.r[j]);
            }
        }
        for wall in &self.walls {
            gap = gap.min(wall.distance(xi).abs());
        }
        let gap = gap - g.r[i];
        gap.is_finite().then_some(gap)
    }

    /// Fails if any position or velocity has become non-finite (an unresolved collision).
    pub fn check_finite(&self) -> Result<(), DemError> {
        match self.non_finite() {
            Some(message) => Err(DemError::Unstable { t: self.t, message }),
            None => Ok(()),
        }
    }

    /// The run-time guards (see the module doc): fails with the first violation found by a scan
    /// inside [`World::step`] or by a scan now.
    pub fn check_guards(&self) -> Result<(), DemError> {
        match self.trip.clone().or_else(|| self.guard_scan()) {
            Some((t, message)) => Err(DemError::Unstable { t, message }),
            None => Ok(()),
        }
    }

    /// The dt that resolves collisions at relative speed `speed` [sqrt(g d)] of grains of radius
    /// `r` [d]: the default t_c / 50, and, when dt is already within the stability limit, at
    /// most 2% of the radius travelled per step.
    fn resolving_dt(&self, r: f64, speed: f64) -> f64 {
        let by_tc = default_dt(&self.params, D_MIN);
        let limit = MAX_DT_FRACTION * shortest_collision_time(&self.params, D_MIN);
        if self.dt > limit || !(speed.is_finite() && speed > 0.0) {
            by_tc
        } else {
            by_tc.min(0.02 * r / speed)
        }
    }

    #[inline(never)]
    fn non_finite(&self) -> Option<String> {
        let g = &self.grains;
        let bad = (0..g.len()).find(|&i| {
            !(g.x[i].norm2().is_finite()
                && g.v[i].norm2().is_finite()
                && g.w[i].norm2().is_finite())
        })?;
        Some(format!(
            "grain {} has a non-finite (or overflowing) position, velocity or spin at step {} \
             (x = {:?}, v = {:?}); dt = {:.4e}: a dt <= {:.4e} (t_c/{STEPS_PER_COLLISION}) \
             would resolve the collisions",
            g.id[bad],
            self.steps,
            g.x[bad],
            g.v[bad],
            self.dt,
            default_dt(&self.params, D_MIN),
        ))
    }

    /// Whether a touching pair may overlap more than [`MAX_OVERLAP_FRACTION`] of its smaller
    /// radius: the test `|x_j - x_i|^2 < (r_i + r_j - 0.9 limit r_min)^2`, with no square root or
    /// division per pair, in list order. Its margin (a tenth of the limit, ~5% of a radius) is far
    /// above any rounding, so it holds for every pair the exact scan reports; [`World::guard_scan`]
    /// makes that scan, which finds the deepest pair, only when it holds (nearly never).
    fn pairs_near_limit(&self) -> bool {
        let (g, nl) = (&self.grains, &self.neighbors);
        let loose = 0.9 * MAX_OVERLAP_FRACTION;
        (0..g.len()).any(|i| {
            let row = nl.start[i] as usize..nl.start[i + 1] as usize;
            nl.partner[row.clone()]
                .iter()
                .zip(&nl.state[row])
                .any(|(&j, state)| {
                    let j = j as usize;
                    let reach = g.r[i] + g.r[j] - loose * g.r[i].min(g.r[j]);
                    state.touching && (g.x[j] - g.x[i]).norm2() < reach * reach
                })
        })
    }

    /// One guard pass: non-finite values, then the deepest grain-grain and grain-wall overlap
    /// against [`MAX_OVERLAP_FRACTION`]. Returns the time and diagnostic of a violation.
    #[inline(never)]
    fn guard_scan(&self) -> Option<(f64, String)> {
        if let Some(message) = self.non_finite() {
            return Some((self.t, message));
        }
        let g = &self.grains;
        let n = g.len();
        let nl = &self.neighbors;
        // (fraction, overlap, slot i, slot j or None for a wall)
        let mut worst: (f64, f64, usize, Option<usize>) = (0.0, 0.0, 0, None);
        // The list indexes slots as of its build; after a removal (fewer grains) it is stale until
        // the next step rebuilds it, and the scan inside that step covers the pairs.
        if nl.start.len() == n + 1 && nl.x_at_build().len() == n && self.pairs_near_limit() {
            for i in 0..n {
                for k in nl.row_in_order(i) {
                    if !nl.state[k].touching {
                        continue;
                    }
                    let j = nl.partner[k] as usize;
                    let overlap = g.r[i] + g.r[j] - (g.x[j] - g.x[i]).norm();
                    let frac = overlap / g.r[i].min(g.r[j]);
                    if frac > worst.0 {
                        worst = (frac, overlap, i, Some(j));
                    }
                }
            }
        }
        for wall in &self.walls {
            for i in 0..n {
                if g.is_fixed(i) {
                    continue;
                }
                if let Some(overlap) = wall.overlap(g.x[i], g.r[i]) {
                    let frac = overlap / g.r[i];
                    if frac > worst.0 {
                        worst = (frac, overlap, i, None);
                    }
                }
            }
        }
        let (frac, overlap, i, j) = worst;
        if frac <= MAX_OVERLAP_FRACTION {
            return None;
        }
        let pct = 100.0 * frac;
        let limit = 100.0 * MAX_OVERLAP_FRACTION;
        let dt = self.dt;
        let (what, r, speed, detail) = match j {
            Some(j) => {
                let rel = (g.v[i] - g.v[j]).norm();
                let (fast, v) = if g.v[i].norm() >= g.v[j].norm() {
                    (g.id[i], g.v[i].norm())
                } else {
                    (g.id[j], g.v[j].norm())
                };
                (
                    format!("grains {} and {}", g.id[i], g.id[j]),
                    g.r[i].min(g.r[j]),
                    rel,
                    format!("relative speed {rel:.4} sqrt(g d), grain {fast} at {v:.4} sqrt(g d)"),
                )
            }
            None => {
                let v = g.v[i].norm();
                (
                    format!("grain {} and a wall", g.id[i]),
                    g.r[i],
                    v,
                    format!("speed {v:.4} sqrt(g d)"),
                )
            }
        };
        let resolving = self.resolving_dt(r, speed);
        let remedy = if dt > resolving {
            format!(
                "a dt <= {resolving:.4e} would resolve it (t_c/{STEPS_PER_COLLISION}, and at most \
                 2% of the radius per step at this speed)"
            )
        } else {
            format!(
                "this dt already resolves collisions at this speed (a dt <= {resolving:.4e} \
                 does): the impact is too fast for the contact stiffness k_n = {} (lower the \
                 release height H or raise k_n)",
                self.params.k_n
            )
        };
        let message = format!(
            "{what} overlap by {overlap:.4} d = {pct:.0}% of the radius {r:.3} d (limit \
             {limit:.0}%) at step {}; {detail}; dt = {dt:.4e}: {remedy}",
            self.steps
        );
        Some((self.t, message))
    }

    /// The world's energy [m g d], computed from the current state.
    pub fn energy(&self) -> Energy {
        let g = &self.grains;
        let p = &self.params;
        let mut e = Energy::default();
        for i in 0..g.len() {
            if g.is_fixed(i) {
                continue;
            }
            e.kinetic += g.kinetic_energy(i);
            e.potential -= g.m[i] * self.gravity.dot(g.x[i]);
        }
        let nl = &self.neighbors;
        for i in 0..nl.start.len().saturating_sub(1).min(g.len()) {
            for k in nl.row_in_order(i) {
                let j = nl.partner[k] as usize;
                let overlap = g.r[i] + g.r[j] - (g.x[j] - g.x[i]).norm();
                if overlap > 0.0 {
                    e.normal_spring += 0.5 * p.k_n * overlap * overlap;
                    e.tangential_spring += 0.5 * p.k_t * D::tangent_norm2(nl.state[k].psi);
                }
            }
        }
        for (w, wall) in self.walls.iter().enumerate() {
            for i in 0..g.len() {
                if let Some(overlap) = wall.overlap(g.x[i], g.r[i]) {
                    e.normal_spring += 0.5 * p.k_n * overlap * overlap;
                    e.tangential_spring +=
                        0.5 * p.k_t * D::tangent_norm2(self.wall_state[w][i].psi);
                }
            }
        }
        e
    }
}
