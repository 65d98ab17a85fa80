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
//! This module knows the contact law's interface, not the integrator's or the neighbour search's
//! insides.

use super::contact::{normal_force, ContactParams};
use super::dim::{Dim, Linear};
use super::grain::Grains;
use super::neighbor::{NeighborList, PairState};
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
}

impl<D: Dim> Work<D> {
    /// Sizes the arrays for `n` grains.
    pub fn resize(&mut self, n: usize) {
        self.vp.resize(n, D::Vector::zero());
        self.wp.resize(n, D::AngVector::zero());
        self.dj.resize(n, D::Vector::zero());
        self.dl.resize(n, D::AngVector::zero());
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

/// The corrections for a contact that began inside the step (see the module doc).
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
/// With sleeping on (see [`crate::dem::sleep`]), a pair is evaluated only if one of its grains is
/// awake or a boundary sleeper (`sleep.flag`); a skipped pair keeps its history and, if it was
/// touching, still counts as a contact. Contacts with awake grains that begin or end mark the
/// sleeper in `sleep.wake`; touching one marks it in `sleep.touches_awake`.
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
    for i in 0..n {
        // Fixed: inv_m = 0 (as `Grains::is_fixed`).
        f[i] = if inv_m[i] == 0.0 {
            D::Vector::zero()
        } else {
            gravity * m[i]
        };
        tau[i] = D::AngVector::zero();
        nc[i] = 0;
    }
    let sleeping = sleep.config.enabled;
    let flag = &sleep.flag[..n];
    let touches_awake = &mut sleep.touches_awake[..n];
    let wake = &mut sleep.wake[..n];
    let (vp, wp) = (&work.vp[..n], &work.wp[..n]);

    let (row_start, all_partners, all_states) =
        (&nl.start[..n + 1], &nl.partner[..], &mut nl.state[..]);
    // Every partner of row i is a later slot (j > i), so while row i is evaluated nothing else
    // touches grain i's sums: in 3D they are kept in locals (fi, taui, nci) and stored at the
    // row's end. The additions are the same, in the same order, as adding into the arrays
    // directly, which 2D does (measured with callgrind: the locals save 2.4% of the 3D step's
    // instructions and cost 2D 8%, through register pressure).
    let local = D::D == 3;
    for i in 0..n {
        let xi = x[i];
        let ri = r[i];
        let flag_i = flag[i];
        let (vpi, wpi) = (vp[i], wp[i]);
        let (mut fi, mut taui, mut nci) = (f[i], tau[i], nc[i]);
        let (start, end) = (row_start[i] as usize, row_start[i + 1] as usize);
        let partners = &all_partners[start..end];
        let states = &mut all_states[start..end];
        for (&j, state) in partners.iter().zip(states.iter_mut()) {
            let j = j as usize;
            debug_assert!(j > i, "partner {j} of row {i} is not a later slot");
            let flag_j = flag[j];
            if flag_i | flag_j == 0 {
                // Both asleep (or one fixed), neither on the boundary: frozen contact.
                if state.touching {
                    if local {
                        nci += 1;
                    } else {
                        nc[i] += 1;
                    }
                    nc[j] += 1;
                }
                continue;
            }
            let d = x[j] - xi;
            let dist2 = d.norm2();
            let rj = r[j];
            let rs = ri + rj;
            let was_touching = state.touching;
            if dist2 >= rs * rs {
                state.touching = false;
                if sleeping && was_touching {
                    sleep_contact_changed(wake, flag_i, flag_j, i, j);
                }
                continue;
            }
            let dist = dist2.sqrt();
            let nrm = d * (1.0 / dist);
            let v_rel = (vpi + D::spin_velocity(wpi, nrm * ri))
                - (vp[j] + D::spin_velocity(wp[j], nrm * (-rj)));
            let out = contact(p, dt, nrm, rs - dist, v_rel, wpi + wp[j], state);
            if local {
                fi += out.force;
                taui += out.n_cross_ft * ri;
                nci += 1;
            } else {
                f[i] += out.force;
                tau[i] += out.n_cross_ft * ri;
                nc[i] += 1;
            }
            f[j] -= out.force;
            tau[j] += out.n_cross_ft * rj;
            nc[j] += 1;
            if sleeping && (flag_i ^ flag_j) & AWAKE != 0 {
                sleep_touch(touches_awake, wake, flag_i, flag_j, i, j, was_touching);
            }
            if let Some(o) = out.onset {
                work.dj[i] += o.dj;
                work.dj[j] -= o.dj;
                work.dl[i] += o.dl * ri;
                work.dl[j] += o.dl * rj;

                work.onset.push(i as u32);
                work.onset.push(j as u32);
            }
        }
        if local {
            f[i] = fi;
            tau[i] = taui;
            nc[i] = nci;
        }
    }

    for (w, wall) in walls.iter().enumerate() {
        let states = &mut wall_state[w][..n];
        for i in 0..n {
            if inv_m[i] == 0.0 {
                continue; // fixed
            }
            let state = &mut states[i];
            if flag[i] == 0 {
                // A plain sleeper: frozen contact, as for grain pairs.
                if state.touching {
                    nc[i] += 1;
                }
                continue;
            }
            let Some(overlap) = wall.overlap(x[i], r[i]) else {
                state.touching = false;
                continue;
            };
            let nrm = -wall.normal;
            let ri = r[i];
            let v_rel = vp[i] + D::spin_velocity(wp[i], nrm * ri);
            let out = contact(p, dt, nrm, overlap, v_rel, wp[i], state);
            f[i] += out.force;
            tau[i] += out.n_cross_ft * ri;
            nc[i] += 1;
            if let Some(o) = out.onset {
                work.dj[i] += o.dj;
                work.dl[i] += o.dl * ri;

                work.onset.push(i as u32);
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
