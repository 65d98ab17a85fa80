//! Scenes: the table, the feeder, the removal of grains that fall off, and the preparation of an
//! initial pile (`docs/model.md`, Units and scene).
//!
//! - 2D table: `round(w)` fixed grains of diameter 1 touching side by side along the x axis,
//!   centred on the origin (centres at y = 0; the table's top is y = 0.5).
//! - 3D table: a wall disc at z = 0 of diameter w (the table's top is z = 0), its rim lined with
//!   fixed grains of diameter 0.8 whose centres lie on the circle of radius w/2 at z = 0.4
//!   (resting on the plane), as many as make them touch side by side ([`add_table_3d`]).
//! - Feeder: one grain every T (whether or not an avalanche is running), diameter uniform in
//!   (0.8, 1), released at rest at height H above the pile's surface directly below the feed point
//!   (the 2D rule) or at H above the table (the 3D rule). The surface is the top of the highest
//!   grain of the pile (a fixed grain, or a mobile grain touching another) under the feed point.
//!   If the release point overlaps a grain (grains fed faster than they fall away), the release
//!   waits for the first step at which it is free; [`FeedStats::delayed`] counts such steps.
//! - Removal: mobile grains whose centre falls below `kill_height` (one diameter below the table's
//!   centres) have left the table and are removed.
//! - Initial pile: grains on a lattice filling a triangle (2D: hexagonal lattice) or a cone (3D:
//!   hexagonal layers stacked ABAB) of slope `fill_angle_deg` over the table, dropped and left to
//!   settle until the fastest grain is slower than `settle_speed`.
//!
//! [`TableDim`] holds what differs between the dimensions (the table and the lattice); everything
//! else, [`build_scene`] included, is written once.

use super::config::{FeedPoint, PileConfig, Release, SceneConfig};
use super::dim::{Dim, Linear, Vec2, Vec3, D2, D3};
use super::error::DemError;
use super::integrate::World;
use super::wall::Wall;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha12Rng;
use serde::{Deserialize, Serialize};

/// Diameter range of mobile grains [d].
pub const DIAMETER_RANGE: (f64, f64) = (0.8, 1.0);

/// Counters of the feeder and the removal.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct FeedStats {
    /// Grains released.
    pub fed: u64,
    /// Grains removed after falling off the table.
    pub removed: u64,
    /// Steps a due release waited because its point was occupied.
    pub delayed: u64,
}

/// The feeder: when and where the next grain is released.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Feeder {
    /// Feed interval T [sqrt(d/g)].
    pub interval: f64,
    /// Release height H [d].
    pub height: f64,
    /// Horizontal feed point rule.
    pub point: FeedPoint,
    /// Release rule.
    pub release: Release,
    /// Time of the next release [sqrt(d/g)].
    pub next_time: f64,
    /// Whether feeding is on.
    pub enabled: bool,
}

impl Feeder {
    /// Whether a release is due at the step that starts at time `t` [sqrt(d/g)] (time step `dt`).
    pub fn due(&self, t: f64, dt: f64) -> bool {
        self.enabled && t + 0.5 * dt >= self.next_time
    }
}

/// A world with a table, a feeder and removal: what experiments run.
pub struct Scene<D: Dim> {
    /// Grains, walls, contacts, time.
    pub world: World<D>,
    /// Table width w [d].
    pub width: f64,
    /// Height of the table's top surface [d].
    pub table_top: f64,
    /// Mobile grains below this height are removed [d].
    pub kill_height: f64,
    /// The feeder.
    pub feeder: Feeder,
    /// Counters.
    pub stats: FeedStats,
    rng: ChaCha12Rng,
    /// The seed `rng` was made from.
    rng_seed: u64,
    /// Feed x_f drawn while the release waited.
    pending_point: Option<D::Vector>,
}

/// Steps between two removal checks (removal is not time-critical: a grain that has fallen off
/// keeps falling freely until removed).
const REMOVAL_CHECK_STEPS: u64 = 64;

impl<D: Dim> Scene<D> {
    /// The feeder configured by `cfg`, first release at `t0 + T`.
    pub fn feeder_from(cfg: &SceneConfig, t0: f64) -> Feeder {
        Feeder {
            interval: cfg.feed_interval,
            height: cfg.release_height,
            point: cfg.feed,
            release: cfg.release,
            next_time: t0 + cfg.feed_interval,
            enabled: true,
        }
    }

