//! What sleeping and freezing change on the fed 3D pile (issues 5 and 7): the 3D figures' pile
//! (w = 30, H = 30 above the table, T = 2; [`super::pile3d`]) run three ways from the same
//! prepared pile with the same seed per replica:
//! - **off**: every grain integrated;
//! - **sleep**: resting grains put to sleep ([`crate::dem::sleep`], default thresholds);
//! - **freeze**: sleeping, and sleepers buried deeper than `[sleep.freeze] depth` for `time`
//!   frozen (the paper's 3D saving; defaults), as the 3D quick and paper profiles run.
//!
//! Compared, for sleep against off and for freeze against sleep: the means of the apex height
//! z_top, the grains on the table, the flank's slope angle
//! ([`crate::observe::surface3d::radial_slope_angle`], sampled with the series), the horizontal
//! momentum |p| = sqrt(p_1^2 + p_2^2), and alpha of the apex azimuth phi's spectrum (Fig. 6's
//! observable, over this profile's window). Errors: each replica's series is cut into `blocks`
//! equal blocks and the standard error taken over all blocks of all replicas (alpha: the fit's
//! standard error). The runs of a replica share the seed but the dynamics is chaotic, so the
//! runs decorrelate within a few time units and a difference's error is the two errors combined;
//! a difference counts as "no change" within `max_z` of them.
//!
//! Cost: each task records its awake grains at every sample; the work ratio of a variant over
//! another is the awake grains summed over the samples (deterministic). Wall seconds of the tasks
//! run in an invocation are in `summary.md` (not hashed: cached tasks show none).
//!
//! Composition only: the physics is in [`crate::dem`], the statistics in [`crate::analysis`].

use super::common::{block_mean, block_stat, column_sum, FittedSpectrum, Pair};
use super::pile3d::Pile3dRun;
use crate::experiment::{
    plot, Comparison, Experiment, ExperimentError, ResultDoc, RunContext, Table, Task,
};
use crate::observe::surface3d::radial_slope_angle;
use crate::simulate::pile_cache_dir;
use serde::Deserialize;
use std::collections::BTreeMap;
use std::sync::Mutex;

/// The experiment.
pub struct FreezeEffect;

/// Profile parameters (`experiments/freeze_effect.toml`).
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct Params {
    /// Table diameter w [d]. The 3D figures: 30.
    width: f64,
    /// Release height H above the table [d]. The 3D figures: 30.
    release_height: f64,
    /// Feed interval T [sqrt(d/g)]. Fig. 6: 2.
    feed_interval: f64,
    /// Replicas per variant (the same seeds for the three variants) [1].
    replicas: u64,
    /// Feeding before sampling [sqrt(d/g)] (freezing needs `[sleep.freeze] time` = 20 of it to
    /// engage).
    warmup: f64,
    /// Sampled time per run [sqrt(d/g)].
    duration: f64,
    /// Sample interval [sqrt(d/g)].
    sample_dt: f64,
    /// Fit window of the phi spectrum [f_lo, f_hi] [1/sqrt(d/g)].
    fit: [f64; 2],
    /// Longest settling time of the initial pile [sqrt(d/g)] (as the 3D figures', so that the
    /// prepared pile is shared).
    settle_max_time: f64,
    /// Blocks per series for the standard errors [1].
    blocks: usize,
    /// A difference within `max_z` combined standard errors counts as no change [1].
    max_z: f64,
}

/// The three variants: name, sleep, freeze.
const VARIANTS: [(&str, bool, bool); 3] = [
    ("off", false, false),
    ("sleep", true, false),
    ("freeze", true, true),
];

/// The comparisons made: (changed variant, reference variant) indices into [`VARIANTS`].
const CONTRASTS: [(usize, usize); 2] = [(1, 0), (2, 1)];

/// Mean of |p| = sqrt(p_1^2 + p_2^2) over samples `a..b`.
fn mean_p(t: &Table, a: usize, b: usize) -> Result<Option<f64>, ExperimentError> {
    let (p1, p2) = (&t.values("p_1")?[a..b], &t.values("p_2")?[a..b]);
    let s: f64 = p1.iter().zip(p2).map(|(x, y)| x.hypot(*y)).sum();
    Ok(Some(s / (b - a) as f64))
}

