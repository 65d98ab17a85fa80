//! The contact law of the paper (its eqs. 3-5; eqs. 1-2 are the equations of motion it enters,
//! [`crate::dem::integrate`]), one function per equation, and the exact solution of a head-on
//! collision under it. The model in words, with every interpretation we made: `docs/model.md`,
//! section 2. These scalar functions are the reference; the copies that run in the force loop
//! for steady contacts are [`crate::dem::force::steady_contact`] and
//! [`crate::dem::force::steady_wall_contact`] (one contact) and their lane-by-lane loops in
//! [`crate::dem::lanes`] (`Lanes2d::run_lanes`, `Lanes3d::run_lanes`), whose comments name the
//! function and equation each line repeats; both are tested bit for bit against these.
//!
//! For grains i, j with unit normal `n` from i to j and overlap `X = r_i + r_j - |x_j - x_i|`:
//! - normal (eq. 4, the trial force, and eq. 3, its cut-off): `F~_n = -k_n X - eta_n n.(v_i - v_j)`,
//!   `F_n = min(F~_n, 0)`: never attractive; the force on i is `F_n n` ([`normal_force`]).
//! - tangential (eq. 5): a spring on the tangential displacement Psi, capped by Coulomb's
//!   `mu |F_n|`. The 2D and 3D rules differ (`docs/model.md`, Tangential force (eq. 5)): in 2D
//!   `eta_t = 0` and Psi does not grow while the contact slides ([`tangential_force_2d`]); in 3D
//!   Psi takes every step's slip, its length capped at `mu |F_n| / k_t`, and a tangential dashpot
//!   `eta_t` acts ([`tangential_force_3d`]).
//!
//! Signs are the physical ones (`docs/model.md`, Friction signs): friction on i opposes the slip of i's contact point
//! relative to j's, `v_slip = (v_i + w_i x r_i n) - (v_j + w_j x (-r_j n))`, tangential part only.
//! The tests in `tests/physics_2d.rs` prove them (a sphere sliding on a wall ends rolling at 5/7 of
//! its speed, friction never adds energy).
//!
//! Units: k_n, k_t in m g / d; eta_n, eta_t in m sqrt(g / d); forces in m g; lengths in d.

use super::dim::{Linear, Vec3};
use super::error::DemError;
use serde::{Deserialize, Serialize};

/// The material constants of the contact law (the paper's Figure 2).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ContactParams {
    /// Normal spring constant k_n [m g / d]. Default 1.0e4 (both sets).
    pub k_n: f64,
    /// Normal dashpot eta_n [m sqrt(g/d)]. Default 1.0e2 (2D), 1.4e2 (3D).
    pub eta_n: f64,
    /// Tangential spring constant k_t [m g / d]. Default 2.0e3 (2D), 2.5e3 (3D).
    pub k_t: f64,
    /// Tangential dashpot eta_t [m sqrt(g/d)]. Default 0 (2D), 7.2e1 (3D).
    pub eta_t: f64,
    /// Coulomb friction coefficient mu [1]. Default 0.5 (2D), 0.2 (3D).
    pub mu: f64,
}

impl ContactParams {
    /// The paper's 2D parameter set (Figure 2).
    pub const PAPER_2D: ContactParams = ContactParams {
        k_n: 1.0e4,
        eta_n: 1.0e2,
        k_t: 2.0e3,
        eta_t: 0.0,
        mu: 0.5,
    };
    /// The paper's 3D parameter set (Figure 2).
    pub const PAPER_3D: ContactParams = ContactParams {
        k_n: 1.0e4,
        eta_n: 1.4e2,
        k_t: 2.5e3,
        eta_t: 7.2e1,
        mu: 0.2,
    };

    /// Checks every constant is finite and in its physical range.
    pub fn validate(&self, prefix: &str) -> Result<(), DemError> {
        let check = |name: &str, v: f64, positive: bool| -> Result<(), DemError> {
            let ok = v.is_finite() && if positive { v > 0.0 } else { v >= 0.0 };
            if ok {
                Ok(())
            } else {
                Err(DemError::config(
                    format!("{prefix}{name}"),
                    v,
                    if positive {
                        "a finite number > 0"
                    } else {
                        "a finite number >= 0"
                    },
                ))
            }
        };
        check("k_n", self.k_n, true)?;
        check("eta_n", self.eta_n, false)?;
        check("k_t", self.k_t, false)?;
        check("eta_t", self.eta_t, false)?;
        check("mu", self.mu, false)
    }
}

