//! Force evaluation: applies the contact law to every listed pair and every wall contact,
//! accumulating forces and torques per grain.
//!
//! Velocities entering the dashpots and the slip are the integrator's predicted end-of-step values
//! (see [`crate::dem::integrate`]). A contact that begins inside a step gets an impulse correction:
//! velocity Verlet integrates its force with the trapezoid rule over the whole step, as if the
//! force at the step's start were zero and the contact had lasted `dt`, which is wrong by
//! `O(eta_n v dt)` because the dashpot force jumps from 0 to `-eta_n v_n` at touching. The onset is
//! placed at `tau = X / v_n` before the step's end (linear approach), and the difference between
//! the trapezoid over `[t_end - tau, t_end]`, from the onset force (the law at X = 0) to the end
//! force, and what Verlet applies is added as an impulse to both grains (equal and opposite, so
//! momentum is conserved). This makes the restitution second order in dt instead of first. (Also shifting the positions
//! by the displacement the onset force would have caused was tried and measured worse: the
//! worst case over onset phases rose from 0.17% to 0.31% for two free 2D grains at t_c/40.)
//!
//! The pairs are done in one pass in list order: it finds the contacts and computes each one's
//! force (a new contact at once, with its onset correction; the steady ones, touching since the
//! last step, in the dimension's [`SteadyBatch`], which evaluates many at once in SIMD lanes,
//! [`crate::dem::lanes`]). Every contact goes through the batch, a new one with its force given,
//! and the batch adds the forces to the grains in the order they were queued, so that every sum
//! is the one a single pass over slot-ordered rows would make, bit for bit. The exception is a row
//! that the list keeps out of slot order (the 3D list orders a row's touching pairs first, see
//! [`NeighborList`]; a row with a contact in both of its runs is merged back into slot order, as
//! are the onset corrections): it is *held*, its forces kept per contact and summed at the row's
//! end ([`SteadyBatch`]). The walls come after the pairs, one at a time and grains in slot order;
//! their steady contacts go through the same batch ([`SteadyBatch::push_wall`]).
//! This module knows the contact law's interface, not the integrator's or the neighbour search's
//! insides.

use super::contact::{normal_force, ContactParams};
use super::dim::{Dim, Linear};
use super::grain::Grains;
use super::lanes::{Queue, LANES_BATCH};
use super::neighbor::{merged_runs, NeighborList, PairState};
use super::sleep::{SleepState, AWAKE};
use super::wall::Wall;

/// Scratch arrays the evaluation writes besides the grains' forces.
#[derive(Clone, Debug, Default)]
pub struct Work<D: Dim> {
    /// Predicted velocities at the step's end [sqrt(g d)].
    pub vp: Vec<D::Vector>,
    /// Predicted angular velocities at the step's end [sqrt(g/d)].
    pub wp: Vec<D::AngVector>,
    /// Onset impulse corrections [m sqrt(g d)].
    pub dj: Vec<D::Vector>,
    /// Onset angular impulse corrections [m d sqrt(g d)].
    pub dl: Vec<D::AngVector>,

    /// Slots that received an onset correction this step.
    pub onset: Vec<u32>,

    /// The grains (i, j) of the pairs in contact this step, by their index among the contacts,
    /// written for the contacts of held rows only (the array is kept as long as the list, so that
    /// the pair pass stores without growing it).
    contacts: Vec<(u32, u32)>,
    /// This step's new contacts' onset corrections, in list order; added to `dj`, `dl` in partner
    /// slot order after the pair pass.
    onsets: Vec<PairOnset<D>>,
    /// Per contact (same order): the force on i [m g] and n x F_t [m g], written for new
    /// contacts (read back by the batch) and the contacts of held rows (summed from here).
    pair_out: PairOut<D>,
    /// The dimension's batch of steady contacts (see [`SteadyBatch`]).
    steady: D::Steady,
    /// Per wall, the grains that may touch it until the next neighbour build, ascending (see
    /// [`near_walls`]); made when the contacts are counted afresh (`counted`).
    wall_near: Vec<Vec<u32>>,
    /// The neighbour list generation ([`NeighborList::generation`]) whose touching flags
    /// `grains.n_contacts` counts (`None`: not counted yet, or the grains, walls or wall contacts
    /// changed): the counts are kept up to date by each evaluation's changes of touching, and
    /// counted afresh after a build or preload, when `wall_near` is made afresh too.
    counted: Option<u64>,
}

impl<D: Dim> Work<D> {
    /// Sizes the arrays for `n` grains.
    pub fn resize(&mut self, n: usize) {
        self.vp.resize(n, D::Vector::zero());
        self.wp.resize(n, D::AngVector::zero());
        self.dj.resize(n, D::Vector::zero());
        self.dl.resize(n, D::AngVector::zero());
    }

    /// Has the next evaluation count every grain's contacts afresh and list the grains near each
    /// wall afresh (after grains, walls or wall contacts were changed other than by an
    /// evaluation).
    pub fn recount_contacts(&mut self) {
        self.counted = None;
    }

    /// Whether `grains.n_contacts` counts the touching flags of the list `nl` as it is now (else
    /// the next evaluation counts them afresh).
    pub fn counts_current(&self, nl: &NeighborList<D>) -> bool {
        self.counted == Some(nl.generation())
    }

