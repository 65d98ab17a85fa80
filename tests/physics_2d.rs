//! Physics tests of the 2D engine, each against an analytic result (issue 2, "Must show").

use sandpile::dem::collision::{run_collision, Partner};
use sandpile::dem::config::SceneConfig;
use sandpile::dem::contact::ContactParams;
use sandpile::dem::integrate::{default_dt, D_MIN};
use sandpile::dem::scene::build_scene_2d;
use sandpile::dem::wall::Wall;
use sandpile::dem::{Linear, Vec2, World, D2};
use sandpile::observe::sample;
use std::path::Path;

const P: ContactParams = ContactParams::PAPER_2D;

/// Restitution against the exact solution of the cutoff dashpot ODE (`exact_collision`, closed
/// form: e = 0.2984 for an immovable partner, m_eff = m; 0.2079 for two free grains, m_eff = m/2),
/// at impact speeds 0.1, 1, 10 and several onset phases, within 0.2% at the default dt; and the
/// separation velocity never decreases within a step (no attraction).
#[test]
fn restitution_matches_exact_ode_at_default_dt() {
    let dt = default_dt(&P, D_MIN);
    for (partner, exact) in [(Partner::Fixed, 0.2984), (Partner::Free, 0.2079)] {
        for speed in [0.1, 1.0, 10.0] {
            for phase in [0.0, 0.37, 0.81] {
                let r = run_collision::<D2>(P, partner, 1.0, speed, dt, phase).unwrap();
                assert!((r.e_exact - exact).abs() < 5e-5);
                assert!(
                    r.e_rel_error.abs() < 2e-3,
                    "{partner:?} v={speed} phase={phase}: e={} exact={}",
                    r.e,
                    r.e_exact
                );
                assert!(!r.attraction, "{partner:?} v={speed}: attractive step");
                assert!((r.max_overlap / r.max_overlap_exact - 1.0).abs() < 5e-3);
            }
        }
    }
}

/// The error in e converges as dt shrinks. Measured order: 2.0 (errors at dt, dt/2, dt/4 from
/// dt = 5e-4 fall by factors of about 4: -0.167%, -0.042%, -0.011% for the immovable partner),
/// against first order for LAMMPS's half-step dashpot. The test asserts an order above 1.7.
#[test]
fn restitution_error_is_second_order_in_dt() {
    for partner in [Partner::Fixed, Partner::Free] {
        let err = |dt: f64| {
            run_collision::<D2>(P, partner, 1.0, 1.0, dt, 0.37)
                .unwrap()
                .e_rel_error
                .abs()
        };
        let (e1, e2, e4) = (err(5e-4), err(2.5e-4), err(1.25e-4));
        let order1 = (e1 / e2).log2();
        let order2 = (e2 / e4).log2();
        assert!(
            order1 > 1.7 && order2 > 1.7,
            "{partner:?}: errors {e1:e} {e2:e} {e4:e}"
        );
    }
}

fn mechanical_energy(w: &World<D2>) -> f64 {
    w.energy().total()
}

/// A sphere (I = 2/5 m r^2) launched sliding without spin on a flat wall ends rolling without slip
/// at 5/7 of its launch speed (angular momentum about the contact point is conserved:
/// m v0 r = m v r + I v / r); friction never adds energy.
#[test]
fn sliding_sphere_ends_rolling_at_five_sevenths() {
    let dt = default_dt(&P, D_MIN);
    let mut w = World::<D2>::new(P, dt, true);
    w.add_wall(Wall::new(Vec2::new(0.0, 0.0), Vec2::new(0.0, 1.0), None));
    let v0 = 1.0;
    let i = w.add_grain(
        Vec2::new(0.0, 0.5 - 1.0 / P.k_n),
        Vec2::new(v0, 0.0),
        1.0,
        false,
    );
    let e0 = mechanical_energy(&w);
    let mut e_max = e0;
    let (mut v_sum, mut slip_sum, mut n) = (0.0, 0.0, 0);
    let steps = (3.0 / dt) as usize;
    for s in 0..steps {
        w.step();
        let e = mechanical_energy(&w);
        assert!(
            e <= e_max + 1e-7 * e0,
            "energy rose at t={}: {e} > {e_max}",
            w.t
        );
        e_max = e_max.max(e);
        if s > steps * 2 / 3 {
            v_sum += w.grains.v[i].x;
            slip_sum += w.grains.v[i].x + w.grains.w[i] * 0.5;
            n += 1;
        }
    }
    let v = v_sum / n as f64;
    let slip = slip_sum / n as f64;
    assert!(
        (v / (5.0 / 7.0 * v0) - 1.0).abs() < 3e-3,
        "final speed {v}, expected {}",
        5.0 / 7.0
    );
    assert!(slip.abs() < 1e-3 * v0, "still slipping: {slip}");
    assert!(mechanical_energy(&w) < e0);
}