/// Eqs. 4 and 3: the normal force F_n [m g] on grain i along n (from i to j), for overlap
/// `overlap` [d] and approach rate `v_n = n.(v_i - v_j)` [sqrt(g d)]. Never positive (no
/// attraction): a negative value pushes i away from j.
#[inline(always)]
pub fn normal_force(p: &ContactParams, overlap: f64, v_n: f64) -> f64 {
    let f = -p.k_n * overlap - p.eta_n * v_n;
    if f < 0.0 {
        f
    } else {
        0.0
    }
}

/// The 2D tangential rule (eq. 5 with eta_t = 0): `psi` is the tangential displacement [d]
/// along t = e_z x n, `v_t` the slip velocity along t [sqrt(g d)], `f_n_abs = |F_n|` [m g].
/// Returns the tangential force on i along t [m g].
///
/// While the trial force `-k_t (psi + v_t dt)` is below the Coulomb bound `mu |F_n|`, the contact
/// sticks: psi takes the increment and the force is the spring's. Otherwise it slides: the force is
/// `mu |F_n|` against the trial force and psi does not grow (the paper's 2D rule). If the bound has
/// fallen below the spring's own force `k_t |psi|` (F_n dropped), psi is cut back to the bound:
/// without that, a spring holding more than friction can transmit would later push the grain along
/// its slip, adding energy (`docs/model.md`, Friction signs: friction never adds energy).
#[inline(always)]
pub fn tangential_force_2d(
    p: &ContactParams,
    psi: &mut f64,
    v_t: f64,
    dt: f64,
    f_n_abs: f64,
) -> f64 {
    let trial_psi = *psi + v_t * dt;
    let trial = -p.k_t * trial_psi;
    let bound = p.mu * f_n_abs;
    if trial.abs() < bound {
        *psi = trial_psi;
        trial
    } else {
        if p.k_t * psi.abs() > bound {
            *psi = psi.signum() * bound / p.k_t;
        }
        if trial == 0.0 {
            0.0
        } else {
            bound.copysign(trial)
        }
    }
}

/// The tangent basis (t_1, t_2) of `docs/model.md` (Tangent basis) for a unit normal n = (sin a cos b, sin a sin b, cos a):
/// t_1 = (cos a cos b, cos a sin b, -sin a), t_2 = (-sin b, cos b, 0), computed without angles.
/// At the poles (n = +-e_z, where b is undefined) b = 0 is used. The basis is only a way of
/// *reading* Psi ([`psi_components`]): near the poles it spins about n as fast as b turns, so the
/// engine does not store Psi as components in it (see [`tangential_force_3d`]).
#[inline(always)]
pub fn tangent_basis(n: Vec3) -> (Vec3, Vec3) {
    let s = (n.x * n.x + n.y * n.y).sqrt(); // sin a
    let (cb, sb) = if s > 1e-300 {
        (n.x / s, n.y / s)
    } else {
        (1.0, 0.0)
    };
    let ca = n.z;
    (Vec3::new(ca * cb, ca * sb, -s), Vec3::new(-sb, cb, 0.0))
}

/// The paper's representation of a 3D tangential displacement: its components (Psi . t_1,
/// Psi . t_2) in the basis of [`tangent_basis`] at the normal `n` [d].
#[inline]
pub fn psi_components(psi: Vec3, n: Vec3) -> [f64; 2] {
    let (t1, t2) = tangent_basis(n);
    [psi.dot(t1), psi.dot(t2)]
}

/// Carries a tangential displacement `psi` (tangent to the contact plane of the previous step) to
/// the current contact plane of unit normal `n`, as the contact rotates rigidly: first about n by
/// the angle `twist` [rad] (the two grains' mean spin about n times dt), then onto the new plane by
/// removing the normal part and restoring the length (LAMMPS's `rotate_rescale_vec`, Luding 2008
/// eq. 17). Length is kept exactly; the direction is right to O(dn^2) per step, dn the normal's
/// rotation in the step (measured: 1e-4 to 2.5e-4 rad after a full orbit at 3.5e4 steps per orbit,
/// see `tests/physics_3d.rs`).
#[inline(always)]
pub fn transport_psi(psi: Vec3, n: Vec3, twist: f64) -> Vec3 {
    let len2 = psi.norm2();
    if len2 == 0.0 {
        return psi;
    }
    let turned = psi + n.cross(psi) * twist;
    let proj = turned - n * turned.dot(n);
    let p2 = proj.norm2();
    if p2 == 0.0 {
        // Psi along the new normal: the contact turned by a right angle in one step; no direction
        // in the new plane is preferred, so the history is dropped.
        return Vec3::default();
    }
    proj * (len2 / p2).sqrt()
}

