//! Sleeping of resting grains (`sandpile::dem::sleep`): a still pile falls asleep and then costs
//! (almost) nothing, a dropped grain wakes what it hits, a fed pile keeps its statistics, and runs
//! stay bit-identical.

use sandpile::dem::config::SceneConfig;
use sandpile::dem::dim::{Linear, Vec2};
use sandpile::dem::scene::{build_scene_2d, Scene};
use sandpile::dem::D2;
use sandpile::observe::sample;
use std::path::Path;

fn config(width: f64, seed: u64, interval: f64, sleep: bool) -> SceneConfig {
    SceneConfig::from_toml(
        &format!(
            "width = {width}\nduration = 1\nseed = {seed}\nfeed_interval = {interval}\n[sleep]\nenabled = {sleep}\n"
        ),
        Path::new("test"),
    )
    .unwrap()
}

fn taken(s: &Scene<D2>) -> u64 {
    s.world.steps - s.world.skipped
}

/// A settled w = 20 pile without feeding falls asleep completely within a few time units; then
/// 100 time units (about 490 000 steps) cost no step at all, and every sample sees k = 0 exactly.
#[test]
fn still_pile_sleeps_and_costs_nothing() {
    let cfg = config(20.0, 3, 2.0, true);
    let mut scene = build_scene_2d(&cfg).unwrap();
    scene.feeder.enabled = false;
    let mobile = scene.mobile_count();
    scene.run(10.0, 1.0, |_| {}).unwrap();
    assert_eq!(
        scene.world.sleep.sleeping_count(),
        mobile,
        "not all asleep after 10 time units"
    );
    let (t0, steps0, taken0) = (scene.world.t, scene.world.steps, taken(&scene));
    let mut samples = 0;
    scene
        .run(100.0, 1.0, |s| {
            let smp = sample(&s.world.grains, s.world.t);
            assert!(smp.k_l == 0.0 && smp.k_r == 0.0);
            samples += 1;
        })
        .unwrap();
    assert_eq!(samples, 100);
    assert_eq!(taken(&scene), taken0, "a still scene took steps");
    let n = scene.world.steps - steps0;
    assert_eq!(n, (100.0 / scene.world.dt).round() as u64);
    // The clock is advanced by the same repeated additions as stepping.
    let mut t = t0;
    for _ in 0..n {
        t += scene.world.dt;
    }
    assert_eq!(scene.world.t.to_bits(), t.to_bits());
}