fn pile_config(width: f64, seed: u64) -> SceneConfig {
    SceneConfig::from_toml(
        &format!("width = {width}\nduration = 1\nseed = {seed}\n"),
        Path::new("test"),
    )
    .unwrap()
}

/// A settled pile (w = 40) left without feeding for 1000 time units stays put: static friction
/// (the tangential spring) holds every grain. No grain moves more than 0.01 d and the largest
/// speed falls below 1e-3.
#[test]
fn settled_pile_does_not_creep() {
    let cfg = pile_config(40.0, 3);
    let mut scene = build_scene_2d(&cfg).unwrap();
    scene.feeder.enabled = false;
    let x0 = scene.world.grains.x.clone();
    let n0 = scene.world.grains.len();
    scene.run(1000.0, 10.0, |_| {}).unwrap();
    assert_eq!(scene.world.grains.len(), n0, "grains were lost");
    let max_move = x0
        .iter()
        .zip(&scene.world.grains.x)
        .map(|(a, b)| (*a - *b).norm())
        .fold(0.0, f64::max);
    assert!(max_move < 0.01, "a grain moved {max_move}");
    assert!(scene.max_speed() < 1e-3, "max speed {}", scene.max_speed());
}

/// Feeding a w = 40 pile at T = 2 for 500 time units: once the pile covers the table, grains
/// leave over the edges as fast as they arrive, so the count has no trend. It does fluctuate with
/// the avalanches (that fluctuation is the paper's f(w)): a 3000-time-unit run of this scene
/// measured a mean of 341 grains, std 17 (5%), range 312..391. Asserted: over the last 300 time
/// units every count is within 20% of the mean, the two halves' means differ by less than 8%,
/// grains were removed, and the apex stays near the feed point x = 0 (measured mean |x_top| =
/// 1.8 d over 3000 time units; asserted < 4 d, a fifth of the half width).
#[test]
fn fed_pile_keeps_grain_count_and_apex_near_centre() {
    let cfg = pile_config(40.0, 5);
    let mut scene = build_scene_2d(&cfg).unwrap();
    let mut counts = Vec::new();
    let mut apex = Vec::new();
    scene
        .run(500.0, 1.0, |s| {
            let smp = sample(&s.world.grains, s.world.t);
            counts.push(smp.n_grains);
            apex.push(smp.x_top);
        })
        .unwrap();
    assert!(scene.stats.fed >= 240, "fed {}", scene.stats.fed);
    assert!(
        scene.stats.removed > 100,
        "removed only {}",
        scene.stats.removed
    );
    let late = &counts[200..];
    let mean = |v: &[f64]| v.iter().sum::<f64>() / v.len() as f64;
    let m = mean(late);
    assert!(
        late.iter().all(|&c| (c - m).abs() < 0.2 * m),
        "count strays from its mean {m}: {late:?}"
    );
    let (a, b) = late.split_at(late.len() / 2);
    assert!(
        (mean(a) - mean(b)).abs() < 0.08 * m,
        "count drifts: {} -> {}",
        mean(a),
        mean(b)
    );
    let mean_abs = apex[200..].iter().map(|x| x.abs()).sum::<f64>() / late.len() as f64;
    assert!(mean_abs < 4.0, "apex wanders: mean |x_top| = {mean_abs}");
}

/// Determinism: the same seed gives bit-identical series; another seed gives different ones.
#[test]
fn same_seed_same_bits_other_seed_differs() {
    let run = |seed| {
        let cfg = pile_config(20.0, seed);
        let mut scene = build_scene_2d(&cfg).unwrap();
        let mut out = Vec::new();
        scene
            .run(30.0, 0.5, |s| {
                let smp = sample(&s.world.grains, s.world.t);
                out.extend([smp.x_top.to_bits(), smp.k_l.to_bits(), smp.k_r.to_bits()]);
            })
            .unwrap();
        out
    };
    let a = run(11);
    assert_eq!(a, run(11));
    assert_ne!(a, run(12));
}

/// A run that prepares its pile and a run that loads the same pile from the cache give
/// bit-identical series (both continue from the saved state).
#[test]
fn cached_pile_continues_bit_identically() {
    let dir = std::env::temp_dir().join(format!("sandpile-pilecache-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let cfg = SceneConfig::from_toml("width = 12\nduration = 20\nwarmup = 5\n", Path::new("test"))
        .unwrap();
    let fresh = sandpile::simulate::run_2d(&cfg, &dir).unwrap();
    let cached = sandpile::simulate::run_2d(&cfg, &dir).unwrap();
    assert!(fresh.series.bit_eq(&cached.series));
    std::fs::remove_dir_all(&dir).unwrap();
}