    /// A scene from its parts; `rng_seed` drives grain sizes and feed points.
    pub fn from_world(world: World<D>, width: f64, feeder: Feeder, rng_seed: u64) -> Self {
        Scene {
            world,
            width,
            table_top: 0.5,
            kill_height: -1.0,
            feeder,
            stats: FeedStats::default(),
            rng: ChaCha12Rng::seed_from_u64(rng_seed),
            rng_seed,
            pending_point: None,
        }
    }

    /// The same scene with its random stream restarted from `rng_seed` (a replica branching from a
    /// shared pile: its fed grains are its own from the first on). Table, removal height and feed
    /// statistics are kept; a grain announced but not yet placed is forgotten.
    pub fn reseeded(self, rng_seed: u64) -> Self {
        let (table_top, kill_height, stats) = (self.table_top, self.kill_height, self.stats);
        let mut scene = Scene::from_world(self.world, self.width, self.feeder, rng_seed);
        scene.table_top = table_top;
        scene.kill_height = kill_height;
        scene.stats = stats;
        scene
    }

    /// The seed of the random stream (as given to [`Scene::from_world`]).
    pub fn rng_seed(&self) -> u64 {
        self.rng_seed
    }

    /// The random stream's position, for state files.
    pub fn rng_word_pos(&self) -> u128 {
        self.rng.get_word_pos()
    }

    /// Restores the random stream's position.
    pub fn set_rng_word_pos(&mut self, pos: u128) {
        self.rng.set_word_pos(pos);
    }

    /// The feed point drawn for a release that waits for its point to clear, for state files.
    pub fn pending_point(&self) -> Option<D::Vector> {
        self.pending_point
    }

    /// Restores the waiting release's feed point.
    pub fn set_pending_point(&mut self, p: Option<D::Vector>) {
        self.pending_point = p;
    }

    /// Draws a mobile grain diameter, uniform in (0.8, 1) [d].
    pub fn draw_diameter(&mut self) -> f64 {
        self.rng.random_range(DIAMETER_RANGE.0..DIAMETER_RANGE.1)
    }

    fn draw_feed_point(&mut self) -> D::Vector {
        let half = 0.5 * self.width;
        let x = match self.feeder.point {
            FeedPoint::Point { x } => x,
            FeedPoint::Uniform {
                exclude_half_width: we,
            } => {
                // Uniform over [-w/2, -w_e] U [w_e, w/2].
                let u = self.rng.random_range(0.0..1.0) * 2.0 * (half - we);
                if u < half - we {
                    -half + u
                } else {
                    we + (u - (half - we))
                }
            }
        };
        let mut c = [0.0; 3];
        c[0] = x;
        D::from_slice(&c[..D::D])
    }

    /// Height of the pile's surface above the horizontal point `p` (height component ignored): the
    /// top of the highest fixed grain or touching mobile grain whose disc covers `p`; the table's
    /// top if none does.
    pub fn surface_height(&self, p: D::Vector) -> f64 {
        let g = &self.world.grains;
        let mut top = self.table_top;
        for i in 0..g.len() {
            if !(g.is_fixed(i) || g.n_contacts[i] > 0) {
                continue;
            }
            let rel = g.x[i] - p;
            let h = D::height(rel);
            let lateral2 = rel.norm2() - h * h;
            let r = g.r[i];
            if lateral2 < r * r {
                top = top.max(D::height(g.x[i]) + (r * r - lateral2).sqrt());
            }
        }
        top
    }

    /// Releases a grain if one is due and its release point is free.
    fn feed(&mut self) {
        if !self.feed_due() {
            return;
        }
        let p = match self.pending_point {
            Some(p) => p,
            None => {
                let p = self.draw_feed_point();
                self.pending_point = Some(p);
                p
            }
        };
        let base = match self.feeder.release {
            Release::AboveSurface => self.surface_height(p),
            Release::AboveTable => self.table_top,
        };
        let pos = p + D::up() * (base + self.feeder.height);
        // The occupancy test uses the largest diameter, so the diameter can be drawn after it.
        let g = &self.world.grains;
        let reach = DIAMETER_RANGE.1 * 0.5;
        let occupied = (0..g.len()).any(|i| {
            let rr = g.r[i] + reach;
            (g.x[i] - pos).norm2() < rr * rr
        });
        if occupied {
            self.stats.delayed += 1;
            return;
        }
        let d = self.draw_diameter();
        self.world.add_grain(pos, D::Vector::zero(), d, false);
        self.pending_point = None;
        self.stats.fed += 1;
        self.feeder.next_time += self.feeder.interval;
    }

