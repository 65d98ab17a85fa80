//! State files: a scene saved as versioned, hashed JSON (grains, contact histories, walls, time,
//! feeder, the random stream's position, sleep states, and for checkpoints the forces and
//! predicted velocities), so experiments start from a prepared pile and runs resume.
//!
//! # File format (version 2)
//! One header line, then the JSON body:
//!
//! ```text
//! sandpile-state v2 <kind> <dim> sha256=<64 hex digits of the body> bytes=<body length>
//! {"format":"sandpile-state","version":2,...}
//! ```
//!
//! `kind` says what the body is (`scene`: a [`SceneState`]; `checkpoint`: a run's checkpoint,
//! see [`crate::simulate`]), `dim` is `2d` or `3d`. [`decode`] refuses, each with its own
//! message: a foreign file (no such header), an older version (version 1 files are bare JSON
//! without a hash), another kind or dimension, a truncated file (fewer body bytes than the
//! header says), a corrupted one (more bytes, or a hash mismatch), and a body that is not a
//! consistent state ([`SceneState::check`]: every index and id it holds points at something that
//! exists, every array has the grains' length), so no file can make a load panic.
//!
//! Floats are written in their shortest round-trip form (serde_json's `float_roundtrip`), so a
//! loaded state holds the same bits. Two ways to continue:
//! - [`SceneState::capture`] (prepared piles): the forces are re-evaluated on loading;
//! - [`SceneState::capture_exact`] (checkpoints): the forces, torques, contact counts and
//!   predicted velocities are saved too, and [`SceneState::restore`] continues with them, so the
//!   resumed run is bit-identical to one that never stopped (the saving run rebuilds its
//!   neighbour list at the save, [`crate::dem::World::rebuild_neighbors`], as loading does).
//!
//! The engine only turns states into text and back; writing the file (atomically) is the
//! caller's.

use super::config::SceneConfig;
use super::dim::{Dim, Linear};
use super::error::DemError;
use super::grain::{GrainRecord, Grains};
use super::integrate::World;
use super::scene::{FeedStats, Feeder, Scene};
use super::wall::Wall;
use serde::{Deserialize, Serialize};
use sha2::{Digest, Sha256};
use std::collections::HashSet;
use std::path::Path;

/// Format tag written into every state file.
pub const FORMAT: &str = "sandpile-state";
/// Current state file version.
pub const VERSION: u32 = 2;
/// The `kind` of a [`SceneState`] file.
pub const KIND_SCENE: &str = "scene";

/// The forces and predicted velocities a step leaves, which the next step starts from (saved in
/// checkpoints so that a resumed run does the same arithmetic), with the waiting release and the
/// counters. Arrays are in slot order, like the grains.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(bound = "")]
pub struct Dynamics<D: Dim> {
    /// Force on each grain, gravity included [m g].
    pub f: Vec<D::Vector>,
    /// Torque on each grain [m g d].
    pub tau: Vec<D::AngVector>,
    /// Contacts of each grain at the last evaluation (the feeder's surface test reads them).
    pub n_contacts: Vec<u32>,
    /// Predicted end-of-step velocities [sqrt(g d)].
    pub vp: Vec<D::Vector>,
    /// Predicted end-of-step spins [sqrt(g/d)].
    pub wp: Vec<D::AngVector>,
    /// The feed point of a release waiting for its point to clear.
    pub pending_point: Option<D::Vector>,
    /// The id the next fed grain gets.
    pub next_id: u32,
    /// Steps a still scene skipped.
    pub skipped: u64,
    /// Grains put to sleep so far.
    pub slept: u64,
    /// Grains woken so far.
    pub woken: u64,
}