    /// Forgets the onset corrections (after the integrator applied them).
    pub fn clear_onset(&mut self) {
        for &i in &self.onset {
            self.dj[i as usize] = D::Vector::zero();
            self.dl[i as usize] = D::AngVector::zero();
        }
        self.onset.clear();
    }
}

/// A new grain-grain contact's onset corrections, as the pair pass found them.
#[derive(Clone, Copy, Debug)]
struct PairOnset<D: Dim> {
    /// The grains' slots.
    i: u32,
    j: u32,
    /// The pair's index in the neighbour list.
    k: u32,
    /// Impulse on i [m sqrt(g d)] (on j: its negative).
    dj: D::Vector,
    /// Angular impulse per unit lever arm [m sqrt(g d)] (times r_i on i, r_j on j).
    dl: D::AngVector,
}

/// The force on grain i of the pairs in contact this step, by their index among the contacts (in
/// list order); written for new contacts and the contacts of held rows only (see
/// [`SteadyBatch`]).
#[derive(Clone, Debug, Default)]
pub struct PairOut<D: Dim> {
    /// Force on i [m g] (on j: its negative).
    pub force: Vec<D::Vector>,
    /// The torque per unit lever arm n x F_t [m g] (times r_i on i, r_j on j).
    pub n_cross_ft: Vec<D::AngVector>,
}

/// One touching contact that was touching at the last evaluation too (a steady contact: no onset
/// correction), as the pair pass found it. A batch evaluates it with [`steady_contact`]'s
/// arithmetic.
#[derive(Clone, Copy, Debug)]
pub struct SteadyPair<D: Dim> {
    /// The pair's index in the neighbour list (where its history is).
    pub k: usize,
    /// Its index among this step's contacts (where its force goes in [`PairOut`] if its row is
    /// held).
    pub c: usize,
    /// The grains' slots (i < j), whose force sums get its force.
    pub i: usize,
    pub j: usize,
    /// x_j - x_i [d].
    pub d: D::Vector,
    /// |x_j - x_i|^2 [d^2], as the touching test computed it.
    pub dist2: f64,
    /// Radii [d].
    pub ri: f64,
    pub rj: f64,
    /// Predicted velocities [sqrt(g d)].
    pub vpi: D::Vector,
    pub vpj: D::Vector,
    /// Predicted angular velocities [sqrt(g/d)].
    pub wpi: D::AngVector,
    pub wpj: D::AngVector,
}

/// One touching contact of a grain with a wall that was touching at the last evaluation too, as
/// the wall pass found it: what [`contact`] takes for a wall (the wall as an infinitely heavy,
/// fixed grain). A batch evaluates it with [`steady_wall_contact`]'s arithmetic.
#[derive(Clone, Copy, Debug)]
pub struct WallPair<D: Dim> {
    /// The grain's slot (where its history with this wall is, and whose sums get its force).
    pub k: usize,
    /// The unit normal from the grain to the wall.
    pub n: D::Vector,
    /// The overlap X [d] (> 0).
    pub overlap: f64,
    /// The slip velocity of the grain's contact point [sqrt(g d)] (the wall is at rest).
    pub v_rel: D::Vector,
    /// The grain's predicted angular velocity [sqrt(g/d)] (the spin sum: the wall has none).
    pub spin: D::AngVector,
}

/// A steady wall contact's force on the grain and n x F_t: the reference every
/// [`SteadyBatch::push_wall`] must equal bit for bit.
#[inline(always)]
pub fn steady_wall_contact<D: Dim>(
    p: &ContactParams,
    dt: f64,
    wall: &WallPair<D>,
    state: &mut PairState<D>,
) -> SteadyOut<D> {
    debug_assert!(state.touching);
    contact(p, dt, wall.n, wall.overlap, wall.v_rel, wall.spin, state).steady()
}

/// Where a batch puts the forces it evaluated: the grains' sums, and the per-contact outputs of
/// held rows (where it also finds the forces of contacts queued as evaluated,
/// [`SteadyBatch::push_evaluated`]).
pub struct Sums<'a, D: Dim> {
    /// Each grain's force [m g].
    pub f: &'a mut [D::Vector],
    /// Each grain's torque [m g d].
    pub tau: &'a mut [D::AngVector],
    /// Radii [d]: the lever arms of n x F_t.
    pub r: &'a [f64],
    /// Per-contact forces, at the contacts' indices.
    pub out: &'a mut PairOut<D>,
}

