//! Each grain's contact count (`Grains::n_contacts`, which the feeder's surface test, the
//! observers and the freeze check read) is the number of its listed pairs and walls whose
//! touching flag is set after the last evaluation; a pair of plain sleepers keeps its flag and
//! still counts. The evaluation keeps the counts up to date by the flags it sets and clears (and
//! counts them afresh after a neighbour build) instead of counting every pair at every step. Here
//! fed runs (2D with sleeping, where contacts begin and end and sleepers wake and fall asleep; 3D
//! with sleeping, freezing and a wall table) are checked every 25 steps against a count made
//! from the flags themselves (`NeighborList::touching`, `World::wall_contacts`).

use sandpile::dem::scene::TableDim;
use sandpile::dem::World;
use sandpile::dem::D2;
use std::collections::HashMap;
#[allow(dead_code)] // this test does not need every helper
mod compare_runs;
use compare_runs::{sleeping_pile_2d, wall_table_3d};

/// The counts made from the touching flags, by grain id.
fn counted_from_flags<D: TableDim>(w: &World<D>) -> HashMap<u32, u32> {
    let mut by_id: HashMap<u32, u32> = w.grains.id.iter().map(|&id| (id, 0)).collect();
    for ((a, b), _) in w.neighbors.touching() {
        *by_id.get_mut(&a).unwrap() += 1;
        *by_id.get_mut(&b).unwrap() += 1;
    }
    for (_, id, _) in w.wall_contacts() {
        *by_id.get_mut(&id).unwrap() += 1;
    }
    by_id
}

/// Steps `w` for `steps`, comparing the kept counts with the flags' every 25 steps; returns how
/// many contacts began or ended over the run (so that a test can say the counts were exercised).
fn check<D: TableDim>(w: &mut World<D>, steps: usize) -> usize {
    let mut changes = 0;
    let mut before = counted_from_flags(w);
    for k in 0..steps {
        w.step();
        if k % 25 == 24 {
            let now = counted_from_flags(w);
            for (i, &id) in w.grains.id.iter().enumerate() {
                assert_eq!(
                    w.grains.n_contacts[i],
                    now[&id],
                    "grain {id} after {} steps: kept count {} but {} touching flags",
                    k + 1,
                    w.grains.n_contacts[i],
                    now[&id]
                );
            }
            changes += now
                .iter()
                .filter(|(id, c)| before.get(id).is_some_and(|b| b != *c))
                .count();
            before = now;
        }
    }
    changes
}

/// 2D, w = 16 fed at T = 2 with sleeping on (feeding continues through the check).
#[test]
fn kept_counts_equal_the_flags_2d() {
    let mut s = sleeping_pile_2d();
    let mut changes = 0;
    let mut slept = 0;
    for _ in 0..8 {
        s.run(1.0, 1.0, |_| {}).unwrap();
        changes += check(&mut s.world, 200);
        slept = slept.max(s.world.sleep.asleep.iter().filter(|&&a| a).count());
    }
    assert!(
        changes > 20,
        "only {changes} count changes: contacts were not exercised"
    );
    assert!(
        slept > 0,
        "no grain slept: plain-sleeper pairs were not exercised"
    );
}

/// 3D, a small wall table (w = 10), sleeping and freezing on.
#[test]
fn kept_counts_equal_the_flags_3d() {
    let mut s = wall_table_3d(true);
    let changes = check(&mut s.world, 1000);
    assert!(
        changes > 5,
        "only {changes} count changes: contacts were not exercised"
    );
}

/// Histories replaced on a world that has already stepped (`NeighborList::preload`, which restarts
/// the list's build count): the counts are made afresh, not carried over from the old list. Two
/// touching grains (one fixed), one step, the histories dropped, one more step: the pair is a
/// new contact again, and each grain must count it once.
#[test]
fn replaced_histories_are_counted_afresh() {
    use sandpile::dem::contact::ContactParams;
    use sandpile::dem::integrate::{default_dt, D_MIN};
    use sandpile::dem::{Linear, Vec2};
    let p = ContactParams::PAPER_2D;
    let mut w = World::<D2>::new(p, default_dt(&p, D_MIN), true);
    w.add_grain(Vec2::new(0.0, 0.0), Vec2::zero(), 1.0, true);
    w.add_grain(Vec2::new(0.0, 0.999), Vec2::zero(), 1.0, false);
    w.step();
    assert_eq!(w.grains.n_contacts, vec![1, 1]);
    w.neighbors.preload(&[]);
    w.step();
    assert_eq!(
        w.neighbors.touching().len(),
        1,
        "the grains no longer touch"
    );
    assert_eq!(w.grains.n_contacts, vec![1, 1], "the contact counted twice");
}
