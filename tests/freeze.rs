//! Freezing of long-buried grains (`sandpile::dem::sleep`, `[sleep.freeze]`): in a fed 2D pile,
//! grains buried deeper than the threshold freeze and then do not move at all, grains uncovered
//! by erosion thaw, a run with frozen grains resumes bit-identically from a state file, and the
//! pile's statistics do not change beyond the seed-to-seed spread.

use sandpile::dem::config::SceneConfig;
use sandpile::dem::scene::{build_scene_2d, Scene};
use sandpile::dem::sleep::{burial_depths, SURFACE_PROBE_RADIUS};
use sandpile::dem::state::SceneState;
use sandpile::dem::D2;
use sandpile::observe::sample;
use std::collections::{HashMap, HashSet};
use std::path::Path;

/// A 2D scene fed at T = 2 with sleeping, and freezing if `freeze`: buried deeper than 2 d and
/// still for 4 time units (a quick criterion, so that freezing engages within a short test),
/// checked every `check` time units.
fn config(width: f64, seed: u64, freeze: bool, check: f64) -> SceneConfig {
    config_with(width, seed, freeze, check, 4.0)
}

/// [`config`] with the freezing time `time` [sqrt(d/g)] (the default criterion: 20).
fn config_with(width: f64, seed: u64, freeze: bool, check: f64, time: f64) -> SceneConfig {
    SceneConfig::from_toml(
        &format!(
            "width = {width}\nduration = 1\nseed = {seed}\nfeed_interval = 2\n\
             [sleep]\nenabled = true\n\
             [sleep.freeze]\nenabled = {freeze}\ndepth = 2.0\ntime = {time}\ncheck_interval = {check}\n"
        ),
        Path::new("test"),
    )
    .unwrap()
}

fn frozen_ids(s: &Scene<D2>) -> Vec<u32> {
    let sl = &s.world.sleep;
    (0..s.world.grains.len())
        .filter(|&i| sl.asleep[i] && sl.frozen[i])
        .map(|i| s.world.grains.id[i])
        .collect()
}

fn depths(s: &Scene<D2>) -> Vec<f64> {
    let mut d = Vec::new();
    burial_depths(&s.world.grains, SURFACE_PROBE_RADIUS, &mut d);
    d
}

/// A w = 30 pile fed for 40 time units with a check at every step: grains freeze, each frozen
/// grain is buried deeper than 2 d after every step, and a grain frozen over a stretch of 20 time
/// units keeps its position to the bit.
#[test]
fn buried_grains_freeze_and_do_not_move() {
    let cfg = config(30.0, 4, true, 1e-4);
    let mut scene = build_scene_2d(&cfg).unwrap();
    scene.run(40.0, 0.5, |_| {}).unwrap();
    let frozen = frozen_ids(&scene);
    assert!(
        frozen.len() >= 10,
        "only {} of {} grains froze",
        frozen.len(),
        scene.mobile_count()
    );
    let slots = scene.world.grains.slots_by_id();
    let x0: HashMap<u32, _> = frozen
        .iter()
        .map(|id| (*id, scene.world.grains.x[slots[id]]))
        .collect();
    let mut thawed_once = HashSet::new();
    let mut checked = 0;
    scene
        .run(20.0, 0.05, |s| {
            let d = depths(s);
            let sl = &s.world.sleep;
            for (i, &depth) in d.iter().enumerate().take(s.world.grains.len()) {
                if sl.asleep[i] && sl.frozen[i] {
                    assert!(depth > 2.0, "frozen grain at depth {depth}");
                    checked += 1;
                } else {
                    thawed_once.insert(s.world.grains.id[i]);
                }
            }
        })
        .unwrap();
    assert!(checked > 0);
    let slots = scene.world.grains.slots_by_id();
    let mut kept = 0;
    for (id, x) in &x0 {
        if thawed_once.contains(id) {
            continue;
        }
        assert_eq!(
            scene.world.grains.x[slots[id]], *x,
            "frozen grain {id} moved"
        );
        kept += 1;
    }
    assert!(kept >= 10, "only {kept} grains stayed frozen");
}

