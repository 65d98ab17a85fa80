//! One module per figure or table of the paper. Each reads its profile from
//! `experiments/<name>.toml`, composes the engine and the analysis, and writes its data, plots and
//! result through the framework ([`crate::experiment`]). None owns any physics.

use crate::experiment::Registry;

/// Every experiment, in the paper's order.
pub fn registry() -> Registry {
    Registry::new(vec![]).expect("experiment names are unique")
}
