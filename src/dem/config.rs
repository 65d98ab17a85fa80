//! Scene configuration: what `sandpile simulate CONFIG.toml` reads and what experiments build from
//! their profiles. Unknown keys are rejected; every value is checked and a bad one is reported
//! with its field name and allowed range.

use super::contact::ContactParams;
use super::error::DemError;
use super::integrate::{default_dt, validate_dt, D_MIN};
use super::sleep::SleepConfig;
use serde::{Deserialize, Serialize};
use std::path::Path;

/// Where fed grains are released horizontally.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum FeedPoint {
    /// Always at x_f = `x` [d] (default: 0, the table's centre).
    Point {
        /// Feed point x_f [d]. Default 0.
        #[serde(default)]
        x: f64,
    },
    /// x_f uniform over the table, |x_f| <= w/2, outside the zone |x_f| < `exclude_half_width`
    /// (the paper's Fig. 10: w_e = 10; 0 feeds uniformly over the whole table).
    Uniform {
        /// Half width w_e [d] of the excluded central zone. Default 0.
        #[serde(default)]
        exclude_half_width: f64,
    },
}

impl Default for FeedPoint {
    fn default() -> Self {
        FeedPoint::Point { x: 0.0 }
    }
}

/// The height fed grains are released from.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum Release {
    /// H above the pile's surface directly below the feed point (the paper's 2D rule).
    #[default]
    AboveSurface,
    /// H above the table (the paper's 3D rule).
    AboveTable,
}

/// How the initial pile is built before measuring (by pouring a lattice and letting it settle).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PileConfig {
    /// Slope [degrees] of the triangle of grains placed on the table before settling. Default 35
    /// (it settles to about the slope a fed pile keeps, so little warm-up is needed).
    pub fill_angle_deg: f64,
    /// Settling ends when the largest grain speed is below this [sqrt(g d)]. Default 1e-3.
    pub settle_speed: f64,
    /// Longest settling time [sqrt(d/g)]. Default 500.
    pub settle_max_time: f64,
}

impl Default for PileConfig {
    fn default() -> Self {
        PileConfig {
            fill_angle_deg: 35.0,
            settle_speed: 1e-3,
            settle_max_time: 500.0,
        }
    }
}

/// A 2D or 3D scene: table, feeding, run length, sampling.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SceneConfig {
    /// Dimension, 2 or 3. Default 2.
    #[serde(default = "default_dim")]
    pub dim: u8,
    /// Table width w [d] (2D: the number of diameter-1 table grains; 3D: the disc's diameter).
    /// Must be >= 2.
    pub width: f64,
    /// Release height H [d] (above the surface or the table, see `release`). Default 20.
    #[serde(default = "default_height")]
    pub release_height: f64,
    /// Feed interval T [sqrt(d/g)]: one grain every T. Must be > 0. Default 2.
    #[serde(default = "default_interval")]
    pub feed_interval: f64,
    /// Release rule. Default "above_surface" (2D rule).
    #[serde(default)]
    pub release: Release,
    /// Horizontal feed point. Default: point at x = 0.
    #[serde(default)]
    pub feed: FeedPoint,
    /// Feeding time before sampling starts [sqrt(d/g)]. Default 0.
    #[serde(default)]
    pub warmup: f64,
    /// Sampled time after the warm-up [sqrt(d/g)]. Must be > 0.
    pub duration: f64,
    /// Sample interval of the observables [sqrt(d/g)]. Default 1.
    #[serde(default = "default_sample_dt")]
    pub sample_dt: f64,
    /// Random seed (grain sizes, feed points, initial pile). Default 1.
    #[serde(default = "default_seed")]
    pub seed: u64,
    /// Time step [sqrt(d/g)]. Default: the shortest collision time / 50.
    #[serde(default)]
    pub dt: Option<f64>,
    /// Contact constants. Default: the paper's set for `dim`.
    #[serde(default)]
    pub contact: Option<ContactParams>,
    /// Initial pile preparation.
    #[serde(default)]
    pub pile: PileConfig,
    /// Width [d] of the x bins of the kinetic-energy map. Default 1; 0 disables the map.
    #[serde(default = "default_bin")]
    pub ke_bin_width: f64,
    /// Sleeping of resting grains ([`crate::dem::sleep`]). Default: off.
    #[serde(default)]
    pub sleep: SleepConfig,
}

fn default_dim() -> u8 {
    2
}
fn default_height() -> f64 {
    20.0
}
fn default_interval() -> f64 {
    2.0
}
fn default_sample_dt() -> f64 {
    1.0
}
fn default_seed() -> u64 {
    1
}
fn default_bin() -> f64 {
    1.0
}

impl SceneConfig {
    /// Parses a config from TOML text; `path` names it in errors.
    pub fn from_toml(text: &str, path: &Path) -> Result<Self, DemError> {
        let cfg: SceneConfig = toml::from_str(text).map_err(|e| DemError::Parse {
            path: path.to_path_buf(),
            message: e.to_string(),
        })?;
        cfg.validate()?;
        Ok(cfg)
    }

    /// Reads and validates a config file.
    pub fn load(path: &Path) -> Result<Self, DemError> {
        let text = std::fs::read_to_string(path).map_err(|e| DemError::io(path, e))?;
        Self::from_toml(&text, path)
    }