/// Removing the top of a fed pile with frozen grains uncovers them: at the next check, those no
/// longer deeper than 2 d thaw (into plain sleepers), the others stay frozen.
#[test]
fn uncovered_grains_thaw() {
    let cfg = config(30.0, 4, true, 1e-4);
    let mut scene = build_scene_2d(&cfg).unwrap();
    scene.run(30.0, 1.0, |_| {}).unwrap();
    scene.feeder.enabled = false;
    let n_frozen = frozen_ids(&scene).len();
    assert!(n_frozen >= 10, "{n_frozen} frozen");
    // Keep the table and the grains below y = 2.5: the frozen grains there are now shallow.
    let g = &scene.world.grains;
    let keep: Vec<bool> = (0..g.len())
        .map(|i| g.is_fixed(i) || g.x[i].y < 2.5)
        .collect();
    scene.world.retain(&keep);
    let thawed0 = scene.world.sleep.thawed;
    scene.run(0.01, 0.01, |_| {}).unwrap();
    let d = depths(&scene);
    let sl = &scene.world.sleep;
    assert!(sl.thawed > thawed0, "nothing thawed");
    for (i, &depth) in d.iter().enumerate().take(scene.world.grains.len()) {
        if sl.asleep[i] && sl.frozen[i] {
            assert!(depth > 2.0, "frozen grain at depth {depth}");
        }
    }
}

/// A state file keeps the freezing state: the restored scene has the same sleep records (asleep,
/// still time, frozen, buried time, per grain), and two restores of the same file continue
/// bit-identically with the same frozen grains.
#[test]
fn frozen_state_survives_a_state_file() {
    let cfg = config(24.0, 9, true, 0.5);
    let mut scene = build_scene_2d(&cfg).unwrap();
    scene.run(30.0, 1.0, |_| {}).unwrap();
    assert!(!frozen_ids(&scene).is_empty(), "nothing froze");
    let records = scene.world.sleep_records();
    assert!(
        records.iter().any(|r| r.buried > 0.0),
        "no buried-time record"
    );
    let text = SceneState::capture(&scene, &cfg).to_json();
    let restore = || {
        SceneState::<D2>::from_json(&text, Path::new("state"))
            .unwrap()
            .restore()
    };
    let mut a = restore();
    assert_eq!(a.world.sleep_records(), records);
    assert_eq!(frozen_ids(&a), frozen_ids(&scene));
    let trace = |s: &mut Scene<D2>| {
        let mut out = Vec::new();
        s.run(15.0, 0.5, |s| {
            let smp = sample(&s.world.grains, s.world.t);
            out.extend([smp.x_top.to_bits(), smp.y_top.to_bits(), smp.k_r.to_bits()]);
            out.push(s.world.sleep.frozen_count() as u64);
        })
        .unwrap();
        out
    };
    let ta = trace(&mut a);
    assert_eq!(ta, trace(&mut restore()));
    assert!(a.world.sleep.froze > 0);
}

/// Per-run time averages of a w = 30 pile fed at T = 2 for 300 time units, over the last 200:
/// (N, x_top, y_top, fraction of grains frozen), sleeping on, freezing if `freeze` with the quick
/// criterion of [`config`] (2 d, 4 time units: it freezes about a third of the grains, where the
/// default 20 time units freeze 4% of this small, busy 2D pile).
fn fed_means(seed: u64, freeze: bool) -> [f64; 4] {
    let cfg = config(30.0, seed, freeze, 0.5);
    let mut scene = build_scene_2d(&cfg).unwrap();
    let mut sum = [0.0; 4];
    let mut count = 0.0;
    scene
        .run(300.0, 1.0, |s| {
            if s.world.t > 100.0 {
                let smp = sample(&s.world.grains, s.world.t);
                sum[0] += smp.n_grains;
                sum[1] += smp.x_top;
                sum[2] += smp.y_top;
                sum[3] += s.world.sleep.frozen_count() as f64 / smp.n_grains;
                count += 1.0;
            }
        })
        .unwrap();
    sum.map(|x| x / count)
}