/// Mean of the flank angle over the samples `a..b` where it is defined (`slope_valid`).
fn mean_slope(t: &Table, a: usize, b: usize) -> Result<Option<f64>, ExperimentError> {
    let (s, ok) = (&t.values("slope")?[a..b], &t.values("slope_valid")?[a..b]);
    let v: Vec<f64> = s
        .iter()
        .zip(ok)
        .filter(|(_, &k)| k != 0.0)
        .map(|(x, _)| *x)
        .collect();
    Ok((!v.is_empty()).then(|| v.iter().sum::<f64>() / v.len() as f64))
}

impl Experiment for FreezeEffect {
    fn name(&self) -> &'static str {
        "freeze_effect"
    }
    fn target(&self) -> &'static str {
        "freeze-effect"
    }
    fn title(&self) -> &'static str {
        "Sleeping and freezing on the fed 3D pile (w = 30, H = 30, T = 2): what they change and \
         what they save"
    }

    fn run(&self, ctx: &mut RunContext) -> Result<(), ExperimentError> {
        let p: Params = ctx.params()?;
        if p.blocks < 2 {
            return Err(ExperimentError::wrap(
                "freeze_effect profile",
                format!("blocks = {}: must be at least 2", p.blocks),
            ));
        }
        let point = format!("w={} T={}", p.width, p.feed_interval);
        let radius = 0.5 * p.width;
        let mut tasks = Vec::new();
        for (name, sleep, freeze) in VARIANTS {
            let run = Pile3dRun {
                width: p.width,
                release_height: p.release_height,
                feed_interval: p.feed_interval,
                warmup: p.warmup,
                duration: p.duration,
                sample_dt: p.sample_dt,
                dt: None,
                settle_max_time: p.settle_max_time,
                sleep,
                freeze,
            };
            let size = run.size()?;
            for r in 0..p.replicas {
                // The same point and replica (hence seed) for the three variants.
                tasks.push(
                    Task::with_data(point.clone(), r, run.clone())
                        .keyed(format!("{point}/{name}/rep={r}"))
                        .sized(size),
                );
            }
        }
        let walls: Mutex<BTreeMap<String, f64>> = Mutex::new(BTreeMap::new());
        let tables = ctx.run_tasks(tasks, |t| {
            let start = std::time::Instant::now();
            let (table, _) = t.data.run_with(
                t.seed,
                &pile_cache_dir(),
                Some(t.resume_dir),
                &[("slope", "deg"), ("slope_valid", "1")],
                |s| {
                    // NaN (fewer than 3 annuli with grains) is stored as 0, flagged.
                    let a = radial_slope_angle(&s.world.grains, radius);
                    if a.is_finite() {
                        vec![a, 1.0]
                    } else {
                        vec![0.0, 0.0]
                    }
                },
            )?;
            walls
                .lock()
                .map_err(|_| ExperimentError::wrap("wall times", "lock poisoned"))?
                .insert(t.key.to_string(), start.elapsed().as_secs_f64());
            Ok::<_, ExperimentError>(table)
        })?;
        let walls = walls.into_inner().unwrap_or_default();
        let n = p.replicas as usize;
        let by_variant: Vec<Vec<&Table>> = (0..VARIANTS.len())
            .map(|v| tables[v * n..(v + 1) * n].iter().collect())
            .collect();

        // Per variant: (value, error) of each quantity.
        let quantities: [(&str, &str); 6] = [
            ("apex height z_top", "d"),
            ("grains on the table", "1"),
            ("flank slope angle", "deg"),
            ("horizontal momentum |p|", "m sqrt(g d)"),
            ("alpha of phi", "1"),
            ("awake fraction of the grains", "1"),
        ];
        let mut values: Vec<Vec<(f64, f64)>> = Vec::new();
        let mut curves = Vec::new();
        for (v, ts) in by_variant.iter().enumerate() {
            let nb = p.blocks;
            let phi: Vec<Vec<f64>> = ts
                .iter()
                .map(|t| t.values("phi").map(<[f64]>::to_vec))
                .collect::<Result<_, _>>()?;
            let fs = FittedSpectrum::of(&phi, p.sample_dt, p.fit)?;
            curves.push(fs.curve(&format!("phi, {}", VARIANTS[v].0), None));
            let awake = |t: &Table, a: usize, b: usize| -> Result<Option<f64>, ExperimentError> {
                let (w, g) = (&t.values("n_awake")?[a..b], &t.values("n_grains")?[a..b]);
                Ok(Some(w.iter().sum::<f64>() / g.iter().sum::<f64>().max(1.0)))
            };
            values.push(vec![
                block_stat(ts, nb, block_mean("z_top"))?,
                block_stat(ts, nb, block_mean("n_table"))?,
                block_stat(ts, nb, mean_slope)?,
                block_stat(ts, nb, mean_p)?,
                (fs.fit.alpha, fs.alpha_err()),
                block_stat(ts, nb, awake)?,
            ]);
        }

        let mut doc = ResultDoc::new();
        let mut summary = format!(
            "# Sleeping and freezing on the fed 3D pile\n\nw = {}, H = {}, T = {}; {} replicas x \
             {} time units per variant after {} of feeding; errors over {} blocks per series \
             (alpha: fit standard error, window {}..{}).\n\n| quantity | off | sleep | freeze |\n\
             | --- | --- | --- | --- |\n",
            p.width,
            p.release_height,
            p.feed_interval,
            p.replicas,
            p.duration,
            p.warmup,
            p.blocks,
            p.fit[0],
            p.fit[1]
        );
        for (q, (name, unit)) in quantities.iter().enumerate() {
            summary.push_str(&format!("| {name} [{unit}] |"));
            for v in &values {
                summary.push_str(&format!(" {:.4} +- {:.4} |", v[q].0, v[q].1));
            }
            summary.push('\n');
        }
        summary.push_str("\nDifferences (z: the difference over its combined error):\n\n");
        let (mut compared, mut changed) = (0, 0);
        let mut table_cols: [Vec<f64>; 5] = Default::default();
        // The awake fraction is what the savings are made of: reported, not tested for change.
        for &(on, off) in &CONTRASTS {
            let (on_name, off_name) = (VARIANTS[on].0, VARIANTS[off].0);
            for (q, (name, unit)) in quantities.iter().enumerate().take(5) {
                let pair = Pair {
                    off: values[off][q],
                    on: values[on][q],
                };
                if !(pair.diff().is_finite() && pair.sigma().is_finite()) {
                    // Undefined in one of the runs (e.g. no flank on a tiny table): not compared.
                    summary.push_str(&format!(
                        "- {on_name} - {off_name}: {name}: undefined, not compared\n"
                    ));
                    continue;
                }
                let z = pair.z();
                let ok = z.is_finite() && z.abs() <= p.max_z;
                compared += 1;
                if !ok {
                    changed += 1;
                }
                summary.push_str(&format!(
                    "- {on_name} - {off_name}: {name} {:.4} +- {:.4} (z = {:.2})\n",
                    pair.diff(),
                    pair.sigma(),
                    z
                ));
                doc.compare(
                    Comparison::claim(
                        format!("{on_name} - {off_name}: {name}"),
                        *unit,
                        pair.diff(),
                        Some(pair.sigma()),
                        "changes nothing that matters (our check)",
                        super::common::no_change_rule(name, unit, pair.off.0),
                    )
                    .as_check()
                    .with_note(format!(
                        "{off_name} {:.4} +- {:.4}, {on_name} {:.4} +- {:.4}; difference {:.4} \
                         +- {:.4} (z = {:.2})",
                        pair.off.0,
                        pair.off.1,
                        pair.on.0,
                        pair.on.1,
                        pair.diff(),
                        pair.sigma(),
                        z
                    )),
                );
                for (k, x) in [
                    (on * 10 + off) as f64,
                    q as f64,
                    pair.diff(),
                    pair.sigma(),
                    z,
                ]
                .into_iter()
                .enumerate()
                {
                    table_cols[k].push(if x.is_finite() { x } else { 0.0 });
                }
            }
        }
        doc.number("quantities_compared", compared as f64);
        doc.number("quantities_beyond_max_z", changed as f64);
        let [a, b, c, d, e] = table_cols;
        ctx.write_table(
            "differences.csv",
            &Table::new()
                .with("contrast", "10 x changed + reference variant index", a)
                .with("quantity_index", "1", b)
                .with("difference", "", c)
                .with("difference_err", "", d)
                .with("z", "1", e),
        )?;
        let mut obs = Table::new().with(
            "quantity_index",
            "1",
            (0..quantities.len()).map(|q| q as f64).collect(),
        );
        // Undefined values (NaN: e.g. no flank angle on a tiny table) are written as 0.
        let finite = |x: f64| if x.is_finite() { x } else { 0.0 };
        for (v, (name, ..)) in VARIANTS.iter().enumerate() {
            let (m, e): (Vec<f64>, Vec<f64>) = values[v]
                .iter()
                .map(|&(m, e)| (finite(m), finite(e)))
                .unzip();
            obs = obs
                .with(*name, "", m)
                .with(format!("{name}_err").as_str(), "", e);
        }
        ctx.write_table("observables.csv", &obs)?;

        // Cost: awake grains summed over the samples (deterministic), wall (this invocation).
        let work: Vec<f64> = by_variant
            .iter()
            .map(|ts| column_sum(ts, "n_awake"))
            .collect::<Result<_, _>>()?;
        summary.push_str(
            "\nCost (sampled period only): work = awake grains summed over the samples; wall = \
             the tasks' wall seconds in the run that wrote this file (none for cached tasks; \
             one core each, machine shared; includes the warm-up).\n\n",
        );
        for (v, (name, ..)) in VARIANTS.iter().enumerate() {
            let prefix = format!("{point}/{name}/");
            let wall: Vec<f64> = walls
                .iter()
                .filter(|(k, _)| k.starts_with(&prefix))
                .map(|(_, w)| *w)
                .collect();
            let wall = if wall.is_empty() {
                "wall: cached".to_string()
            } else {
                format!("wall {:.1} s", wall.iter().sum::<f64>())
            };
            let ratio = work[0] / work[v].max(1.0);
            doc.number(format!("work_ratio_off_over_{name}"), ratio);
            summary.push_str(&format!(
                "- {name}: work ratio off / {name} = {ratio:.2}; {wall}\n"
            ));
            let frozen: f64 = by_variant[v]
                .iter()
                .map(|t| {
                    t.values("n_frozen")
                        .map(|x| x.iter().sum::<f64>() / x.len() as f64)
                })
                .sum::<Result<f64, _>>()?
                / n as f64;
            doc.number(format!("frozen_mean_{name}"), frozen);
        }
        for (q, (name, ..)) in quantities.iter().enumerate() {
            for (v, (vname, ..)) in VARIANTS.iter().enumerate() {
                let key = name.replace([' ', '|'], "_");
                if values[v][q].0.is_finite() {
                    doc.number(format!("{key}_{vname}"), values[v][q].0);
                }
            }
        }
        doc.compare(
            Comparison::info(
                "work ratio off / freeze (grain-steps integrated)",
                "1",
                work[0] / work[2].max(1.0),
            )
            .with_note(format!(
                "off / sleep {:.2}; awake fraction off {:.3}, sleep {:.3}, freeze {:.3}",
                work[0] / work[1].max(1.0),
                values[0][5].0,
                values[1][5].0,
                values[2][5].0
            )),
        );
        summary.push_str(&format!(
            "\n{changed} of {compared} differences beyond {} combined standard errors.\n",
            p.max_z
        ));
        ctx.write_text("summary.md", &summary)?;
        doc.notes.push(format!(
            "the same seed per replica for the three variants; errors over {} blocks per series \
             (alpha: the fit's standard error); a difference counts as no change within {} \
             combined errors",
            p.blocks, p.max_z
        ));

        let svg = plot::spectrum_svg(&plot::SpectrumPlot {
            y: plot::Axis::log("S(f) [rad² per frequency bin]"),
            title: format!(
                "3D, w = {}, T = {}: S(f) of phi, sleeping and freezing off and on",
                p.width, p.feed_interval
            ),
            curves,
            ..Default::default()
        })?;
        ctx.write_svg("spectrum_phi.svg", svg)?;
        let mut series = Vec::new();
        for (v, (name, ..)) in VARIANTS.iter().enumerate() {
            let t = by_variant[v][0];
            series.push(plot::Series {
                label: format!("z_top, {name}"),
                x: t.values("t")?.to_vec(),
                y: t.values("z_top")?.to_vec(),
            });
        }
        let svg = plot::time_series_svg(&plot::TimeSeriesPlot {
            title: "apex height, replica 0 of each variant".into(),
            y: plot::Axis::linear("z_top [d]"),
            series,
            ..Default::default()
        })?;
        ctx.write_svg("z_top.svg", svg)?;
        ctx.write_result(&doc)?;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The ci, quick and paper profiles of `experiments/freeze_effect.toml` all parse.
    #[test]
    fn every_profile_parses() {
        let dir = crate::experiment::experiments_dir();
        let all = crate::experiment::profile::check_all_profiles::<Params>(&dir, "freeze_effect")
            .unwrap();
        assert_eq!(all.len(), 3);
    }

    /// |p| of a block: the mean of sqrt(p_1^2 + p_2^2) (3-4-5 triangles give 5).
    #[test]
    fn momentum_magnitude() {
        let t = Table::new()
            .with("t", "", vec![1.0, 2.0])
            .with("p_1", "", vec![3.0, -3.0])
            .with("p_2", "", vec![4.0, 4.0]);
        assert_eq!(mean_p(&t, 0, 2).unwrap(), Some(5.0));
    }
}
