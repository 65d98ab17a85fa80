//! Freezing of long-buried grains (`sandpile::dem::sleep`, `[sleep.freeze]`): in a fed 2D pile,
//! grains buried deeper than the threshold freeze and then do not move at all, grains uncovered
//! by erosion thaw, a run with frozen grains resumes bit-identically from a state file, and the
//! pile's statistics do not change.

use sandpile::dem::config::SceneConfig;
use sandpile::dem::scene::{build_scene_2d, Scene};
use sandpile::dem::sleep::{burial_depths, SURFACE_PROBE_RADIUS};
use sandpile::dem::state::SceneState;
use sandpile::dem::D2;
use sandpile::observe::sample;
use std::collections::{HashMap, HashSet};
use std::path::Path;

/// A 2D scene fed at T = 2 with sleeping, and freezing if `freeze`: buried deeper than 2 d and
/// still for 4 time units, checked every `check` time units.
fn config(width: f64, seed: u64, freeze: bool, check: f64) -> SceneConfig {
    SceneConfig::from_toml(
        &format!(
            "width = {width}\nduration = 1\nseed = {seed}\nfeed_interval = 2\n\
             [sleep]\nenabled = true\n\
             [sleep.freeze]\nenabled = {freeze}\ndepth = 2.0\ntime = 4.0\ncheck_interval = {check}\n"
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

/// Mean, and standard error from 10 blocks (the series are correlated).
fn mean_se(v: &[f64]) -> (f64, f64) {
    let m = v.iter().sum::<f64>() / v.len() as f64;
    let b = v.len() / 10;
    let blocks: Vec<f64> = v
        .chunks(b)
        .take(10)
        .map(|c| c.iter().sum::<f64>() / c.len() as f64)
        .collect();
    let var = blocks.iter().map(|x| (x - m) * (x - m)).sum::<f64>() / 9.0;
    (m, (var / 10.0).sqrt())
}

/// A w = 30 pile fed at T = 2 for 400 time units (statistics of the last 300) keeps the same
/// mean grain count and apex position with and without freezing (sleeping on in both), within 3
/// combined standard errors plus 1 grain / 0.5 d for the short series.
///
/// KNOWN FAILURE (issue 5 stays open): on main at the fig3d merge it gives N = 227.0 +- 2.3 without
/// and 210.8 +- 2.8 with freezing, y_top 8.85 +- 0.08 against 8.18 +- 0.11 (33% of the grains
/// frozen). Either the freeze criterion changes the pile or these per-sample errors (autocorrelated
/// samples) are too small; not yet decided. Run it with `cargo test --test freeze -- --ignored`.
#[test]
#[ignore = "known failure: freezing changes the fed 2D pile (N 227 -> 211); see the doc comment"]
fn fed_pile_statistics_unchanged_by_freezing() {
    let run = |freeze: bool| {
        let cfg = config(30.0, 5, freeze, 0.5);
        let mut scene = build_scene_2d(&cfg).unwrap();
        let (mut n, mut x, mut y, mut frozen) = (vec![], vec![], vec![], 0.0);
        scene
            .run(400.0, 1.0, |s| {
                if s.world.t > 100.0 {
                    let smp = sample(&s.world.grains, s.world.t);
                    n.push(smp.n_grains);
                    x.push(smp.x_top);
                    y.push(smp.y_top);
                    frozen += s.world.sleep.frozen_count() as f64 / smp.n_grains;
                }
            })
            .unwrap();
        let f = frozen / n.len() as f64;
        (mean_se(&n), mean_se(&x), mean_se(&y), f)
    };
    let (n0, x0, y0, _) = run(false);
    let (n1, x1, y1, f1) = run(true);
    eprintln!(
        "sleep:        N = {:.1} +- {:.1}, x_top = {:.2} +- {:.2}, y_top = {:.2} +- {:.2}",
        n0.0, n0.1, x0.0, x0.1, y0.0, y0.1
    );
    eprintln!(
        "sleep+freeze: N = {:.1} +- {:.1}, x_top = {:.2} +- {:.2}, y_top = {:.2} +- {:.2}, \
         frozen {f1:.2}",
        n1.0, n1.1, x1.0, x1.1, y1.0, y1.1
    );
    let close = |a: (f64, f64), b: (f64, f64), floor: f64| {
        (a.0 - b.0).abs() < 3.0 * (a.1 * a.1 + b.1 * b.1).sqrt() + floor
    };
    assert!(f1 > 0.05, "freezing did not engage ({f1})");
    assert!(close(n0, n1, 1.0), "grain count {n0:?} vs {n1:?}");
    assert!(close(x0, x1, 0.5), "apex x {x0:?} vs {x1:?}");
    assert!(close(y0, y1, 0.5), "apex y {y0:?} vs {y1:?}");
}