/// Freezing changes no statistic of a fed 2D pile beyond the ensemble's error: for seeds 1 to 6,
/// a w = 30 pile fed at T = 2 for 300 time units with and without freezing ([`fed_means`]; sleeping
/// on in both). Per seed, the time averages over the last 200 time units of
/// N, x_top and y_top; compared: the mean over seeds of the paired differences (on - off), within
/// 3 standard errors of that mean (sample std of the differences / sqrt(6)) plus 2 grains / 0.2 d.
///
/// The error must come from the ensemble: the pile is still growing (N ~ 210 at t = 0, ~240 at
/// t = 200) and wanders between long-lived asymmetric states, so the seed-to-seed spread of the
/// 200-unit averages (e.g. N = 227.0, 211.0, 200.9 for seeds 5, 6, 7 without freezing) is far
/// larger than the standard errors of one series' blocks. An earlier version of this test
/// compared one seed per arm with block errors and "failed" (227.0 +- 2.3 without against
/// 210.8 +- 2.8 with freezing): that gap is the spread between trajectories, not an effect of
/// freezing (seed 5 with the default criterion gave 226.7).
///
/// Measured (on - off, mean over the 6 seeds): with this test's criterion (38% of the grains
/// frozen) N -1.96 +- 4.04, x_top -0.51 +- 0.45, y_top -0.09 +- 0.18 d; the spread of N over the
/// seeds is larger with freezing (sd 8.5 against 4.7). With the default criterion (20 time
/// units; 4.2% frozen): N -0.07 +- 1.26, x_top -0.35 +- 0.35, y_top 0.02 +- 0.11. The 3D
/// counterpart, on the paper's pile, is the `freeze_effect` experiment.
#[test]
fn fed_pile_statistics_unchanged_by_freezing() {
    let seeds: Vec<u64> = (1..=6).collect();
    // Two threads: the runs without freezing on one, those with it on the other.
    let (off, on) = std::thread::scope(|sc| {
        let a = sc.spawn(|| {
            seeds
                .iter()
                .map(|&s| fed_means(s, false))
                .collect::<Vec<_>>()
        });
        let b = sc.spawn(|| {
            seeds
                .iter()
                .map(|&s| fed_means(s, true))
                .collect::<Vec<_>>()
        });
        (a.join().unwrap(), b.join().unwrap())
    });
    let runs: Vec<([f64; 4], [f64; 4])> = off.into_iter().zip(on).collect();
    let k = seeds.len() as f64;
    for (name, q, floor) in [("N", 0, 2.0), ("x_top", 1, 0.2), ("y_top", 2, 0.2)] {
        let d: Vec<f64> = runs.iter().map(|(off, on)| on[q] - off[q]).collect();
        let mean = d.iter().sum::<f64>() / k;
        let sd = (d.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (k - 1.0)).sqrt();
        let se = sd / k.sqrt();
        let off: Vec<String> = runs.iter().map(|r| format!("{:.2}", r.0[q])).collect();
        let on: Vec<String> = runs.iter().map(|r| format!("{:.2}", r.1[q])).collect();
        eprintln!("{name}: off {off:?}, on {on:?}; on - off = {mean:.2} +- {se:.2} (sd {sd:.2})");
        assert!(
            mean.abs() <= 3.0 * se + floor,
            "{name}: freezing changes the mean by {mean:.2} +- {se:.2}"
        );
    }
    let frozen = runs.iter().map(|r| r.1[3]).sum::<f64>() / k;
    eprintln!("frozen fraction (freezing on): {frozen:.3}");
    assert!(frozen > 0.05, "freezing did not engage ({frozen})");
    assert!(
        runs.iter().all(|r| r.0[3] == 0.0),
        "froze with freezing off"
    );
}
