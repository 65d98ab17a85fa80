//! One module per figure or table of the paper. Each reads its profile from
//! `experiments/<name>.toml`, composes the engine and the analysis, and writes its data, plots and
//! result through the framework ([`crate::experiment`]). None owns any physics.

pub mod common;
pub mod fig01_snapshots;
pub mod fig02_parameters;
pub mod fig03_apex_series;
pub mod fig04_spectra;
pub mod fig06_angle_spectra;
pub mod fig07_alpha_phi;
pub mod fig10_random_feed;
pub mod fig13_fluctuation;
pub mod lifetime;
pub mod pile3d;

use crate::experiment::Registry;

/// Every experiment, in the paper's order.
pub fn registry() -> Registry {
    Registry::new(vec![
        &fig01_snapshots::Fig01,
        &fig02_parameters::Fig02,
        &fig03_apex_series::Fig03,
        &fig04_spectra::Fig04,
        &fig06_angle_spectra::Fig06,
        &fig07_alpha_phi::Fig07,
        &fig10_random_feed::Fig10,
        &fig13_fluctuation::Fig13,
        &lifetime::Lifetime,
    ])
    .expect("experiment names are unique")
}
