//! State files: a scene saved as versioned JSON (grains, contact histories, time, feeder, the
//! random stream's position), so experiments start from a prepared pile and runs can resume.
//! Floats are written in their shortest round-trip form, so a loaded state continues
//! bit-identically. The engine only turns states into text and back; writing the file
//! (atomically) is the caller's.

use super::config::SceneConfig;
use super::dim::Dim;
use super::error::DemError;
use super::grain::{GrainRecord, Grains};
use super::integrate::World;
use super::scene::{FeedStats, Feeder, Scene};
use super::wall::Wall;
use serde::{Deserialize, Serialize};

/// Format tag and version written into every state file.
pub const FORMAT: &str = "sandpile-state";
/// Current state file version.
pub const VERSION: u32 = 1;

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
    /// The grains.
    pub grains: Vec<GrainRecord<D>>,
    /// Touching grain pairs: (id, id, Psi).
    pub contacts: Vec<(u32, u32, D::Tangent)>,
    /// The walls, in the order the wall contacts index them (none in 2D; older files have none).
    #[serde(default)]
    pub walls: Vec<Wall<D>>,
    /// Touching wall contacts: (wall, id, Psi).
    pub wall_contacts: Vec<(usize, u32, D::Tangent)>,
    /// Height of the table's top [d] (older files: the 2D value 0.5).
    #[serde(default = "default_table_top")]
    pub table_top: f64,
    /// Removal height [d] (older files: the 2D value -1).
    #[serde(default = "default_kill_height")]
    pub kill_height: f64,
    /// The feeder.
    pub feeder: Feeder,
    /// Feed counters.
    pub stats: FeedStats,
    /// Position of the scene's random stream.
    pub rng_word_pos: u128,
    /// Sleep states of the grains that sleep or are becoming still: (id, asleep, still time,
    /// boundary). Absent in files written before sleeping existed (nobody sleeps).
    #[serde(default)]
    pub sleep: Vec<crate::dem::sleep::SleepRecord>,
}

impl<D: Dim> SceneState<D> {
    /// Captures a scene.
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
            sleep: w.sleep_records(),
        }
    }

    /// Rebuilds the scene: grains, walls, then the grain and wall contact histories (the walls
    /// are re-added before their histories, which index them).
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
        let mut scene = Scene::from_world(world, self.width, self.feeder.clone(), cfg.seed);
        scene.table_top = self.table_top;
        scene.kill_height = self.kill_height;
        scene.stats = self.stats;
        scene.set_rng_word_pos(self.rng_word_pos);
        scene
    }

    /// The state as JSON text.
    pub fn to_json(&self) -> String {
        serde_json::to_string(self).expect("a scene state always serialises")
    }

    /// Parses a state from JSON text, checking its format, version and dimension; `origin` names
    /// the source in errors.
    pub fn from_json(text: &str, origin: &std::path::Path) -> Result<Self, DemError> {
        let bad = |message: String| DemError::State {
            path: origin.to_path_buf(),
            message,
        };
        let head: serde_json::Value = serde_json::from_str(text).map_err(|e| bad(e.to_string()))?;
        if head.get("format").and_then(|f| f.as_str()) != Some(FORMAT) {
            return Err(bad(format!("not a {FORMAT} file")));
        }
        let version = head.get("version").and_then(|v| v.as_u64()).unwrap_or(0);
        if version != VERSION as u64 {
            return Err(bad(format!(
                "version {version}; this build reads version {VERSION}"
            )));
        }
        if head.get("dim").and_then(|d| d.as_str()) != Some(D::NAME) {
            return Err(bad(format!("not a {} state", D::NAME)));
        }
        serde_json::from_value(head).map_err(|e| bad(e.to_string()))
    }
}

fn default_table_top() -> f64 {
    0.5
}

fn default_kill_height() -> f64 {
    -1.0
}