    /// Removes mobile grains that fell below `kill_height`.
    pub fn remove_fallen(&mut self) {
        let g = &self.world.grains;
        let kill = self.kill_height;
        let fallen = (0..g.len()).any(|i| !g.is_fixed(i) && D::height(g.x[i]) < kill);
        if fallen {
            let keep: Vec<bool> = (0..g.len())
                .map(|i| g.is_fixed(i) || D::height(g.x[i]) >= kill)
                .collect();
            let removed = keep.iter().filter(|k| !**k).count() as u64;
            self.world.retain(&keep);
            self.stats.removed += removed;
        }
    }

    /// Advances one step: feed if due, step, remove fallen grains periodically.
    pub fn step(&mut self) {
        self.feed();
        self.world.step();
        if self.world.steps.is_multiple_of(REMOVAL_CHECK_STEPS) {
            self.remove_fallen();
        }
    }

    /// Advances by at most `max` steps: when every grain sleeps ([`World::is_still`]), as many
    /// skipped steps as pass before the next feed is due; when one grain flies free onto a
    /// sleeping pile ([`World::fly`]), as many steps of it alone as pass before the next feed,
    /// removal check or the end of its clearance; else one step. Each gives the bits of
    /// [`Scene::step`] repeated. Returns the number of steps advanced (>= 1 when `max` >= 1).
    pub fn advance(&mut self, max: u64) -> u64 {
        let mut k = 0;
        while k < max && self.world.is_still() && !self.feed_due() {
            self.world.skip_still_step();
            k += 1;
        }
        if k == 0 && max > 0 {
            // Stop before the step that ends on a removal check (the full step does it).
            let to_check = REMOVAL_CHECK_STEPS - self.world.steps % REMOVAL_CHECK_STEPS;
            let (feeder, dt) = (&self.feeder, self.world.dt);
            k = self.world.fly(max.min(to_check - 1), |t| feeder.due(t, dt));
        }
        if k == 0 && max > 0 {
            self.step();
            k = 1;
        }
        k
    }

    fn feed_due(&self) -> bool {
        self.feeder.due(self.world.t, self.world.dt)
    }

    /// Runs for `duration` [sqrt(d/g)], calling `sample` every `sample_dt` (at the first step whose
    /// time reaches each sample time; the first sample after one interval). Checks the run-time
    /// guards ([`World::check_guards`]) before every sample, so no sample sees a blown-up state. A
    /// still scene (all grains asleep) skips the steps until the next feed.
    pub fn run(
        &mut self,
        duration: f64,
        sample_dt: f64,
        mut sample: impl FnMut(&Scene<D>),
    ) -> Result<(), DemError> {
        let dt = self.world.dt;
        let steps = (duration / dt).round() as u64;
        let per_sample = ((sample_dt / dt).round() as u64).max(1);
        let mut s = 0;
        while s < steps {
            let to_sample = per_sample - s % per_sample;
            s += self.advance(to_sample.min(steps - s));
            if s.is_multiple_of(per_sample) {
                self.world.check_guards()?;
                sample(self);
            }
        }
        self.world.check_guards()
    }

    /// Number of mobile grains.
    pub fn mobile_count(&self) -> usize {
        let g = &self.world.grains;
        (0..g.len()).filter(|&i| !g.is_fixed(i)).count()
    }

    /// Largest speed of a mobile grain [sqrt(g d)].
    pub fn max_speed(&self) -> f64 {
        let g = &self.world.grains;
        (0..g.len())
            .filter(|&i| !g.is_fixed(i))
            .map(|i| g.v[i].norm())
            .fold(0.0, f64::max)
    }
}

/// Builds the 2D table: `round(w)` fixed diameter-1 grains touching along x, centred on 0.
pub fn add_table_2d(world: &mut World<D2>, width: f64) {
    let n = width.round() as usize;
    for k in 0..n {
        let x = -0.5 * n as f64 + 0.5 + k as f64;
        world.add_grain(Vec2::new(x, 0.0), Vec2::zero(), 1.0, true);
    }
}

