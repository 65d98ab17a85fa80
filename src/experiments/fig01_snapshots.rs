//! Fig. 1: pictures of the piles while they are fed. (a) the 2D pile, w = 80 (H = 20, T = 2),
//! grains drawn as circles coloured by speed on a log scale; (b) the 3D pile, w = 30 (H = 30
//! above the table, T = 2), drawn in an oblique view (spheres as circles sorted far to near) and
//! from above (sorted low to high), coloured by height. Each state is also dumped for OVITO
//! (extended XYZ) and ParaView (legacy VTK, [`crate::observe::dump`]).

use super::common::PileRun;
use super::pile3d::Pile3dRun;
use crate::dem::config::FeedPoint;
use crate::dem::grain::Grains;
use crate::dem::{Linear, Vec2, Vec3, D2, D3};
use crate::experiment::{
    plot, Comparison, Experiment, ExperimentError, ResultDoc, RunContext, Table, Task,
};
use crate::observe::dump::{extended_xyz, vtk_polydata, ParticleFrame};
use crate::observe::slope_angles;
use crate::observe::surface3d::radial_slope_angle;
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
    /// The 3D pile (the `[<profile>.pile_3d]` table).
    pile_3d: Params3d,
}

/// The 3D part's parameters.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct Params3d {
    /// Table diameter w [d]. Paper: 30.
    width: f64,
    /// Release height H above the table [d]. Paper: 30.
    release_height: f64,
    /// Feed interval T [sqrt(d/g)].
    feed_interval: f64,
    /// Feeding before the snapshot [sqrt(d/g)].
    warmup: f64,
    /// Longest settling time of the initial pile [sqrt(d/g)].
    settle_max_time: f64,
    /// Sleeping of resting grains (default thresholds).
    sleep: bool,
    /// Freezing of long-buried grains (default criterion; needs `sleep`).
    freeze: bool,
}

/// Elevation of the oblique 3D view above the horizontal [degrees].
const VIEW_ELEVATION_DEG: f64 = 30.0;

/// What a snapshot task runs.
enum Snapshot {
    /// The 2D pile.
    Flat(PileRun),
    /// The 3D pile.
    Solid(Pile3dRun),
}

/// A 2D task table: the grains at the snapshot.
fn grains_table_2d(g: &Grains<D2>) -> Table {
    let n = g.len();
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
        )
}

/// A 3D task table: the grains at the snapshot.
fn grains_table_3d(g: &Grains<D3>) -> Table {
    let n = g.len();
    Table::new()
        .with("x", "d", g.x.iter().map(|v| v.x).collect())
        .with("y", "d", g.x.iter().map(|v| v.y).collect())
        .with("z", "d", g.x.iter().map(|v| v.z).collect())
        .with("diameter", "d", g.r.iter().map(|r| 2.0 * r).collect())
        .with("vx", "sqrt(g d)", g.v.iter().map(|v| v.x).collect())
        .with("vy", "sqrt(g d)", g.v.iter().map(|v| v.y).collect())
        .with("vz", "sqrt(g d)", g.v.iter().map(|v| v.z).collect())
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
        )
}

