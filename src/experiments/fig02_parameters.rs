//! Fig. 2: the parameter table of both sets, with the restitution coefficient e measured by the
//! engine (a head-on collision of two diameter-1 grains, and of one against an immovable grain,
//! at the default dt) beside the exact value of the contact ODE and the paper's "about 0.3"
//! (2D) and "about 0.2" (3D).

use crate::dem::collision::{run_collision, Partner};
use crate::dem::contact::{exact_collision, ContactParams};
use crate::dem::integrate::{default_dt, D_MIN};
use crate::dem::{D2, D3};
use crate::experiment::result::format_number;
use crate::experiment::{
    Comparison, Experiment, ExperimentError, ResultDoc, Rule, RunContext, Table, Task,
};
use serde::Deserialize;

/// The experiment.
pub struct Fig02;

/// Profile parameters (`experiments/fig02_parameters.toml`).
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct Params {
    /// Impact speed of the collisions [sqrt(g d)].
    speed: f64,
    /// Onset phase: where inside a step the grains touch, as a fraction of dt [1].
    onset_phase: f64,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct PaperValues {
    /// "about 0.3": the range read as agreeing.
    e_2d: [f64; 2],
    /// "about 0.2": the range read as agreeing.
    e_3d: [f64; 2],
}

#[derive(Clone, Copy)]
struct Case {
    dim: u8,
    partner: Partner,
}

impl Experiment for Fig02 {
    fn name(&self) -> &'static str {
        "fig02_parameters"
    }
    fn target(&self) -> &'static str {
        "fig2"
    }
    fn title(&self) -> &'static str {
        "Fig. 2: contact parameters and the restitution they give"
    }

    fn run(&self, ctx: &mut RunContext) -> Result<(), ExperimentError> {
        let p: Params = ctx.params()?;
        let paper: PaperValues = ctx.paper_values_as()?;
        let mut tasks = Vec::new();
        for dim in [2u8, 3] {
            for partner in [Partner::Fixed, Partner::Free] {
                let point = format!(
                    "{dim}d/{}",
                    if partner == Partner::Fixed {
                        "fixed"
                    } else {
                        "free"
                    }
                );
                ctx.seed(&point, 0);
                tasks.push(Task::with_data(point, 0, Case { dim, partner }));
            }
        }
        let (speed, phase) = (p.speed, p.onset_phase);
        let tables = ctx.run_tasks(tasks, move |t| {
            let c = t.data;
            let r = if c.dim == 2 {
                let pr = ContactParams::PAPER_2D;
                run_collision::<D2>(pr, c.partner, 1.0, speed, default_dt(&pr, D_MIN), phase)
            } else {
                let pr = ContactParams::PAPER_3D;
                run_collision::<D3>(pr, c.partner, 1.0, speed, default_dt(&pr, D_MIN), phase)
            }
            .map_err(|e| ExperimentError::wrap("collision", e))?;
            Ok::<_, ExperimentError>(
                Table::new()
                    .with("e", "1", vec![r.e])
                    .with("contact_time", "sqrt(d/g)", vec![r.contact_time])
                    .with("max_overlap", "d", vec![r.max_overlap])
                    .with("dt", "sqrt(d/g)", vec![r.dt]),
            )
        })?;

        let sets = [
            (2u8, ContactParams::PAPER_2D),
            (3u8, ContactParams::PAPER_3D),
        ];
        let mut table = Table::new();
        let names = [
            "k_n [m g/d]",
            "eta_n [m sqrt(g/d)]",
            "k_t [m g/d]",
            "eta_t [m sqrt(g/d)]",
            "mu",
        ];
        let values = |c: &ContactParams| vec![c.k_n, c.eta_n, c.k_t, c.eta_t, c.mu];
        table = table.with("dim", "1", vec![2.0, 3.0]);
        for (k, name) in ["k_n", "eta_n", "k_t", "eta_t", "mu"].iter().enumerate() {
            let unit = names[k]
                .split_once('[')
                .map_or("1", |(_, u)| u.trim_end_matches(']'));
            table = table.with(
                *name,
                unit,
                sets.iter().map(|(_, c)| values(c)[k]).collect(),
            );
        }
        let e_of = |i: usize| tables[i].values("e").map(|v| v[0]);
        let exact = |c: &ContactParams, m: f64| exact_collision(c.k_n, c.eta_n, m).e;
        table = table
            .with("e_fixed", "1", vec![e_of(0)?, e_of(2)?])
            .with(
                "e_fixed_exact",
                "1",
                sets.iter().map(|(_, c)| exact(c, 1.0)).collect(),
            )
            .with("e_free", "1", vec![e_of(1)?, e_of(3)?])
            .with(
                "e_free_exact",
                "1",
                sets.iter().map(|(_, c)| exact(c, 0.5)).collect(),
            )
            .with(
                "dt",
                "sqrt(d/g)",
                vec![tables[0].values("dt")?[0], tables[2].values("dt")?[0]],
            );
        ctx.write_table("parameters.csv", &table)?;

        let mut md = String::from("| parameter | 2D | 3D |\n| --- | --- | --- |\n");
        for (k, name) in names.iter().enumerate() {
            md.push_str(&format!(
                "| {name} | {} | {} |\n",
                values(&sets[0].1)[k],
                values(&sets[1].1)[k]
            ));
        }
        md.push_str(&format!(
            "| e, immovable partner (engine / exact / paper) | {:.4} / {:.4} / about 0.3 | {:.4} / {:.4} / about 0.2 |\n",
            e_of(0)?, exact(&sets[0].1, 1.0), e_of(2)?, exact(&sets[1].1, 1.0)
        ));
        md.push_str(&format!(
            "| e, two free grains (engine / exact) | {:.4} / {:.4} | {:.4} / {:.4} |\n",
            e_of(1)?,
            exact(&sets[0].1, 0.5),
            e_of(3)?,
            exact(&sets[1].1, 0.5)
        ));
        ctx.write_text("parameters.md", &md)?;

        let mut doc = ResultDoc::new();
        let note = |i: usize, exact: f64| -> Result<String, ExperimentError> {
            Ok(format!(
                "engine at default dt, speed {speed}; exact ODE {exact:.4}; relative error {:+.3}%",
                100.0 * (e_of(i)? / exact - 1.0)
            ))
        };
        doc.compare(
            Comparison::range(
                "e, 2D set, immovable partner",
                "",
                e_of(0)?,
                None,
                (paper.e_2d[0], paper.e_2d[1]),
                "about 0.3",
            )
            .with_note(note(0, exact(&sets[0].1, 1.0))?),
        );
        doc.compare(
            Comparison::range(
                "e, 3D set, immovable partner",
                "",
                e_of(2)?,
                None,
                (paper.e_3d[0], paper.e_3d[1]),
                "about 0.2",
            )
            .with_note(note(2, exact(&sets[1].1, 1.0))?),
        );
        doc.compare(free_grains_check(
            "e, 2D set, two free grains (vs exact ODE)",
            e_of(1)?,
            exact(&sets[0].1, 0.5),
            note(1, exact(&sets[0].1, 0.5))?,
        ));
        doc.compare(free_grains_check(
            "e, 3D set, two free grains (vs exact ODE)",
            e_of(3)?,
            exact(&sets[1].1, 0.5),
            note(3, exact(&sets[1].1, 0.5))?,
        ));
        for (i, key) in ["e_2d_fixed", "e_2d_free", "e_3d_fixed", "e_3d_free"]
            .iter()
            .enumerate()
        {
            doc.number(*key, e_of(i)?);
        }
        ctx.write_result(&doc)?;
        Ok(())
    }
}

/// Our check of the integrator against the exact solution of the contact ODE (not a number of
/// the paper's: it gives e only against an immovable partner): e within 0.2% of the exact value.
fn free_grains_check(quantity: &str, ours: f64, exact: f64, note: String) -> Comparison {
    let tolerance = 0.002 * exact;
    Comparison::claim(
        quantity,
        "",
        ours,
        None,
        format!("exact ODE {exact:.4} (docs/model.md, Restitution)"),
        Rule::near(
            exact,
            tolerance,
            format!(
                "within {} (0.2%) of the exact ODE's {}",
                format_number(tolerance),
                format_number(exact)
            ),
        ),
    )
    .as_check()
    .with_note(note)
}