/// Fills a triangle of slope `pile.fill_angle_deg` over a 2D table of width w with grains on a
/// hexagonal lattice of spacing 1.02 d (no initial overlaps), diameters from the scene's stream.
pub fn fill_triangle_2d(scene: &mut Scene<D2>, pile: &PileConfig) {
    let half = 0.5 * scene.width;
    // tan comes from libm: rounded to 12 digits so that the lattice is the same on every platform.
    let slope = (pile.fill_angle_deg.to_radians().tan() * 1e12).round() / 1e12;
    let a = 1.02;
    let row_h = a * 3f64.sqrt() / 2.0;
    let y0 = scene.table_top + 0.5 * a + 0.01;
    let mut row = 0;
    loop {
        let y = y0 + row as f64 * row_h;
        let half_row = half - 0.5 - (y - y0) / slope;
        if half_row < 0.0 {
            break;
        }
        let offset = if row % 2 == 0 { 0.0 } else { 0.5 * a };
        let mut x = -half + 0.5 + offset;
        while x <= half - 0.5 {
            if x.abs() <= half_row {
                let d = scene.draw_diameter();
                scene
                    .world
                    .add_grain(Vec2::new(x, y), Vec2::zero(), d, false);
            }
            x += a;
        }
        row += 1;
    }
}

/// What a scene needs per dimension: its table and its initial lattice.
pub trait TableDim: Dim {
    /// Height of the table's top surface [d] (2D: the top of the table grains; 3D: the plane).
    const TABLE_TOP: f64;
    /// Mobile grains whose centre falls below this height have left the table [d].
    const KILL_HEIGHT: f64;
    /// Adds the table of width (diameter) `width` to an empty world.
    fn add_table(world: &mut World<Self>, width: f64);
    /// Fills the space over the table with the initial lattice.
    fn fill_pile(scene: &mut Scene<Self>, pile: &PileConfig);
}

impl TableDim for D2 {
    const TABLE_TOP: f64 = 0.5;
    const KILL_HEIGHT: f64 = -1.0;
    fn add_table(world: &mut World<D2>, width: f64) {
        add_table_2d(world, width)
    }
    fn fill_pile(scene: &mut Scene<D2>, pile: &PileConfig) {
        fill_triangle_2d(scene, pile)
    }
}

impl TableDim for D3 {
    const TABLE_TOP: f64 = 0.0;
    const KILL_HEIGHT: f64 = -1.0;
    fn add_table(world: &mut World<D3>, width: f64) {
        add_table_3d(world, width)
    }
    fn fill_pile(scene: &mut Scene<D3>, pile: &PileConfig) {
        fill_cone_3d(scene, pile)
    }
}

/// Diameter of the fixed grains lining the 3D table's rim [d].
pub const RIM_DIAMETER: f64 = 0.8;

/// Builds the 3D table: the wall disc z = 0 of radius w/2 and its rim of fixed 0.8 grains,
/// centres on the circle of radius w/2 at z = 0.4. Their number is the smallest that leaves no
/// gap, ceil(pi / asin(0.4 / (w/2))) (chord <= 0.8; fixed grains do not interact).
pub fn add_table_3d(world: &mut World<D3>, width: f64) {
    let radius = 0.5 * width;
    world.add_wall(Wall::new(
        Vec3::zero(),
        Vec3::new(0.0, 0.0, 1.0),
        Some(radius),
    ));
    let r = 0.5 * RIM_DIAMETER;
    let n = (std::f64::consts::PI / (r / radius).min(1.0).asin()).ceil() as usize;
    for k in 0..n {
        let a = 2.0 * std::f64::consts::PI * k as f64 / n as f64;
        world.add_grain(
            Vec3::new(radius * a.cos(), radius * a.sin(), r),
            Vec3::zero(),
            RIM_DIAMETER,
            true,
        );
    }
}

