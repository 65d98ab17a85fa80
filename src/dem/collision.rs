//! A head-on collision of two grains without gravity, run through the full engine (neighbour
//! list, contact law, integrator), and measured against the exact solution of the contact ODE
//! ([`crate::dem::contact::exact_collision`]). This is what `sandpile collide` runs and what the
//! restitution tests check.

use super::contact::{exact_collision, ContactParams};
use super::dim::{Dim, Linear};
use super::error::DemError;
use super::integrate::World;
use serde::Serialize;

/// The partner of the moving grain.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Partner {
    /// An immovable grain (infinite mass): reduced mass m.
    Fixed,
    /// A free grain of the same size at rest: reduced mass m/2.
    Free,
}

/// Measured and exact results of one collision.
#[derive(Clone, Debug, Serialize)]
pub struct CollisionReport {
    /// "2d" or "3d".
    pub dim: &'static str,
    /// The partner.
    pub partner: Partner,
    /// Grain diameter [d].
    pub diameter: f64,
    /// Impact speed [sqrt(g d)].
    pub speed: f64,
    /// Time step [sqrt(d/g)].
    pub dt: f64,
    /// Measured restitution: separation speed / impact speed [1].
    pub e: f64,
    /// Exact restitution of the contact ODE [1].
    pub e_exact: f64,
    /// (e - e_exact) / e_exact.
    pub e_rel_error: f64,
    /// Steps with a non-zero contact force, times dt [sqrt(d/g)] (resolution dt).
    pub contact_time: f64,
    /// Exact contact time [sqrt(d/g)].
    pub contact_time_exact: f64,
    /// Largest overlap seen at a step [d].
    pub max_overlap: f64,
    /// Exact largest overlap [d].
    pub max_overlap_exact: f64,
    /// Whether the separation velocity ever decreased during a step (an attractive force).
    pub attraction: bool,
    /// Steps simulated.
    pub steps: u64,
}

/// Runs a head-on collision along x of a grain of `diameter` at `speed` into a partner of the
/// same diameter. `onset_phase` in [0, 1) places the instant of touching inside a step (a fraction
/// of dt), so that tests can check the result does not depend on it.
pub fn run_collision<D: Dim>(
    params: ContactParams,
    partner: Partner,
    diameter: f64,
    speed: f64,
    dt: f64,
    onset_phase: f64,
) -> Result<CollisionReport, DemError> {
    if !(speed.is_finite() && speed > 0.0) {
        return Err(DemError::config("speed", speed, "a finite number > 0"));
    }
    if !(diameter.is_finite() && diameter > 0.0) {
        return Err(DemError::config(
            "diameter",
            diameter,
            "a finite number > 0",
        ));
    }
    if !(dt.is_finite() && dt > 0.0) {
        return Err(DemError::config("dt", dt, "a finite number > 0"));
    }
    let m = diameter.powi(3);
    let m_eff = match partner {
        Partner::Fixed => m,
        Partner::Free => 0.5 * m,
    };
    let exact = exact_collision(params.k_n, params.eta_n, m_eff);
    let mut world = World::<D>::new(params, dt, false);
    let ex = D::from_slice(&[1.0, 0.0, 0.0][..D::D]);
    // Touch after (3 + onset_phase) steps of free flight.
    let gap = speed * dt * (3.0 + onset_phase.clamp(0.0, 0.999_999));
    let a = world.add_grain(D::Vector::zero(), ex * speed, diameter, false);
    let b = world.add_grain(
        ex * (diameter + gap),
        D::Vector::zero(),
        diameter,
        partner == Partner::Fixed,
    );
    let sep_velocity = |w: &World<D>| (w.grains.v[b] - w.grains.v[a]).dot(ex);
    let mut max_overlap = 0.0f64;
    let mut force_steps = 0u64;
    let mut attraction = false;
    let mut touched = false;
    let t_max = 100.0 * exact.contact_time + 10.0 * dt + gap / speed;
    let mut prev = sep_velocity(&world);
    loop {
        world.step();
        let now = sep_velocity(&world);
        if now < prev - 1e-12 * speed {
            attraction = true;
        }
        prev = now;
        let overlap = diameter - (world.grains.x[b] - world.grains.x[a]).norm();
        max_overlap = max_overlap.max(overlap);
        if world.grains.f[a].norm2() > 0.0 {
            force_steps += 1;
            touched = true;
        } else if touched && overlap < 0.0 {
            break;
        }
        if world.t > t_max {
            return Err(DemError::Unstable {
                t: world.t,
                message: "the grains did not separate".into(),
            });
        }
    }
    world.check_finite()?;
    let e = sep_velocity(&world) / speed;
    Ok(CollisionReport {
        dim: D::NAME,
        partner,
        diameter,
        speed,
        dt,
        e,
        e_exact: exact.e,
        e_rel_error: (e - exact.e) / exact.e,
        contact_time: force_steps as f64 * dt,
        contact_time_exact: exact.contact_time,
        max_overlap,
        max_overlap_exact: exact.max_overlap_per_speed * speed,
        attraction,
        steps: world.steps,
    })
}