/// How a dimension evaluates its steady contacts: queued and evaluated many at once
/// ([`crate::dem::lanes`]: [`crate::dem::lanes::Lanes2d`], [`crate::dem::lanes::Lanes3d`]). Every
/// contact gets exactly the IEEE operations of [`steady_contact`] (a wall contact, of
/// [`steady_wall_contact`]), so the forces are the same bits as evaluating them one by one.
///
/// A flush adds the forces of the queued pairs to `sums` in the order they were pushed: for each
/// pair, F to `f[i]`, (n x F_t) r_i to `tau[i]`, -F to `f[j]`, (n x F_t) r_j to `tau[j]`, the
/// additions a single pass over the pairs in that order makes. Pairs of a *held* row
/// ([`Queue::hold`]: those queued from a mark on, until [`Queue::release`]) are instead written
/// to `sums.out` at `pair.c`, for the caller to sum. A wall contact's force goes to its grain,
/// `f[k]` and `tau[k]` (a grain has one contact per wall, so their order does not matter).
pub trait SteadyBatch<D: Dim>: Clone + std::fmt::Debug + Default + Send + Sync {
    /// Takes one steady contact, evaluated now or at the next [`SteadyBatch::flush`], which
    /// writes its new history into `states[pair.k]` and its force into `sums`. Its history is read
    /// now: `states[pair.k]` must not change until then.
    fn push(
        &mut self,
        p: &ContactParams,
        dt: f64,
        pair: SteadyPair<D>,
        states: &mut [PairState<D>],
        sums: &mut Sums<D>,
    );
    /// Takes a pair evaluated by the caller (a new contact), `ids` = (k, c, i, j) as in
    /// [`SteadyPair`], whose force is in `sums.out` at `c` and new history in `states[k]`, so
    /// that its force is summed in its place among the queued pairs'.
    fn push_evaluated(
        &mut self,
        p: &ContactParams,
        dt: f64,
        ids: (usize, usize, usize, usize),
        states: &mut [PairState<D>],
        sums: &mut Sums<D>,
    );
    /// Takes one steady wall contact, as [`SteadyBatch::push`] takes a pair (its history is
    /// `states[wall.k]`, its force goes to grain `wall.k`). The default evaluates it at once
    /// with [`steady_wall_contact`]. A batch writes every queued history into the `states` of the
    /// flush that runs it, so flush before the table changes: between pairs and walls (a batch
    /// may panic there) and between one wall and the next (nothing can tell those apart).
    #[inline(always)]
    fn push_wall(
        &mut self,
        p: &ContactParams,
        dt: f64,
        wall: WallPair<D>,
        states: &mut [PairState<D>],
        sums: &mut Sums<D>,
    ) {
        let o = steady_wall_contact(p, dt, &wall, &mut states[wall.k]);
        sums.f[wall.k] += o.force;
        sums.tau[wall.k] += o.n_cross_ft * sums.r[wall.k];
    }
    /// Forgets every queued contact without evaluating it (what an evaluation that stopped
    /// half-way, by a panic, may have left), and any hold.
    fn clear(&mut self);
    /// Evaluates every queued contact and puts its force in place.
    fn flush(
        &mut self,
        p: &ContactParams,
        dt: f64,
        states: &mut [PairState<D>],
        sums: &mut Sums<D>,
    );
    /// The batch's bookkeeping of the queued contacts (for marks and holds).
    fn queue(&self) -> &Queue;
    fn queue_mut(&mut self) -> &mut Queue;
}

/// The contact of a listed pair (i, j) from what the pair pass found: the unit normal, the slip
/// velocity of i's contact point relative to j's and the law ([`contact`]).
#[inline(always)]
fn pair_contact<D: Dim>(
    p: &ContactParams,
    dt: f64,
    pair: &SteadyPair<D>,
    state: &mut PairState<D>,
) -> ContactOut<D> {
    let dist = pair.dist2.sqrt();
    let nrm = pair.d * (1.0 / dist);
    let v_rel = (pair.vpi + D::spin_velocity(pair.wpi, nrm * pair.ri))
        - (pair.vpj + D::spin_velocity(pair.wpj, nrm * (-pair.rj)));
    contact(
        p,
        dt,
        nrm,
        (pair.ri + pair.rj) - dist,
        v_rel,
        pair.wpi + pair.wpj,
        state,
    )
}

/// A steady contact's force on i and n x F_t: the reference every [`SteadyBatch`] must equal bit
/// for bit.
#[inline(always)]
pub fn steady_contact<D: Dim>(
    p: &ContactParams,
    dt: f64,
    pair: &SteadyPair<D>,
    state: &mut PairState<D>,
) -> SteadyOut<D> {
    debug_assert!(state.touching);
    pair_contact(p, dt, pair, state).steady()
}

/// What a steady contact exerts on grain i.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SteadyOut<D: Dim> {
    /// Force [m g].
    pub force: D::Vector,
    /// n x F_t [m g].
    pub n_cross_ft: D::AngVector,
}

/// The corrections for a contact that began inside the step (see the module doc).
#[derive(Clone, Copy, Debug)]
struct Onset<D: Dim> {
    /// Impulse [m sqrt(g d)].
    dj: D::Vector,
    /// Angular impulse per unit lever arm [m sqrt(g d)].
    dl: D::AngVector,
}

/// What one contact exerts on grain i: force, the torque per unit lever arm `n x F_t`, and, for a
/// contact that began in this step, the onset corrections.
struct ContactOut<D: Dim> {
    force: D::Vector,
    n_cross_ft: D::AngVector,
    onset: Option<Onset<D>>,
}

impl<D: Dim> ContactOut<D> {
    /// What a steady contact (no onset correction) returns.
    #[inline(always)]
    fn steady(self) -> SteadyOut<D> {
        SteadyOut {
            force: self.force,
            n_cross_ft: self.n_cross_ft,
        }
    }
}