/// Fills a cone of slope `pile.fill_angle_deg` over the 3D table, base radius w/2 - 0.92 (inside
/// the rim), with grains on hexagonal layers of spacing 1.02 d stacked ABAB (layer height
/// 1.02 sqrt(2/3)): no initial overlaps. Diameters from the scene's stream, in lattice order.
pub fn fill_cone_3d(scene: &mut Scene<D3>, pile: &PileConfig) {
    let base = 0.5 * scene.width - 0.5 * RIM_DIAMETER - 0.52;
    let slope = (pile.fill_angle_deg.to_radians().tan() * 1e12).round() / 1e12;
    let a = 1.02;
    let row_h = a * 3f64.sqrt() / 2.0;
    let layer_h = a * (2.0f64 / 3.0).sqrt();
    let z0 = scene.table_top + 0.5 * a + 0.01;
    let n_side = (base / a).ceil() as i64 + 2;
    let mut layer = 0;
    loop {
        let z = z0 + layer as f64 * layer_h;
        let reach = base - (z - z0) / slope;
        if reach < 0.0 {
            break;
        }
        let (ox, oy) = if layer % 2 == 0 {
            (0.0, 0.0)
        } else {
            (0.5 * a, row_h / 3.0)
        };
        for j in -n_side..=n_side {
            let y = j as f64 * row_h + oy;
            let shift = if j.rem_euclid(2) == 0 { 0.0 } else { 0.5 * a };
            for i in -n_side..=n_side {
                let x = i as f64 * a + shift + ox;
                if (x * x + y * y).sqrt() <= reach {
                    let d = scene.draw_diameter();
                    scene
                        .world
                        .add_grain(Vec3::new(x, y, z), Vec3::zero(), d, false);
                }
            }
        }
        layer += 1;
    }
}

/// Builds a scene of dimension `D` from a config: the table, an initial pile settled from a
/// lattice (no feeding while it settles), and the feeder, whose first release is one T after the
/// pile is ready. The pile's time origin is reset to 0. Fails if `cfg.dim` is not `D`'s.
pub fn build_scene<D: TableDim>(cfg: &SceneConfig) -> Result<Scene<D>, DemError> {
    cfg.validate()?;
    if cfg.dim as usize != D::D {
        return Err(DemError::config(
            "dim",
            cfg.dim,
            format!("{} for a {} scene", D::D, D::NAME),
        ));
    }
    let mut world = World::new(cfg.params(), cfg.time_step(), true);
    D::add_table(&mut world, cfg.width);
    let mut feeder = Scene::<D>::feeder_from(cfg, 0.0);
    feeder.enabled = false;
    let mut scene = Scene::from_world(world, cfg.width, feeder, cfg.seed);
    scene.table_top = D::TABLE_TOP;
    scene.kill_height = D::KILL_HEIGHT;
    // fill_angle_deg = 0: no initial pile (an empty table).
    if cfg.pile.fill_angle_deg > 0.0 {
        D::fill_pile(&mut scene, &cfg.pile);
    }
    settle(&mut scene, &cfg.pile)?;
    scene.world.t = 0.0;
    scene.world.steps = 0;
    scene.feeder = Scene::<D>::feeder_from(cfg, 0.0);
    scene.stats = FeedStats::default();
    // The pile settles without sleeping (so it does not depend on the sleep settings, which are
    // not part of its cache key); sleeping starts with the run.
    scene.world.set_sleep(cfg.sleep);
    // Likewise the reordering (the pile is the same whatever `sort_steps` says).
    scene.world.sort_every = cfg.sort_steps;
    Ok(scene)
}

/// [`build_scene`] for 2D.
pub fn build_scene_2d(cfg: &SceneConfig) -> Result<Scene<D2>, DemError> {
    build_scene::<D2>(cfg)
}

/// [`build_scene`] for 3D.
pub fn build_scene_3d(cfg: &SceneConfig) -> Result<Scene<D3>, DemError> {
    build_scene::<D3>(cfg)
}

/// Runs without feeding until the fastest grain is slower than `pile.settle_speed` (checked every
/// 0.5 time units, after at least 5), or `pile.settle_max_time` has passed.
pub fn settle<D: Dim>(scene: &mut Scene<D>, pile: &PileConfig) -> Result<(), DemError> {
    let was = scene.feeder.enabled;
    scene.feeder.enabled = false;
    let t0 = scene.world.t;
    loop {
        scene.run(0.5, 0.5, |_| {})?;
        let elapsed = scene.world.t - t0;
        if (elapsed >= 5.0 && scene.max_speed() < pile.settle_speed)
            || elapsed >= pile.settle_max_time
        {
            break;
        }
    }
    scene.remove_fallen();
    scene.feeder.enabled = was;
    Ok(())
}
