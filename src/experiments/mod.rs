//! One module per figure or table of the paper. Each reads its profile from
//! `experiments/<name>.toml`, composes the engine and the analysis, and writes its data, plots and
//! result through the framework ([`crate::experiment`]). None owns any physics.

pub mod common;
pub mod feed_stop;
pub mod fig01_snapshots;
pub mod fig02_parameters;
pub mod fig03_apex_series;
pub mod fig04_spectra;
pub mod fig05_alpha_vs_interval;
pub mod fig06_angle_spectra;
pub mod fig07_alpha_phi;
pub mod fig08_ke_map;
pub mod fig09_slow_modes;
pub mod fig10_random_feed;
pub mod fig11_solid_slope;
pub mod fig12_fluid_slope;
pub mod fig13_fluctuation;
pub mod fig14_rescaled_alpha;
pub mod freeze_effect;
pub mod lifetime;
pub mod mode_memory;
pub mod pile3d;
pub mod sleep_effect;
pub mod slope_state;
pub mod speed_vs_error;
pub mod width_interval_sweep;

use crate::experiment::Registry;

/// Every experiment, in the paper's order.
pub fn registry() -> Registry {
    Registry::new(vec![
        &fig01_snapshots::Fig01,
        &fig02_parameters::Fig02,
        &fig03_apex_series::Fig03,
        &fig04_spectra::Fig04,
        &fig05_alpha_vs_interval::Fig05,
        &fig06_angle_spectra::Fig06,
        &fig07_alpha_phi::Fig07,
        &fig08_ke_map::Fig08,
        &fig09_slow_modes::Fig09,
        &mode_memory::ModeMemory,
        &fig10_random_feed::Fig10,
        &fig11_solid_slope::Fig11,
        &fig12_fluid_slope::Fig12,
        &fig13_fluctuation::Fig13,
        &lifetime::Lifetime,
        &fig14_rescaled_alpha::Fig14,
        &speed_vs_error::SpeedVsError,
        &sleep_effect::SleepEffect,
        &freeze_effect::FreezeEffect,
    ])
    .expect("experiment names are unique")
}