/// Everything needed to continue a scene.
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(bound = "")]
pub struct SceneState<D: Dim> {
    /// Always [`FORMAT`].
    pub format: String,
    /// [`VERSION`] of the writer.
    pub version: u32,
    /// "2d" or "3d".
    pub dim: String,
    /// The config the scene was built from.
    pub config: SceneConfig,
    /// Simulated time [sqrt(d/g)].
    pub t: f64,
    /// Steps taken.
    pub steps: u64,
    /// Time step [sqrt(d/g)].
    pub dt: f64,
    /// Table width [d].
    pub width: f64,
    /// The grains, in slot order.
    pub grains: Vec<GrainRecord<D>>,
    /// Touching grain pairs: (id, id, Psi), sorted by ids.
    pub contacts: Vec<(u32, u32, D::Tangent)>,
    /// The walls, in the order the wall contacts index them (none in 2D).
    pub walls: Vec<Wall<D>>,
    /// Touching wall contacts: (wall, id, Psi).
    pub wall_contacts: Vec<(usize, u32, D::Tangent)>,
    /// Height of the table's top [d].
    pub table_top: f64,
    /// Removal height [d].
    pub kill_height: f64,
    /// The feeder.
    pub feeder: Feeder,
    /// Feed counters.
    pub stats: FeedStats,
    /// Position of the scene's random stream.
    pub rng_word_pos: u128,
    /// Seed of the scene's random stream when it is not `config.seed` (a run re-seeded from a
    /// shared prepared pile, as the 3D experiments do); absent: `config.seed`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub rng_seed: Option<u64>,
    /// Sleep states of the grains that sleep or are becoming still: (id, asleep, still time,
    /// boundary).
    pub sleep: Vec<crate::dem::sleep::SleepRecord>,
    /// Forces and predicted velocities ([`SceneState::capture_exact`]); absent: re-evaluated on
    /// loading.
    #[serde(default)]
    pub dynamics: Option<Dynamics<D>>,
}

/// Wraps a JSON `body` of `kind` and dimension `dim` in the state file format (module doc).
pub fn encode(kind: &str, dim: &str, body: &str) -> String {
    let hash = hex(&Sha256::digest(body.as_bytes()));
    format!(
        "{FORMAT} v{VERSION} {kind} {dim} sha256={hash} bytes={}\n{body}",
        body.len()
    )
}

fn hex(bytes: &[u8]) -> String {
    bytes.iter().map(|b| format!("{b:02x}")).collect()
}

/// Checks a state file's header (format, version, kind, dimension), length and hash, and returns
/// its body; `origin` names the file in errors. See the module doc for what is refused.
pub fn decode<'a>(
    bytes: &'a [u8],
    kind: &str,
    dim: &str,
    origin: &Path,
) -> Result<&'a str, DemError> {
    let bad = |m: String| DemError::state(origin, m);
    if bytes.is_empty() {
        return Err(bad("empty file (truncated: nothing was written)".into()));
    }
    let Some(nl) = bytes.iter().take(400).position(|&b| b == b'\n') else {
        if bytes.starts_with(FORMAT.as_bytes()) {
            return Err(bad(format!(
                "truncated: the header line is incomplete ({} bytes)",
                bytes.len()
            )));
        }
        return Err(foreign_or_old(bytes, origin));
    };
    let header = std::str::from_utf8(&bytes[..nl]).map_err(|_| foreign_or_old(bytes, origin))?;
    let fields: Vec<&str> = header.split(' ').collect();
    if fields.first() != Some(&FORMAT) {
        return Err(foreign_or_old(bytes, origin));
    }
    let version = fields
        .get(1)
        .and_then(|v| v.strip_prefix('v'))
        .and_then(|v| v.parse::<u32>().ok())
        .ok_or_else(|| bad(format!("corrupted header line `{header}`")))?;
    if version != VERSION {
        return Err(bad(format!(
            "version {version}; this build reads version {VERSION} (delete the file: a cached pile \
             is rebuilt; a checkpoint must be resumed by the version that wrote it)"
        )));
    }
    let (Some(&file_kind), Some(&file_dim), Some(hash), Some(len)) = (
        fields.get(2),
        fields.get(3),
        fields.get(4).and_then(|f| f.strip_prefix("sha256=")),
        fields
            .get(5)
            .and_then(|f| f.strip_prefix("bytes="))
            .and_then(|n| n.parse::<usize>().ok()),
    ) else {
        return Err(bad(format!("corrupted header line `{header}`")));
    };
    if fields.len() != 6 || hash.len() != 64 {
        return Err(bad(format!("corrupted header line `{header}`")));
    }
    if file_kind != kind {
        return Err(bad(format!(
            "holds a `{file_kind}` state, not a `{kind}` one"
        )));
    }
    if file_dim != dim {
        return Err(bad(format!("a {file_dim} state, not {dim}")));
    }
    let body = &bytes[nl + 1..];
    if body.len() < len {
        return Err(bad(format!(
            "truncated: {} of the {len} bytes its header announces",
            body.len()
        )));
    }
    if body.len() > len {
        return Err(bad(format!(
            "corrupted: {} bytes more than the {len} its header announces",
            body.len() - len
        )));
    }
    let actual = hex(&Sha256::digest(body));
    if actual != hash {
        return Err(bad(format!(
            "corrupted: the content's sha256 {} differs from the header's {}",
            &actual[..16],
            &hash[..16]
        )));
    }
    std::str::from_utf8(body).map_err(|e| bad(format!("corrupted: not UTF-8 ({e})")))
}

