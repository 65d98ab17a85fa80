//! The steady contacts evaluated many at once: a batch of up to [`LANES_BATCH`] contacts kept as
//! a structure of arrays and run through branch-free loops (two in 2D, four in 3D, so that the
//! law's chain of square roots and divisions overlaps across contacts), which the compiler turns
//! into packed code for the widest instruction set the CPU has ([`Isa::best`], detected at run
//! time): AVX-512, AVX (four contacts per instruction) or SSE2 (two, x86-64's baseline); on other
//! targets whatever the compiler makes of the same loop (NEON's two lanes on aarch64, or one
//! contact at a time).
//!
//! Every lane does exactly the IEEE operations of the scalar path
//! ([`crate::dem::force::steady_contact`]: the unit normal, the slip velocity, eqs. 3-5 with the 2D
//! or 3D tangential rule of [`crate::dem::contact`]; for a 3D wall contact
//! [`crate::dem::force::steady_wall_contact`], which starts from the normal and slip), in the same order
//! and with the same roundings; the branches become selects, both sides computed. Packed and
//! scalar SSE2, AVX and AVX-512 arithmetic round alike (IEEE binary64, round to nearest; Rust never
//! contracts a multiply and an add into a fused one), so the forces are the same bits as the
//! one-by-one evaluation on every x86-64 machine, whichever copy it runs; the tests below check
//! that on random contacts of every branch (and the SSE2 loop against every other the CPU has),
//! and `bench fingerprint` on whole runs. A flush adds the forces to the grains in the order the
//! contacts were queued, or keeps them per contact for a held row ([`Queue`]).

use super::contact::ContactParams;
use super::dim::{Dim, Vec2, Vec3, D2, D3};
use super::force::{SteadyBatch, SteadyPair, Sums, WallPair};
use super::isa::Isa;
use super::neighbor::PairState;

/// Contacts per batch: enough that the loop's set-up is paid rarely, few enough that the arrays
/// (2D: 17 of 8 bytes per contact, 8.7 kB; 3D: 29, 14.8 kB) stay in the first-level cache.
pub const LANES_BATCH: usize = 64;
const _: () = assert!(LANES_BATCH <= 64, "Queue::evaluated holds one bit per lane");

/// The lanes of a packed loop of each copy, which a batch's loops run in groups of
/// ([`Queue::lanes_run`]): four binary64 (AVX's register) for the SSE2 and AVX copies, eight
/// (AVX-512's) for the AVX-512 copy. Eight for all would compute up to four idle lanes per
/// batch in the AVX copy; four in the AVX-512 copy leaves a batch of 8k + 4 lanes a masked
/// epilogue (measured: the 3D pass 1.01-1.02x faster with eight, 2D unchanged).
const LANE_GROUP: usize = 4;
const LANE_GROUP_AVX512: usize = 8;
const _: () = assert!(LANES_BATCH.is_multiple_of(LANE_GROUP));
const _: () = assert!(LANES_BATCH.is_multiple_of(LANE_GROUP_AVX512));

/// [`Queue::held_from`] when no row is held.
const NOT_HELD: usize = usize::MAX;

/// What a batch keeps of each queued contact besides the law's inputs: where its history is,
/// where its force goes, and whether its row is held. A held row's contacts (see
/// [`crate::dem::force`]'s module doc) have their forces written per contact, for the caller to sum
/// in another order; the others' are added to the grains' sums in the order they were queued.
#[derive(Clone, Debug)]
pub struct Queue {
    len: usize,
    /// The first lane of the held row (`NOT_HELD`: none); 0 after a flush while holding.
    held_from: usize,
    /// Batches flushed so far: a [`Mark`] names a lane of one batch.
    flushes: u64,
    /// The lanes queued as evaluated (bit l: lane l; [`SteadyBatch::push_evaluated`]), whose
    /// results the flush takes from `sums.out` and the history table.
    evaluated: u64,
    /// Each contact's index in its history table (a wall contact's: the grain's slot).
    k: [u32; LANES_BATCH],
    /// Its index among the contacts (where a held contact's force goes).
    c: [u32; LANES_BATCH],
    /// Its grains' slots (a wall contact: `i` only).
    i: [u32; LANES_BATCH],
    j: [u32; LANES_BATCH],
}

/// A place in a batch: the lane that the next contact queued takes, in the batch then being
/// filled ([`Queue::mark`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Mark {
    flushes: u64,
    lane: usize,
}

impl Default for Queue {
    fn default() -> Self {
        let z = [0; LANES_BATCH];
        Queue {
            len: 0,
            held_from: NOT_HELD,
            flushes: 0,
            evaluated: 0,
            k: z,
            c: z,
            i: z,
            j: z,
        }
    }
}

impl Queue {
    /// The contacts queued and not yet run.
    pub fn queued(&self) -> usize {
        self.len
    }

    /// Where the next contact queued will be.
    pub fn mark(&self) -> Mark {
        Mark {
            flushes: self.flushes,
            lane: self.len,
        }
    }

    /// Holds the contacts queued from `from` on, and every one queued until [`Queue::release`]:
    /// their forces go to `sums.out` at their contact index instead of the grains' sums. Panics if
    /// the batch was flushed since `from` was taken: some of those contacts were summed already.
    pub fn hold(&mut self, from: Mark) {
        self.lane_of(from);
        self.held_from = self.held_from.min(from.lane);
    }

    /// The lane `from` names. Panics if the batch was flushed since `from` was taken.
    fn lane_of(&self, from: Mark) -> usize {
        assert!(
            from.flushes == self.flushes && from.lane <= self.len,
            "a mark of a batch already flushed"
        );
        from.lane
    }

    /// Ends a hold. Called with nothing queued (after a flush), so that no contact of the held
    /// row stays queued unheld.
    pub fn release(&mut self) {
        assert!(self.len == 0, "a hold released with contacts queued");
        self.held_from = NOT_HELD;
    }

    /// How many lanes a batch's loops run: the queued ones, rounded up to a multiple of the
    /// copy's group `G` ([`LANE_GROUP`], [`LANE_GROUP_AVX512`]; at most a batch). The lanes are
    /// independent, so the ones past the queued compute whatever their arrays hold and nothing
    /// reads them; a batch of a length the packed loop does not divide would run its last lanes
    /// in an epilogue, one at a time or masked, at up to four times a packed lane's cost (the 3D
    /// pass flushes before a row with a second run that does not fit and at a held row's end, so
    /// most 3D batches are a little short of full).
    #[inline(always)]
    fn lanes_run<const G: usize>(&self) -> usize {
        self.len.next_multiple_of(G).min(LANES_BATCH)
    }

    /// Queues a contact: its lane.
    #[inline(always)]
    fn push(&mut self, k: usize, c: usize, i: usize, j: usize) -> usize {
        let l = self.len;
        (self.k[l], self.c[l], self.i[l], self.j[l]) = (k as u32, c as u32, i as u32, j as u32);
        l
    }

