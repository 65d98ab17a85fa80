//! Scene configuration: what `sandpile simulate CONFIG.toml` reads and what experiments build from
//! their profiles. Unknown keys, wrong types and out-of-range values are rejected with one line
//! naming the file, the field (as a dotted path, e.g. `pile.fill_angle_deg`), the value and the
//! allowed range ([`allowed_range`] holds the ranges; [`SceneConfig::validate`] checks them).
//!
//! Besides the physical ranges, the limits that keep a run finite in time and memory are checked
//! here: at most [`MAX_SAMPLES`] samples, [`MAX_STEPS`] steps and [`MAX_KE_CELLS`] cells of the
//! kinetic-energy map, and a dt within the stability limit (t_c / 5, see
//! [`crate::dem::integrate::validate_dt`]).
//!
//! A scene file may also hold output settings of `sandpile simulate` ([`OutputConfig`]: the
//! top-level `dump_every`, a trajectory's frame interval). They choose what is written, not what
//! is simulated, so they are kept out of [`SceneConfig`] (and of the pile keys, state files and
//! checkpoint identities made from it); [`SceneConfig::from_toml_with_output`] reads both.

use super::contact::ContactParams;
use super::error::DemError;
use super::integrate::{default_dt, shortest_collision_time, validate_dt, D_MIN};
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
    /// (it settles to about the slope a fed pile keeps, so little warm-up is needed); 0: no
    /// initial pile (an empty table).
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
    /// Checkpoint interval [sqrt(d/g)] of `sandpile simulate`: the full state is written to
    /// `OUT/checkpoint/` every this much simulated time (rounded to whole sample intervals), and
    /// the same command resumes from it. Must be >= `sample_dt`. Default: none (no checkpoints).
    /// Checkpoints do not change the data (the resumed run is bit-identical).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub checkpoint_every: Option<f64>,
    /// Steps between two reorderings of the grain arrays by cell ([`crate::dem::World::sort_by_cell`]:
    /// memory order for the pair loop; changes the order of the force sums, so the last bits of a
    /// run) [steps]. Default 0: never (the grains stay in feeding order).
    #[serde(default, skip_serializing_if = "is_zero")]
    pub sort_steps: u64,
    /// Skip the check dt <= t_c / 5 (only for testing the run-time guards: such a dt does not
    /// resolve collisions, and the run is stopped by a guard with exit code 3). Default false.
    #[serde(default, skip_serializing_if = "is_false")]
    pub unchecked_dt: bool,
}

fn is_false(b: &bool) -> bool {
    !*b
}

fn is_zero(n: &u64) -> bool {
    *n == 0
}

/// Most samples a run may take (`duration / sample_dt`): 1e8 (the series are held in memory).
pub const MAX_SAMPLES: f64 = 1e8;
/// Most time steps a run may take (`(warmup + duration) / dt`): 1e12.
pub const MAX_STEPS: f64 = 1e12;
/// Most cells of the kinetic-energy map (bins times samples): 1e9 (held in memory).
pub const MAX_KE_CELLS: f64 = 1e9;
/// Most bins of the kinetic-energy map (`w / ke_bin_width`): 100000.
pub const MAX_KE_BINS: f64 = 1e5;
/// Widest table [d].
pub const MAX_WIDTH: f64 = 10_000.0;
/// Highest release height [d]. A 0.8 d grain falling H = 1000 (speed 44.7 sqrt(g d)) onto a fixed
/// one overlaps it by at most 0.147 d = 37% of its radius under the paper's 2D constants
/// (`sandpile collide --speed 44.7 --diameter 0.8`), within the run-time guard's half radius.
pub const MAX_RELEASE_HEIGHT: f64 = 1000.0;
/// Longest settling time of the initial pile [sqrt(d/g)].
pub const MAX_SETTLE_TIME: f64 = 1e5;
/// Most trajectory frames a run may write (`duration / dump_every`): 1e5 (one VTK file each).
pub const MAX_FRAMES: f64 = 1e5;

/// The top-level keys of a scene file that are [`OutputConfig`] fields, not [`SceneConfig`] ones.
pub const OUTPUT_KEYS: [&str; 1] = ["dump_every"];