/// The 3D tangential rule (eq. 5 with eta_t > 0), as implemented: Psi [d] is stored as a vector
/// in the contact plane (its (t_1, t_2) components are [`psi_components`]); `v_t` is the slip
/// velocity's tangential part [sqrt(g d)], `spin_sum` the sum of the two bodies' angular velocities
/// [sqrt(g/d)] (the wall's is zero), `f_n_abs = |F_n|` [m g]. Returns the tangential force on i
/// [m g]. Each step:
///
/// 1. *Transport* ([`transport_psi`]): Psi is turned with the contact, about n by the mean spin
///    `spin_sum . n / 2` and onto the current tangent plane, keeping its length.
/// 2. *Accumulate*: `Psi += v_t dt`, whether the contact sticks or slides (the paper's 3D rule;
///    in 2D the increment is dropped while sliding).
/// 3. *Cap the spring*: if `k_t |Psi| > mu |F_n|`, Psi is scaled back to `|Psi| = mu |F_n| / k_t`
///    along itself: the spring never holds more than friction can transmit.
/// 4. *Force*: `F~_t = -k_t Psi - eta_t v_t`; `F_t = F~_t` if `|F~_t| <= mu |F_n|`, else
///    `mu |F_n| F~_t / |F~_t|` (eq. 5).
///
/// With `dt = 0` the force is evaluated but `psi` is not written.
///
/// Why this reading of "Psi accumulates while sliding". Taken literally (no cap), Psi grows
/// without bound during a slide; the force stays capped, so nothing shows until the slip reverses:
/// then `-k_t Psi` points along the new slip and the capped force pushes the grain along its slip,
/// adding energy, and a sphere rolling after a slide keeps a huge spring that spoils the 5/7
/// result. With the cap of step 3, Psi still takes every increment (its direction follows the slip,
/// unlike the frozen 2D rule) but its length saturates at the Coulomb bound. Energy: with
/// `P = k_t |Psi| <= mu |F_n| = b`, `V = eta_t |v_t|` and `c` the cosine between Psi and v_t, the
/// rate of change of kinetic plus spring energy while sliding is
/// `|v_t| (P c - s (P c + V))`, `s = b / |F~_t| < 1`, which is <= 0 because
/// `|F~_t| <= P + V`; while sticking it is `-eta_t |v_t|^2`. LAMMPS's `linear_history` caps the
/// force instead and stores Psi = -(F_t + eta_t v_t) / k_t, the elastic part of the capped force:
/// with eta_t = 72 that spring grows with eta_t |v_t| and points against the friction, and when
/// the slip stops it pushes the grain along its old slip (energy gain), so it is not used here.
///
/// Why a vector and not two components. Components in the (t_1, t_2) basis are carried with the
/// basis, which follows n; away from the poles that is a rigid rotation with the pair, but the
/// basis is singular at n = +-e_z (b = atan2(n_y, n_x) undefined) and spins about n at the rate
/// b' cos a, which diverges as n passes near the pole: a contact whose normal passes within
/// 0.01 rad of e_z has its stored Psi turned by 3.12 rad (through the pole: pi) as it passes
/// (measured in `tests/physics_3d.rs`). No smooth tangent basis exists on the whole sphere (hairy ball), so
/// two components cannot be stored without also storing n; the vector is the smaller correct
/// record (the same information, since Psi is tangent) and is transported as in step 1.
#[inline(always)]
pub fn tangential_force_3d(
    p: &ContactParams,
    psi: &mut Vec3,
    n: Vec3,
    v_t: Vec3,
    spin_sum: Vec3,
    dt: f64,
    f_n_abs: f64,
) -> Vec3 {
    let mut s = transport_psi(*psi, n, 0.5 * spin_sum.dot(n) * dt);
    s += v_t * dt;
    let bound = p.mu * f_n_abs;
    let b2 = bound * bound;
    // The two caps compare a length with the bound; where the squares show the length is
    // surely within it ([`surely_below`]) the square root is not taken: the outcome, and every
    // bit, are those of the comparison itself.
    let s2 = s.norm2();
    // k_t^2 must be normal too: a subnormal one (k_t below ~1.5e-154) is rounded far more coarsely
    // than the margin allows.
    let kt2 = p.k_t * p.k_t;
    if !(kt2 >= f64::MIN_POSITIVE && surely_below(kt2 * s2, b2)) {
        let spring = p.k_t * s2.sqrt();
        if spring > bound {
            s = if bound > 0.0 {
                s * (bound / spring)
            } else {
                Vec3::default()
            };
        }
    }
    // dt = 0 evaluates without advancing (the integrator's refresh after a load): the stored
    // record is left as it is, so that a loaded state continues from the saved bits.
    if dt > 0.0 {
        *psi = s;
    }
    let trial = s * (-p.k_t) - v_t * p.eta_t;
    let t2 = trial.norm2();
    if surely_below(t2, b2) {
        return trial;
    }
    let mag = t2.sqrt();
    if mag <= bound {
        trial
    } else {
        trial * (bound / mag)
    }
}

