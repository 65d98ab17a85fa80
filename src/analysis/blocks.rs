//! Errors of averages over one correlated series: the integrated correlation time and block
//! means several correlation times long.
//!
//! Samples of one run are not independent (an avalanche spans many samples), so their scatter
//! divided by sqrt(n) understates the error of their mean. The standard remedy: measure the
//! integrated correlation time tau (in samples), tau = 1 + 2 sum_{k >= 1} rho_k summed up to the
//! first lag whose autocorrelation rho_k is not positive, cut the series into blocks of
//! [`BLOCK_TAUS`] tau or more samples, and take the standard error over the block means, which are
//! then nearly independent. With fewer than [`MIN_BLOCKS`] blocks the error is not known (NaN).

/// Block length in correlation times.
pub const BLOCK_TAUS: f64 = 5.0;

/// The fewest blocks from which an error is given.
pub const MIN_BLOCKS: usize = 4;

/// The integrated correlation time of `x` in samples (>= 1): 1 + 2 sum of the autocorrelation
/// over lags 1, 2, ... up to (not including) the first lag where it is not positive, and at most
/// a quarter of the series. 1 for a constant or too short series.
pub fn correlation_samples(x: &[f64]) -> f64 {
    let n = x.len();
    if n < 8 {
        return 1.0;
    }
    let mean = x.iter().sum::<f64>() / n as f64;
    let d: Vec<f64> = x.iter().map(|v| v - mean).collect();
    let c0: f64 = d.iter().map(|v| v * v).sum::<f64>() / n as f64;
    if c0 <= 0.0 {
        return 1.0;
    }
    let mut tau = 1.0;
    for k in 1..n / 4 {
        let ck: f64 = d[..n - k]
            .iter()
            .zip(&d[k..])
            .map(|(a, b)| a * b)
            .sum::<f64>()
            / n as f64;
        let rho = ck / c0;
        if rho <= 0.0 {
            break;
        }
        tau += 2.0 * rho;
    }
    tau
}

/// The block length (samples) for a series with correlation time `tau` samples:
/// ceil([`BLOCK_TAUS`] tau), at least 1.
pub fn block_len(tau: f64) -> usize {
    (BLOCK_TAUS * tau.max(1.0)).ceil() as usize
}

/// The means of consecutive blocks of `len` samples of `x` (a trailing partial block dropped).
pub fn block_means(x: &[f64], len: usize) -> Vec<f64> {
    let len = len.max(1);
    x.chunks_exact(len)
        .map(|b| b.iter().sum::<f64>() / len as f64)
        .collect()
}

/// Mean and standard error of independent values `v` (block means or replicas' values): NaN
/// error for fewer than [`MIN_BLOCKS`] values ([`mean_and_error_from`]).
pub fn mean_and_error(v: &[f64]) -> (f64, f64) {
    mean_and_error_from(v, MIN_BLOCKS)
}

/// Mean and standard error of independent values `v`, NaN error for fewer than `min` (>= 2)
/// values: the sample std / sqrt(n) widened by t_{n-1} / z ([`student_t95`]), so that mean
/// +- 1.96 errors is Student's 95% interval.
pub fn mean_and_error_from(v: &[f64], min: usize) -> (f64, f64) {
    let n = v.len() as f64;
    let mean = v.iter().sum::<f64>() / n;
    if v.len() < min.max(2) {
        return (mean, f64::NAN);
    }
    let var = v.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1.0);
    let widen = student_t95(v.len() - 1) / 1.959_963_984_540_054;
    (mean, widen * (var / n).sqrt())
}