/// What `sandpile simulate` writes beyond its series, read from the top level of the scene file
/// (module doc). Not part of the scene: changing it changes no simulated number.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct OutputConfig {
    /// Simulated time between two frames of the trajectory [sqrt(d/g)], rounded to whole sample
    /// intervals; frames are taken in the sampled part, on the samples at t = dump_every,
    /// 2 dump_every, ... (the `t` of `observables.csv`). Must be within
    /// sample_dt <= dump_every <= duration, with at most [`MAX_FRAMES`] frames. Default: none
    /// (no trajectory). See `docs/trajectories.md`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub dump_every: Option<f64>,
}

impl OutputConfig {
    /// Samples between two trajectory frames of a run of `scene` (`dump_every / sample_dt`
    /// rounded, at least 1), or None without a trajectory.
    pub fn samples_per_frame(&self, scene: &SceneConfig) -> Option<u64> {
        self.dump_every
            .map(|every| ((every / scene.sample_dt).round() as u64).max(1))
    }

    /// Checks the settings against `scene` (see [`allowed_range`]).
    pub fn validate(&self, scene: &SceneConfig) -> Result<(), DemError> {
        let (Some(every), Some(k)) = (self.dump_every, self.samples_per_frame(scene)) else {
            return Ok(());
        };
        let samples = (scene.duration / scene.sample_dt * (1.0 + 1e-12)).floor();
        let frames = (samples / k as f64).floor();
        if !(every.is_finite()
            && every >= scene.sample_dt
            && every <= scene.duration
            && (1.0..=MAX_FRAMES).contains(&frames))
        {
            return Err(DemError::config(
                "dump_every",
                every,
                format!(
                    "a finite number, sample_dt = {} <= dump_every <= duration = {} (at least one \
                     frame), and at most {MAX_FRAMES:e} frames: dump_every >= {} [sqrt(d/g)]",
                    scene.sample_dt,
                    scene.duration,
                    (scene.duration / MAX_FRAMES).max(scene.sample_dt)
                ),
            ));
        }
        Ok(())
    }
}

/// The output settings at the top level of a scene file ([`OUTPUT_KEYS`]) and the text with their
/// lines blanked (spaces in place of `key = value`, so every other byte, line and span stays where
/// it was for the scene's own errors). A text that does not parse is returned as is: the scene's
/// parse reports it.
fn split_output<'a>(
    text: &'a str,
    path: &Path,
) -> Result<(OutputConfig, std::borrow::Cow<'a, str>), DemError> {
    #[derive(Deserialize)]
    struct Probe {
        dump_every: Option<toml::Spanned<toml::Value>>,
    }
    let unchanged = (OutputConfig::default(), std::borrow::Cow::Borrowed(text));
    let Ok(Probe {
        dump_every: Some(value),
    }) = toml::from_str::<Probe>(text)
    else {
        return Ok(unchanged);
    };
    let span = value.span();
    let (start, end) = (char_floor(text, span.start), char_floor(text, span.end));
    let every = match value.get_ref() {
        toml::Value::Float(f) => *f,
        toml::Value::Integer(i) => *i as f64,
        other => {
            let shown = text[start..end].trim();
            let shown = if shown.contains('\n') {
                String::new()
            } else if shown.chars().count() > 60 {
                format!(" = {}...", shown.chars().take(60).collect::<String>())
            } else {
                format!(" = {shown}")
            };
            return Err(DemError::Parse {
                path: path.to_path_buf(),
                field: Some("dump_every".into()),
                message: format!(
                    "field `dump_every`{shown} (line {}): invalid type: {}, expected a number; \
                     allowed: {}",
                    text[..start].matches('\n').count() + 1,
                    other.type_str(),
                    allowed_range("dump_every").unwrap_or_default()
                ),
            });
        }
    };
    let line_start = text[..start].rfind('\n').map_or(0, |k| k + 1);
    let mut blanked = String::with_capacity(text.len());
    blanked.push_str(&text[..line_start]);
    blanked.extend(std::iter::repeat_n(' ', end - line_start));
    blanked.push_str(&text[end..]);
    Ok((
        OutputConfig {
            dump_every: Some(every),
        },
        std::borrow::Cow::Owned(blanked),
    ))
}

