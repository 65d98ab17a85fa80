//! Shared by the tests that compare two runs of a scene: a scene config from TOML text, a scene
//! built and fed for a while, the two scenes they share (a sleeping 2D pile, a 3D pile on a wall
//! table), and a world's grains and contacts as exact text.

use sandpile::dem::config::SceneConfig;
use sandpile::dem::scene::{build_scene, Scene, TableDim};
use sandpile::dem::{Dim, World, D2, D3};
use std::collections::BTreeMap;
use std::path::Path;

/// A scene config from TOML text.
pub fn config(text: &str) -> SceneConfig {
    SceneConfig::from_toml(text, Path::new("test")).unwrap()
}

/// The scene of `cfg`, built and run (fed) for `time` [sqrt(d/g)].
pub fn fed<D: TableDim>(cfg: &SceneConfig, time: f64) -> Scene<D> {
    let mut s = build_scene::<D>(cfg).unwrap();
    s.run(time, time, |_| {}).unwrap();
    s
}

/// 2D, w = 16 fed at T = 2 with sleeping on (seed 4), fed for 8 time units: a small pile with
/// sleepers, contacts beginning and ending.
pub fn sleeping_pile_2d() -> Scene<D2> {
    let text = "width = 16\nduration = 1\nseed = 4\nfeed_interval = 2\n[sleep]\nenabled = true\n";
    fed::<D2>(&config(text), 8.0)
}

/// 3D, a small table (w = 10, the table a wall: wall contact histories) fed every 0.2 (seed 2)
/// for 3 time units; `sleep_and_freeze` turns on sleeping and freezing. Fails if no grain touches
/// the wall (the wall histories would then go untested).
pub fn wall_table_3d(sleep_and_freeze: bool) -> Scene<D3> {
    let mut text = String::from(
        "dim = 3\nwidth = 10\nrelease_height = 6\nrelease = \"above_table\"\nduration = 1\n\
         seed = 2\nfeed_interval = 0.2\n[pile]\nfill_angle_deg = 25\nsettle_max_time = 5\n",
    );
    if sleep_and_freeze {
        text += "[sleep]\nenabled = true\n[sleep.freeze]\nenabled = true\n";
    }
    let s = fed::<D3>(&config(&text), 3.0);
    assert!(
        !s.world.wall_contacts().is_empty(),
        "no wall contact: the wall histories were not exercised"
    );
    s
}

/// Every grain's state as exact text (`{:?}` of f64 reads back to the same bits), by id.
pub fn grains_by_id<D: Dim>(w: &World<D>) -> BTreeMap<u32, String> {
    let g = &w.grains;
    let s = &w.sleep;
    (0..g.len())
        .map(|i| {
            let text = format!(
                "{:?} {:?} {:?} {:?} {:?} {} {} {} {:?} {} {:?} {} {}",
                g.x[i],
                g.v[i],
                g.w[i],
                g.f[i],
                g.tau[i],
                g.n_contacts[i],
                g.r[i],
                g.inv_m[i],
                s.flag[i],
                s.asleep[i],
                s.still[i],
                s.frozen[i],
                s.buried[i]
            );
            (g.id[i], text)
        })
        .collect()
}

/// Every grain's state (by id) and every grain-grain and wall contact history, as exact text.
pub fn grains_and_contacts<D: Dim>(w: &World<D>) -> Vec<String> {
    grains_by_id(w)
        .into_iter()
        .map(|(id, text)| format!("{id} {text}"))
        .chain(w.neighbors.touching().iter().map(|c| format!("{c:?}")))
        .chain(w.wall_contacts().iter().map(|c| format!("{c:?}")))
        .collect()
}