/// Whether `a2 < b2` by a margin that makes `sqrt(a2)` (or `k sqrt(x2)` with `a2 = (k k) x2`),
/// rounded, certainly below `sqrt(b2)` (`b2 = bound * bound`, rounded): true only if both are
/// normal, finite and `a2 < (1 - 1e-12) b2` (and the caller makes sure `k k` is normal). Each side
/// carries at most a few roundings (relative 2^-53 each), far inside the margin, so then
/// `k * sqrt(x2) <= bound` exactly as computed; false says nothing (the caller compares the
/// lengths themselves).
#[inline(always)]
fn surely_below(a2: f64, b2: f64) -> bool {
    a2 > 1e-280 && b2 < 1e280 && a2 < b2 * (1.0 - 1e-12)
}

/// The exact head-on collision under eq. 4 with the no-attraction cut-off of eq. 3, for reduced mass
/// `m_eff` [m]: the ODE `m_eff X'' = -(k_n X + eta_n X')` while `k_n X + eta_n X' > 0`, from
/// X(0) = 0, X'(0) = v0. Linear, so every result below is independent of v0.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct ExactCollision {
    /// Coefficient of restitution: separation speed / impact speed [1].
    pub e: f64,
    /// Duration of the force, from touching to the instant the force vanishes [sqrt(d/g)].
    pub contact_time: f64,
    /// Largest overlap per unit impact speed [d / sqrt(g d)].
    pub max_overlap_per_speed: f64,
}

