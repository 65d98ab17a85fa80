//! Fig. 12: k_l against time at T = 5, H = 20 on a narrow table (w = 20): a fluid slope, its k_l
//! swinging far more than on Fig. 11's wide table. Runs and reduces as [`super::slope_state`].

use super::slope_state::run_slope;
use crate::experiment::{Experiment, ExperimentError, RunContext};

/// Fig. 12: k_l at w = 20.
pub struct Fig12;

impl Experiment for Fig12 {
    fn name(&self) -> &'static str {
        "fig12_fluid_slope"
    }
    fn target(&self) -> &'static str {
        "fig12"
    }
    fn title(&self) -> &'static str {
        "Fig. 12: k_l against time on a narrow table, w = 20, H = 20, T = 5"
    }

    fn run(&self, ctx: &mut RunContext) -> Result<(), ExperimentError> {
        let (_, _, _, doc) = run_slope(ctx, "Fig. 12")?;
        ctx.write_result(&doc)?;
        Ok(())
    }
}