impl Experiment for Fig01 {
    fn name(&self) -> &'static str {
        "fig01_snapshots"
    }
    fn target(&self) -> &'static str {
        "fig1"
    }
    fn title(&self) -> &'static str {
        "Fig. 1: snapshots of the 2D pile (w = 80), coloured by speed, and of the 3D pile (w = 30), \
         coloured by height"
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
        let size_2d = pile.size()?;
        let q = &p.pile_3d;
        let pile3 = Pile3dRun {
            width: q.width,
            release_height: q.release_height,
            feed_interval: q.feed_interval,
            warmup: q.warmup,
            duration: 1.0,
            sample_dt: 1.0,
            dt: None,
            settle_max_time: q.settle_max_time,
            sleep: q.sleep,
            freeze: q.freeze,
        };
        let size_3d = pile3.size()?;
        ctx.seed("2d", 0);
        // Both snapshots in one task list, so that they run side by side.
        let tables = ctx.run_tasks(
            vec![
                Task::with_data("2d", 0, Snapshot::Flat(pile)).sized(size_2d),
                Task::with_data("3d", 0, Snapshot::Solid(pile3.clone())).sized(size_3d),
            ],
            |t| match &t.data {
                Snapshot::Flat(run) => Ok::<_, ExperimentError>(grains_table_2d(
                    &run.run(t.seed, t.resume_dir)?.grains,
                )),
                Snapshot::Solid(run) => run
                    .run(t.seed, t.resume_dir)
                    .map(|(_, g)| grains_table_3d(&g)),
            },
        )?;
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
        // Dumps: one frame, z = 0, radius and velocity per grain, species Si (fixed) / C (free).
        let frame = ParticleFrame {
            x: (0..x.len()).map(|i| [x[i], y[i], 0.0]).collect(),
            v: (0..x.len()).map(|i| [vx[i], vy[i], 0.0]).collect(),
            radius: d.iter().map(|d| 0.5 * d).collect(),
            fixed: fixed.iter().map(|f| *f > 0.5).collect(),
            origin: [-0.5 * p.width - 2.0, -1.0, 0.0],
            lengths: [
                p.width + 4.0,
                y.iter().cloned().fold(0.0, f64::max) + 2.0,
                1.0,
            ],
        };
        let dump_err = |e: String| ExperimentError::wrap("particle dump", e);
        ctx.write_text("pile_2d.xyz", &extended_xyz(&frame).map_err(dump_err)?)?;
        ctx.write_text(
            "pile_2d.vtk",
            &vtk_polydata(&frame, "sandpile Fig. 1a: 2D pile").map_err(dump_err)?,
        )?;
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
        run_3d(ctx, q, &tables[1], &mut doc)?;
        ctx.write_result(&doc)?;
        Ok(())
    }
}

