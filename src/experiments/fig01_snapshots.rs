//! Fig. 1 (2D part): a picture of the w = 80 pile while it is fed (H = 20, T = 2), grains drawn as
//! circles coloured by speed on a log scale, and a particle dump of the same state in extended XYZ
//! (readable by OVITO and ParaView). The 3D part comes with the 3D engine.

use super::common::PileRun;
use crate::dem::config::FeedPoint;
use crate::dem::grain::Grains;
use crate::dem::{Linear, Vec2, D2};
use crate::experiment::{
    plot, Comparison, Experiment, ExperimentError, ResultDoc, RunContext, Table, Task,
};
use crate::observe::slope_angles;
use serde::Deserialize;

/// The experiment.
pub struct Fig01;

/// Profile parameters (`experiments/fig01_snapshots.toml`).
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct Params {
    /// Table width w [d]. Paper: 80.
    width: f64,
    /// Release height H [d].
    release_height: f64,
    /// Feed interval T [sqrt(d/g)].
    feed_interval: f64,
    /// Feeding before the snapshot [sqrt(d/g)].
    warmup: f64,
}

impl Experiment for Fig01 {
    fn name(&self) -> &'static str {
        "fig01_snapshots"
    }
    fn target(&self) -> &'static str {
        "fig1"
    }
    fn title(&self) -> &'static str {
        "Fig. 1: snapshot of the 2D pile (w = 80), coloured by speed"
    }

    /// 2: the task table gained the `touching` column.
    fn cache_version(&self) -> u32 {
        2
    }

    fn run(&self, ctx: &mut RunContext) -> Result<(), ExperimentError> {
        let p: Params = ctx.params()?;
        let pile = PileRun {
            width: p.width,
            release_height: p.release_height,
            feed_interval: p.feed_interval,
            feed: FeedPoint::Point { x: 0.0 },
            warmup: p.warmup,
            duration: 1.0,
            sample_dt: 1.0,
            dt: None,
            sleep: false,
        };
        let size = pile.size()?;
        ctx.seed("2d", 0);
        let tables = ctx.run_tasks(vec![Task::with_data("2d", 0, pile).sized(size)], |t| {
            let out = t.data.run(t.seed)?;
            let g = &out.grains;
            let n = g.len();
            Ok::<_, ExperimentError>(
                Table::new()
                    .with("x", "d", g.x.iter().map(|v| v.x).collect())
                    .with("y", "d", g.x.iter().map(|v| v.y).collect())
                    .with("diameter", "d", g.r.iter().map(|r| 2.0 * r).collect())
                    .with("vx", "sqrt(g d)", g.v.iter().map(|v| v.x).collect())
                    .with("vy", "sqrt(g d)", g.v.iter().map(|v| v.y).collect())
                    .with(
                        "fixed",
                        "1",
                        (0..n)
                            .map(|i| if g.is_fixed(i) { 1.0 } else { 0.0 })
                            .collect(),
                    )
                    .with(
                        "touching",
                        "1",
                        g.n_contacts
                            .iter()
                            .map(|&c| if c > 0 { 1.0 } else { 0.0 })
                            .collect(),
                    ),
            )
        })?;
        let t = &tables[0];
        let (x, y, d, vx, vy, fixed) = (
            t.values("x")?,
            t.values("y")?,
            t.values("diameter")?,
            t.values("vx")?,
            t.values("vy")?,
            t.values("fixed")?,
        );
        let speed: Vec<f64> = vx
            .iter()
            .zip(vy)
            .map(|(a, b)| Vec2::new(*a, *b).norm())
            .collect();
        let svg = plot::grains_svg(&plot::GrainsPlot {
            title: format!(
                "2D pile, w = {}, H = {}, T = {}, after {} time units of feeding",
                p.width, p.release_height, p.feed_interval, p.warmup
            ),
            x: x.to_vec(),
            y: y.to_vec(),
            r: d.iter().map(|d| 0.5 * d).collect(),
            value: speed.iter().map(|s| s.max(1e-6)).collect(),
            fixed: fixed.iter().map(|f| *f > 0.5).collect(),
            colour_label: "speed [sqrt(g d)]".into(),
            log_colour: true,
            colour_range: Some((1e-4, 10.0)),
            width_px: 1100,
        })?;
        ctx.write_svg("pile_2d.svg", svg)?;
        // Extended XYZ: one frame, z = 0, radius and velocity per grain, species table/grain.
        let mut xyz = format!(
            "{}\nLattice=\"{w} 0 0 0 {h} 0 0 0 1\" Origin=\"{o} -1 0\" Properties=species:S:1:pos:R:3:radius:R:1:velo:R:3 pbc=\"F F F\"\n",
            x.len(),
            w = p.width + 4.0,
            h = y.iter().cloned().fold(0.0, f64::max) + 2.0,
            o = -0.5 * p.width - 2.0
        );
        for i in 0..x.len() {
            let species = if fixed[i] > 0.5 { "T" } else { "G" };
            xyz.push_str(&format!(
                "{species} {} {} 0 {} {} {} 0\n",
                x[i],
                y[i],
                0.5 * d[i],
                vx[i],
                vy[i]
            ));
        }
        ctx.write_text("pile_2d.xyz", &xyz)?;
        // The slope angles of the pictured pile, from the same grains.
        let touching = t.values("touching")?;
        let mut grains = Grains::<D2>::default();
        for i in 0..x.len() {
            let k = grains.push(
                Vec2::new(x[i], y[i]),
                Vec2::new(vx[i], vy[i]),
                d[i],
                fixed[i] > 0.5,
            );
            grains.n_contacts[k] = touching[i] as u32;
        }
        let (left, right) = slope_angles(&grains, p.width);
        let mobile = fixed.iter().filter(|f| **f < 0.5).count();
        let moving = speed
            .iter()
            .zip(fixed)
            .filter(|(s, f)| **f < 0.5 && **s > 1e-2)
            .count();
        let mut doc = ResultDoc::new();
        doc.compare(
            Comparison::info("grains on the 2D pile", "", mobile as f64).with_paper_text("picture"),
        );
        doc.compare(Comparison::info(
            "fraction of grains moving faster than 0.01",
            "",
            moving as f64 / mobile as f64,
        ));
        doc.compare(
            Comparison::info("slope angle, left flank", "degrees", left).with_note(
                "least-squares line through the surface over 20%..80% of the half width",
            ),
        );
        doc.compare(Comparison::info(
            "slope angle, right flank",
            "degrees",
            right,
        ));
        doc.number("grains", mobile as f64);
        doc.number("slope_left_deg", left);
        doc.number("slope_right_deg", right);
        ctx.write_result(&doc)?;
        Ok(())
    }
}