    /// The contact index and grains (c, i, j) of every lane queued from `from` on (a mark of the
    /// batch being filled, as [`Queue::hold`] takes).
    pub fn lanes_from(&self, from: Mark) -> impl Iterator<Item = (usize, u32, u32)> + '_ {
        (self.lane_of(from)..self.len).map(|l| (self.c[l] as usize, self.i[l], self.j[l]))
    }

    /// Queues a contact evaluated by the caller, `ids` = (k, c, i, j): its lane.
    #[inline(always)]
    fn push_evaluated(&mut self, (k, c, i, j): (usize, usize, usize, usize)) -> usize {
        let l = self.push(k, c, i, j);
        self.mark_evaluated(l);
        l
    }

    /// Marks lane `l` as evaluated: the flush takes its force and history from the caller's
    /// arrays (at its contact and history indices) instead of from its run.
    #[inline(always)]
    fn mark_evaluated(&mut self, l: usize) {
        self.evaluated |= 1 << l;
    }

    /// The lanes queued as evaluated, with their contact and history indices, ascending.
    #[inline(always)]
    fn evaluated(&self) -> impl Iterator<Item = (usize, usize, usize)> + '_ {
        let mut bits = self.evaluated;
        std::iter::from_fn(move || {
            if bits == 0 {
                return None;
            }
            let l = bits.trailing_zeros() as usize;
            bits &= bits - 1;
            Some((l, self.c[l] as usize, self.k[l] as usize))
        })
    }

    /// Forgets the queued contacts and any hold.
    fn clear(&mut self) {
        self.len = 0;
        self.evaluated = 0;
        self.held_from = NOT_HELD;
    }

    /// Puts the results of the batch just run in place (lane `l`'s new history `psi(l)`, force
    /// `force(l)` and n x F_t `ncf(l)`): each history into `states`; for pairs (`!walls`), the
    /// unheld lanes' forces added to both grains in lane order, a run of lanes of one grain i
    /// summed in registers (the same additions in the same order: its partners are later
    /// slots), the held lanes' written to `sums.out`; for wall contacts, each added to its
    /// grain. Then empties the batch.
    #[inline(always)]
    fn finish<D: Dim>(
        &mut self,
        walls: bool,
        states: &mut [PairState<D>],
        sums: &mut Sums<D>,
        psi: impl Fn(usize) -> D::Tangent,
        force: impl Fn(usize) -> D::Vector,
        ncf: impl Fn(usize) -> D::AngVector,
    ) {
        // At most a batch (which lets the compiler drop the lane arrays' bounds checks).
        let n = self.len.min(LANES_BATCH);
        let Sums { f, tau, r, out } = sums;
        if walls {
            debug_assert!(self.held_from == NOT_HELD, "held wall contacts");
            for (l, &k) in self.k[..n].iter().enumerate() {
                let i = k as usize;
                states[i].psi = psi(l);
                f[i] += force(l);
                tau[i] += ncf(l) * r[i];
            }
        } else {
            let direct = self.held_from.min(n);
            let (ks, is, js) = (&self.k[..direct], &self.i[..direct], &self.j[..direct]);
            let mut l = 0;
            while l < direct {
                let i = is[l];
                let iu = i as usize;
                let (mut fi, mut taui, ri) = (f[iu], tau[iu], r[iu]);
                while l < direct && is[l] == i {
                    let j = js[l] as usize;
                    debug_assert!(j != iu, "contact of grain {iu} with itself");
                    states[ks[l] as usize].psi = psi(l);
                    let (fl, cl) = (force(l), ncf(l));
                    fi += fl;
                    taui += cl * ri;
                    f[j] -= fl;
                    tau[j] += cl * r[j];
                    l += 1;
                }
                f[iu] = fi;
                tau[iu] = taui;
            }
            for l in direct..n {
                states[self.k[l] as usize].psi = psi(l);
                let c = self.c[l] as usize;
                out.force[c] = force(l);
                out.n_cross_ft[c] = ncf(l);
            }
        }
        self.len = 0;
        self.evaluated = 0;
        self.flushes += 1;
        if self.held_from != NOT_HELD {
            self.held_from = 0;
        }
    }
}

/// A batch's branch-free loop, which [`run`] compiles once per instruction set.
trait LaneLoop {
    /// Runs the queued contacts, lane by lane, in groups of `G` ([`Queue::lanes_run`]).
    fn run_lanes<const G: usize>(&mut self, p: &ContactParams, dt: f64);
}

/// Runs a batch's queued contacts with the widest lanes the CPU has ([`Isa::best`]): up to eight
/// with AVX-512 (as the compiler chooses), four with AVX, else SSE2's two. The same loop compiled
/// three times: packed IEEE operations do not depend on the lane count (no fused multiply-add is
/// used), so all give the same bits.
#[inline(never)]
fn run<B: LaneLoop>(batch: &mut B, p: &ContactParams, dt: f64) {
    run_in(Isa::best(), batch, p, dt);
}

/// [`run`] with the loop compiled for `isa` (panics if the CPU has not got it).
fn run_in<B: LaneLoop>(isa: Isa, batch: &mut B, p: &ContactParams, dt: f64) {
    isa.assert_available();
    match isa {
        Isa::Baseline => batch.run_lanes::<LANE_GROUP>(p, dt),
        // SAFETY: the CPU has the instruction set (asserted just above), the only requirement of
        // each copy.
        #[cfg(target_arch = "x86_64")]
        Isa::Avx => unsafe { run_avx(batch, p, dt) },
        #[cfg(target_arch = "x86_64")]
        Isa::Avx512 => unsafe { run_avx512(batch, p, dt) },
        #[cfg(not(target_arch = "x86_64"))]
        _ => unreachable!("{isa:?} is x86-64's"),
    }
}

/// [`LaneLoop::run_lanes`] compiled for AVX.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx")]
fn run_avx<B: LaneLoop>(batch: &mut B, p: &ContactParams, dt: f64) {
    batch.run_lanes::<LANE_GROUP>(p, dt);
}

/// [`LaneLoop::run_lanes`] compiled for AVX-512 (F, DQ, VL: [`Isa::Avx512`]).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx,avx2,avx512f,avx512dq,avx512vl")]
fn run_avx512<B: LaneLoop>(batch: &mut B, p: &ContactParams, dt: f64) {
    batch.run_lanes::<LANE_GROUP_AVX512>(p, dt);
}

/// A batch of queued 2D steady contacts, one array per input and output.
#[derive(Clone, Debug)]
pub struct Lanes2d {
    /// The queued pairs' histories, grains and contact indices.
    q: Queue,
    /// x_j - x_i [d].
    dx: [f64; LANES_BATCH],
    dy: [f64; LANES_BATCH],
    /// |x_j - x_i|^2 [d^2].
    dist2: [f64; LANES_BATCH],
    /// Radii [d].
    ri: [f64; LANES_BATCH],
    rj: [f64; LANES_BATCH],
    /// Predicted velocities [sqrt(g d)] and spins [sqrt(g/d)].
    vix: [f64; LANES_BATCH],
    viy: [f64; LANES_BATCH],
    vjx: [f64; LANES_BATCH],
    vjy: [f64; LANES_BATCH],
    wi: [f64; LANES_BATCH],
    wj: [f64; LANES_BATCH],
    /// The tangential displacement Psi [d]: in before, out after.
    psi: [f64; LANES_BATCH],
    /// Outputs: the force on i [m g] and n x F_t [m g].
    fx: [f64; LANES_BATCH],
    fy: [f64; LANES_BATCH],
    ncf: [f64; LANES_BATCH],
}

impl Default for Lanes2d {
    fn default() -> Self {
        let z = [0.0; LANES_BATCH];
        Lanes2d {
            q: Queue::default(),
            dx: z,
            dy: z,
            dist2: z,
            ri: z,
            rj: z,
            vix: z,
            viy: z,
            vjx: z,
            vjy: z,
            wi: z,
            wj: z,
            psi: z,
            fx: z,
            fy: z,
            ncf: z,
        }
    }
}