/// One contact between i and j (j may be a wall: zero velocity, infinite mass). `n` is the unit
/// normal from i to j, `overlap` > 0, `v_rel` the slip velocity of i's contact point relative to
/// j's, `spin_sum` the sum of the two spins (all computed by the caller).
#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn contact<D: Dim>(
    p: &ContactParams,
    dt: f64,
    n: D::Vector,
    overlap: f64,
    v_rel: D::Vector,
    spin_sum: D::AngVector,
    state: &mut PairState<D>,
) -> ContactOut<D> {
    let v_n = v_rel.dot(n);
    let v_t = v_rel - n * v_n;
    let was_touching = state.touching;
    if !was_touching {
        state.psi = D::Tangent::default();
        state.touching = true;
    }
    let f_n = normal_force(p, overlap, v_n);
    let f_t = D::tangential(p, &mut state.psi, n, v_t, spin_sum, dt, f_n.abs());
    let force = n * f_n + f_t;
    let n_cross_ft = D::torque(n, f_t);
    let onset = if was_touching {
        None
    } else {
        let tau = if v_n > 0.0 && overlap < v_n * dt {
            overlap / v_n
        } else {
            dt
        };
        let f_n0 = normal_force(p, 0.0, v_n);
        let mut psi0 = D::Tangent::default();
        let f_t0 = D::tangential(p, &mut psi0, n, v_t, spin_sum, 0.0, f_n0.abs());
        let force0 = n * f_n0 + f_t0;
        // Force linear from force0 at onset to force at the step's end, over tau: the impulse
        // is the trapezoid.
        Some(Onset {
            dj: ((force0 + force) * tau - force * dt) * 0.5,
            dl: ((D::torque(n, f_t0) + n_cross_ft) * tau - n_cross_ft * dt) * 0.5,
        })
    };
    ContactOut {
        force,
        n_cross_ft,
        onset,
    }
}

/// Evaluates all forces and torques for the current positions and predicted velocities: gravity
/// `gravity` [g] on every mobile grain, every listed pair, every wall contact. Fills `grains.f`,
/// `grains.tau`, `grains.n_contacts`, and the onset corrections in `work`.
///
/// `grains.n_contacts` is each grain's number of listed pairs and walls whose touching flag is
/// set after the evaluation (a pair of plain sleepers keeps its flag: it still counts). It is not
/// counted afresh at every step (that loop over every pair made a mostly sleeping pile's steps
/// cost O(N)): after a neighbour build (or [`Work::recount_contacts`]) it is counted from the
/// flags, and otherwise each flag the evaluation sets or clears adds or removes one, which gives
/// the same counts.
///
/// With sleeping on (see [`crate::dem::sleep`]), a pair is evaluated only if one of its grains is
/// awake or a boundary sleeper (`sleep.flag`); a skipped pair keeps its history and, if it was
/// touching, still counts as a contact. Contacts with awake grains that begin or end mark the
/// sleeper in `sleep.wake`; touching one marks it in `sleep.touches_awake`.
///
/// Always inlined, so that the caller's instruction set applies (the integrator's step is
/// compiled for SSE2 and for AVX, see [`crate::dem::integrate::World::step`]).
#[inline(always)]
#[allow(clippy::too_many_arguments)]
pub fn evaluate<D: Dim>(
    p: &ContactParams,
    dt: f64,
    gravity: D::Vector,
    grains: &mut Grains<D>,
    work: &mut Work<D>,
    nl: &mut NeighborList<D>,
    walls: &[Wall<D>],
    wall_state: &mut [Vec<PairState<D>>],
    sleep: &mut SleepState,
) {
    if sleep.sleeper_free() && !sleep.sleeper_tests_always {
        evaluate_in::<D, false>(p, dt, gravity, grains, work, nl, walls, wall_state, sleep);
    } else {
        evaluate_in::<D, true>(p, dt, gravity, grains, work, nl, walls, wall_state, sleep);
    }
}