/// The allowed range of a config field (dotted path), in the words the errors use; `None` for a
/// field that does not exist.
pub fn allowed_range(field: &str) -> Option<&'static str> {
    Some(match field {
        "dim" => "2 or 3",
        "width" => "a number, 2 <= w <= 10000 [d]",
        "release_height" => "a number, 1 <= H <= 1000 [d]",
        "feed_interval" => "a number, dt <= T, finite [sqrt(d/g)]",
        "release" => "\"above_surface\" or \"above_table\"",
        "feed" => "a table: kind = \"point\" with x, or kind = \"uniform\" with exclude_half_width",
        "feed.kind" => "\"point\" or \"uniform\"",
        "feed.x" => "a number, |x_f| <= w/2 [d]",
        "feed.exclude_half_width" => "a number, 0 <= w_e < w/2 [d]",
        "warmup" => "a number >= 0, finite [sqrt(d/g)]",
        "duration" => "a number, sample_dt <= duration, at most 1e8 samples [sqrt(d/g)]",
        "sample_dt" => "a number, dt <= sample_dt <= duration [sqrt(d/g)]",
        "seed" => "an integer, 0 <= seed <= 2^63 - 1 (TOML integers are signed 64-bit)",
        "dt" => "a number, 0 < dt <= t_c/5 (t_c: shortest collision time) [sqrt(d/g)]",
        "contact" => "a table with k_n, eta_n, k_t, eta_t, mu",
        "contact.k_n" => "a finite number > 0 [m g / d]",
        "contact.eta_n" | "contact.eta_t" => "a finite number >= 0 [m sqrt(g/d)]",
        "contact.k_t" => "a finite number >= 0 [m g / d]",
        "contact.mu" => "a finite number >= 0 [1]",
        "pile" => "a table with fill_angle_deg, settle_speed, settle_max_time",
        "pile.fill_angle_deg" => "a number, 0 <= angle < 60 (0: an empty table) [degrees]",
        "pile.settle_speed" => "a finite number > 0 [sqrt(g d)]",
        "pile.settle_max_time" => "a number, 0 < time <= 1e5 [sqrt(d/g)]",
        "ke_bin_width" => "0 (no map) or a number > 0 with at most 1e5 bins and 1e9 map cells [d]",
        "sleep" => "a table with enabled, speed, force, time, wake_force",
        "sleep.enabled" => "true or false",
        "sleep.speed" => "a finite number > 0 [sqrt(g d)]",
        "sleep.force" | "sleep.wake_force" => "a finite number > 0 [m_i g] (wake_force >= force)",
        "sleep.time" => "a finite number > 0 [sqrt(d/g)]",
        "checkpoint_every" => "a finite number >= sample_dt [sqrt(d/g)]",
        "dump_every" => {
            "a number, sample_dt <= dump_every <= duration, at most 1e5 frames [sqrt(d/g)]"
        }
        "unchecked_dt" => "true or false",
        _ => return None,
    })
}

/// The dotted key assigned on the line of byte `pos` of `text` (`key = ...` under the last
/// `[table]` header above it), if that line is an assignment.
fn key_at(text: &str, pos: usize) -> Option<String> {
    let pos = char_floor(text, pos);
    let start = text[..pos].rfind('\n').map_or(0, |k| k + 1);
    let line = text[start..].lines().next().unwrap_or("");
    let (key, _) = line.split_once('=')?;
    let key = key.trim();
    let plain = |k: &str| {
        !k.is_empty()
            && k.chars()
                .all(|c| c.is_ascii_alphanumeric() || c == '_' || c == '-' || c == '.')
    };
    if !plain(key) {
        return None;
    }
    let table = text[..start]
        .lines()
        .rev()
        .map(str::trim)
        .find(|l| l.starts_with('[') && l.ends_with(']') && !l.starts_with("[["))
        .map(|l| l.trim_matches(|c| c == '[' || c == ']').trim().to_string());
    Some(match table {
        Some(t) if plain(&t) => format!("{t}.{key}"),
        _ => key.to_string(),
    })
}

/// `pos` clamped to `text` and moved back to a character boundary (so slicing cannot panic).
fn char_floor(text: &str, pos: usize) -> usize {
    let mut pos = pos.min(text.len());
    while !text.is_char_boundary(pos) {
        pos -= 1;
    }
    pos
}

/// The text after `=` on the line of byte `pos`, trimmed and cut to 60 characters.
fn rhs_at(text: &str, pos: usize) -> Option<String> {
    let pos = char_floor(text, pos);
    let start = text[..pos].rfind('\n').map_or(0, |k| k + 1);
    let line = text[start..].lines().next().unwrap_or("");
    let v = line.split_once('=')?.1.trim();
    (!v.is_empty()).then(|| v.chars().take(60).collect())
}

