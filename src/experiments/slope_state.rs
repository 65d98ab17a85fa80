//! What Figs. 11 and 12 share: k_l against time at T = 5, H = 20 on a wide table (Fig. 11,
//! w = 160) and a narrow one (Fig. 12, w = 20), on the same vertical scale. The paper: at
//! w = 160 k_l is small on average and stays at zero for long spells (a solid-like slope); at
//! w = 20 it swings far more (a fluid slope): the slope's state depends on w as well as on T.
//!
//! Each figure is its own experiment ([`super::fig11_solid_slope`],
//! [`super::fig12_fluid_slope`]): one pile run per replica, the observables cached as raw data
//! ([`run_slope`]). The plot shows k_l on the profile's fixed axis `[0, k_axis_max]` (the same in
//! both profiles) with the fraction of time k_l < `zero_energy` printed on it. Fig. 11 reads
//! Fig. 12's numbers (a cheap run) and compares the two slopes.

use super::common::{mean_sem, PileRun};
use crate::dem::config::FeedPoint;
use crate::experiment::{plot, Comparison, ExperimentError, ResultDoc, RunContext, Task};
use serde::Deserialize;

/// Profile parameters (`experiments/fig11_solid_slope.toml`, `fig12_fluid_slope.toml`).
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct Params {
    /// Table width w [d]. Paper: 160 (Fig. 11), 20 (Fig. 12).
    pub(super) width: f64,
    /// Release height H [d]. Paper: 20.
    pub(super) release_height: f64,
    /// Feed interval T [sqrt(d/g)]. Paper: 5.
    pub(super) feed_interval: f64,
    /// Independent replicas [1].
    pub(super) replicas: u64,
    /// Feeding before sampling [sqrt(d/g)].
    pub(super) warmup: f64,
    /// Sampled time per replica [sqrt(d/g)].
    pub(super) duration: f64,
    /// Sample interval [sqrt(d/g)].
    pub(super) sample_dt: f64,
    /// Put resting grains to sleep ([`crate::dem::sleep`]); a sleeping grain has exactly zero
    /// kinetic energy. Default false.
    #[serde(default)]
    pub(super) sleep: bool,
    /// k_l below this counts as zero ("k_l = 0" in the paper) [m g d]. Issue 6: 1e-6.
    pub(super) zero_energy: f64,
    /// A second, higher threshold reported beside it (its fraction depends less on how the
    /// last motions of resting grains end) [m g d].
    pub(super) quiet_energy: f64,
    /// Top of the vertical axis [m g d]; the same in both figures' profiles.
    pub(super) k_axis_max: f64,
    /// Time step [sqrt(d/g)]; absent: the default.
    #[serde(default)]
    pub(super) dt: Option<f64>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct PaperValues {
    /// The paper's words for this figure.
    pub(super) text: String,
    /// Fig. 11 only: the ratio std(k_l, w = 20) / std(k_l, w = 160) at and above which the
    /// swings count as "far larger" (our reading).
    #[serde(default)]
    pub(super) far_larger_ratio: Option<f64>,
}

/// What one figure measures, by name in its `[numbers]`.
pub(super) struct SlopeNumbers {
    pub(super) zero_fraction: f64,
    pub(super) quiet_fraction: f64,
    pub(super) longest_zero: f64,
    pub(super) mean: f64,
    pub(super) median: f64,
    pub(super) std: f64,
    pub(super) max: f64,
    /// Standard errors of `zero_fraction`, `mean` and `std` from blocks of the series
    /// ([`crate::analysis::blocks`]; NaN with fewer than 4 blocks).
    pub(super) zero_fraction_err: f64,
    pub(super) mean_err: f64,
    pub(super) std_err: f64,
    /// The correlation time of k_l [sqrt(d/g)] and the blocks' length [sqrt(d/g)] and number.
    pub(super) tau: f64,
    pub(super) block_time: f64,
    pub(super) blocks: usize,
}

/// Block estimates of k_l's mean, standard deviation and zero fraction over the replicas' series
/// `series` (blocks of 5 correlation times of each series, the longest correlation time of the
/// replicas): the error of the mean and fraction from the block means, that of the std from the
/// blocks' mean squared deviation from the overall `mean` (d std = d var / (2 std)). Returns
/// (zero_fraction_err, mean_err, std_err, tau samples, block samples, blocks).
fn block_errors(
    series: &[&[f64]],
    mean: f64,
    std: f64,
    zero: f64,
) -> (f64, f64, f64, f64, usize, usize) {
    use crate::analysis::blocks::{block_len, block_means, correlation_samples, mean_and_error};
    let tau = series
        .iter()
        .map(|x| correlation_samples(x))
        .fold(1.0, f64::max);
    let len = block_len(tau);
    let (mut means, mut sq, mut zeros) = (Vec::new(), Vec::new(), Vec::new());
    for x in series {
        means.extend(block_means(x, len));
        let d2: Vec<f64> = x.iter().map(|v| (v - mean).powi(2)).collect();
        sq.extend(block_means(&d2, len));
        let z: Vec<f64> = x.iter().map(|&v| f64::from(u8::from(v < zero))).collect();
        zeros.extend(block_means(&z, len));
    }
    let (_, mean_err) = mean_and_error(&means);
    let (_, var_err) = mean_and_error(&sq);
    let (_, zero_err) = mean_and_error(&zeros);
    let std_err = if std > 0.0 {
        var_err / (2.0 * std)
    } else {
        f64::NAN
    };
    (zero_err, mean_err, std_err, tau, len, means.len())
}

/// Fraction of samples below `e`, and the longest run of consecutive such samples (in samples).
fn below(k: &[f64], e: f64) -> (f64, usize) {
    let (mut n, mut run, mut longest) = (0usize, 0usize, 0usize);
    for &v in k {
        if v < e {
            n += 1;
            run += 1;
            longest = longest.max(run);
        } else {
            run = 0;
        }
    }
    (n as f64 / k.len().max(1) as f64, longest)
}

/// Runs one figure's pile replicas and reduces them to its numbers, plot and result (Fig. 11
/// adds the comparison with Fig. 12).
pub(super) fn run_slope(
    ctx: &mut RunContext,
    figure: &str,
) -> Result<(Params, PaperValues, SlopeNumbers, ResultDoc), ExperimentError> {
    let p: Params = ctx.params()?;
    let paper: PaperValues = ctx.paper_values_as()?;
    let run = PileRun {
        width: p.width,
        release_height: p.release_height,
        feed_interval: p.feed_interval,
        feed: FeedPoint::Point { x: 0.0 },
        warmup: p.warmup,
        duration: p.duration,
        sample_dt: p.sample_dt,
        dt: p.dt,
        sleep: p.sleep,
    };
    run.config(0)?;
    for (name, v) in [
        ("zero_energy", p.zero_energy),
        ("quiet_energy", p.quiet_energy),
        ("k_axis_max", p.k_axis_max),
    ] {
        if !(v.is_finite() && v > 0.0) {
            return Err(ExperimentError::wrap(
                "slope profile",
                format!("`{name}` = {v}: allowed a finite number > 0"),
            ));
        }
    }
    let size = run.size()?; // for `sandpile plan`'s cost estimate
    let tasks = (0..p.replicas)
        .map(|r| Task::with_data(format!("w={}", p.width), r, run.clone()).sized(size))
        .collect();
    let tables = ctx.run_tasks(tasks, |t| t.data.observables(t.seed, t.resume_dir))?;

    let mut all = Vec::new();
    let mut longest = 0usize;
    let mut zero_n = 0.0;
    let mut quiet_n = 0.0;
    let mut grains_first = Vec::new();
    let mut grains_last = Vec::new();
    for (r, table) in tables.iter().enumerate() {
        let t = table.values("t")?;
        let kl = table.values("k_l")?;
        let n = table.values("n_grains")?;
        let (zf, zl) = below(kl, p.zero_energy);
        let (qf, _) = below(kl, p.quiet_energy);
        zero_n += zf * kl.len() as f64;
        quiet_n += qf * kl.len() as f64;
        longest = longest.max(zl);
        let tenth = (n.len() / 10).max(1);
        grains_first.push(n[..tenth].iter().sum::<f64>() / tenth as f64);
        grains_last.push(n[n.len() - tenth..].iter().sum::<f64>() / tenth as f64);
        all.extend_from_slice(kl);
        let max = kl.iter().cloned().fold(0.0, f64::max);
        let clipped = if max > p.k_axis_max {
            format!("; clipped above {} (max {:.3})", p.k_axis_max, max)
        } else {
            String::new()
        };
        let svg = plot::time_series_svg(&plot::TimeSeriesPlot {
            title: format!(
                "{figure}, replica {r}: k_l, w = {}, H = {}, T = {}; k_l < {:e} for {:.1}% of the \
                 time{clipped}",
                p.width,
                p.release_height,
                p.feed_interval,
                p.zero_energy,
                100.0 * zf
            ),
            y: plot::Axis::linear("k_l [m g d]").with_range(0.0, p.k_axis_max),
            series: vec![plot::Series {
                label: "k_l".into(),
                x: t.to_vec(),
                y: kl.iter().map(|v| v.min(p.k_axis_max)).collect(),
            }],
            size: (1100, 480),
            ..Default::default()
        })?;
        ctx.write_svg(&format!("k_l_rep{r}.svg"), svg)?;
    }
    let total = all.len() as f64;
    let mean = all.iter().sum::<f64>() / total;
    let std = (all.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / total).sqrt();
    let mut sorted = all.clone();
    sorted.sort_by(f64::total_cmp);
    let median = if sorted.len() % 2 == 1 {
        sorted[sorted.len() / 2]
    } else {
        0.5 * (sorted[sorted.len() / 2 - 1] + sorted[sorted.len() / 2])
    };
    let series: Vec<&[f64]> = tables
        .iter()
        .map(|t| t.values("k_l"))
        .collect::<Result<_, _>>()?;
    let (zero_fraction_err, mean_err, std_err, tau, block, blocks) =
        block_errors(&series, mean, std, p.zero_energy);
    let numbers = SlopeNumbers {
        zero_fraction_err,
        mean_err,
        std_err,
        tau: tau * p.sample_dt,
        block_time: block as f64 * p.sample_dt,
        blocks,
        zero_fraction: zero_n / total,
        quiet_fraction: quiet_n / total,
        longest_zero: longest as f64 * p.sample_dt,
        mean,
        median,
        std,
        max: all.iter().cloned().fold(0.0, f64::max),
    };
    let mut doc = ResultDoc::new();
    doc.compare(
        Comparison::info(
            format!(
                "fraction of time k_l < {:e}, w = {}",
                p.zero_energy, p.width
            ),
            "",
            numbers.zero_fraction,
        )
        .with_paper_text(paper.text.clone())
        .with_note(format!(
            "longest spell {} sqrt(d/g) ({:.1} T); k_l < {:e} for {:.1}% of the time; sleeping \
             {}",
            numbers.longest_zero,
            numbers.longest_zero / p.feed_interval,
            p.quiet_energy,
            100.0 * numbers.quiet_fraction,
            if p.sleep {
                "on (a sleeping grain has exactly zero energy)"
            } else {
                "off"
            }
        )),
    );
    doc.compare(
        Comparison::info(
            format!("mean of k_l, w = {}", p.width),
            "m g d",
            numbers.mean,
        )
        .with_note(format!(
            "standard deviation {:.4}, max {:.4}",
            numbers.std, numbers.max
        )),
    );
    let label = format!("w = {}, T = {}", p.width, p.feed_interval);
    if let Some(c) = super::common::steady_state(&label, Some(&format!("w={}", p.width)), &tables) {
        doc.compare(c);
    }
    let (g0, _) = mean_sem(&grains_first);
    let (g1, _) = mean_sem(&grains_last);
    doc.notes.push(format!(
        "mobile grains: {g0:.0} over the first tenth of the sampled time, {g1:.0} over the last \
         ({} time units of warm-up)",
        p.warmup
    ));
    doc.notes.push(format!(
        "errors from {} blocks of {} time units (5 correlation times of k_l, tau = {:.1})",
        numbers.blocks, numbers.block_time, numbers.tau
    ));
    doc.number("width", p.width);
    doc.number("zero_fraction", numbers.zero_fraction);
    doc.number("zero_fraction_err", numbers.zero_fraction_err);
    doc.number("k_l_mean_err", numbers.mean_err);
    doc.number("k_l_std_err", numbers.std_err);
    doc.number("k_l_tau", numbers.tau);
    doc.number("quiet_fraction", numbers.quiet_fraction);
    doc.number("longest_zero", numbers.longest_zero);
    doc.number("k_l_mean", numbers.mean);
    doc.number("k_l_median", numbers.median);
    doc.number("k_l_std", numbers.std);
    doc.number("k_l_max", numbers.max);
    doc.number("grains_first_tenth", g0);
    doc.number("grains_last_tenth", g1);
    Ok((p, paper, numbers, doc))
}

#[cfg(test)]
mod tests {
    use super::{below, Params};

    /// The ci, quick and paper profiles of both figures parse, and share the vertical axis.
    #[test]
    fn every_profile_parses() {
        let dir = crate::experiment::experiments_dir();
        let check = crate::experiment::profile::check_all_profiles::<Params>;
        let wide = check(&dir, "fig11_solid_slope").unwrap();
        let narrow = check(&dir, "fig12_fluid_slope").unwrap();
        for (a, b) in wide.iter().zip(&narrow) {
            assert_eq!(a.k_axis_max, b.k_axis_max);
        }
    }

    /// Fraction of samples below the threshold and the longest run of them.
    #[test]
    fn below_counts_runs() {
        let k = [0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 2.0, 1e-7];
        let (f, l) = below(&k, 1e-6);
        assert_eq!((f, l), (6.0 / 8.0, 3));
        assert_eq!(below(&[1.0, 2.0], 1e-6), (0.0, 0));
    }
}