/// [`evaluate`] for a scene that may have sleepers (`SLEEPERS`), or for one where sleeping is
/// off and every mobile grain is awake (`!SLEEPERS`): there no listed pair has two grains of flag
/// 0 (a pair of fixed grains is not listed), so the tests for sleepers are compiled out.
#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn evaluate_in<D: Dim, const SLEEPERS: bool>(
    p: &ContactParams,
    dt: f64,
    gravity: D::Vector,
    grains: &mut Grains<D>,
    work: &mut Work<D>,
    nl: &mut NeighborList<D>,
    walls: &[Wall<D>],
    wall_state: &mut [Vec<PairState<D>>],
    sleep: &mut SleepState,
) {
    let n = grains.len();
    debug_assert!(work.onset.is_empty(), "onset corrections not consumed");
    assert!(nl.start.len() == n + 1 && sleep.flag.len() == n && work.vp.len() == n);
    // Plain slices throughout, so that the compiler keeps their pointers in registers.
    let (x, r, m, inv_m) = (
        &grains.x[..n],
        &grains.r[..n],
        &grains.m[..n],
        &grains.inv_m[..n],
    );
    let (f, tau, nc) = (
        &mut grains.f[..n],
        &mut grains.tau[..n],
        &mut grains.n_contacts[..n],
    );
    reset_forces::<D>(gravity, m, inv_m, f, tau);
    if !work.counts_current(nl) {
        count_contacts(nc, inv_m, nl, wall_state);
        near_walls(&mut work.wall_near, x, r, nl.skin, walls, wall_state);
        work.counted = Some(nl.generation());
    }
    let sleeping = SLEEPERS && sleep.config.enabled;
    debug_assert!(
        SLEEPERS || (0..n).all(|i| (sleep.flag[i] & AWAKE != 0) == (inv_m[i] != 0.0)),
        "the sleeper-free evaluation with a sleeper"
    );
    let flag = &sleep.flag[..n];
    let touches_awake = &mut sleep.touches_awake[..n];
    let wake = &mut sleep.wake[..n];
    let Work {
        vp,
        wp,
        dj: work_dj,
        dl: work_dl,
        onset: work_onset,
        contacts,
        onsets,
        pair_out,
        steady,
        wall_near,
        counted: _,
    } = work;
    let (vp, wp) = (&vp[..n], &wp[..n]);

    let (row_start, row_mid, all_partners) = (&nl.start[..n + 1], &nl.mid[..n], &nl.partner[..]);
    let states = &mut nl.state[..];
    onsets.clear();
    steady.clear();
    // Room for every listed pair in contact, made once (the arrays only grow), so that the pass
    // stores each contact without a length check and count.
    if contacts.len() < states.len() {
        contacts.resize(states.len(), (0, 0));
    }
    if pair_out.force.len() < states.len() {
        pair_out.force.resize(states.len(), D::Vector::zero());
        pair_out
            .n_cross_ft
            .resize(states.len(), D::AngVector::zero());
    }
    let mut sums = Sums {
        f,
        tau,
        r,
        out: pair_out,
    };
    // The contacts found so far (`contacts[..used]`).
    let mut used = 0;
    // The rows kept out of partner slot order since the build (ascending), held from the start:
    // the next one is `late_rows[late]` (u32::MAX: none).
    let late_rows = &nl.late_rows[..];
    // Only a 3D list has rows in two runs (see [`NeighborList`]); in 2D none is ever held, and
    // the bookkeeping below is compiled out.
    let two_runs = D::D == 3;
    let mut late = 0;
    let mut next_late = late_rows.first().map_or(u32::MAX, |&r| r);

    // The pairs, in list order: which pairs touch; the contact counts and the onset corrections
    // (nothing else adds to those); the force of each contact (a new one at once, a steady one
    // through the dimension's batch, which adds it to the grains' sums); the sleep bookkeeping
    // (flags only).
    for i in 0..n {
        let flag_i = flag[i];
        let (start, end) = (row_start[i] as usize, row_start[i + 1] as usize);
        // Taken before a sleeper's row is skipped, so that `next_late` stays at row i or after.
        let late_row = two_runs && i as u32 == next_late;
        if late_row {
            late += 1;
            next_late = late_rows.get(late).map_or(u32::MAX, |&r| r);
        }
        // A plain sleeper's row with only plain sleepers (or fixed grains) in it has nothing to
        // evaluate: one tight test, so that the pair test below mostly sees rows it evaluates
        // whole (where its branch is predictable).
        if SLEEPERS
            && flag_i == 0
            && all_partners[start..end]
                .iter()
                .all(|&j| flag[j as usize] == 0)
        {
            continue;
        }
        // Whether the row is held (summed at its end from `pair_out`, see the module doc): a row
        // out of slot order, or one with a second run that cannot be queued whole. Any other row
        // with a second run is held from the moment a pair of that run touches, which needs all
        // its contacts still queued: so the batch is flushed here unless the whole row fits.
        // (A 2D row is one run: its `mid` is its end, here as a constant fact so that 2D compiles
        // no second loop.)
        let mid = if two_runs { row_mid[i] as usize } else { end };
        let may_turn_late = two_runs && mid < end;
        let mut held = late_row || (may_turn_late && end - start > LANES_BATCH);
        if held {
            let from = steady.queue().mark();
            steady.queue_mut().hold(from);
        } else if may_turn_late && steady.queue().queued() + (end - start) > LANES_BATCH {
            steady.flush(p, dt, states, &mut sums);
        }
        let row_mark = steady.queue().mark();
        let first = used;
        let xi = x[i];
        let ri = r[i];
        let (vpi, wpi) = (vp[i], wp[i]);
        // One listed pair k of the row (`$second_run`: whether k is in the row's second run). The
        // row's two runs are two loops, so that the touching test's branch has a steady outcome in
        // each (the first run's pairs nearly all touch, the second's nearly all are apart) and
        // the change between them is a loop's end, known from the list alone: in one loop it was a
        // mispredicted branch that waits on the loads of x[j] (2D rows are one run).
        macro_rules! listed_pair {
            ($k:expr, $second_run:expr) => {{
                let k = $k;
                let j = all_partners[k] as usize;
                debug_assert!(j > i, "partner {j} of row {i} is not a later slot");
                let flag_j = if SLEEPERS { flag[j] } else { AWAKE };
                if SLEEPERS && flag_i | flag_j == 0 {
                    // Both asleep (or one fixed), neither on the boundary: frozen contact (its flag,
                    // and so its count, stays).
                    continue;
                }
                let d = x[j] - xi;
                let dist2 = d.norm2();
                let rj = r[j];
                let rs = ri + rj;
                let state = &mut states[k];
                let was_touching = state.touching;
                if dist2 >= rs * rs {
                    // Stored only on a change: most listed pairs are apart and stay apart.
                    if was_touching {
                        state.touching = false;
                        nc[i] -= 1;
                        nc[j] -= 1;
                        if sleeping {
                            sleep_contact_changed(wake, flag_i, flag_j, i, j);
                        }
                    }
                    continue;
                }
                if sleeping && (flag_i ^ flag_j) & AWAKE != 0 {
                    sleep_touch(touches_awake, wake, flag_i, flag_j, i, j, was_touching);
                }
                let c = used;
                used += 1;
                if held {
                    // Summed from `contacts` at the row's end (the others are summed by the batch).
                    contacts[c] = (i as u32, j as u32);
                }
                let pair = SteadyPair {
                    k,
                    c,
                    i,
                    j,
                    d,
                    dist2,
                    ri,
                    rj,
                    vpi,
                    vpj: vp[j],
                    wpi,
                    wpj: wp[j],
                };
                if was_touching {
                    steady.push(p, dt, pair, states, &mut sums);
                } else {
                    // A new contact: one more for each grain; evaluated here and queued as
                    // evaluated. In the row's second run, it puts the row out of slot order: held
                    // from its start (its contacts queued so far with it).
                    if $second_run && may_turn_late && !held {
                        steady.queue_mut().hold(row_mark);
                        held = true;
                        for (c, i, j) in steady.queue().lanes_from(row_mark) {
                            contacts[c] = (i, j);
                        }
                        contacts[c] = (i as u32, j as u32);
                    }
                    nc[i] += 1;
                    nc[j] += 1;
                    let out = pair_contact(p, dt, &pair, state);
                    sums.out.force[c] = out.force;
                    sums.out.n_cross_ft[c] = out.n_cross_ft;
                    steady.push_evaluated(p, dt, (k, c, i, j), states, &mut sums);
                    let o = out.onset.expect("a new contact has an onset correction");
                    onsets.push(PairOnset {
                        i: i as u32,
                        j: j as u32,
                        k: k as u32,
                        dj: o.dj,
                        dl: o.dl,
                    });
                }
            }};
        }
        for k in start..mid {
            listed_pair!(k, false);
        }
        for k in mid..end {
            listed_pair!(k, true);
        }
        if held {
            // The row's forces, all evaluated by the flush, summed in partner slot order after
            // those of every earlier row (the flush adds the queued ones before it).
            steady.flush(p, dt, states, &mut sums);
            steady.queue_mut().release();
            add_row_in_slot_order::<D>(&mut sums, contacts, first..used);
        }
    }
    steady.flush(p, dt, states, &mut sums);

    // The onset corrections in partner slot order within each row (the list's runs may hold a
    // row's new contacts out of that order): the order of a single pass over sorted rows. (A few
    // per step at most, nearly always in order already, which the stable sort finds in one scan.)
    onsets.sort_by_key(|o| (o.i, o.j));
    for &PairOnset { i, j, k, dj, dl } in onsets.iter() {
        if k >= row_mid[i as usize] {
            // A pair of the row's second run touches: the row's contacts may be out of partner
            // slot order until the next build.
            mark_late_row(&mut nl.late_rows, i);
        }
        let (i, j) = (i as usize, j as usize);
        work_dj[i] += dj;
        work_dj[j] -= dj;
        work_dl[i] += dl * r[i];
        work_dl[j] += dl * r[j];
        work_onset.push(i as u32);
        work_onset.push(j as u32);
    }

    // The walls, one at a time, grains in slot order: a new contact at once (with its onset
    // correction), the steady ones through the batch. A grain has at most one contact per wall,
    // so each grain's sum is in wall order as one pass makes it.
    for (w, wall) in walls.iter().enumerate() {
        let states = &mut wall_state[w][..n];
        for &i in &wall_near[w] {
            let i = i as usize;
            if inv_m[i] == 0.0 {
                continue; // fixed
            }
            let state = &mut states[i];
            if SLEEPERS && flag[i] == 0 {
                // A plain sleeper: frozen contact, as for grain pairs.
                continue;
            }
            let Some(overlap) = wall.overlap(x[i], r[i]) else {
                if state.touching {
                    state.touching = false;
                    nc[i] -= 1;
                }
                continue;
            };
            let nrm = -wall.normal;
            let ri = r[i];
            let v_rel = vp[i] + D::spin_velocity(wp[i], nrm * ri);
            if state.touching {
                let contact = WallPair {
                    k: i,
                    n: nrm,
                    overlap,
                    v_rel,
                    spin: wp[i],
                };
                steady.push_wall(p, dt, contact, states, &mut sums);
                continue;
            }
            nc[i] += 1;
            let out = contact(p, dt, nrm, overlap, v_rel, wp[i], state);
            sums.f[i] += out.force;
            sums.tau[i] += out.n_cross_ft * ri;
            let o = out.onset.expect("a new contact has an onset correction");
            work_dj[i] += o.dj;
            work_dl[i] += o.dl * ri;
            work_onset.push(i as u32);
        }
        steady.flush(p, dt, states, &mut sums);
    }
}

