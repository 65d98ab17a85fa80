//! Reordering the grains by cell (`World::sort_by_cell`, the scene config's `sort_steps`): a
//! pure relabelling of the slots (every grain keeps its position, velocity, spin, force, torque,
//! contact count and sleep state; every grain and wall contact history survives, by id), and a
//! fed run that sorts agrees with one that does not to rounding (the sort changes only the order
//! of the force sums). That a captured state continues bit-identically across sorts is in
//! `tests/robust_checkpoint.rs`.

use sandpile::dem::{Dim, Linear, World, D2};
#[allow(dead_code)] // this test does not need every helper
mod compare_runs;
use compare_runs::{config, fed, grains_by_id, sleeping_pile_2d, wall_table_3d};

fn wall_contacts_sorted<D: Dim>(w: &World<D>) -> Vec<String> {
    let mut c: Vec<String> = w.wall_contacts().iter().map(|c| format!("{c:?}")).collect();
    c.sort();
    c
}

/// Sorts a copy of `world` and checks that it is the same world relabelled; returns how many
/// mobile grains changed slot.
fn check_relabelling<D: Dim>(world: &World<D>) -> usize {
    let mut sorted = world.clone();
    sorted.sort_by_cell();
    assert_eq!(
        grains_by_id(world),
        grains_by_id(&sorted),
        "a grain's state changed"
    );
    assert_eq!(
        world.neighbors.touching(),
        sorted.neighbors.touching(),
        "a grain-grain contact history changed"
    );
    assert_eq!(
        wall_contacts_sorted(world),
        wall_contacts_sorted(&sorted),
        "a wall contact history changed"
    );
    // Fixed grains keep their slots; mobile ones are in cell order (height, then y, then x).
    let (g, h) = (&world.grains, &sorted.grains);
    let cell = |i: usize| -> Vec<i64> {
        (0..D::D)
            .rev()
            .map(|k| D::get(h.x[i], k).floor() as i64)
            .collect()
    };
    let mut last: Option<Vec<i64>> = None;
    let mut moved = 0;
    for i in 0..g.len() {
        assert_eq!(g.is_fixed(i), h.is_fixed(i), "slot {i} changed fixedness");
        if g.is_fixed(i) {
            assert_eq!(g.id[i], h.id[i], "fixed grain moved from slot {i}");
            continue;
        }
        moved += usize::from(g.id[i] != h.id[i]);
        let c = cell(i);
        if let Some(l) = &last {
            assert!(*l <= c, "slot {i}: cell {c:?} after {l:?}");
        }
        last = Some(c);
    }
    // The sleep lists are rebuilt for the new slots: the same grains move.
    let ids = |w: &World<D>| -> Vec<u32> {
        let mut v: Vec<u32> = w
            .sleep
            .moving
            .iter()
            .map(|&i| w.grains.id[i as usize])
            .collect();
        v.sort();
        v
    };
    assert_eq!(ids(world), ids(&sorted), "the moving grains changed");
    moved
}

/// 2D, w = 16 fed at T = 2 with sleeping on for 8 time units (the prepared pile asleep, fed
/// grains in flight): sorting relabels only.
#[test]
fn sort_is_a_relabelling_2d() {
    let s = sleeping_pile_2d();
    assert!(
        s.world.sleep.asleep.iter().any(|&a| a),
        "no grain sleeps: the sleep states were not exercised"
    );
    let moved = check_relabelling(&s.world);
    assert!(
        moved > 10,
        "only {moved} grains changed slot: not a test of reordering"
    );
}

/// 3D, a small table (w = 10, the table a wall: wall contact histories), fed for 3 time units
/// (~70 of ~83 mobile slots change).
#[test]
fn sort_is_a_relabelling_3d() {
    let s = wall_table_3d(false);
    let moved = check_relabelling(&s.world);
    assert!(
        moved > 10,
        "only {moved} grains changed slot: not a test of reordering"
    );
}

/// The same fed 2D run (w = 16, T = 0.5, sleeping off) with and without a sort every 500 steps:
/// the sort reorders the force sums, so the runs differ by rounding (2^-53 relative per
/// addition) amplified by the pile's dynamics; over 1 time unit (~4900 steps, 9 sorts) every
/// grain agrees to 1e-9 d and 1e-9 sqrt(g d) (measured: 3e-15 d and 8e-14 sqrt(g d)).
#[test]
fn sorted_run_agrees_to_rounding() {
    let text = "width = 16\nduration = 1\nseed = 4\nfeed_interval = 0.5\n";
    let mut a = fed::<D2>(&config(text), 5.0);
    // b: the same scene (built and fed identically), sorting from now on.
    let mut b = fed::<D2>(&config(text), 5.0);
    b.world.sort_every = 500;
    assert_eq!(
        grains_by_id(&a.world),
        grains_by_id(&b.world),
        "not the same start"
    );
    let before = b.world.grains.id.clone();
    a.run(1.0, 1.0, |_| {}).unwrap();
    b.run(1.0, 1.0, |_| {}).unwrap();
    assert_ne!(before, b.world.grains.id, "b never sorted");
    let slot_b = b.world.grains.slots_by_id();
    let (ga, gb) = (&a.world.grains, &b.world.grains);
    assert_eq!(ga.len(), gb.len());
    let (mut dx, mut dv) = (0.0f64, 0.0f64);
    for i in 0..ga.len() {
        let j = slot_b[&ga.id[i]];
        dx = dx.max((ga.x[i] - gb.x[j]).norm2().sqrt());
        dv = dv.max((ga.v[i] - gb.v[j]).norm2().sqrt());
    }
    assert!(
        dx < 1e-9 && dv < 1e-9,
        "largest differences: x {dx:e} d, v {dv:e}"
    );
    println!("largest differences after 1 time unit: x {dx:e} d, v {dv:e}");
}