impl LaneLoop for Lanes2d {
    /// Runs the queued contacts: the arithmetic of `force::steady_contact::<D2>` lane by lane
    /// (the comments name the scalar expressions each line repeats), in two loops, so that the
    /// chain of a square root and two divisions overlaps across contacts (see the 3D loops); the
    /// first hands the normal, the slip and F_n on in the spent input arrays.
    #[inline(always)]
    fn run_lanes<const G: usize>(&mut self, p: &ContactParams, dt: f64) {
        let n = self.q.lanes_run::<G>();
        let (neg_k_n, eta_n, neg_k_t, k_t, mu) = (-p.k_n, p.eta_n, -p.k_t, p.k_t, p.mu);
        {
            // In: x_j - x_i; out: the unit normal.
            let (dx, dy) = (&mut self.dx[..n], &mut self.dy[..n]);
            // In: |x_j - x_i|^2; out: F_n. In: v_i,x; out: the slip along t.
            let (dist2, vix) = (&mut self.dist2[..n], &mut self.vix[..n]);
            let (ri, rj, wi, wj) = (&self.ri[..n], &self.rj[..n], &self.wi[..n], &self.wj[..n]);
            let (viy, vjx, vjy) = (&self.viy[..n], &self.vjx[..n], &self.vjy[..n]);
            for l in 0..n {
                // pair_contact: dist, nrm = d * (1 / dist).
                let dist = dist2[l].sqrt();
                let inv = 1.0 / dist;
                let (nx, ny) = (dx[l] * inv, dy[l] * inv);
                // v_rel = (vp_i + spin_velocity(w_i, n r_i)) - (vp_j + spin_velocity(w_j, n
                // (-r_j))), spin_velocity(w, r) = (-w r_y, w r_x).
                let (rix, riy) = (nx * ri[l], ny * ri[l]);
                let neg_rj = -rj[l];
                let (rjx, rjy) = (nx * neg_rj, ny * neg_rj);
                let ax = vix[l] + -wi[l] * riy;
                let ay = viy[l] + wi[l] * rix;
                let bx = vjx[l] + -wj[l] * rjy;
                let by = vjy[l] + wj[l] * rjx;
                let (vrx, vry) = (ax - bx, ay - by);
                let overlap = (ri[l] + rj[l]) - dist;
                // contact: v_n = v_rel . n (Linear::dot starts from 0.0), v_t = v_rel - n v_n.
                let v_n = 0.0 + vrx * nx + vry * ny;
                let (vtx, vty) = (vrx - nx * v_n, vry - ny * v_n);
                // normal_force (eqs. 4, 3): min(-k_n X - eta_n v_n, 0).
                let f = neg_k_n * overlap - eta_n * v_n;
                let f_n = if f < 0.0 { f } else { 0.0 };
                // D2::tangential: t = (-n_y, n_x), the slip along t.
                let v_t = 0.0 + vtx * -ny + vty * nx;
                (dx[l], dy[l], dist2[l], vix[l]) = (nx, ny, f_n, v_t);
            }
        }
        let (nx, ny, f_n, v_t) = (
            &self.dx[..n],
            &self.dy[..n],
            &self.dist2[..n],
            &self.vix[..n],
        );
        let psi = &mut self.psi[..n];
        let (fx, fy, ncf) = (&mut self.fx[..n], &mut self.fy[..n], &mut self.ncf[..n]);
        for l in 0..n {
            let (nx, ny, f_n) = (nx[l], ny[l], f_n[l]);
            // tangential_force_2d (eq. 5, eta_t = 0).
            let psi_old = psi[l];
            let trial_psi = psi_old + v_t[l] * dt;
            let trial = neg_k_t * trial_psi;
            let bound = mu * f_n.abs();
            let stick = trial.abs() < bound;
            let capped = k_t * psi_old.abs() > bound;
            let psi_capped = 1.0f64.copysign(psi_old) * bound / k_t;
            let psi_slide = if capped { psi_capped } else { psi_old };
            let force_slide = if trial == 0.0 {
                0.0
            } else {
                bound.copysign(trial)
            };
            psi[l] = if stick { trial_psi } else { psi_slide };
            let s = if stick { trial } else { force_slide };
            // f_t = t s; force = n f_n + f_t; n x F_t = n_x f_t,y - n_y f_t,x.
            let (ftx, fty) = (-ny * s, nx * s);
            fx[l] = nx * f_n + ftx;
            fy[l] = ny * f_n + fty;
            ncf[l] = nx * fty - ny * ftx;
        }
    }
}

impl SteadyBatch<D2> for Lanes2d {
    #[inline(always)]
    fn push(
        &mut self,
        p: &ContactParams,
        dt: f64,
        pair: SteadyPair<D2>,
        states: &mut [PairState<D2>],
        sums: &mut Sums<D2>,
    ) {
        let l = self.q.push(pair.k, pair.c, pair.i, pair.j);
        self.dx[l] = pair.d.x;
        self.dy[l] = pair.d.y;
        self.dist2[l] = pair.dist2;
        self.ri[l] = pair.ri;
        self.rj[l] = pair.rj;
        self.vix[l] = pair.vpi.x;
        self.viy[l] = pair.vpi.y;
        self.vjx[l] = pair.vpj.x;
        self.vjy[l] = pair.vpj.y;
        self.wi[l] = pair.wpi;
        self.wj[l] = pair.wpj;
        self.psi[l] = states[pair.k].psi;
        self.q.len = l + 1;
        if self.q.len == LANES_BATCH {
            self.flush(p, dt, states, sums);
        }
    }

    #[inline(always)]
    fn push_evaluated(
        &mut self,
        p: &ContactParams,
        dt: f64,
        ids: (usize, usize, usize, usize),
        states: &mut [PairState<D2>],
        sums: &mut Sums<D2>,
    ) {
        self.q.push_evaluated(ids);
        self.q.len += 1;
        if self.q.len == LANES_BATCH {
            self.flush(p, dt, states, sums);
        }
    }

    fn clear(&mut self) {
        self.q.clear();
    }

    fn queue(&self) -> &Queue {
        &self.q
    }

    fn queue_mut(&mut self) -> &mut Queue {
        &mut self.q
    }

    // Always inlined, so that the caller's instruction set applies (the step is compiled for
    // SSE2 and for AVX, see `World::step`) whatever the inliner would decide.
    #[inline(always)]
    fn flush(
        &mut self,
        p: &ContactParams,
        dt: f64,
        states: &mut [PairState<D2>],
        sums: &mut Sums<D2>,
    ) {
        let n = self.q.len;
        if n == 0 {
            return;
        }
        run(self, p, dt);
        // The lanes queued as evaluated ran on stale inputs: their results are the caller's.
        for (l, c, k) in self.q.evaluated() {
            (self.fx[l], self.fy[l]) = (sums.out.force[c].x, sums.out.force[c].y);
            self.ncf[l] = sums.out.n_cross_ft[c];
            self.psi[l] = states[k].psi;
        }
        let (psi, fx, fy, ncf) = (&self.psi, &self.fx, &self.fy, &self.ncf);
        self.q.finish::<D2>(
            false,
            states,
            sums,
            |l| psi[l],
            |l| Vec2::new(fx[l], fy[l]),
            |l| ncf[l],
        );
    }
}

/// A batch of queued 3D steady contacts, one array per input and output component. It holds
/// either grain pairs or wall contacts (`walls`), which enter the law at different points; their
/// histories are different tables, so one kind is flushed before the other is pushed (asserted),
/// as is one wall's before the next's (see [`SteadyBatch::push_wall`]).
#[derive(Clone, Debug)]
pub struct Lanes3d {
    /// The queued contacts' histories, grains and contact indices.
    q: Queue,
    /// Whether the queued contacts are wall contacts ([`SteadyBatch::push_wall`]): then `d` holds
    /// the unit normal, `dist2` the overlap [d], `vi` the slip velocity and `wi` the spin sum,
    /// and the other inputs are unused.
    walls: bool,
    /// x_j - x_i [d] and its square length [d^2].
    d: [[f64; LANES_BATCH]; 3],
    dist2: [f64; LANES_BATCH],
    /// Radii [d].
    ri: [f64; LANES_BATCH],
    rj: [f64; LANES_BATCH],
    /// Predicted velocities [sqrt(g d)] and angular velocities [sqrt(g/d)].
    vi: [[f64; LANES_BATCH]; 3],
    vj: [[f64; LANES_BATCH]; 3],
    wi: [[f64; LANES_BATCH]; 3],
    wj: [[f64; LANES_BATCH]; 3],
    /// Psi [d]: in before, out after.
    psi: [[f64; LANES_BATCH]; 3],
    /// Outputs: the force on i [m g] and n x F_t [m g].
    f: [[f64; LANES_BATCH]; 3],
    ncf: [[f64; LANES_BATCH]; 3],
}

impl Default for Lanes3d {
    fn default() -> Self {
        let z = [0.0; LANES_BATCH];
        let z3 = [z; 3];
        Lanes3d {
            q: Queue::default(),
            walls: false,
            d: z3,
            dist2: z,
            ri: z,
            rj: z,
            vi: z3,
            vj: z3,
            wi: z3,
            wj: z3,
            psi: z3,
            f: z3,
            ncf: z3,
        }
    }
}

/// What the first of the 3D loops hands on for one contact (see [`law_head_3d`]).
struct LawHead3d {
    /// The tangential slip v_t [sqrt(g d)].
    v_t: (f64, f64, f64),
    /// Psi transported into the new tangent plane, before its rescale: the projection q [d].
    q: (f64, f64, f64),
    /// F_n [m g].
    f_n: f64,
    /// |q|^2 and |Psi|^2 [d^2].
    p2: f64,
    len2: f64,
}

/// One lane of `force::contact::<D3>` from the kinematics on, up to Psi's rescale: v_n, v_t, F_n
/// (`contact::normal_force`) and `contact::transport_psi` with twist = 0.5 (spin_sum . n) dt, in
/// the scalar path's order of operations. `n` is the unit normal, `vr` the slip velocity, `ss` the
/// spin sum, `ps` the old Psi.
#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn law_head_3d(
    (nx, ny, nz): (f64, f64, f64),
    (vrx, vry, vrz): (f64, f64, f64),
    overlap: f64,
    (ssx, ssy, ssz): (f64, f64, f64),
    (px, py, pz): (f64, f64, f64),
    neg_k_n: f64,
    eta_n: f64,
    dt: f64,
) -> LawHead3d {
    // contact: v_n = v_rel . n, v_t = v_rel - n v_n, F_n = min(-k_n X - eta_n v_n, 0).
    let v_n = 0.0 + vrx * nx + vry * ny + vrz * nz;
    let v_t = (vrx - nx * v_n, vry - ny * v_n, vrz - nz * v_n);
    let f = neg_k_n * overlap - eta_n * v_n;
    let f_n = if f < 0.0 { f } else { 0.0 };
    // tangential_force_3d, 1: transport_psi with twist = 0.5 (spin_sum . n) dt.
    let twist = 0.5 * (0.0 + ssx * nx + ssy * ny + ssz * nz) * dt;
    let len2 = 0.0 + px * px + py * py + pz * pz;
    let tx = px + (ny * pz - nz * py) * twist;
    let ty = py + (nz * px - nx * pz) * twist;
    let tz = pz + (nx * py - ny * px) * twist;
    let tn = 0.0 + tx * nx + ty * ny + tz * nz;
    let (qx, qy, qz) = (tx - nx * tn, ty - ny * tn, tz - nz * tn);
    let p2 = 0.0 + qx * qx + qy * qy + qz * qz;
    LawHead3d {
        v_t,
        q: (qx, qy, qz),
        f_n,
        p2,
        len2,
    }
}