/// Lists in `near[w]`, for each wall `w` in slot order, the grains that may touch it before the
/// next neighbour build: those whose centre is nearer the wall's plane than `r_i + 2 skin` [d],
/// and those touching it now. Until that build every grain stays within `skin / 2` of where it
/// was at the last build, so within `skin` of where it is now (the list is made at a build, or
/// later when the walls or their contacts changed); the second `skin` is a margin far above any
/// rounding. So a grain not listed neither overlaps the wall ([`Wall::overlap`] needs the centre
/// within `r_i` of the plane) nor has a contact with it to end: the wall loop skips only grains
/// for which it would do nothing.
fn near_walls<D: Dim>(
    near: &mut Vec<Vec<u32>>,
    x: &[D::Vector],
    r: &[f64],
    skin: f64,
    walls: &[Wall<D>],
    wall_state: &[Vec<PairState<D>>],
) {
    near.resize_with(walls.len(), Vec::new);
    for ((near, wall), states) in near.iter_mut().zip(walls).zip(wall_state) {
        near.clear();
        for (i, (&xi, &ri)) in x.iter().zip(r).enumerate() {
            let dist = wall.distance(xi);
            // A NaN distance is listed too, as the wall loop would evaluate it.
            if dist.abs() < ri + 2.0 * skin || dist.is_nan() || states[i].touching {
                near.push(i as u32);
            }
        }
    }
}

