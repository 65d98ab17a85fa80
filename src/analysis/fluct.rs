//! Grain-count fluctuation f(w): the standard deviations of N_l and N_r, the numbers of grains
//! with x < -1.5 d and x > 1.5 d, and their mean; and the charging time T_s = T f(w) (eq. 8).
//!
//! The standard deviations are *population* standard deviations (divide by n, not n - 1),
//! consistent with the variance normalisation of [`super::spectrum`]. The paper measures over
//! 2.0e6 time units, where the difference is negligible.

use serde::Serialize;

use super::{check_positive, check_series, mean_and_population_variance, Result};

/// The fluctuation of the slope grain counts.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Fluctuation {
    /// Mean of N_l, grains.
    pub mean_l: f64,
    /// Mean of N_r, grains.
    pub mean_r: f64,
    /// Population standard deviation of N_l, grains.
    pub std_l: f64,
    /// Population standard deviation of N_r, grains.
    pub std_r: f64,
    /// f(w) = (std_l + std_r) / 2, grains.
    pub f_w: f64,
}

impl Fluctuation {
    /// T_s = T f(w) (eq. 8): the time (sqrt(d/g)) to charge an avalanche at feed period
    /// `feed_period` (time per grain). Errors if the period is not finite and positive.
    pub fn charge_time(&self, feed_period: f64) -> Result<f64> {
        check_positive("feed_period", feed_period)?;
        Ok(feed_period * self.f_w)
    }
}

/// f(w) from the grain-count series N_l and N_r (counts as f64, one entry per sample).
///
/// The two series need not have the same length (each standard deviation is computed on its
/// own series). Errors if either is empty or has a non-finite value.
pub fn fluctuation(n_l: &[f64], n_r: &[f64]) -> Result<Fluctuation> {
    check_series("N_l", n_l, 1)?;
    check_series("N_r", n_r, 1)?;
    let (mean_l, var_l) = mean_and_population_variance(n_l);
    let (mean_r, var_r) = mean_and_population_variance(n_r);
    let (std_l, std_r) = (var_l.sqrt(), var_r.sqrt());
    Ok(Fluctuation {
        mean_l,
        mean_r,
        std_l,
        std_r,
        f_w: 0.5 * (std_l + std_r),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Population std of {2, 4, 4, 4, 5, 5, 7, 9} is exactly 2 (mean 5); of {10, 12} it is 1;
    /// f(w) = 1.5 and T_s = 80 x 1.5 = 120.
    #[test]
    fn population_std_and_mean() {
        let fl = fluctuation(&[2.0, 4.0, 4.0, 4.0, 5.0, 5.0, 7.0, 9.0], &[10.0, 12.0]).unwrap();
        assert!((fl.std_l - 2.0).abs() < 1e-15 && (fl.mean_l - 5.0).abs() < 1e-15);
        assert!((fl.std_r - 1.0).abs() < 1e-15 && (fl.mean_r - 11.0).abs() < 1e-15);
        assert!((fl.f_w - 1.5).abs() < 1e-15);
        assert!((fl.charge_time(80.0).unwrap() - 120.0).abs() < 1e-12);
        assert!(fl.charge_time(0.0).is_err());
    }

    /// A constant count has zero fluctuation; a large offset does not spoil the two-pass std.
    #[test]
    fn constant_and_offset() {
        let fl = fluctuation(&[300.0; 4], &[1e9 + 1.0, 1e9 - 1.0]).unwrap();
        assert_eq!(fl.std_l, 0.0);
        assert!((fl.std_r - 1.0).abs() < 1e-12);
    }

    /// Empty or non-finite input is refused, naming the series.
    #[test]
    fn errors() {
        assert!(fluctuation(&[], &[1.0])
            .unwrap_err()
            .to_string()
            .contains("`N_l`"));
        assert!(fluctuation(&[1.0], &[f64::NAN])
            .unwrap_err()
            .to_string()
            .contains("`N_r`"));
    }
}