impl LaneLoop for Lanes3d {
    /// Runs the queued contacts: the arithmetic of `force::steady_contact::<D3>` (wall contacts:
    /// `force::steady_wall_contact::<D3>`; with `contact::tangential_force_3d` and
    /// `contact::transport_psi`) lane by lane. The scalar rule
    /// skips two square roots where [`surely_below`](crate::dem::contact) proves the comparison
    /// they feed; here both are always taken and compared, which by that proof gives the same
    /// outcome, so the same bits.
    ///
    /// A contact's arithmetic is one chain through four square roots and four divisions, each
    /// waiting for the last (about 170 cycles of latency), so one loop over the whole law was
    /// bound by that chain, not by the divider's throughput. It is split into four loops, each
    /// through at most one square root and one division; a loop's lanes are independent, so the
    /// CPU overlaps many of them. The loops hand their results on in the batch's input arrays,
    /// which are spent by then (each array's new content is named where it is written). Wall
    /// contacts enter the first loop with their normal, overlap and slip given.
    #[inline(always)]
    fn run_lanes<const G: usize>(&mut self, p: &ContactParams, dt: f64) {
        let n = self.q.lanes_run::<G>();
        let (neg_k_n, eta_n, neg_k_t, k_t, mu, eta_t) =
            (-p.k_n, p.eta_n, -p.k_t, p.k_t, p.mu, p.eta_t);
        // 1: the normal, the slip, F_n and Psi transported up to its rescale.
        if self.walls {
            // In: the normal, the overlap (dist2), the slip (vi) and the spin sum (wi); out: as
            // for pairs below (the normal stays in d).
            let [nx, ny, nz] = &self.d;
            let [vix, viy, viz] = &mut self.vi;
            let [vjx, vjy, vjz] = &mut self.vj;
            let [wix, wiy, wiz] = &self.wi;
            let (dist2, ri, rj) = (&mut self.dist2, &mut self.ri, &mut self.rj);
            let [psx, psy, psz] = &self.psi;
            for l in 0..n {
                let nrm = (nx[l], ny[l], nz[l]);
                let vr = (vix[l], viy[l], viz[l]);
                let ss = (wix[l], wiy[l], wiz[l]);
                let ps = (psx[l], psy[l], psz[l]);
                let h = law_head_3d(nrm, vr, dist2[l], ss, ps, neg_k_n, eta_n, dt);
                (vix[l], viy[l], viz[l]) = h.v_t;
                (vjx[l], vjy[l], vjz[l]) = h.q;
                (dist2[l], ri[l], rj[l]) = (h.f_n, h.p2, h.len2);
            }
        } else {
            // 0: the normal alone, so that its square root and division overlap across many
            // contacts (the rest of the head is a long chain of its own). In: x_j - x_i (d) and
            // |x_j - x_i|^2 (dist2); out: the unit normal n (d) and |x_j - x_i| (dist2).
            {
                let [dx, dy, dz] = &mut self.d;
                let dist2 = &mut self.dist2;
                for l in 0..n {
                    // pair_contact: n = d * (1 / dist).
                    let dist = dist2[l].sqrt();
                    let inv = 1.0 / dist;
                    (dx[l], dy[l], dz[l]) = (dx[l] * inv, dy[l] * inv, dz[l] * inv);
                    dist2[l] = dist;
                }
            }
            // In: the unit normal n, kept.
            let [dx, dy, dz] = &self.d;
            // In: the velocities; out: the tangential slip v_t (vi) and the transported Psi's
            // projection q (vj).
            let [vix, viy, viz] = &mut self.vi;
            let [vjx, vjy, vjz] = &mut self.vj;
            let [wix, wiy, wiz] = &self.wi;
            let [wjx, wjy, wjz] = &self.wj;
            // In: |x_j - x_i| and the radii; out: F_n (dist2), |q|^2 (ri), |Psi|^2 (rj).
            let (dist2, ri, rj) = (&mut self.dist2, &mut self.ri, &mut self.rj);
            let [psx, psy, psz] = &self.psi;
            for l in 0..n {
                let (dist, nx, ny, nz) = (dist2[l], dx[l], dy[l], dz[l]);
                // v_rel = (v_i + w_i x (n r_i)) - (v_j + w_j x (n (-r_j))); a x b =
                // (a_y b_z - a_z b_y, a_z b_x - a_x b_z, a_x b_y - a_y b_x).
                let (rix, riy, riz) = (nx * ri[l], ny * ri[l], nz * ri[l]);
                let neg_rj = -rj[l];
                let (rjx, rjy, rjz) = (nx * neg_rj, ny * neg_rj, nz * neg_rj);
                let ax = vix[l] + (wiy[l] * riz - wiz[l] * riy);
                let ay = viy[l] + (wiz[l] * rix - wix[l] * riz);
                let az = viz[l] + (wix[l] * riy - wiy[l] * rix);
                let bx = vjx[l] + (wjy[l] * rjz - wjz[l] * rjy);
                let by = vjy[l] + (wjz[l] * rjx - wjx[l] * rjz);
                let bz = vjz[l] + (wjx[l] * rjy - wjy[l] * rjx);
                let vr = (ax - bx, ay - by, az - bz);
                let overlap = (ri[l] + rj[l]) - dist;
                let ss = (wix[l] + wjx[l], wiy[l] + wjy[l], wiz[l] + wjz[l]);
                let ps = (psx[l], psy[l], psz[l]);
                let h = law_head_3d((nx, ny, nz), vr, overlap, ss, ps, neg_k_n, eta_n, dt);
                (vix[l], viy[l], viz[l]) = h.v_t;
                (vjx[l], vjy[l], vjz[l]) = h.q;
                (dist2[l], ri[l], rj[l]) = (h.f_n, h.p2, h.len2);
            }
        }
        // 2: Psi rescaled and accumulated.
        {
            let [vtx, vty, vtz] = &self.vi;
            // In: the projection q; out: the accumulated Psi s (vj).
            let [qx, qy, qz] = &mut self.vj;
            // In: |q|^2 (ri) and |Psi|^2 (rj); out: |s|^2 (ri).
            let (p2, len2) = (&mut self.ri, &self.rj);
            let [psx, psy, psz] = &self.psi;
            for l in 0..n {
                let scale = (len2[l] / p2[l]).sqrt();
                // len2 = 0: Psi as it is; p2 = 0: dropped; else the projection rescaled.
                let (keep_psi, drop_psi) = (len2[l] == 0.0, p2[l] == 0.0);
                let moved = |p: f64, q: f64| {
                    if keep_psi {
                        p
                    } else if drop_psi {
                        0.0
                    } else {
                        q * scale
                    }
                };
                // tangential_force_3d, 2: accumulate.
                let sx = moved(psx[l], qx[l]) + vtx[l] * dt;
                let sy = moved(psy[l], qy[l]) + vty[l] * dt;
                let sz = moved(psz[l], qz[l]) + vtz[l] * dt;
                (qx[l], qy[l], qz[l]) = (sx, sy, sz);
                p2[l] = 0.0 + sx * sx + sy * sy + sz * sz;
            }
        }
        // 3: Psi capped at the Coulomb bound; the trial force.
        {
            let [vtx, vty, vtz] = &self.vi;
            let [sxs, sys, szs] = &self.vj;
            let (f_n, s2) = (&self.dist2, &self.ri);
            // In: the old Psi; out: the new Psi.
            let [psx, psy, psz] = &mut self.psi;
            // Out: the trial force F~_t (wi).
            let [gx, gy, gz] = &mut self.wi;
            for l in 0..n {
                let (sx, sy, sz) = (sxs[l], sys[l], szs[l]);
                let bound = mu * f_n[l].abs();
                let spring = k_t * s2[l].sqrt();
                // tangential_force_3d, 3: if spring > bound: Psi *= bound / spring if bound > 0,
                // else Psi = 0.
                let (over, positive, cut) = (spring > bound, bound > 0.0, bound / spring);
                let capped = |s: f64| {
                    if !over {
                        s
                    } else if positive {
                        s * cut
                    } else {
                        0.0
                    }
                };
                let (sx, sy, sz) = (capped(sx), capped(sy), capped(sz));
                // dt = 0 (the refresh after a load) leaves the record as it was.
                let advance = dt > 0.0;
                let (px, py, pz) = (psx[l], psy[l], psz[l]);
                psx[l] = if advance { sx } else { px };
                psy[l] = if advance { sy } else { py };
                psz[l] = if advance { sz } else { pz };
                // tangential_force_3d, 4 (eq. 5): F~_t = -k_t Psi - eta_t v_t (capped in the next
                // loop).
                (gx[l], gy[l], gz[l]) = (
                    sx * neg_k_t - vtx[l] * eta_t,
                    sy * neg_k_t - vty[l] * eta_t,
                    sz * neg_k_t - vtz[l] * eta_t,
                );
            }
        }
        // 4: F~_t capped at mu |F_n|; the force and n x F_t.
        {
            let [nx, ny, nz] = &self.d;
            let [gx, gy, gz] = &self.wi;
            let f_n = &self.dist2;
            let [fx, fy, fz] = &mut self.f;
            let [cx, cy, cz] = &mut self.ncf;
            for l in 0..n {
                let bound = mu * f_n[l].abs();
                let (gx, gy, gz) = (gx[l], gy[l], gz[l]);
                let mag = (0.0 + gx * gx + gy * gy + gz * gz).sqrt();
                let slide = bound / mag;
                let within = mag <= bound;
                let (ftx, fty, ftz) = (
                    if within { gx } else { gx * slide },
                    if within { gy } else { gy * slide },
                    if within { gz } else { gz * slide },
                );
                // force = n F_n + F_t; n x F_t.
                let (nx, ny, nz, f_n) = (nx[l], ny[l], nz[l], f_n[l]);
                fx[l] = nx * f_n + ftx;
                fy[l] = ny * f_n + fty;
                fz[l] = nz * f_n + ftz;
                cx[l] = ny * ftz - nz * fty;
                cy[l] = nz * ftx - nx * ftz;
                cz[l] = nx * fty - ny * ftx;
            }
        }
    }
}