/// A grain dropped from 2 d above the apex of a sleeping pile wakes the grains it hits (and only
/// a part of the pile), comes to rest on the pile instead of sinking into it, and the pile falls
/// asleep again.
#[test]
fn dropped_grain_wakes_what_it_hits() {
    let cfg = config(20.0, 3, 2.0, true);
    let mut scene = build_scene_2d(&cfg).unwrap();
    scene.feeder.enabled = false;
    scene.run(10.0, 1.0, |_| {}).unwrap();
    let mobile = scene.mobile_count();
    assert_eq!(scene.world.sleep.sleeping_count(), mobile);
    let top = scene.surface_height(Vec2::new(0.0, 0.0));
    let woken0 = scene.world.sleep.woken;
    let slot = scene
        .world
        .add_grain(Vec2::new(0.0, top + 2.0), Vec2::zero(), 0.9, false);
    let id = scene.world.grains.id[slot];
    let mut max_awake = 0;
    scene
        .run(5.0, 0.01, |s| {
            max_awake = max_awake.max(s.world.sleep.moving.len());
        })
        .unwrap();
    let woken = scene.world.sleep.woken - woken0;
    assert!(woken >= 2, "the impact woke {woken} grains");
    assert!(max_awake < mobile, "the whole pile woke ({max_awake})");
    let i = scene.world.grains.id.iter().position(|&g| g == id).unwrap();
    let y = scene.world.grains.x[i].y;
    assert!(
        y > top - 1.0,
        "the dropped grain sank to {y} (surface {top})"
    );
    scene.run(20.0, 1.0, |_| {}).unwrap();
    assert_eq!(scene.world.sleep.sleeping_count(), mobile + 1);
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

/// A settled w = 40 pile fed at T = 2 for 600 time units (statistics of the last 500): the grain
/// count and the apex position have the same means with and without sleeping, within 3 combined
/// standard errors (plus 1 grain / 0.5 d for the short series). Measured (seed 5): N = 360.5 +- 5.8
/// without, 353.6 +- 4.4 with; x_top = -0.60 +- 0.25 and -1.03 +- 0.21; y_top = 10.77 +- 0.20 and
/// 10.62 +- 0.10.
#[test]
fn fed_pile_statistics_unchanged_by_sleeping() {
    let run = |sleep: bool| {
        let cfg = config(40.0, 5, 2.0, sleep);
        let mut scene = build_scene_2d(&cfg).unwrap();
        let (mut n, mut x, mut y) = (Vec::new(), Vec::new(), Vec::new());
        let mut moving = 0.0;
        scene
            .run(600.0, 1.0, |s| {
                if s.world.t > 100.0 {
                    let smp = sample(&s.world.grains, s.world.t);
                    n.push(smp.n_grains);
                    x.push(smp.x_top);
                    y.push(smp.y_top);
                    moving += s.world.sleep.moving.len() as f64 / smp.n_grains;
                }
            })
            .unwrap();
        let frac = moving / n.len() as f64;
        (mean_se(&n), mean_se(&x), mean_se(&y), frac)
    };
    let (n0, x0, y0, f0) = run(false);
    let (n1, x1, y1, f1) = run(true);
    eprintln!(
        "no sleep: N = {:.1} +- {:.1}, x_top = {:.2} +- {:.2}, y_top = {:.2} +- {:.2}, awake {:.2}",
        n0.0, n0.1, x0.0, x0.1, y0.0, y0.1, f0
    );
    eprintln!(
        "sleep:    N = {:.1} +- {:.1}, x_top = {:.2} +- {:.2}, y_top = {:.2} +- {:.2}, awake {:.2}",
        n1.0, n1.1, x1.0, x1.1, y1.0, y1.1, f1
    );
    let close = |a: (f64, f64), b: (f64, f64), floor: f64| {
        (a.0 - b.0).abs() < 3.0 * (a.1 * a.1 + b.1 * b.1).sqrt() + floor
    };
    assert!(close(n0, n1, 1.0), "grain count {n0:?} vs {n1:?}");
    assert!(close(x0, x1, 0.5), "apex x {x0:?} vs {x1:?}");
    assert!(close(y0, y1, 0.5), "apex y {y0:?} vs {y1:?}");
    // At T = 2 the avalanches of this small pile reach most grains: sleeping saves little here
    // (measured awake fraction 0.99); the point of this test is that it changes nothing.
    assert!(f1 <= 1.0 && f0 == 1.0);
}

/// Determinism with sleeping on: the same seed gives bit-identical series (fed at T = 2, so
/// grains sleep and wake throughout).
#[test]
fn sleeping_runs_are_bit_identical() {
    let run = || {
        let cfg = config(20.0, 11, 2.0, true);
        let mut scene = build_scene_2d(&cfg).unwrap();
        let mut out = Vec::new();
        scene
            .run(60.0, 0.5, |s| {
                let smp = sample(&s.world.grains, s.world.t);
                out.extend([smp.x_top.to_bits(), smp.k_l.to_bits(), smp.k_r.to_bits()]);
                out.push(s.world.sleep.moving.len() as u64);
            })
            .unwrap();
        (out, scene.world.sleep.slept, scene.world.sleep.woken)
    };
    let a = run();
    assert!(a.1 > 0 && a.2 > 0, "nobody slept or woke: {:?}", (a.1, a.2));
    assert_eq!(a, run());
}