    /// The contact constants in force.
    pub fn params(&self) -> ContactParams {
        self.contact.unwrap_or(if self.dim == 3 {
            ContactParams::PAPER_3D
        } else {
            ContactParams::PAPER_2D
        })
    }

    /// The time step in force [sqrt(d/g)]: the configured (or default) dt, lowered to the largest
    /// value that divides `sample_dt` into a whole number of steps, so that samples fall on exact
    /// multiples of `sample_dt`.
    pub fn time_step(&self) -> f64 {
        let nominal = self.nominal_dt();
        if self.sample_dt.is_finite() && self.sample_dt >= nominal && nominal > 0.0 {
            self.sample_dt / (self.sample_dt / nominal).ceil()
        } else {
            nominal
        }
    }

    /// The configured dt, or the default (shortest collision time / 50) [sqrt(d/g)].
    pub fn nominal_dt(&self) -> f64 {
        self.dt.unwrap_or_else(|| default_dt(&self.params(), D_MIN))
    }

    /// Checks every field against its allowed range.
    pub fn validate(&self) -> Result<(), DemError> {
        let finite_pos = |field: &str, v: f64| {
            if v.is_finite() && v > 0.0 {
                Ok(())
            } else {
                Err(DemError::config(field, v, "a finite number > 0"))
            }
        };
        if self.dim != 2 && self.dim != 3 {
            return Err(DemError::config("dim", self.dim, "2 or 3"));
        }
        if !(self.width.is_finite() && self.width >= 2.0 && self.width <= 10_000.0) {
            return Err(DemError::config("width", self.width, "2 <= w <= 10000 [d]"));
        }
        if !(self.release_height.is_finite() && self.release_height >= 1.0) {
            return Err(DemError::config(
                "release_height",
                self.release_height,
                "a finite H >= 1 [d]",
            ));
        }
        finite_pos("feed_interval", self.feed_interval)?;
        finite_pos("duration", self.duration)?;
        finite_pos("sample_dt", self.sample_dt)?;
        if !(self.warmup.is_finite() && self.warmup >= 0.0) {
            return Err(DemError::config(
                "warmup",
                self.warmup,
                "a finite number >= 0",
            ));
        }
        if !(self.ke_bin_width.is_finite() && self.ke_bin_width >= 0.0) {
            return Err(DemError::config(
                "ke_bin_width",
                self.ke_bin_width,
                "a finite number >= 0 (0: no map)",
            ));
        }
        match self.feed {
            FeedPoint::Point { x } => {
                if !(x.is_finite() && x.abs() <= 0.5 * self.width) {
                    return Err(DemError::config(
                        "feed.x",
                        x,
                        format!("|x_f| <= w/2 = {}", 0.5 * self.width),
                    ));
                }
            }
            FeedPoint::Uniform { exclude_half_width } => {
                if !(exclude_half_width.is_finite()
                    && exclude_half_width >= 0.0
                    && exclude_half_width < 0.5 * self.width)
                {
                    return Err(DemError::config(
                        "feed.exclude_half_width",
                        exclude_half_width,
                        format!("0 <= w_e < w/2 = {}", 0.5 * self.width),
                    ));
                }
            }
        }
        let p = &self.pile;
        if !(p.fill_angle_deg.is_finite() && p.fill_angle_deg > 0.0 && p.fill_angle_deg < 60.0) {
            return Err(DemError::config(
                "pile.fill_angle_deg",
                p.fill_angle_deg,
                "0 < angle < 60 [degrees]",
            ));
        }
        finite_pos("pile.settle_speed", p.settle_speed)?;
        finite_pos("pile.settle_max_time", p.settle_max_time)?;
        self.sleep.validate()?;
        let params = self.params();
        params.validate("contact.")?;
        validate_dt(&params, D_MIN, self.nominal_dt(), "dt")?;
        if self.sample_dt < self.nominal_dt() {
            return Err(DemError::config(
                "sample_dt",
                self.sample_dt,
                format!(">= dt = {:.3e}", self.nominal_dt()),
            ));
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn parse(text: &str) -> Result<SceneConfig, DemError> {
        SceneConfig::from_toml(text, Path::new("test.toml"))
    }

    /// Bad input is refused with the field named: unknown key, w < 2, T <= 0, dt too large.
    #[test]
    fn bad_configs_name_the_field() {
        let base = "width = 40\nduration = 10\n";
        assert!(parse(base).is_ok());
        let msg = |t: &str| parse(t).unwrap_err().to_string();
        assert!(msg(&format!("{base}colour = 3\n")).contains("colour"));
        assert!(msg("width = 1.5\nduration = 10\n").contains("`width`"));
        assert!(msg("width = -3\nduration = 10\n").contains("2 <= w"));
        assert!(msg(&format!("{base}feed_interval = 0\n")).contains("`feed_interval`"));
        assert!(msg(&format!("{base}feed_interval = -1\n")).contains("> 0"));
        let m = msg(&format!("{base}dt = 0.01\n"));
        assert!(m.contains("`dt`") && m.contains("collision time"), "{m}");
        assert!(msg(&format!(
            "{base}[feed]\nkind = \"uniform\"\nexclude_half_width = 30\n"
        ))
        .contains("exclude_half_width"));
        assert!(msg(&format!(
            "{base}[contact]\nk_n = 1e4\neta_n = 100\nk_t = 2e3\neta_t = 0\nmu = -1\n"
        ))
        .contains("contact.mu"));
    }
}