/// Adds row `i` to the list's rows whose second run has had a touching pair since the build
/// ([`NeighborList::late_rows`], kept ascending without repeats). Called at a new contact only.
#[inline(never)]
fn mark_late_row(late_rows: &mut Vec<u32>, i: u32) {
    if let Err(at) = late_rows.binary_search(&i) {
        late_rows.insert(at, i);
    }
}

/// Adds the forces of one row's contacts `range` (indices into `contacts` and `sums.out`, in list
/// order) to both grains of each, in partner slot order: where the row's contacts lie in both of
/// its runs, the second run starts at the first descent of the partner slots and the two are
/// merged; otherwise they are in that order already.
fn add_row_in_slot_order<D: Dim>(
    sums: &mut Sums<D>,
    contacts: &[(u32, u32)],
    range: std::ops::Range<usize>,
) {
    let Sums { f, tau, r, out } = sums;
    let (begin, end) = (range.start, range.end);
    let mid = (begin + 1..end)
        .find(|&c| contacts[c].1 < contacts[c - 1].1)
        .unwrap_or(end);
    if mid == end {
        add_contacts::<D>(f, tau, r, contacts, &out.force, &out.n_cross_ft, range);
        return;
    }
    for c in merged_runs(begin..mid, mid..end, |a, b| contacts[a].1 < contacts[b].1) {
        add_contacts::<D>(f, tau, r, contacts, &out.force, &out.n_cross_ft, c..c + 1);
    }
}

/// Adds the forces of the contacts `range` (indices into `contacts` and the per-contact forces) to
/// both grains of each, in that order. A run of contacts of one row `i` sums grain i's force and
/// torque in registers and stores them at the run's end: the same additions in the same order as
/// adding to `f[i]` at each contact (its partners are later slots, so no other contact of the run
/// touches `f[i]`), without a store and reload between them.
#[inline(always)]
fn add_contacts<D: Dim>(
    f: &mut [D::Vector],
    tau: &mut [D::AngVector],
    r: &[f64],
    contacts: &[(u32, u32)],
    force: &[D::Vector],
    ncf: &[D::AngVector],
    range: std::ops::Range<usize>,
) {
    let (contacts, force, ncf) = (&contacts[range.clone()], &force[range.clone()], &ncf[range]);
    let mut c = 0;
    while c < contacts.len() {
        let row = contacts[c].0;
        let i = row as usize;
        let (mut fi, mut taui, ri) = (f[i], tau[i], r[i]);
        while c < contacts.len() && contacts[c].0 == row {
            let j = contacts[c].1 as usize;
            debug_assert!(j != i, "contact {c} of grain {i} with itself");
            fi += force[c];
            taui += ncf[c] * ri;
            f[j] -= force[c];
            tau[j] += ncf[c] * r[j];
            c += 1;
        }
        f[i] = fi;
        tau[i] = taui;
    }
}

/// Sets every grain's force to its weight `gravity * m` (zero for a fixed grain) and its torque to
/// zero: where each evaluation starts.
#[inline(always)]
pub fn reset_forces<D: Dim>(
    gravity: D::Vector,
    m: &[f64],
    inv_m: &[f64],
    f: &mut [D::Vector],
    tau: &mut [D::AngVector],
) {
    let n = f.len();
    let (m, inv_m, tau) = (&m[..n], &inv_m[..n], &mut tau[..n]);
    for i in 0..n {
        // Fixed: inv_m = 0 (as `Grains::is_fixed`).
        f[i] = if inv_m[i] == 0.0 {
            D::Vector::zero()
        } else {
            gravity * m[i]
        };
        tau[i] = D::AngVector::zero();
    }
}

