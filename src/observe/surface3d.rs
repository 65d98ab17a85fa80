//! The 3D pile's surface seen from the table's axis (the feed point): the radial profile of its
//! top and the slope of its flank, the 3D counterparts of [`crate::observe::surface_profile`] and
//! [`crate::observe::slope_angles`].

use crate::dem::dim::D3;
use crate::dem::grain::Grains;

/// For each annulus of width `bin` [d] around the vertical axis through the origin, out to
/// `radius`, the top (centre height + radius) of the highest mobile grain touching another grain
/// or a wall; annuli without one are left out. Returns (annulus mid-radius, top) pairs [d].
pub fn radial_profile(grains: &Grains<D3>, radius: f64, bin: f64) -> Vec<(f64, f64)> {
    let n = (radius / bin).ceil() as usize;
    let mut top = vec![f64::NEG_INFINITY; n];
    for i in 0..grains.len() {
        if grains.is_fixed(i) || grains.n_contacts[i] == 0 {
            continue;
        }
        let x = grains.x[i];
        let k = ((x.x * x.x + x.y * x.y).sqrt() / bin).floor() as usize;
        if k < n {
            top[k] = top[k].max(x.z + grains.r[i]);
        }
    }
    top.iter()
        .enumerate()
        .filter(|(_, t)| t.is_finite())
        .map(|(k, &t)| ((k as f64 + 0.5) * bin, t))
        .collect()
}

/// The slope angle [degrees] of the pile's flank: the least-squares line through the radial
/// profile (annuli of 1 d) over 20% to 80% of the table's radius, positive when the surface falls
/// outwards. NaN with fewer than 3 annuli there.
pub fn radial_slope_angle(grains: &Grains<D3>, radius: f64) -> f64 {
    let pts: Vec<(f64, f64)> = radial_profile(grains, radius, 1.0)
        .into_iter()
        .filter(|(r, _)| *r >= 0.2 * radius && *r <= 0.8 * radius)
        .collect();
    if pts.len() < 3 {
        return f64::NAN;
    }
    let n = pts.len() as f64;
    let (mr, mh) = (
        pts.iter().map(|p| p.0).sum::<f64>() / n,
        pts.iter().map(|p| p.1).sum::<f64>() / n,
    );
    let srh: f64 = pts.iter().map(|p| (p.0 - mr) * (p.1 - mh)).sum();
    let srr: f64 = pts.iter().map(|p| (p.0 - mr).powi(2)).sum();
    (-srh / srr).atan().to_degrees()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::dem::dim::{Linear, Vec3};

    /// Grains on a cone of slope 20 degrees (tops at h = 10 - r tan 20) give a flank angle of 20
    /// degrees to rounding; lone grains (no contact) and fixed grains are ignored.
    #[test]
    fn cone_slope() {
        let mut g = Grains::<D3>::default();
        let tan = 20f64.to_radians().tan();
        for k in 0..15 {
            let r = k as f64 + 0.5;
            for a in 0..8 {
                let phi = a as f64 * std::f64::consts::FRAC_PI_4;
                let top = 10.0 - r * tan;
                g.push(
                    Vec3::new(r * phi.cos(), r * phi.sin(), top - 0.5),
                    Vec3::zero(),
                    1.0,
                    false,
                );
            }
        }
        g.push(Vec3::new(5.5, 0.0, 30.0), Vec3::zero(), 1.0, false);
        g.push(Vec3::new(6.5, 0.0, 40.0), Vec3::zero(), 1.0, true);
        let lone = g.len() - 2;
        for i in 0..g.len() {
            g.n_contacts[i] = if i == lone { 0 } else { 1 };
        }
        let angle = radial_slope_angle(&g, 15.0);
        assert!((angle - 20.0).abs() < 1e-9, "{angle}");
        let prof = radial_profile(&g, 15.0, 1.0);
        assert_eq!(prof.len(), 15);
        assert!((prof[0].1 - (10.0 - 0.5 * tan)).abs() < 1e-12);
    }
}