impl Lanes3d {
    /// Starts queueing a contact of the kind `walls` (see [`Queue`] for the indices): its lane.
    #[inline(always)]
    fn lane(&mut self, walls: bool, k: usize, c: usize, i: usize, j: usize) -> usize {
        if self.walls != walls {
            // The other kind's histories are another table than the caller's `states`.
            assert!(
                self.q.len == 0,
                "a batch takes one kind of contact at a time: flush it before the other"
            );
            self.walls = walls;
        }
        self.q.push(k, c, i, j)
    }

    /// Ends queueing the lane [`Lanes3d::lane`] gave: runs the batch once it is full.
    #[inline(always)]
    fn queued(
        &mut self,
        p: &ContactParams,
        dt: f64,
        states: &mut [PairState<D3>],
        sums: &mut Sums<D3>,
    ) {
        self.q.len += 1;
        if self.q.len == LANES_BATCH {
            self.flush(p, dt, states, sums);
        }
    }
}

/// Writes `v` into lane `l` of a three-component array.
#[inline(always)]
fn put3(a: &mut [[f64; LANES_BATCH]; 3], l: usize, v: Vec3) {
    (a[0][l], a[1][l], a[2][l]) = (v.x, v.y, v.z);
}

impl SteadyBatch<D3> for Lanes3d {
    #[inline(always)]
    fn push(
        &mut self,
        p: &ContactParams,
        dt: f64,
        pair: SteadyPair<D3>,
        states: &mut [PairState<D3>],
        sums: &mut Sums<D3>,
    ) {
        let l = self.lane(false, pair.k, pair.c, pair.i, pair.j);
        put3(&mut self.d, l, pair.d);
        put3(&mut self.vi, l, pair.vpi);
        put3(&mut self.vj, l, pair.vpj);
        put3(&mut self.wi, l, pair.wpi);
        put3(&mut self.wj, l, pair.wpj);
        put3(&mut self.psi, l, states[pair.k].psi);
        self.dist2[l] = pair.dist2;
        self.ri[l] = pair.ri;
        self.rj[l] = pair.rj;
        self.queued(p, dt, states, sums);
    }

    #[inline(always)]
    fn push_wall(
        &mut self,
        p: &ContactParams,
        dt: f64,
        wall: WallPair<D3>,
        states: &mut [PairState<D3>],
        sums: &mut Sums<D3>,
    ) {
        let l = self.lane(true, wall.k, 0, wall.k, 0);
        put3(&mut self.d, l, wall.n);
        put3(&mut self.vi, l, wall.v_rel);
        put3(&mut self.wi, l, wall.spin);
        put3(&mut self.psi, l, states[wall.k].psi);
        self.dist2[l] = wall.overlap;
        self.queued(p, dt, states, sums);
    }

    #[inline(always)]
    fn push_evaluated(
        &mut self,
        p: &ContactParams,
        dt: f64,
        (k, c, i, j): (usize, usize, usize, usize),
        states: &mut [PairState<D3>],
        sums: &mut Sums<D3>,
    ) {
        let l = self.lane(false, k, c, i, j);
        self.q.mark_evaluated(l);
        self.queued(p, dt, states, sums);
    }

    fn clear(&mut self) {
        self.q.clear();
    }

    fn queue(&self) -> &Queue {
        &self.q
    }

    fn queue_mut(&mut self) -> &mut Queue {
        &mut self.q
    }