/// The error for a file without a version-2 header: a version-1 state (bare JSON) or foreign.
fn foreign_or_old(bytes: &[u8], origin: &Path) -> DemError {
    if let Ok(v) = serde_json::from_slice::<serde_json::Value>(bytes) {
        if v.get("format").and_then(|f| f.as_str()) == Some(FORMAT) {
            let version = v.get("version").and_then(|v| v.as_u64()).unwrap_or(0);
            return DemError::state(
                origin,
                format!(
                    "an old version {version} state file (bare JSON, no hash); this build reads \
                     version {VERSION} (delete it: a cached pile is rebuilt)"
                ),
            );
        }
    }
    let start: String = String::from_utf8_lossy(&bytes[..bytes.len().min(24)])
        .chars()
        .map(|c| if c.is_control() { '.' } else { c })
        .collect();
    DemError::state(
        origin,
        format!("not a {FORMAT} file (foreign: it begins with `{start}`)"),
    )
}

impl<D: Dim> SceneState<D> {
    /// Captures a scene without its forces (a prepared pile: they are re-evaluated on loading).
    pub fn capture(scene: &Scene<D>, config: &SceneConfig) -> Self {
        let w = &scene.world;
        SceneState {
            format: FORMAT.into(),
            version: VERSION,
            dim: D::NAME.into(),
            config: config.clone(),
            t: w.t,
            steps: w.steps,
            dt: w.dt,
            width: scene.width,
            grains: w.grains.records(),
            contacts: w
                .neighbors
                .touching()
                .into_iter()
                .map(|((a, b), p)| (a, b, p))
                .collect(),
            walls: w.walls().to_vec(),
            wall_contacts: w.wall_contacts(),
            table_top: scene.table_top,
            kill_height: scene.kill_height,
            feeder: scene.feeder.clone(),
            stats: scene.stats,
            rng_word_pos: scene.rng_word_pos(),
            rng_seed: (scene.rng_seed() != config.seed).then_some(scene.rng_seed()),
            sleep: w.sleep_records(),
            dynamics: None,
        }
    }

    /// Captures a scene with its forces and predicted velocities, so that [`SceneState::restore`]
    /// continues bit-identically (a checkpoint). The caller rebuilds the neighbour list first
    /// ([`crate::dem::World::rebuild_neighbors`]), as restoring does. Without valid forces
    /// (nothing stepped since the grains were set) this is [`SceneState::capture`].
    pub fn capture_exact(scene: &Scene<D>, config: &SceneConfig) -> Self {
        let mut state = Self::capture(scene, config);
        let w = &scene.world;
        if w.forces_valid() {
            let (vp, wp) = w.predicted();
            state.dynamics = Some(Dynamics {
                f: w.grains.f.clone(),
                tau: w.grains.tau.clone(),
                n_contacts: w.grains.n_contacts.clone(),
                vp: vp.to_vec(),
                wp: wp.to_vec(),
                pending_point: scene.pending_point(),
                next_id: w.grains.next_id(),
                skipped: w.skipped,
                slept: w.sleep.slept,
                woken: w.sleep.woken,
            });
        }
        state
    }