/// The one-line [`DemError::Parse`] of a TOML or serde error at `field` (a dotted path, "." for the
/// whole file) in `text`.
fn parse_error(text: &str, path: &Path, field: &str, err: &toml::de::Error) -> DemError {
    let mut message = err.message().trim().replace('\n', " ");
    let mut value = None;
    let mut line = None;
    if let Some(span) = err.span() {
        let start = char_floor(text, span.start);
        line = Some(text[..start].matches('\n').count() + 1);
        if let Some(v) = text.get(span.clone()) {
            let v = v.trim();
            if !v.is_empty() && !v.contains('\n') {
                value = Some(if v.chars().count() > 60 {
                    format!("{}...", v.chars().take(60).collect::<String>())
                } else {
                    v.to_string()
                });
            }
        }
    }
    let field = (field != "." && !field.is_empty()).then(|| field.to_string());
    // An unknown key: serde names it in the message (the path already ends with it).
    let unknown = message.starts_with("unknown field `");
    if unknown {
        // "unknown field `x`, expected one of ..." -> keep the list, it is the allowed range.
        // At the top level the output settings ([`OUTPUT_KEYS`]) are allowed too.
        let top_level = field.as_deref().is_some_and(|f| !f.contains('.'));
        let extra: String = OUTPUT_KEYS
            .iter()
            .filter(|_| top_level)
            .map(|k| format!(", `{k}`"))
            .collect();
        message = match message.split_once(", expected ") {
            Some((_, rest)) => format!(
                "unknown field; allowed here: {}{extra}",
                rest.strip_prefix("one of ").unwrap_or(rest)
            ),
            None => "unknown field".to_string(),
        };
    }
    // A missing key: serde names it in the message; the path is the table it belongs in.
    let missing = message
        .strip_prefix("missing field `")
        .and_then(|rest| rest.split('`').next())
        .map(str::to_string);
    let field = match (missing, field) {
        (Some(key), Some(table)) => Some(format!("{table}.{key}")),
        (Some(key), None) => Some(key),
        (None, f) => f,
    };
    // A TOML syntax error on a `key = value` line: name the key (under its table header) and
    // show the line's value.
    let field = match (field, err.span()) {
        (None, Some(span)) if !message.starts_with("missing field") => {
            let key = key_at(text, span.start);
            if key.is_some() {
                value = rhs_at(text, span.start);
            }
            key
        }
        (f, _) => f,
    };
    if field.is_none() || message.starts_with("missing field") {
        // A TOML syntax error or a missing key: the span is not a value.
        value = None;
    }
    if message.starts_with("missing field") {
        // The span is the enclosing table, not where the key should have been.
        line = None;
    }
    let mut out = match &field {
        Some(f) => format!("field `{f}`"),
        None => "config".to_string(),
    };
    if let (Some(v), false) = (&value, unknown) {
        out.push_str(&format!(" = {v}"));
    }
    if let Some(l) = line {
        out.push_str(&format!(" (line {l})"));
    }
    out.push_str(&format!(": {message}"));
    if !unknown {
        if let Some(range) = field.as_deref().and_then(allowed_range) {
            out.push_str(&format!("; allowed: {range}"));
        }
    }
    DemError::Parse {
        path: path.to_path_buf(),
        field,
        message: out,
    }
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
    /// Parses and validates a config from TOML text; `path` names it in errors. Output settings
    /// in the text ([`OutputConfig`]) are checked and left out (see
    /// [`SceneConfig::from_toml_with_output`]).
    pub fn from_toml(text: &str, path: &Path) -> Result<Self, DemError> {
        Self::from_toml_with_output(text, path).map(|(cfg, _)| cfg)
    }

    /// Parses and validates a scene file's TOML text: the scene and the output settings at its
    /// top level ([`OutputConfig`], module doc); `path` names it in errors.
    pub fn from_toml_with_output(
        text: &str,
        path: &Path,
    ) -> Result<(Self, OutputConfig), DemError> {
        let (output, scene_text) = split_output(text, path)?;
        let de = toml::Deserializer::new(&scene_text);
        let cfg: SceneConfig = serde_path_to_error::deserialize(de)
            .map_err(|e| parse_error(&scene_text, path, &e.path().to_string(), e.inner()))?;
        cfg.validate().map_err(|e| e.in_file(path))?;
        output.validate(&cfg).map_err(|e| e.in_file(path))?;
        Ok((cfg, output))
    }

    /// Reads and validates a config file (a file that cannot be read is bad input too); output
    /// settings are checked and left out ([`SceneConfig::load_with_output`] keeps them).
    pub fn load(path: &Path) -> Result<Self, DemError> {
        Self::load_with_output(path).map(|(cfg, _)| cfg)
    }

    /// Reads and validates a scene file: the scene and its output settings ([`OutputConfig`]),
    /// what `sandpile simulate` reads.
    pub fn load_with_output(path: &Path) -> Result<(Self, OutputConfig), DemError> {
        let bytes = std::fs::read(path).map_err(|e| DemError::Parse {
            path: path.to_path_buf(),
            field: None,
            message: format!("cannot read the config: {e}"),
        })?;
        let text = String::from_utf8(bytes).map_err(|e| DemError::Parse {
            path: path.to_path_buf(),
            field: None,
            message: format!("not UTF-8 text (byte {})", e.utf8_error().valid_up_to()),
        })?;
        Self::from_toml_with_output(&text, path)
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

    /// Checks every field against its allowed range (see [`allowed_range`]).
    pub fn validate(&self) -> Result<(), DemError> {
        let range = |field: &str| allowed_range(field).unwrap_or("see the docs");
        let finite_pos = |field: &str, v: f64| {
            if v.is_finite() && v > 0.0 {
                Ok(())
            } else {
                Err(DemError::config(field, v, range(field)))
            }
        };
        if self.dim != 2 && self.dim != 3 {
            return Err(DemError::config("dim", self.dim, range("dim")));
        }
        if !(self.width.is_finite() && self.width >= 2.0 && self.width <= MAX_WIDTH) {
            return Err(DemError::config("width", self.width, range("width")));
        }
        if !(self.release_height.is_finite()
            && self.release_height >= 1.0
            && self.release_height <= MAX_RELEASE_HEIGHT)
        {
            return Err(DemError::config(
                "release_height",
                self.release_height,
                range("release_height"),
            ));
        }
        let params = self.params();
        params.validate("contact.")?;
        let tc = shortest_collision_time(&params, D_MIN);
        if !(tc.is_finite() && tc > 0.0) {
            return Err(DemError::config(
                "contact",
                format!("{params:?}"),
                format!(
                    "constants whose collision time of two {D_MIN} d grains is finite and > 0 \
                     (it is {tc})"
                ),
            ));
        }
        let dt = self.nominal_dt();
        if self.unchecked_dt {
            finite_pos("dt", dt)?;
        } else {
            validate_dt(&params, D_MIN, dt, "dt")?;
        }
        if !(self.feed_interval.is_finite() && self.feed_interval >= dt) {
            return Err(DemError::config(
                "feed_interval",
                self.feed_interval,
                format!("a finite T >= dt = {dt:.4e} (one grain per step at most) [sqrt(d/g)]"),
            ));
        }
        finite_pos("sample_dt", self.sample_dt)?;
        if self.sample_dt < dt {
            return Err(DemError::config(
                "sample_dt",
                self.sample_dt,
                format!(">= dt = {dt:.4e} [sqrt(d/g)]"),
            ));
        }
        if !(self.duration.is_finite() && self.duration >= self.sample_dt) {
            return Err(DemError::config(
                "duration",
                self.duration,
                format!(
                    "a finite duration >= sample_dt = {} (at least one sample) [sqrt(d/g)]",
                    self.sample_dt
                ),
            ));
        }
        let samples = self.duration / self.sample_dt;
        if samples > MAX_SAMPLES {
            return Err(DemError::config(
                "duration",
                self.duration,
                format!(
                    "at most {MAX_SAMPLES:e} samples: duration <= {:e} at sample_dt = {} \
                     [sqrt(d/g)]",
                    MAX_SAMPLES * self.sample_dt,
                    self.sample_dt
                ),
            ));
        }
        if !(self.warmup.is_finite() && self.warmup >= 0.0) {
            return Err(DemError::config("warmup", self.warmup, range("warmup")));
        }
        let steps = (self.warmup + self.duration) / self.time_step();
        if steps > MAX_STEPS {
            let field = if self.warmup > self.duration {
                "warmup"
            } else {
                "duration"
            };
            let value = if field == "warmup" {
                self.warmup
            } else {
                self.duration
            };
            return Err(DemError::config(
                field,
                value,
                format!(
                    "warmup + duration <= {:e} (at most {MAX_STEPS:e} steps of dt = {:.4e}) \
                     [sqrt(d/g)]",
                    MAX_STEPS * self.time_step(),
                    self.time_step()
                ),
            ));
        }
        if !(self.ke_bin_width.is_finite() && self.ke_bin_width >= 0.0) {
            return Err(DemError::config(
                "ke_bin_width",
                self.ke_bin_width,
                range("ke_bin_width"),
            ));
        }
        if self.ke_bin_width > 0.0 {
            let bins = (self.width / self.ke_bin_width).ceil();
            if bins > MAX_KE_BINS || bins * samples > MAX_KE_CELLS {
                return Err(DemError::config(
                    "ke_bin_width",
                    self.ke_bin_width,
                    format!(
                        "0 (no map) or >= {:e} here: at most {MAX_KE_BINS:e} bins over w = {} \
                         and {MAX_KE_CELLS:e} map cells over {samples:e} samples [d]",
                        (self.width / MAX_KE_BINS).max(self.width * samples / MAX_KE_CELLS),
                        self.width
                    ),
                ));
            }
        }
        match self.feed {
            FeedPoint::Point { x } => {
                if !(x.is_finite() && x.abs() <= 0.5 * self.width) {
                    return Err(DemError::config(
                        "feed.x",
                        x,
                        format!("|x_f| <= w/2 = {} [d]", 0.5 * self.width),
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
                        format!("0 <= w_e < w/2 = {} [d]", 0.5 * self.width),
                    ));
                }
            }
        }
        let p = &self.pile;
        if !(p.fill_angle_deg.is_finite() && p.fill_angle_deg >= 0.0 && p.fill_angle_deg < 60.0) {
            return Err(DemError::config(
                "pile.fill_angle_deg",
                p.fill_angle_deg,
                range("pile.fill_angle_deg"),
            ));
        }
        finite_pos("pile.settle_speed", p.settle_speed)?;
        if !(p.settle_max_time.is_finite()
            && p.settle_max_time > 0.0
            && p.settle_max_time <= MAX_SETTLE_TIME)
        {
            return Err(DemError::config(
                "pile.settle_max_time",
                p.settle_max_time,
                range("pile.settle_max_time"),
            ));
        }
        self.sleep.validate()?;
        if let Some(every) = self.checkpoint_every {
            if !(every.is_finite() && every >= self.sample_dt) {
                return Err(DemError::config(
                    "checkpoint_every",
                    every,
                    format!(
                        "a finite number >= sample_dt = {} [sqrt(d/g)]",
                        self.sample_dt
                    ),
                ));
            }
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
        assert!(msg(&format!("{base}feed_interval = -1\n")).contains("T >= dt"));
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

    /// Wrong types and unknown keys are one line naming the file, the dotted field, the value
    /// and the allowed range.
    #[test]
    fn parse_errors_name_file_field_value_and_range() {
        let e = parse("width = \"wide\"\nduration = 10\n").unwrap_err();
        let m = e.to_string();
        assert_eq!(e.field(), Some("width"));
        for part in [
            "test.toml",
            "`width`",
            "\"wide\"",
            "line 1",
            "2 <= w <= 10000",
        ] {
            assert!(m.contains(part), "{m} lacks {part}");
        }
        assert!(!m.contains('\n'), "{m}");
        let e = parse("width = 12\nduration = 10\n[pile]\nfill_angle_deg = [1]\n").unwrap_err();
        assert_eq!(e.field(), Some("pile.fill_angle_deg"), "{e}");
        assert!(e.to_string().contains("0 <= angle < 60"), "{e}");
        let e = parse("width = 12\nduration = 10\n[sleep]\nenabeld = true\n").unwrap_err();
        assert_eq!(e.field(), Some("sleep.enabeld"), "{e}");
        assert!(e.to_string().contains("enabled"), "{e}");
        let e = parse("width = 12\n").unwrap_err();
        assert!(e.to_string().contains("duration"), "{e}");
        let e = parse("width = 12\nduration = 10\nseed = -1\n").unwrap_err();
        assert_eq!(e.field(), Some("seed"), "{e}");
        let e = parse("width = 12\nduration = 10\n").map(|c| c.validate());
        assert!(matches!(e, Ok(Ok(()))));
        let e = parse("width = 1\nduration = 10\n").unwrap_err();
        assert!(e.to_string().starts_with("test.toml: "), "{e}");
    }
}
