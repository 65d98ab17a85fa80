//! What is sampled from a running scene (`docs/model.md`, Units and scene; Observables), as plain numbers.
//!
//! - apex: the centre of the highest mobile grain that touches another grain or a wall (2D:
//!   x_top, y_top);
//! - k_l, k_r: total kinetic energy, translational plus rotational, of the mobile grains with
//!   x < -d and with x > d [m g d];
//! - N_l, N_r: mobile grains with x < -1.5 d and x > 1.5 d;
//! - the number of mobile grains;
//! - the kinetic energy summed in x bins (for the space-time map of Fig. 8);
//! - 3D ([`sample_3d`]): the apex (x_top, y_top, z_top) and its azimuth phi = atan2(y_top, x_top);
//!   the mean horizontal momentum (p_1, p_2) = (1/N) sum m_i (v_x, v_y) over the N mobile grains on
//!   the table (centre above the table's plane and within its disc) and its direction
//!   theta = atan2(p_2, p_1) (eq. 7); N and the number of mobile grains.
//!
//! - the 3D surface's radial profile and flank slope ([`surface3d`]); particle dumps (single
//!   frames and trajectory frames) for OVITO, ASE and ParaView ([`dump`]).
//!
//! Samples are plain structs; the composition layer ([`crate::simulate`], the experiments) turns
//! them into tables. [`OBSERVABLE_COLUMNS`] names the columns and their units.

pub mod dump;
pub mod surface3d;

use crate::analysis::angles::{apex_angle, flow_angle};
use crate::dem::dim::{Dim, D3};
use crate::dem::grain::Grains;

/// Names and units of the [`Sample`] fields, in [`Sample::values`] order.
pub const OBSERVABLE_COLUMNS: [(&str, &str); 8] = [
    ("t", "sqrt(d/g)"),
    ("x_top", "d"),
    ("y_top", "d"),
    ("k_l", "m g d"),
    ("k_r", "m g d"),
    ("n_l", "1"),
    ("n_r", "1"),
    ("n_grains", "1"),
];

/// One sample of the 2D observables.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Sample {
    /// Time [sqrt(d/g)].
    pub t: f64,
    /// Apex x [d] (NaN-free: 0 when no grain touches another).
    pub x_top: f64,
    /// Apex height [d].
    pub y_top: f64,
    /// Kinetic energy of grains with x < -1 [m g d].
    pub k_l: f64,
    /// Kinetic energy of grains with x > 1 [m g d].
    pub k_r: f64,
    /// Grains with x < -1.5 [1].
    pub n_l: f64,
    /// Grains with x > 1.5 [1].
    pub n_r: f64,
    /// Mobile grains [1].
    pub n_grains: f64,
}

impl Sample {
    /// The fields in [`OBSERVABLE_COLUMNS`] order.
    pub fn values(&self) -> [f64; 8] {
        [
            self.t,
            self.x_top,
            self.y_top,
            self.k_l,
            self.k_r,
            self.n_l,
            self.n_r,
            self.n_grains,
        ]
    }
}

/// The 2D observables of `grains` at time `t` (in 3D, x is the first horizontal coordinate and the
/// apex height is z).
pub fn sample<D: Dim>(grains: &Grains<D>, t: f64) -> Sample {
    let mut s = Sample {
        t,
        y_top: f64::NEG_INFINITY,
        ..Default::default()
    };
    for i in 0..grains.len() {
        if grains.is_fixed(i) {
            continue;
        }
        let x = D::x(grains.x[i]);
        let h = D::height(grains.x[i]);
        s.n_grains += 1.0;
        if grains.n_contacts[i] > 0 && h > s.y_top {
            s.y_top = h;
            s.x_top = x;
        }
        let ke = grains.kinetic_energy(i);
        if x < -1.0 {
            s.k_l += ke;
        } else if x > 1.0 {
            s.k_r += ke;
        }
        if x < -1.5 {
            s.n_l += 1.0;
        } else if x > 1.5 {
            s.n_r += 1.0;
        }
    }
    if s.y_top == f64::NEG_INFINITY {
        s.y_top = 0.0;
    }
    s
}

/// Kinetic energy [m g d] summed over mobile grains in `n_bins` x bins of width `bin` covering
/// [-n_bins bin / 2, n_bins bin / 2); grains outside are not counted.
pub fn ke_bins<D: Dim>(grains: &Grains<D>, bin: f64, n_bins: usize, out: &mut Vec<f64>) {
    out.clear();
    out.resize(n_bins, 0.0);
    let lo = -0.5 * n_bins as f64 * bin;
    for i in 0..grains.len() {
        if grains.is_fixed(i) {
            continue;
        }
        let k = ((D::x(grains.x[i]) - lo) / bin).floor();
        if k >= 0.0 && (k as usize) < n_bins {
            out[k as usize] += grains.kinetic_energy(i);
        }
    }
}