/// The 3D part: the two pictures, the dumps and the 3D numbers from the snapshot's table `t`.
fn run_3d(
    ctx: &mut RunContext,
    q: &Params3d,
    t: &Table,
    doc: &mut ResultDoc,
) -> Result<(), ExperimentError> {
    let (x, y, z, d) = (
        t.values("x")?,
        t.values("y")?,
        t.values("z")?,
        t.values("diameter")?,
    );
    let (vx, vy, vz) = (t.values("vx")?, t.values("vy")?, t.values("vz")?);
    let (fixed, touching) = (t.values("fixed")?, t.values("touching")?);
    let n = x.len();
    let r: Vec<f64> = d.iter().map(|d| 0.5 * d).collect();
    let is_fixed: Vec<bool> = fixed.iter().map(|f| *f > 0.5).collect();
    let z_max = (0..n)
        .filter(|&i| !is_fixed[i])
        .map(|i| z[i] + r[i])
        .fold(1.0, f64::max);
    // Colours span the pile's grains (those touching another grain or the table); a fed
    // grain in flight above takes the top colour.
    let z_pile = (0..n)
        .filter(|&i| !is_fixed[i] && touching[i] > 0.5)
        .map(|i| z[i])
        .fold(0.5, f64::max);
    let caption = format!(
        "3D pile, w = {}, H = {}, T = {}, fed for {}",
        q.width, q.release_height, q.feed_interval, q.warmup
    );
    // Oblique view: looking along (0, cos e, -sin e) from y < 0 and above; screen up is
    // (0, sin e, cos e). Far grains first, so near ones cover them.
    let (se, ce) = VIEW_ELEVATION_DEG.to_radians().sin_cos();
    let depth = |i: usize| y[i] * ce - z[i] * se;
    // The fed grains in flight high above the pile are left out of the pictures (not the dumps).
    let shown: Vec<usize> = (0..n).filter(|&i| z[i] <= z_pile + 3.0).collect();
    let caption = if shown.len() < n {
        format!("{caption} ({} falling grains not drawn)", n - shown.len())
    } else {
        caption
    };
    let mut order = shown.clone();
    order.sort_by(|&a, &b| depth(b).total_cmp(&depth(a)).then(a.cmp(&b)));
    let view = |order: &[usize], sx: &dyn Fn(usize) -> f64, sy: &dyn Fn(usize) -> f64, title| {
        plot::grains_svg(&plot::GrainsPlot {
            title,
            x: order.iter().map(|&i| sx(i)).collect(),
            y: order.iter().map(|&i| sy(i)).collect(),
            r: order.iter().map(|&i| r[i]).collect(),
            value: order.iter().map(|&i| z[i]).collect(),
            fixed: order.iter().map(|&i| is_fixed[i]).collect(),
            colour_label: "height z [d]".into(),
            log_colour: false,
            colour_range: Some((0.0, z_pile)),
            width_px: 1000,
        })
    };
    let svg = view(
        &order,
        &|i| x[i],
        &|i| y[i] * se + z[i] * ce,
        format!("{caption}: seen from {VIEW_ELEVATION_DEG} degrees up"),
    )?;
    ctx.write_svg("pile_3d.svg", svg)?;
    let mut order = shown;
    order.sort_by(|&a, &b| z[a].total_cmp(&z[b]).then(a.cmp(&b)));
    let svg = view(
        &order,
        &|i| x[i],
        &|i| y[i],
        format!("{caption}: seen from above"),
    )?;
    ctx.write_svg("pile_3d_top.svg", svg)?;
    let half = 0.5 * q.width;
    let frame = ParticleFrame {
        x: (0..n).map(|i| [x[i], y[i], z[i]]).collect(),
        v: (0..n).map(|i| [vx[i], vy[i], vz[i]]).collect(),
        radius: r.clone(),
        fixed: is_fixed.clone(),
        origin: [-half - 2.0, -half - 2.0, -1.0],
        lengths: [q.width + 4.0, q.width + 4.0, z_max + 3.0],
    };
    let dump_err = |e: String| ExperimentError::wrap("particle dump", e);
    ctx.write_text("pile_3d.xyz", &extended_xyz(&frame).map_err(dump_err)?)?;
    ctx.write_text(
        "pile_3d.vtk",
        &vtk_polydata(&frame, "sandpile Fig. 1b: 3D pile").map_err(dump_err)?,
    )?;

    let mut grains = Grains::<D3>::default();
    for i in 0..n {
        let k = grains.push(
            Vec3::new(x[i], y[i], z[i]),
            Vec3::new(vx[i], vy[i], vz[i]),
            d[i],
            is_fixed[i],
        );
        grains.n_contacts[k] = touching[i] as u32;
    }
    let slope = radial_slope_angle(&grains, half);
    let apex = crate::observe::sample_3d(&grains, 0.0, 0.0, half);
    let mobile = is_fixed.iter().filter(|f| !**f).count();
    doc.compare(
        Comparison::info("grains on the 3D pile", "", mobile as f64).with_paper_text("picture"),
    );
    doc.compare(
        Comparison::info("apex height z_top (3D)", "d", apex.z_top)
            .with_note("centre of the highest mobile grain touching another grain or a wall"),
    );
    if slope.is_finite() {
        doc.compare(
            Comparison::info("slope angle of the 3D flank", "degrees", slope).with_note(
                "least-squares line through the radial profile of the surface over 20%..80% \
                     of the table's radius",
            ),
        );
        doc.number("slope_3d_deg", slope);
    } else {
        doc.notes.push(format!(
            "The 3D table (w = {}) is too small for a flank slope (fewer than 3 annuli \
                 between 20% and 80% of its radius).",
            q.width
        ));
    }
    doc.number("grains_3d", mobile as f64);
    doc.number("z_top_3d", apex.z_top);
    Ok(())
}