/// Solves the cutoff dashpot ODE of [`ExactCollision`] in closed form (under-, critically or
/// over-damped). Reference values: 2D set, m_eff = 1 (immovable partner, diameter-1 grain):
/// e = 0.2984; m_eff = 1/2 (two free grains): 0.2079; 3D set: 0.2103 and 0.1372.
pub fn exact_collision(k_n: f64, eta_n: f64, m_eff: f64) -> ExactCollision {
    let g = eta_n / (2.0 * m_eff); // gamma
    let w0 = (k_n / m_eff).sqrt();
    let disc = w0 * w0 - g * g;
    let rel = disc / (w0 * w0);
    if rel > 1e-9 {
        // Under-damped: X = e^{-g t} sin(w t)/w, X' = e^{-g t}(cos w t - g/w sin w t).
        let w = disc.sqrt();
        // Force zero: (w0^2 - 2 g^2) sin(wt)/w + 2 g cos(wt) = 0, first root in (0, pi/w).
        let phase = (-2.0 * g * w).atan2(w0 * w0 - 2.0 * g * g);
        let phase = if phase <= 0.0 {
            phase + std::f64::consts::PI
        } else {
            phase
        };
        let tc = phase / w;
        let xd = (-g * tc).exp() * ((w * tc).cos() - g / w * (w * tc).sin());
        let tm = (w / g).atan() / w;
        let xm = (-g * tm).exp() * (w * tm).sin() / w;
        ExactCollision {
            e: -xd,
            contact_time: tc,
            max_overlap_per_speed: if g == 0.0 { 1.0 / w } else { xm },
        }
    } else if rel < -1e-9 {
        // Over-damped: X = (e^{l1 t} - e^{l2 t}) / (2 b), l1,2 = -g +- b.
        let b = (-disc).sqrt();
        let (l1, l2) = (-g + b, -g - b);
        let a1 = w0 * w0 + 2.0 * g * l1;
        let a2 = w0 * w0 + 2.0 * g * l2;
        let tc = (a2 / a1).ln() / (2.0 * b);
        let xd = (l1 * (l1 * tc).exp() - l2 * (l2 * tc).exp()) / (2.0 * b);
        let tm = (l2 / l1).ln() / (2.0 * b);
        let xm = ((l1 * tm).exp() - (l2 * tm).exp()) / (2.0 * b);
        ExactCollision {
            e: -xd,
            contact_time: tc,
            max_overlap_per_speed: xm,
        }
    } else {
        // Critically damped: X = t e^{-g t}; force zero at t = 2/g where X' = -e^{-2}.
        ExactCollision {
            e: (-2.0f64).exp(),
            contact_time: 2.0 / g,
            max_overlap_per_speed: (-1.0f64).exp() / g,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Eq. 3: the normal force is the spring-dashpot sum where that pushes, zero where it would pull.
    #[test]
    fn normal_force_never_attracts() {
        let p = ContactParams::PAPER_2D;
        assert_eq!(normal_force(&p, 0.01, 0.0), -100.0);
        assert_eq!(normal_force(&p, 0.01, -2.0), 0.0); // separating fast: dashpot would pull
        assert!(normal_force(&p, 0.0, 1.0) < 0.0);
    }

    /// The closed forms agree with the values in `docs/model.md` (Restitution, 4 digits), and with
    /// a brute-force RK4 integration of the same ODE (1e-7).
    #[test]
    fn exact_collision_matches_reference_values_and_rk4() {
        let c = |p: ContactParams, m| exact_collision(p.k_n, p.eta_n, m).e;
        let (p2, p3) = (ContactParams::PAPER_2D, ContactParams::PAPER_3D);
        assert!((c(p2, 1.0) - 0.2984).abs() < 5e-5);
        assert!((c(p2, 0.5) - 0.2079).abs() < 5e-5);
        assert!((c(p3, 1.0) - 0.2103).abs() < 5e-5);
        assert!((c(p3, 0.5) - 0.1372).abs() < 5e-5);
        assert!((c(p3, 0.256) - 0.0854).abs() < 5e-5); // over-damped: two 0.8 grains
        for &(p, m) in &[(p2, 1.0), (p2, 0.256), (p3, 0.256), (p3, 1.0)] {
            let ex = exact_collision(p.k_n, p.eta_n, m);
            let (mut x, mut v, mut t, mut xmax) = (0.0f64, 1.0f64, 0.0, 0.0f64);
            let h = 1e-7;
            let acc = |x: f64, v: f64| -((p.k_n * x + p.eta_n * v) / m).max(0.0);
            while !(t > 0.0 && p.k_n * x + p.eta_n * v <= 0.0) {
                let (k1x, k1v) = (v, acc(x, v));
                let (k2x, k2v) = (v + 0.5 * h * k1v, acc(x + 0.5 * h * k1x, v + 0.5 * h * k1v));
                let (k3x, k3v) = (v + 0.5 * h * k2v, acc(x + 0.5 * h * k2x, v + 0.5 * h * k2v));
                let (k4x, k4v) = (v + h * k3v, acc(x + h * k3x, v + h * k3v));
                x += h / 6.0 * (k1x + 2.0 * k2x + 2.0 * k3x + k4x);
                v += h / 6.0 * (k1v + 2.0 * k2v + 2.0 * k3v + k4v);
                t += h;
                xmax = xmax.max(x);
            }
            assert!((-v - ex.e).abs() < 1e-5, "e {} vs {}", -v, ex.e);
            assert!((t - ex.contact_time).abs() < 1e-6);
            assert!((xmax - ex.max_overlap_per_speed).abs() < 1e-7);
        }
    }

    /// The (t_1, t_2, n) basis of `docs/model.md` (Tangent basis) is orthonormal and right-handed (t_1 x t_2 = n).
    #[test]
    fn tangent_basis_is_orthonormal() {
        for &(a, b) in &[
            (0.3f64, 1.2f64),
            (2.0, -2.5),
            (0.0, 0.0),
            (std::f64::consts::PI, 0.0),
        ] {
            let n = Vec3::new(a.sin() * b.cos(), a.sin() * b.sin(), a.cos());
            let (t1, t2) = tangent_basis(n);
            assert!(t1.dot(n).abs() < 1e-15 && t2.dot(n).abs() < 1e-15 && t1.dot(t2).abs() < 1e-15);
            assert!((t1.norm() - 1.0).abs() < 1e-15 && (t2.norm() - 1.0).abs() < 1e-15);
            let c = t1.cross(t2);
            assert!((c - n).norm() < 1e-12);
        }
    }

    /// 2D rule: sticking accumulates psi; sliding caps the force at mu|F_n| without growing psi.
    #[test]
    fn tangential_2d_sticks_then_slides() {
        let p = ContactParams::PAPER_2D;
        let mut psi = 0.0;
        let f = tangential_force_2d(&p, &mut psi, 1.0, 1e-4, 10.0);
        assert!((psi - 1e-4).abs() < 1e-18 && (f + 0.2).abs() < 1e-12);
        let mut psi = 0.002; // spring 4 > bound 0.5*5
        let f = tangential_force_2d(&p, &mut psi, 1.0, 1e-4, 5.0);
        assert_eq!(f, -2.5);
        assert!((psi - 2.5 / 2000.0).abs() < 1e-15);
    }

    /// 3D rule under a prescribed slip that reverses (v_t = 0.005 (cos 2t, 0.4 sin 3t, 0), |F_n| = 1,
    /// so the contact alternates between sticking and sliding): the work done by friction on the
    /// grain plus the change of spring energy never exceeds 0 (friction never adds energy), and
    /// whenever the contact slides the force opposes the slip (F_t . v_t < 0, proved in the doc of
    /// [`tangential_force_3d`]). The literal rule (Psi accumulated without the cap) is shown to
    /// push along the slip while sliding after a reversal.
    #[test]
    fn tangential_3d_never_adds_energy_and_literal_rule_does() {
        let p = ContactParams::PAPER_3D;
        let n = Vec3::new(0.0, 0.0, 1.0);
        let (dt, f_n) = (1e-4, 1.0);
        let bound = p.mu * f_n;
        let mut psi = Vec3::default();
        let mut literal = Vec3::default();
        let mut budget = 0.0;
        let (mut slid, mut literal_pushes) = (0, 0);
        for k in 0..100_000 {
            let t = k as f64 * dt;
            let v = Vec3::new((2.0 * t).cos(), 0.4 * (3.0 * t).sin(), 0.0) * 0.005;
            let e_before = 0.5 * p.k_t * psi.norm2();
            let f = tangential_force_3d(&p, &mut psi, n, v, Vec3::default(), dt, f_n);
            budget += f.dot(v) * dt + 0.5 * p.k_t * psi.norm2() - e_before;
            assert!(budget <= 1e-15, "energy gained at t={t}: {budget:e}");
            assert!(p.k_t * psi.norm() <= bound * (1.0 + 1e-12));
            if (psi * (-p.k_t) - v * p.eta_t).norm() > bound {
                slid += 1;
                assert!(f.dot(v) < 0.0, "sliding friction along the slip at t={t}");
            }
            literal += v * dt;
            let trial = literal * (-p.k_t) - v * p.eta_t;
            if trial.norm() > bound {
                let fl = trial * (bound / trial.norm());
                if fl.dot(v) > 0.0 {
                    literal_pushes += 1;
                }
            }
        }
        assert!(slid > 1000, "the profile should slide: {slid}");
        assert!(
            literal_pushes > 1000,
            "literal rule pushed {literal_pushes} steps"
        );
    }

    /// Transport keeps the length, makes Psi tangent to the new normal, and turns it by the twist.
    #[test]
    fn transport_keeps_length_and_turns_by_twist() {
        let psi = Vec3::new(1e-4, 0.0, 0.0);
        let n = Vec3::new(0.0, 0.01f64.sin(), 0.01f64.cos());
        let out = transport_psi(psi, Vec3::new(0.0, 0.0, 1.0), 1e-3);
        assert!((out.norm() - 1e-4).abs() < 1e-18 && (out.y / out.x - 1e-3).abs() < 1e-9);
        let tilted = transport_psi(Vec3::new(0.0, 1e-4, 0.0), n, 0.0);
        assert!(tilted.dot(n).abs() < 1e-20 && (tilted.norm() - 1e-4).abs() < 1e-18);
        assert_eq!(transport_psi(Vec3::default(), n, 0.3), Vec3::default());
    }
}
