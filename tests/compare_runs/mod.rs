//! Shared by the tests that compare two runs of a scene: a scene config from TOML text, a scene
//! built and fed for a while, and a world's grains as exact text.

use sandpile::dem::config::SceneConfig;
use sandpile::dem::scene::{build_scene, Scene, TableDim};
use sandpile::dem::{Dim, World};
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