/// Counts each grain's touching pairs and walls from the flags (fixed grains have no wall
/// contacts: the evaluation skips them).
#[inline(never)]
fn count_contacts<D: Dim>(
    nc: &mut [u32],
    inv_m: &[f64],
    nl: &NeighborList<D>,
    wall_state: &[Vec<PairState<D>>],
) {
    nc.fill(0);
    for i in 0..nc.len() {
        for k in nl.start[i] as usize..nl.start[i + 1] as usize {
            if nl.state[k].touching {
                nc[i] += 1;
                nc[nl.partner[k] as usize] += 1;
            }
        }
    }
    for states in wall_state {
        for (i, s) in states.iter().enumerate().take(nc.len()) {
            if s.touching && inv_m[i] != 0.0 {
                nc[i] += 1;
            }
        }
    }
}

/// A touching contact between i and j, exactly one of them awake: records that the other (a
/// sleeper, or a fixed grain, which the caller ignores) touches an awake grain, and wakes it if the
/// contact is new.
#[inline(never)]
fn sleep_touch(
    touches_awake: &mut [bool],
    wake: &mut [bool],
    flag_i: u8,
    flag_j: u8,
    i: usize,
    j: usize,
    was_touching: bool,
) {
    if flag_j & AWAKE != 0 {
        touches_awake[i] = true;
        wake[i] |= !was_touching;
    }
    if flag_i & AWAKE != 0 {
        touches_awake[j] = true;
        wake[j] |= !was_touching;
    }
}

/// A contact between i and j ended: a sleeper loses an awake partner, so it wakes.
#[inline(never)]
fn sleep_contact_changed(wake: &mut [bool], flag_i: u8, flag_j: u8, i: usize, j: usize) {
    if flag_i & AWAKE == 0 && flag_j & AWAKE != 0 {
        wake[i] = true;
    }
    if flag_j & AWAKE == 0 && flag_i & AWAKE != 0 {
        wake[j] = true;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::dem::dim::{Vec3, D3};
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    /// [`near_walls`]' defining property: a grain it leaves out does not overlap the wall
    /// ([`Wall::overlap`]) after any displacement of at most `skin` (the most a grain moves before
    /// the next build, counted from where it is when the list is made), and every grain touching
    /// the wall is listed. Grains are drawn around a disc wall and a tilted plane, within a few
    /// diameters, a quarter of them just outside the listed band (`r + 2 skin` from the plane,
    /// and a little more), one in ten flagged as touching.
    #[test]
    fn near_walls_lists_every_grain_that_can_touch_before_the_next_build() {
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        let skin = 0.3;
        let walls = [
            Wall::<D3>::new(
                Vec3::new(0.0, 0.0, 0.0),
                Vec3::new(0.0, 0.0, 1.0),
                Some(5.0),
            ),
            Wall::<D3>::new(Vec3::new(1.0, -2.0, 0.5), Vec3::new(0.3, -1.0, 0.2), None),
        ];
        let n = 4000;
        let r: Vec<f64> = (0..n).map(|_| rng.random_range(0.35..0.65)).collect();
        let x: Vec<Vec3> = (0..n)
            .map(|i| {
                let wall = &walls[i % 2];
                let lateral = Vec3::new(
                    rng.random_range(-6.0..6.0),
                    rng.random_range(-6.0..6.0),
                    rng.random_range(-6.0..6.0),
                );
                let lateral = lateral - wall.normal * lateral.dot(wall.normal);
                let sign = if rng.random_bool(0.5) { 1.0 } else { -1.0 };
                let dist = match rng.random_range(0..4) {
                    0 => sign * (r[i] + 2.0 * skin + rng.random_range(0.0..1e-3)),
                    _ => rng.random_range(-3.0..3.0),
                };
                wall.point + lateral + wall.normal * dist
            })
            .collect();
        let wall_state: Vec<Vec<PairState<D3>>> = (0..2)
            .map(|_| {
                (0..n)
                    .map(|_| PairState {
                        psi: Vec3::default(),
                        touching: rng.random_range(0..10) == 0,
                    })
                    .collect()
            })
            .collect();
        let mut near = Vec::new();
        near_walls(&mut near, &x, &r, skin, &walls, &wall_state);
        assert_eq!(near.len(), 2);
        let mut left_out = 0;
        for (w, wall) in walls.iter().enumerate() {
            assert!(
                near[w].windows(2).all(|p| p[0] < p[1]),
                "wall {w}: not ascending"
            );
            for i in 0..n {
                if near[w].binary_search(&(i as u32)).is_ok() {
                    continue;
                }
                left_out += 1;
                assert!(
                    !wall_state[w][i].touching,
                    "wall {w}: touching grain {i} left out"
                );
                // The worst displacements: skin along either normal direction, and random ones.
                let mut moves = vec![wall.normal * skin, wall.normal * -skin];
                for _ in 0..20 {
                    let v = Vec3::new(
                        rng.random_range(-1.0..1.0),
                        rng.random_range(-1.0..1.0),
                        rng.random_range(-1.0..1.0),
                    );
                    moves.push(v * (skin * rng.random_range(0.0..1.0) / v.norm()));
                }
                for m in moves {
                    assert!(
                        wall.overlap(x[i] + m, r[i]).is_none(),
                        "wall {w}: grain {i} left out overlaps after moving by {m:?}"
                    );
                }
            }
        }
        // The draw leaves many grains out and lists many: the test sees both sides.
        assert!(
            left_out > n / 2 && left_out < 2 * n - n / 4,
            "left out {left_out}"
        );
    }
}