/// The pile's surface: for each x bin of width `bin` over the table [-w/2, w/2), the top
/// (centre height + radius) of the highest mobile grain touching another grain in it; bins
/// without one are left out. Returns (bin centre, top) pairs [d].
pub fn surface_profile<D: Dim>(grains: &Grains<D>, width: f64, bin: f64) -> Vec<(f64, f64)> {
    let n = (width / bin).ceil() as usize;
    let lo = -0.5 * width;
    let mut top = vec![f64::NEG_INFINITY; n];
    for i in 0..grains.len() {
        if grains.is_fixed(i) || grains.n_contacts[i] == 0 {
            continue;
        }
        let k = ((D::x(grains.x[i]) - lo) / bin).floor();
        if k >= 0.0 && (k as usize) < n {
            let h = D::height(grains.x[i]) + grains.r[i];
            top[k as usize] = top[k as usize].max(h);
        }
    }
    top.iter()
        .enumerate()
        .filter(|(_, t)| t.is_finite())
        .map(|(k, &t)| (lo + (k as f64 + 0.5) * bin, t))
        .collect()
}

/// The slope angles [degrees] of the left and right flanks: least-squares lines through the
/// surface profile (bins of 1 d) over 20% to 80% of each half width, away from the rounded apex
/// and the table's edges. NaN for a flank with fewer than 3 bins.
pub fn slope_angles<D: Dim>(grains: &Grains<D>, width: f64) -> (f64, f64) {
    let profile = surface_profile(grains, width, 1.0);
    let half = 0.5 * width;
    let angle = |sign: f64| {
        let pts: Vec<(f64, f64)> = profile
            .iter()
            .filter(|(x, _)| sign * x >= 0.2 * half && sign * x <= 0.8 * half)
            .map(|&(x, h)| (sign * x, h))
            .collect();
        if pts.len() < 3 {
            return f64::NAN;
        }
        let n = pts.len() as f64;
        let (mx, my) = (
            pts.iter().map(|p| p.0).sum::<f64>() / n,
            pts.iter().map(|p| p.1).sum::<f64>() / n,
        );
        let sxy: f64 = pts.iter().map(|p| (p.0 - mx) * (p.1 - my)).sum();
        let sxx: f64 = pts.iter().map(|p| (p.0 - mx).powi(2)).sum();
        (-sxy / sxx).atan().to_degrees()
    };
    (angle(-1.0), angle(1.0))
}

/// Names and units of the [`Sample3`] fields, in [`Sample3::values`] order.
pub const OBSERVABLE_COLUMNS_3D: [(&str, &str); 10] = [
    ("t", "sqrt(d/g)"),
    ("x_top", "d"),
    ("y_top", "d"),
    ("z_top", "d"),
    ("phi", "rad"),
    ("p_1", "m sqrt(g d)"),
    ("p_2", "m sqrt(g d)"),
    ("theta", "rad"),
    ("n_table", "1"),
    ("n_grains", "1"),
];

/// One sample of the 3D observables.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Sample3 {
    /// Time [sqrt(d/g)].
    pub t: f64,
    /// Apex x [d] (0 when no grain touches another).
    pub x_top: f64,
    /// Apex y [d].
    pub y_top: f64,
    /// Apex height z [d].
    pub z_top: f64,
    /// Apex azimuth atan2(y_top, x_top) in (-pi, pi] [rad].
    pub phi: f64,
    /// Mean horizontal momentum, x component, over the grains on the table [m sqrt(g d)].
    pub p_1: f64,
    /// Mean horizontal momentum, y component [m sqrt(g d)].
    pub p_2: f64,
    /// Avalanche direction atan2(p_2, p_1) in (-pi, pi] [rad] (0 when p = 0).
    pub theta: f64,
    /// N: mobile grains on the table [1].
    pub n_table: f64,
    /// Mobile grains [1].
    pub n_grains: f64,
}

impl Sample3 {
    /// The fields in [`OBSERVABLE_COLUMNS_3D`] order.
    pub fn values(&self) -> [f64; 10] {
        [
            self.t,
            self.x_top,
            self.y_top,
            self.z_top,
            self.phi,
            self.p_1,
            self.p_2,
            self.theta,
            self.n_table,
            self.n_grains,
        ]
    }
}

/// The 3D observables of `grains` at time `t` on a table whose plane is at height `table_top` and
/// whose disc has radius `table_radius` [d]: a grain is on the table when its centre is above the
/// plane and within the disc. The apex is the highest mobile grain touching a grain or a wall.
pub fn sample_3d(grains: &Grains<D3>, t: f64, table_top: f64, table_radius: f64) -> Sample3 {
    let mut s = Sample3 {
        t,
        z_top: f64::NEG_INFINITY,
        ..Default::default()
    };
    let (mut px, mut py) = (0.0, 0.0);
    for i in 0..grains.len() {
        if grains.is_fixed(i) {
            continue;
        }
        let x = grains.x[i];
        s.n_grains += 1.0;
        if grains.n_contacts[i] > 0 && x.z > s.z_top {
            s.z_top = x.z;
            s.x_top = x.x;
            s.y_top = x.y;
        }
        if x.z > table_top && x.x * x.x + x.y * x.y <= table_radius * table_radius {
            s.n_table += 1.0;
            px += grains.m[i] * grains.v[i].x;
            py += grains.m[i] * grains.v[i].y;
        }
    }
    if s.z_top == f64::NEG_INFINITY {
        s.z_top = 0.0;
    }
    if s.n_table > 0.0 {
        s.p_1 = px / s.n_table;
        s.p_2 = py / s.n_table;
    }
    s.phi = apex_angle(s.x_top, s.y_top);
    s.theta = flow_angle(s.p_1, s.p_2);
    s
}