    /// Checks that the state is one [`SceneState::restore`] can rebuild without panicking and
    /// that its config is valid; the message says what is inconsistent.
    pub fn check(&self) -> Result<(), String> {
        if self.format != FORMAT || self.version != VERSION || self.dim != D::NAME {
            return Err(format!(
                "body says format `{}` version {} dim `{}`; expected `{FORMAT}` {VERSION} `{}`",
                self.format,
                self.version,
                self.dim,
                D::NAME
            ));
        }
        self.config
            .validate()
            .map_err(|e| format!("its config is invalid: {e}"))?;
        if self.config.dim as usize != D::D {
            return Err(format!("its config is for dim = {}", self.config.dim));
        }
        let positive = |name: &str, v: f64| {
            if v.is_finite() && v > 0.0 {
                Ok(())
            } else {
                Err(format!("`{name}` = {v} is not a finite number > 0"))
            }
        };
        positive("dt", self.dt)?;
        positive("width", self.width)?;
        positive("feeder.interval", self.feeder.interval)?;
        if !(self.t.is_finite() && self.feeder.next_time.is_finite()) {
            return Err("a non-finite time".into());
        }
        let mut ids = HashSet::new();
        for (k, g) in self.grains.iter().enumerate() {
            if !ids.insert(g.id) {
                return Err(format!("grain {k}: id {} appears twice", g.id));
            }
            if !(g.diameter.is_finite() && g.diameter > 0.0) {
                return Err(format!("grain id {}: diameter {}", g.id, g.diameter));
            }
        }
        for &(a, b, _) in &self.contacts {
            if a == b || !ids.contains(&a) || !ids.contains(&b) {
                return Err(format!("contact ({a}, {b}) names a missing grain"));
            }
        }
        for &(w, id, _) in &self.wall_contacts {
            if w >= self.walls.len() || !ids.contains(&id) {
                return Err(format!(
                    "wall contact ({w}, {id}) names a missing wall or grain"
                ));
            }
        }
        for wall in &self.walls {
            let n = wall.normal.norm();
            if (n - 1.0).abs() >= 1e-9 || n.is_nan() {
                return Err(format!("a wall normal of length {n}"));
            }
        }
        for r in &self.sleep {
            if !ids.contains(&r.id) || !r.still.is_finite() || !r.buried.is_finite() {
                return Err(format!("sleep record of grain {} is inconsistent", r.id));
            }
        }
        if let Some(d) = &self.dynamics {
            let n = self.grains.len();
            let lens = [
                d.f.len(),
                d.tau.len(),
                d.n_contacts.len(),
                d.vp.len(),
                d.wp.len(),
            ];
            if lens.iter().any(|&l| l != n) {
                return Err(format!(
                    "dynamics arrays of lengths {lens:?} for {n} grains"
                ));
            }
            if ids.iter().any(|&id| id >= d.next_id) {
                return Err(format!("next_id {} is not past every grain id", d.next_id));
            }
        }
        Ok(())
    }

    /// The seed of the scene's random stream.
    pub fn seed(&self) -> u64 {
        self.rng_seed.unwrap_or(self.config.seed)
    }

    /// Rebuilds the scene: grains, walls, then the grain and wall contact histories (the walls
    /// are re-added before their histories, which index them), the sleep states, and with saved
    /// dynamics the forces and predicted velocities. Call on a checked state (the loaders do).
    pub fn restore(&self) -> Scene<D> {
        let cfg = &self.config;
        let mut world = World::new(cfg.params(), self.dt, true);
        world.t = self.t;
        world.steps = self.steps;
        let contacts: Vec<_> = self.contacts.iter().map(|&(a, b, p)| ((a, b), p)).collect();
        world.set_grains(Grains::from_records(&self.grains), &contacts);
        for wall in &self.walls {
            world.add_wall(*wall);
        }
        world.set_wall_contacts(&self.wall_contacts);
        world.set_sleep(cfg.sleep);
        world.set_sleep_records(&self.sleep);
        world.sort_every = cfg.sort_steps;
        if let Some(d) = &self.dynamics {
            let g = &mut world.grains;
            g.f.copy_from_slice(&d.f);
            g.tau.copy_from_slice(&d.tau);
            g.n_contacts.copy_from_slice(&d.n_contacts);
            g.set_next_id(d.next_id);
            world.skipped = d.skipped;
            world.sleep.slept = d.slept;
            world.sleep.woken = d.woken;
            world.resume(&d.vp, &d.wp);
        }
        let mut scene = Scene::from_world(world, self.width, self.feeder.clone(), self.seed());
        scene.table_top = self.table_top;
        scene.kill_height = self.kill_height;
        scene.stats = self.stats;
        scene.set_rng_word_pos(self.rng_word_pos);
        if let Some(d) = &self.dynamics {
            scene.set_pending_point(d.pending_point);
        }
        scene
    }

    /// The body as JSON (see [`SceneState::to_text`] for the file).
    pub fn to_json_body(&self) -> String {
        serde_json::to_string(self).expect("a scene state always serialises")
    }