/// The two-sided 95% quantile of Student's t with `df` degrees of freedom (df >= 1): tabulated
/// to 30, then the Cornish-Fisher expansion z + (z^3 + z)/(4 df) + (5z^5 + 16z^3 + 3z)/(96 df^2),
/// good to 1e-3 there.
pub fn student_t95(df: usize) -> f64 {
    const T: [f64; 30] = [
        12.706, 4.303, 3.182, 2.776, 2.571, 2.447, 2.365, 2.306, 2.262, 2.228, 2.201, 2.179, 2.160,
        2.145, 2.131, 2.120, 2.110, 2.101, 2.093, 2.086, 2.080, 2.074, 2.069, 2.064, 2.060, 2.056,
        2.052, 2.048, 2.045, 2.042,
    ];
    if (1..=30).contains(&df) {
        return T[df - 1];
    }
    let z: f64 = 1.959_963_984_540_054;
    let d = df.max(1) as f64;
    z + (z.powi(3) + z) / (4.0 * d)
        + (5.0 * z.powi(5) + 16.0 * z.powi(3) + 3.0 * z) / (96.0 * d * d)
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    fn ar1(rng: &mut ChaCha8Rng, n: usize, phi: f64) -> Vec<f64> {
        let mut x = 0.0;
        (0..n)
            .map(|_| {
                let u: f64 = rng.random::<f64>() - 0.5;
                x = phi * x + u;
                x
            })
            .collect()
    }

    /// An AR(1) series x_t = phi x_{t-1} + e_t has rho_k = phi^k, so tau = (1 + phi)/(1 - phi):
    /// 19 for phi = 0.9. The estimate (truncated at the first non-positive rho) is within 15%.
    #[test]
    fn ar1_correlation_time() {
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        let x = ar1(&mut rng, 200_000, 0.9);
        let tau = correlation_samples(&x);
        assert!((tau / 19.0 - 1.0).abs() < 0.15, "{tau}");
        let white: Vec<f64> = (0..10_000).map(|_| rng.random::<f64>()).collect();
        assert!(correlation_samples(&white) < 1.2);
    }

    /// Blocks of 5 tau give an error of the mean that covers the truth (0) about as a standard
    /// error should: over 200 AR(1) series, |mean| <= 2 errors in 88-99% of them, where the naive
    /// sample error (std / sqrt(n)) covers far fewer.
    #[test]
    fn block_errors_cover_the_mean() {
        let mut rng = ChaCha8Rng::seed_from_u64(6);
        let (mut covered, mut naive_covered) = (0, 0);
        let trials = 200;
        for _ in 0..trials {
            let x = ar1(&mut rng, 4000, 0.9);
            let len = block_len(correlation_samples(&x));
            let (m, e) = mean_and_error(&block_means(&x, len));
            covered += usize::from(m.abs() <= 2.0 * e);
            let n = x.len() as f64;
            let var = x.iter().map(|v| (v - m).powi(2)).sum::<f64>() / (n - 1.0);
            naive_covered += usize::from(m.abs() <= 2.0 * (var / n).sqrt());
        }
        let share = covered as f64 / trials as f64;
        let naive = naive_covered as f64 / trials as f64;
        assert!((0.88..=0.99).contains(&share), "{share}");
        assert!(naive < 0.6, "naive {naive}");
    }

    /// Student's quantiles: the table's ends and the expansion beyond it (t_40 = 2.021,
    /// t_120 = 1.980) to 1e-3.
    #[test]
    fn student_quantiles() {
        assert_eq!(student_t95(1), 12.706);
        assert_eq!(student_t95(30), 2.042);
        assert!(
            (student_t95(40) - 2.021).abs() < 1e-3,
            "{}",
            student_t95(40)
        );
        assert!(
            (student_t95(120) - 1.980).abs() < 1e-3,
            "{}",
            student_t95(120)
        );
    }

    #[test]
    fn too_few_blocks_have_no_error() {
        let (m, e) = mean_and_error(&[1.0, 2.0, 3.0]);
        assert_eq!(m, 2.0);
        assert!(e.is_nan());
        assert_eq!(block_means(&[1.0, 2.0, 3.0, 4.0, 5.0], 2), vec![1.5, 3.5]);
    }
}