    // Always inlined, so that the caller's instruction set applies (the step is compiled for
    // SSE2 and for AVX, see `World::step`) whatever the inliner would decide.
    #[inline(always)]
    fn flush(
        &mut self,
        p: &ContactParams,
        dt: f64,
        states: &mut [PairState<D3>],
        sums: &mut Sums<D3>,
    ) {
        let n = self.q.len;
        if n == 0 {
            return;
        }
        run(self, p, dt);
        // The lanes queued as evaluated ran on stale inputs: their results are the caller's.
        for (l, c, k) in self.q.evaluated() {
            put3(&mut self.f, l, sums.out.force[c]);
            put3(&mut self.ncf, l, sums.out.n_cross_ft[c]);
            put3(&mut self.psi, l, states[k].psi);
        }
        let get = |a: &[[f64; LANES_BATCH]; 3], l: usize| Vec3::new(a[0][l], a[1][l], a[2][l]);
        let (psi, f, ncf) = (&self.psi, &self.f, &self.ncf);
        self.q.finish::<D3>(
            self.walls,
            states,
            sums,
            |l| get(psi, l),
            |l| get(f, l),
            |l| get(ncf, l),
        );
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::dem::contact::normal_force;
    use crate::dem::force::{steady_contact, steady_wall_contact, PairOut, SteadyOut};
    use crate::dem::{Dim, Linear};
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    /// Batch sizes checked: one lane, a pair, an odd tail, around one and two full batches.
    const TOTALS: [usize; 8] = [1, 2, 3, 63, 64, 65, 127, 128];

    /// +1.0 or -1.0.
    fn sign(rng: &mut ChaCha8Rng) -> f64 {
        if rng.random_bool(0.5) {
            1.0
        } else {
            -1.0
        }
    }

    /// A random number in (-scale, scale), or exactly 0.0 or -0.0 (one in four).
    fn pick(rng: &mut ChaCha8Rng, scale: f64) -> f64 {
        match rng.random_range(0..8) {
            0 => 0.0,
            1 => -0.0,
            _ => rng.random_range(-scale..scale),
        }
    }

    /// Evaluates `pairs` (each with its Psi) through the batch `B` and one by one through
    /// [`steady_contact`], and checks that the grains' force and torque sums (a single pass over
    /// the pairs in push order), a held pair's force and n x F_t, and the new Psi are the same
    /// bits (the `Debug` text of an f64 is its shortest round-trip form: equal text, equal bits,
    /// -0.0 told from 0.0).
    fn check_batch<D: Dim, B: SteadyBatch<D> + Lanes>(
        p: &ContactParams,
        dt: f64,
        pairs: &[(SteadyPair<D>, D::Tangent)],
    ) {
        let state = |psi: D::Tangent| PairState::<D> {
            psi,
            touching: true,
        };
        let mut want_states: Vec<_> = pairs.iter().map(|&(_, psi)| state(psi)).collect();
        let want: Vec<_> = pairs
            .iter()
            .zip(&mut want_states)
            .map(|((pair, _), s)| steady_contact(p, dt, pair, s))
            .collect();
        let text = |v: &dyn std::fmt::Debug| format!("{v:?}");
        let n = pairs.len();
        let zeros = || PairOut::<D> {
            force: vec![D::Vector::zero(); n],
            n_cross_ft: vec![D::AngVector::zero(); n],
        };
        let sums_zero = || {
            (
                vec![D::Vector::zero(); GRAINS],
                vec![D::AngVector::zero(); GRAINS],
            )
        };
        let r = lever_arms();
        // 1: every pair queued, its force summed in push order. Outputs go to `pair.c`, histories
        // to `pair.k`, grains to `pair.i`, `pair.j`: the generators make them differ.
        let mut states: Vec<_> = pairs.iter().map(|&(_, psi)| state(psi)).collect();
        let mut out = zeros();
        let (mut f, mut tau) = sums_zero();
        let mut sums = Sums {
            f: &mut f,
            tau: &mut tau,
            r: &r,
            out: &mut out,
        };
        let mut batch = B::default();
        for &(pair, _) in pairs {
            batch.push(p, dt, pair, &mut states, &mut sums);
        }
        batch.flush(p, dt, &mut states, &mut sums);
        let what = format!("{n} pairs (dt {dt})");
        let (want_f, want_tau) = summed(pairs, &want, &r);
        assert_eq!(text(&f), text(&want_f), "forces, {what}");
        assert_eq!(text(&tau), text(&want_tau), "torques, {what}");
        for (k, (pair, _)) in pairs.iter().enumerate() {
            assert_eq!(pair.k, k, "histories are indexed by the pair's place");
            let what = format!("pair {k} of {n} (dt {dt})");
            assert_eq!(
                text(&states[k].psi),
                text(&want_states[k].psi),
                "psi, {what}"
            );
        }
        // 2: two pairs queued as evaluated (their forces and histories given: one in the first
        // batch, and the last pair, at lane 63 of a second batch for 128 pairs), and a hold from
        // lane m/4, taken when pair m/2 is reached (as a row turning late holds from its start):
        // the pairs from m/4 on written to `out` (over a flush for more than a batch of pairs),
        // the others summed.
        let m = n.min(LANES_BATCH);
        let (from_lane, switch) = (m / 4, m / 2);
        let evaluated = [m / 3, n - 1];
        let mut states: Vec<_> = pairs.iter().map(|&(_, psi)| state(psi)).collect();
        let mut out = zeros();
        for e in evaluated {
            states[e] = want_states[e];
            let c = pairs[e].0.c;
            (out.force[c], out.n_cross_ft[c]) = (want[e].force, want[e].n_cross_ft);
        }
        let (mut f, mut tau) = sums_zero();
        let mut sums = Sums {
            f: &mut f,
            tau: &mut tau,
            r: &r,
            out: &mut out,
        };
        let mut batch = B::default();
        let mut mark = None;
        for (k, &(pair, _)) in pairs.iter().enumerate() {
            if k == from_lane {
                mark = Some(batch.queue().mark());
            }
            if k == switch {
                let from = mark.expect("marked before");
                let queued: Vec<_> = batch.queue().lanes_from(from).collect();
                let want_queued: Vec<_> = pairs[from_lane..k]
                    .iter()
                    .map(|(q, _)| (q.c, q.i as u32, q.j as u32))
                    .collect();
                assert_eq!(queued, want_queued, "lanes from the mark");
                batch.queue_mut().hold(from);
            }
            if evaluated.contains(&k) {
                let ids = (pair.k, pair.c, pair.i, pair.j);
                batch.push_evaluated(p, dt, ids, &mut states, &mut sums);
            } else {
                batch.push(p, dt, pair, &mut states, &mut sums);
            }
        }
        batch.flush(p, dt, &mut states, &mut sums);
        batch.queue_mut().release();
        let what = format!("{n} pairs held from {from_lane}, {evaluated:?} evaluated (dt {dt})");
        let (want_f, want_tau) = summed(&pairs[..from_lane], &want[..from_lane], &r);
        assert_eq!(text(&f), text(&want_f), "forces, {what}");
        assert_eq!(text(&tau), text(&want_tau), "torques, {what}");
        for (k, (pair, _)) in pairs.iter().enumerate() {
            let what = format!("pair {k} of {what}");
            if k >= from_lane {
                assert_eq!(text(&out.force[pair.c]), text(&want[k].force), "{what}");
                let ncf = &out.n_cross_ft[pair.c];
                assert_eq!(text(ncf), text(&want[k].n_cross_ft), "{what}");
            }
            let psi = &states[k].psi;
            assert_eq!(text(psi), text(&want_states[k].psi), "psi, {what}");
        }
        // The loop as compiled for SSE2 against each other copy the CPU runs (none on a CPU
        // without AVX, where this part checks nothing): one batch, not flushed, run each way.
        let mut states: Vec<_> = pairs.iter().map(|&(_, psi)| state(psi)).collect();
        let (mut f, mut tau) = sums_zero();
        let mut sums = Sums {
            f: &mut f,
            tau: &mut tau,
            r: &r,
            out: &mut out,
        };
        let mut sse2 = B::default();
        for &(pair, _) in pairs.iter().take(LANES_BATCH - 1) {
            sse2.push(p, dt, pair, &mut states, &mut sums);
        }
        sse2.assert_copies_agree(p, dt);
    }

    /// Grains in the tests' force sums: rows of three pairs (`grains_of`), partners from 512 on.
    const GRAINS: usize = 1024;

    /// The grains (i, j) the tests give the pair queued `k`-th: rows of three pairs, so that a
    /// batch sums runs of one grain i, and partners that are later slots, all different.
    fn grains_of(k: usize) -> (usize, usize) {
        (k / 3, 512 + k)
    }

    /// The tests' lever arms, one per grain, all different.
    fn lever_arms() -> Vec<f64> {
        (0..GRAINS).map(|g| 0.4 + 1e-4 * g as f64).collect()
    }

    /// The force sums a single pass over `pairs` in order makes from their forces `want`: for
    /// each pair F on i, -F on j, n x F_t times r_i and r_j, from zero (the order and operations
    /// of [`crate::dem::force::evaluate`]'s sums).
    fn summed<D: Dim>(
        pairs: &[(SteadyPair<D>, D::Tangent)],
        want: &[SteadyOut<D>],
        r: &[f64],
    ) -> (Vec<D::Vector>, Vec<D::AngVector>) {
        let mut f = vec![D::Vector::zero(); GRAINS];
        let mut tau = vec![D::AngVector::zero(); GRAINS];
        for ((pair, _), o) in pairs.iter().zip(want) {
            let (i, j) = (pair.i, pair.j);
            f[i] += o.force;
            tau[i] += o.n_cross_ft * r[i];
            f[j] -= o.force;
            tau[j] += o.n_cross_ft * r[j];
        }
        (f, tau)
    }

    /// The compilations of a batch's loop, for the tests above.
    trait Lanes: LaneLoop + Clone + Sized {
        /// Runs a copy of the queued batch through the SSE2 loop and one through each other
        /// loop the CPU runs, and requires the same outputs and histories, bit for bit.
        fn assert_copies_agree(&self, p: &ContactParams, dt: f64) {
            let mut sse2 = self.clone();
            run_in(Isa::Baseline, &mut sse2, p, dt);
            for isa in Isa::available().into_iter().skip(1) {
                let mut other = self.clone();
                run_in(isa, &mut other, p, dt);
                assert_eq!(
                    sse2.outputs(),
                    other.outputs(),
                    "SSE2 and {isa:?} lanes differ"
                );
            }
        }
        /// The queued lanes' outputs and histories, as text (equal text, equal bits). The idle
        /// lanes past them differ between copies, which run groups of different widths.
        fn outputs(&self) -> String;
    }
    impl Lanes for Lanes2d {
        fn outputs(&self) -> String {
            let n = self.q.len;
            let (fx, fy, ncf, psi) = (&self.fx[..n], &self.fy[..n], &self.ncf[..n], &self.psi[..n]);
            format!("{fx:?} {fy:?} {ncf:?} {psi:?}")
        }
    }
    impl Lanes for Lanes3d {
        fn outputs(&self) -> String {
            let n = self.q.len;
            let queued = |a: &[[f64; LANES_BATCH]; 3]| a.map(|c| c[..n].to_vec());
            format!(
                "{:?} {:?} {:?}",
                queued(&self.f),
                queued(&self.ncf),
                queued(&self.psi)
            )
        }
    }

    /// The 2D lanes equal the one-by-one evaluation bit for bit (forces, torques, Psi) on random
    /// steady contacts that reach every branch of the 2D law (released, sticking, sliding,
    /// sliding with the spring cut back; each counted and required), with -0.0 and 0.0 inputs
    /// and all-zero velocities, for batches of every length up to two full ones, stepping
    /// (dt > 0) and refreshing (dt = 0), with forces and histories at different indices.
    #[test]
    fn lanes_2d_equal_the_scalar_contact_bit_for_bit() {
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        let p = ContactParams::PAPER_2D;
        let mut reached = [0usize; 4];
        for (case, total) in TOTALS.into_iter().enumerate() {
            let dt = if case == 3 { 0.0 } else { 1.7e-4 };
            let mut pairs = Vec::new();
            for k in 0..total {
                let ri = rng.random_range(0.4..0.6);
                let rj = rng.random_range(0.4..0.6);
                let ang: f64 = rng.random_range(0.0..std::f64::consts::TAU);
                let dist = (ri + rj) * rng.random_range(0.97..1.0);
                let d = Vec2::new(dist * ang.cos(), dist * ang.sin());
                // One in eight: every velocity and spin a signed zero, so that the dot products
                // meet -0.0 + -0.0 (the `0.0 +` of `Linear::dot` decides their sign).
                let scale = zero_one_in_eight(&mut rng);
                let mut v = |s: f64| pick(&mut rng, s) * scale * sign(&mut rng);
                let (i, j) = grains_of(k);
                let pair = SteadyPair::<D2> {
                    k,
                    c: total - 1 - k,
                    i,
                    j,
                    d,
                    dist2: d.norm2(),
                    ri,
                    rj,
                    vpi: Vec2::new(v(3.0), v(3.0)),
                    vpj: Vec2::new(v(3.0), v(3.0)),
                    wpi: v(5.0),
                    wpj: v(5.0),
                };
                // Psi from nothing to well beyond the Coulomb bound, and (one in four) just
                // inside it, along the slip, so that the step's increment makes it slide.
                let (f_n, v_t) = law_2d(&p, &pair);
                let psi = if rng.random_range(0..4) == 0 {
                    (p.mu * f_n.abs() / p.k_t * rng.random_range(0.99..1.0)).copysign(v_t)
                } else {
                    pick(&mut rng, 0.05)
                };
                reached[branch_2d(&p, dt, &pair, psi)] += 1;
                pairs.push((pair, psi));
            }
            check_batch::<D2, Lanes2d>(&p, dt, &pairs);
        }
        assert!(
            reached.iter().all(|&c| c >= 10),
            "branches reached: {reached:?}"
        );
    }

    /// The normal force F_n [m g] and the slip along t [sqrt(g d)] of a 2D steady contact (the
    /// scalar arithmetic, restated).
    fn law_2d(p: &ContactParams, pair: &SteadyPair<D2>) -> (f64, f64) {
        let dist = pair.dist2.sqrt();
        let n = pair.d * (1.0 / dist);
        let v_rel = (pair.vpi + D2::spin_velocity(pair.wpi, n * pair.ri))
            - (pair.vpj + D2::spin_velocity(pair.wpj, n * (-pair.rj)));
        let v_n = v_rel.dot(n);
        let f_n = normal_force(p, pair.ri + pair.rj - dist, v_n);
        (f_n, (v_rel - n * v_n).dot(Vec2::new(-n.y, n.x)))
    }

    /// Which branch of the 2D law a steady contact takes: 0 released, 1 sticking, 2 sliding,
    /// 3 sliding with the spring cut back.
    fn branch_2d(p: &ContactParams, dt: f64, pair: &SteadyPair<D2>, psi: f64) -> usize {
        let (f_n, v_t) = law_2d(p, pair);
        let bound = p.mu * f_n.abs();
        if f_n == 0.0 {
            0
        } else if (p.k_t * (psi + v_t * dt)).abs() < bound {
            1
        } else if p.k_t * psi.abs() > bound {
            3
        } else {
            2
        }
    }

    /// The 3D lanes equal the one-by-one evaluation bit for bit on random steady contacts that
    /// reach every branch of the 3D rule: released (F_n = 0, the spring dropped), Psi = 0 (no
    /// transport), Psi along the normal (transport drops it: normals and Psi on an axis), the
    /// spring cut back to a positive bound (counted separately), the force within and beyond
    /// the bound, all-zero velocities; batches of every length up to two full ones, stepping and
    /// refreshing (dt = 0), with forces and histories at different indices.
    #[test]
    fn lanes_3d_equal_the_scalar_contact_bit_for_bit() {
        let mut rng = ChaCha8Rng::seed_from_u64(11);
        let p = ContactParams::PAPER_3D;
        let mut reached = [0usize; 5];
        let mut capped = 0;
        for (case, total) in TOTALS.into_iter().enumerate() {
            let dt = if case == 3 { 0.0 } else { 1.8e-4 };
            let mut pairs = Vec::new();
            for k in 0..total {
                let (pair, psi) = random_pair_3d(&mut rng, k, total - 1 - k);
                let kin = kinematics_3d(&p, &pair);
                reached[branch_3d(&p, dt, &kin, psi)] += 1;
                capped += spring_capped(&p, dt, &kin, psi) as usize;
                pairs.push((pair, psi));
            }
            check_batch::<D3, Lanes3d>(&p, dt, &pairs);
        }
        assert!(
            reached.iter().all(|&c| c >= 5),
            "branches reached: {reached:?}"
        );
        assert!(
            capped >= 5,
            "spring capped (bound > 0) in {capped} contacts"
        );
    }

    /// Which case of the 3D rule a steady contact reaches (restated from the scalar rule):
    /// 0 released, 1 Psi = 0, 2 Psi along n (dropped), 3 force within the bound, 4 beyond it.
    fn branch_3d(p: &ContactParams, dt: f64, kin: &Kinematics3d, psi: Vec3) -> usize {
        let &Kinematics3d { n, v_t, f_n } = kin;
        let proj = psi - n * psi.dot(n);
        let s = proj + v_t * dt;
        let trial = s * (-p.k_t) - v_t * p.eta_t;
        if f_n == 0.0 {
            0
        } else if psi.norm2() == 0.0 {
            1
        } else if proj.norm2() == 0.0 {
            2
        } else if trial.norm() <= p.mu * f_n.abs() {
            3
        } else {
            4
        }
    }

    /// Whether the 3D spring is cut back to a positive Coulomb bound (restated without the
    /// transport's twist, which turns Psi without changing its length).
    fn spring_capped(p: &ContactParams, dt: f64, kin: &Kinematics3d, psi: Vec3) -> bool {
        let &Kinematics3d { n, v_t, f_n } = kin;
        let bound = p.mu * f_n.abs();
        let proj = psi - n * psi.dot(n);
        let s = proj * (psi.norm() / proj.norm().max(1e-300)) + v_t * dt;
        bound > 0.0 && p.k_t * s.norm() > bound
    }

    /// A 3D steady contact's unit normal, tangential slip and normal force, restated from the
    /// scalar law for the two classifiers above.
    struct Kinematics3d {
        n: Vec3,
        v_t: Vec3,
        f_n: f64,
    }

    fn kinematics_3d(p: &ContactParams, pair: &SteadyPair<D3>) -> Kinematics3d {
        let dist = pair.dist2.sqrt();
        let n = pair.d * (1.0 / dist);
        let v_rel =
            (pair.vpi + pair.wpi.cross(n * pair.ri)) - (pair.vpj + pair.wpj.cross(n * (-pair.rj)));
        let v_n = v_rel.dot(n);
        Kinematics3d {
            n,
            v_t: v_rel - n * v_n,
            f_n: normal_force(p, pair.ri + pair.rj - dist, v_n),
        }
    }

    /// A random 3D vector of components `pick(scale)`.
    fn vec3(rng: &mut ChaCha8Rng, scale: f64) -> Vec3 {
        Vec3::new(pick(rng, scale), pick(rng, scale), pick(rng, scale))
    }

    /// 0.0 one time in eight (every velocity and spin then a signed zero), else 1.0.
    fn zero_one_in_eight(rng: &mut ChaCha8Rng) -> f64 {
        if rng.random_range(0..8) == 0 {
            0.0
        } else {
            1.0
        }
    }

    /// A vector of length `|len|` and a Psi: one time in six `len e_z` with Psi along it (the
    /// transport's projection zero), else a random direction (sign of `len` ignored) and Psi.
    fn random_normal_and_psi(rng: &mut ChaCha8Rng, len: f64) -> (Vec3, Vec3) {
        if rng.random_range(0..6) == 0 {
            (
                Vec3::new(0.0, 0.0, len),
                Vec3::new(0.0, 0.0, pick(rng, 0.05)),
            )
        } else {
            let u = Vec3::new(
                rng.random_range(-1.0..1.0),
                rng.random_range(-1.0..1.0),
                rng.random_range(-1.0..1.0),
            );
            (u * (len.abs() / u.norm().max(1e-3)), vec3(rng, 0.05))
        }
    }

    /// A random steady 3D pair (history at `k`, contact index `c`, where its force goes if held,
    /// grains [`grains_of`] `k`) and its Psi: overlaps up to 3%, one in six on the z axis with Psi
    /// along the normal (the transport's projection zero), one in eight with every velocity and
    /// spin a signed zero (see the 2D test).
    fn random_pair_3d(rng: &mut ChaCha8Rng, k: usize, c: usize) -> (SteadyPair<D3>, Vec3) {
        let ri = rng.random_range(0.4..0.6);
        let rj = rng.random_range(0.4..0.6);
        let dist = (ri + rj) * rng.random_range(0.97..1.0);
        let (d, psi) = random_normal_and_psi(rng, dist);
        let scale = zero_one_in_eight(rng);
        let mut v = |s: f64| vec3(rng, s) * (scale * sign(rng));
        let (i, j) = grains_of(k);
        let pair = SteadyPair::<D3> {
            k,
            c,
            i,
            j,
            d,
            dist2: d.norm2(),
            ri,
            rj,
            vpi: v(3.0),
            vpj: v(3.0),
            wpi: v(5.0),
            wpj: v(5.0),
        };
        (pair, psi)
    }

    /// A random steady wall contact (grain and history at `k`) and its Psi, drawn as
    /// [`random_pair_3d`] draws pairs: one in six with the table's normal, -e_z, and Psi along it.
    fn random_wall_3d(rng: &mut ChaCha8Rng, k: usize) -> (WallPair<D3>, Vec3) {
        let (n, psi) = random_normal_and_psi(rng, -1.0);
        let scale = zero_one_in_eight(rng);
        let overlap = rng.random_range(0.4..0.6) * rng.random_range(1e-6..0.06);
        let wall = WallPair::<D3> {
            k,
            n,
            overlap,
            v_rel: vec3(rng, 3.0) * (scale * sign(rng)),
            spin: vec3(rng, 5.0) * (scale * sign(rng)),
        };
        (wall, psi)
    }

    /// The 3D lanes' wall contacts (their normal, overlap and slip given, as the wall pass finds
    /// them) equal the one-by-one evaluation, [`steady_wall_contact`], bit for bit: on random
    /// wall contacts that reach every branch of the 3D rule (each counted and required), for
    /// batches of every length up to two full ones, stepping and refreshing. Each batch takes
    /// pairs, then walls, then pairs again, each kind flushed before the other (their histories
    /// are different tables), and every contact must come out as its own kind's scalar law; the
    /// wall loop compiled for SSE2 must equal the AVX one.
    #[test]
    fn lanes_3d_wall_contacts_equal_the_scalar_contact_bit_for_bit() {
        let mut rng = ChaCha8Rng::seed_from_u64(13);
        let p = ContactParams::PAPER_3D;
        let mut reached = [0usize; 5];
        let text = |v: &dyn std::fmt::Debug| format!("{v:?}");
        let state = |psi: Vec3| PairState::<D3> {
            psi,
            touching: true,
        };
        for (case, total) in TOTALS.into_iter().enumerate() {
            let dt = if case == 3 { 0.0 } else { 1.8e-4 };
            let pairs: Vec<_> = (0..total).map(|k| random_pair_3d(&mut rng, k, k)).collect();
            // Wall contacts of grains 0.., histories in their own table; their forces summed
            // apart from the pairs'.
            let walls: Vec<_> = (0..total).map(|k| random_wall_3d(&mut rng, k)).collect();
            let mut pair_states: Vec<_> = pairs.iter().map(|&(_, psi)| state(psi)).collect();
            let mut wall_states: Vec<_> = walls.iter().map(|&(_, psi)| state(psi)).collect();
            let r = lever_arms();
            let mut out = PairOut::<D3> {
                force: vec![Vec3::zero(); total],
                n_cross_ft: vec![Vec3::zero(); total],
            };
            let (mut pair_f, mut pair_tau) =
                (vec![Vec3::zero(); GRAINS], vec![Vec3::zero(); GRAINS]);
            let (mut wall_f, mut wall_tau) =
                (vec![Vec3::zero(); GRAINS], vec![Vec3::zero(); GRAINS]);
            let mut pair_sums = Sums {
                f: &mut pair_f,
                tau: &mut pair_tau,
                r: &r,
                out: &mut out,
            };
            let mut batch = Lanes3d::default();
            let half = total / 2;
            for &(pair, _) in &pairs[..half] {
                batch.push(&p, dt, pair, &mut pair_states, &mut pair_sums);
            }
            batch.flush(&p, dt, &mut pair_states, &mut pair_sums);
            let mut wall_out = PairOut::<D3>::default();
            let mut wall_sums = Sums {
                f: &mut wall_f,
                tau: &mut wall_tau,
                r: &r,
                out: &mut wall_out,
            };
            for &(wall, _) in &walls {
                batch.push_wall(&p, dt, wall, &mut wall_states, &mut wall_sums);
            }
            batch.flush(&p, dt, &mut wall_states, &mut wall_sums);
            for &(pair, _) in &pairs[half..] {
                batch.push(&p, dt, pair, &mut pair_states, &mut pair_sums);
            }
            batch.flush(&p, dt, &mut pair_states, &mut pair_sums);
            let mut want_pairs = Vec::new();
            for (k, &(pair, psi)) in pairs.iter().enumerate() {
                let mut s = state(psi);
                want_pairs.push(steady_contact(&p, dt, &pair, &mut s));
                let what = format!("pair {k} of {total} (dt {dt})");
                assert_eq!(text(&pair_states[k].psi), text(&s.psi), "psi, {what}");
            }
            let (want_f, want_tau) = summed(&pairs, &want_pairs, &r);
            let what = format!("{total} pairs around {total} wall contacts (dt {dt})");
            assert_eq!(text(&pair_f), text(&want_f), "forces, {what}");
            assert_eq!(text(&pair_tau), text(&want_tau), "torques, {what}");
            let (mut want_f, mut want_tau) =
                (vec![Vec3::zero(); GRAINS], vec![Vec3::zero(); GRAINS]);
            for (k, &(wall, psi)) in walls.iter().enumerate() {
                let v_n = wall.v_rel.dot(wall.n);
                let kin = Kinematics3d {
                    n: wall.n,
                    v_t: wall.v_rel - wall.n * v_n,
                    f_n: normal_force(&p, wall.overlap, v_n),
                };
                reached[branch_3d(&p, dt, &kin, psi)] += 1;
                let mut s = state(psi);
                let want = steady_wall_contact(&p, dt, &wall, &mut s);
                want_f[k] += want.force;
                want_tau[k] += want.n_cross_ft * r[k];
                let what = format!("wall contact {k} of {total} (dt {dt})");
                assert_eq!(text(&wall_states[k].psi), text(&s.psi), "psi, {what}");
            }
            let what = format!("{total} wall contacts (dt {dt})");
            assert_eq!(text(&wall_f), text(&want_f), "forces, {what}");
            assert_eq!(text(&wall_tau), text(&want_tau), "torques, {what}");
            // SSE2 against the run-time choice, on one unflushed batch of wall contacts.
            let mut wall_states: Vec<_> = walls.iter().map(|&(_, psi)| state(psi)).collect();
            let mut sse2 = Lanes3d::default();
            let (mut f, mut tau) = (vec![Vec3::zero(); GRAINS], vec![Vec3::zero(); GRAINS]);
            let mut sums = Sums {
                f: &mut f,
                tau: &mut tau,
                r: &r,
                out: &mut wall_out,
            };
            for &(wall, _) in walls.iter().take(LANES_BATCH - 1) {
                sse2.push_wall(&p, dt, wall, &mut wall_states, &mut sums);
            }
            sse2.assert_copies_agree(&p, dt);
        }
        assert!(
            reached.iter().all(|&c| c >= 5),
            "branches reached: {reached:?}"
        );
    }
}