    /// The state file's text: header line and JSON body (module doc).
    pub fn to_text(&self) -> String {
        encode(KIND_SCENE, D::NAME, &self.to_json_body())
    }

    /// Parses a JSON body and checks it ([`SceneState::check`]); `origin` names the source.
    pub fn from_json_body(body: &str, origin: &Path) -> Result<Self, DemError> {
        let state: Self = serde_json::from_str(body)
            .map_err(|e| DemError::state(origin, format!("not a valid {} state: {e}", D::NAME)))?;
        state
            .check()
            .map_err(|m| DemError::state(origin, format!("inconsistent: {m}")))?;
        Ok(state)
    }

    /// Parses a state file's text (header, hash, body, consistency).
    pub fn from_text(bytes: &[u8], origin: &Path) -> Result<Self, DemError> {
        let body = decode(bytes, KIND_SCENE, D::NAME, origin)?;
        Self::from_json_body(body, origin)
    }

    /// Reads and parses a state file.
    pub fn load(path: &Path) -> Result<Self, DemError> {
        let bytes = std::fs::read(path).map_err(|e| DemError::io(path, e))?;
        Self::from_text(&bytes, path)
    }

    /// The state file's text ([`SceneState::to_text`]; kept for callers of the old name).
    pub fn to_json(&self) -> String {
        self.to_text()
    }

    /// Parses a state file's text ([`SceneState::from_text`]; kept for callers of the old name).
    pub fn from_json(text: &str, origin: &Path) -> Result<Self, DemError> {
        Self::from_text(text.as_bytes(), origin)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::dem::D2;

    fn tiny_state() -> SceneState<D2> {
        let cfg = SceneConfig::from_toml(
            "width = 4\nduration = 1\n[pile]\nsettle_max_time = 5\n",
            Path::new("t.toml"),
        )
        .unwrap();
        let scene = crate::dem::scene::build_scene::<D2>(&cfg).unwrap();
        SceneState::capture(&scene, &cfg)
    }

    /// A state file round-trips, and each kind of damage is refused with its own message.
    #[test]
    fn envelope_refuses_truncated_corrupted_old_and_foreign() {
        let state = tiny_state();
        let text = state.to_text();
        let p = Path::new("s.state");
        let back = SceneState::<D2>::from_text(text.as_bytes(), p).unwrap();
        assert_eq!(back.to_text(), text);
        let err = |b: &[u8]| SceneState::<D2>::from_text(b, p).unwrap_err().to_string();
        assert!(err(&text.as_bytes()[..text.len() - 10]).contains("truncated"));
        assert!(err(b"").contains("empty"));
        let mut flipped = text.clone().into_bytes();
        let k = flipped.len() - 40;
        flipped[k] = if flipped[k] == b'1' { b'2' } else { b'1' };
        assert!(err(&flipped).contains("corrupted"), "{}", err(&flipped));
        let old = text.replacen(" v2 ", " v1 ", 1);
        assert!(err(old.as_bytes()).contains("version 1"));
        let bare = state
            .to_json_body()
            .replace("\"version\":2", "\"version\":1");
        assert!(err(bare.as_bytes()).contains("old version 1"));
        assert!(err(b"PK\x03\x04 zip file\n").contains("foreign"));
        assert!(SceneState::<crate::dem::D3>::from_text(text.as_bytes(), p)
            .unwrap_err()
            .to_string()
            .contains("not 3d"));
    }

    /// A body with a valid hash but inconsistent content is refused, not a panic at restore.
    #[test]
    fn inconsistent_bodies_are_refused() {
        let state = tiny_state();
        let p = Path::new("s.state");
        let mut dup = state.clone();
        dup.grains.push(dup.grains[0].clone());
        let e = SceneState::<D2>::from_text(dup.to_text().as_bytes(), p).unwrap_err();
        assert!(e.to_string().contains("appears twice"), "{e}");
        let mut contact = state.clone();
        contact.contacts.push((0, 99_999, 0.0));
        let e = SceneState::<D2>::from_text(contact.to_text().as_bytes(), p).unwrap_err();
        assert!(e.to_string().contains("missing grain"), "{e}");
        let mut wall = state;
        wall.wall_contacts.push((3, 0, 0.0));
        let e = SceneState::<D2>::from_text(wall.to_text().as_bytes(), p).unwrap_err();
        assert!(e.to_string().contains("missing wall"), "{e}");
    }
}
