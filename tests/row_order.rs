//! The 3D neighbour list keeps each row as two runs, the partners that touched at the build first
//! (so that the touching test's branch is predictable), and the force evaluation sums every
//! grain's contacts in partner slot order all the same: a row whose second run has a contact since
//! the build (a late row) is merged. So the results cannot depend on when the list was built. Fed
//! 3D (a wall table, sleeping and freezing on) and 2D (sleeping on; one run per row, so no late
//! rows) runs are continued twice, once as they are and once with the list rebuilt before every
//! step (its rows then hold every contact in their first run, in slot order), and compared grain
//! by grain and contact by contact, bit for bit. A four-grain case sets up the rare step the
//! fed runs may not meet: new contacts in both runs of one row at once. A dense polydisperse case
//! drives the batch's bookkeeping of long rows: a row held from its start (more pairs than a
//! batch), a row queued whole after a flush, both turning late with lanes queued.

use sandpile::dem::scene::{Scene, TableDim};
use sandpile::dem::{Dim, World};
mod compare_runs;
use compare_runs::{grains_and_contacts as state, sleeping_pile_2d, wall_table_3d};

/// Continues `scene` for `steps` steps both ways; returns the largest number of late rows seen in
/// the run that keeps its list.
fn compare<D: TableDim>(scene: &Scene<D>, steps: usize) -> usize {
    let mut late = 0;
    compare_worlds(&scene.world, steps, |kept| {
        late = late.max(kept.neighbors.late_rows.len());
    });
    late
}

/// [`compare`] for a world, with `seen` shown the run that keeps its list after every step.
fn compare_worlds<D: Dim>(world: &World<D>, steps: usize, mut seen: impl FnMut(&World<D>)) {
    let (mut kept, mut rebuilt) = (world.clone(), world.clone());
    for k in 0..steps {
        kept.step();
        rebuilt.rebuild_neighbors();
        rebuilt.step();
        seen(&kept);
        if k % 100 == 99 {
            assert_eq!(
                state(&kept),
                state(&rebuilt),
                "the runs differ after {} steps",
                k + 1
            );
        }
    }
    assert_eq!(state(&kept), state(&rebuilt), "the runs differ at the end");
}

/// 2D, w = 16 fed at T = 2 with sleeping on for 8 time units, then 2000 steps: a 2D row is one
/// run, so no row is ever late.
#[test]
fn row_order_does_not_matter_2d() {
    let late = compare(&sleeping_pile_2d(), 2000);
    assert_eq!(late, 0, "a 2D row was late: 2D rows are one run");
}

/// 3D, a small wall table (w = 10), sleeping and freezing on, fed for 3 time units, then 1000
/// steps.
#[test]
fn row_order_does_not_matter_3d() {
    let late = compare(&wall_table_3d(true), 1000);
    assert!(late > 0, "no late row: the merge was not exercised");
}

/// The rare case of the late-row merge: in one step, three contacts of one row begin, two in the
/// row's first run and one in its second, with the second-run partner the lowest slot. The pair
/// pass meets them in list order (slots 2, 3, then 1); the forces and the onset corrections must
/// still be added in slot order (1, 2, 3), as with a list rebuilt just before the step (whose
/// rows are one run in slot order). Three terms per sum, because two added to zero commute.
/// Four 3D grains, no gravity, the positions set by hand between steps (never more than half
/// the skin from where the list was built, so the list is kept).
#[test]
fn onsets_in_both_runs_of_a_row_in_one_step() {
    use sandpile::dem::{ContactParams, Linear, Vec3, D3};
    let mut w = World::<D3>::new(ContactParams::PAPER_3D, 1.0e-4, false);
    w.add_grain(Vec3::new(0.013, -0.007, 0.021), Vec3::zero(), 1.0, false);
    // Slot 1: listed (within the skin) but apart; slots 2 and 3: touching.
    w.add_grain(Vec3::new(1.093, 0.031, -0.017), Vec3::zero(), 0.97, false);
    w.add_grain(Vec3::new(0.029, 0.994, 0.011), Vec3::zero(), 1.02, false);
    w.add_grain(Vec3::new(-0.021, 0.017, 1.008), Vec3::zero(), 1.03, false);
    w.step();
    // Built with 2 and 3 touching: row 0 is [2, 3 | 1].
    w.rebuild_neighbors();
    let nl = &w.neighbors;
    let row0 = &nl.partner[nl.start[0] as usize..nl.start[1] as usize];
    assert_eq!(row0, &[2, 3, 1], "row 0 is not two runs [2, 3 | 1]");
    assert_eq!(nl.mid[0] - nl.start[0], 2);
    // 2 and 3 apart: both contacts end.
    w.grains.x[2] = Vec3::new(0.031, 1.052, 0.012);
    w.grains.x[3] = Vec3::new(-0.022, 0.018, 1.061);
    w.step();
    assert_eq!(
        w.grains.n_contacts[0], 0,
        "contacts 0-2 and 0-3 did not end"
    );
    // All three begin in the next step, approaching grain 0.
    let x0 = w.grains.x[0];
    // Each with a slip in all three components, so that every component of grain 0's sums
    // (forces and onset corrections) has three terms of comparable size.
    for (j, dir, speed, slip) in [
        (
            1,
            Vec3::new(1.0, 0.031, -0.029),
            0.37,
            Vec3::new(0.13, 0.71, -0.53),
        ),
        (
            2,
            Vec3::new(0.017, 1.0, -0.011),
            0.23,
            Vec3::new(-0.67, 0.11, 0.59),
        ),
        (
            3,
            Vec3::new(-0.013, 0.027, 1.0),
            0.51,
            Vec3::new(0.61, -0.73, 0.07),
        ),
    ] {
        let u = dir * (1.0 / dir.norm());
        let reach = w.grains.r[0] + w.grains.r[j];
        w.grains.x[j] = x0 + u * (reach - 1.3e-3);
        w.grains.v[j] = u * (-speed) + slip;
    }
    // Grain 0 at rest with no force on it: its new velocity and spin are the step's force and
    // onset sums alone, so that a last-bit difference in either shows.
    w.grains.v[0] = Vec3::zero();
    w.grains.w[0] = Vec3::zero();
    let (mut kept, mut rebuilt) = (w.clone(), w.clone());
    rebuilt.rebuild_neighbors();
    kept.step();
    rebuilt.step();
    assert_eq!(
        kept.neighbors.builds, w.neighbors.builds,
        "the list was rebuilt"
    );
    assert_eq!(
        kept.grains.n_contacts[0], 3,
        "the three contacts did not begin"
    );
    assert_eq!(kept.neighbors.late_rows, vec![0], "row 0 is not late");
    assert_eq!(
        state(&kept),
        state(&rebuilt),
        "the sums depend on the list's order"
    );
}

/// A dense polydisperse 3D case for the batch's bookkeeping of long rows. Three clusters, no
/// gravity, no walls, each a centre grain in a shell of small grains (diameters 0.55-0.7, on a
/// Fibonacci lattice of the sphere, so that no two small grains overlap), in slot order centre
/// then shell:
/// - A: diameter 5, 150 grains: a row of more pairs than a batch (held from its start), with 75
///   contacts at once;
/// - B: diameter 2.2, 40 grains: a row queued whole (it fits the empty batch), leaving its 20
///   contacts queued;
/// - C: diameter 2.6, 50 grains: a row queued whole with B's lanes before it, which does not fit
///   with them (so the batch is flushed before it).
///
/// Half of each shell (alternate lattice points) touches its centre when the list is built, the
/// other half is apart by 0.5e-3 to 2e-3, and all move inwards at 0.3 to 0.8 with a slip of up
/// to 0.2 a component: within the contacts' first ~90 steps (the collision time) the apart half
/// touches too. So all three rows turn late (a second-run contact begins) while their first-run
/// contacts are still queued. Kept and rebuilt lists must give the same bits.
#[test]
fn dense_rows_longer_than_a_batch() {
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;
    use sandpile::dem::lanes::LANES_BATCH;
    use sandpile::dem::{ContactParams, Linear, Vec3, D3};
    let mut rng = ChaCha8Rng::seed_from_u64(20261222);
    let mut w = World::<D3>::new(ContactParams::PAPER_3D, 1.0e-4, false);
    let mut centres = Vec::new();
    for (c, d, count) in [
        (Vec3::zero(), 5.0, 150),
        (Vec3::new(12.0, 0.0, 0.0), 2.2, 40),
        (Vec3::new(24.0, 0.0, 0.0), 2.6, 50),
    ] {
        centres.push(w.add_grain(c, Vec3::zero(), d, false));
        // Fibonacci lattice: `count` nearly evenly spaced unit vectors.
        let golden = std::f64::consts::PI * (3.0 - 5f64.sqrt());
        for k in 0..count {
            let z = 1.0 - 2.0 * (k as f64 + 0.5) / count as f64;
            let s = (1.0 - z * z).sqrt();
            let phi = golden * k as f64;
            let u = Vec3::new(s * phi.cos(), s * phi.sin(), z);
            let ds = rng.random_range(0.55..0.7);
            let gap = if k % 2 == 0 {
                rng.random_range(-5e-4..-5e-5)
            } else {
                rng.random_range(5e-4..2e-3)
            };
            let x = c + u * (0.5 * (d + ds) + gap);
            let slip = Vec3::new(
                rng.random_range(-0.2..0.2),
                rng.random_range(-0.2..0.2),
                rng.random_range(-0.2..0.2),
            );
            let v = u * (-rng.random_range(0.3..0.8)) + slip;
            w.add_grain(x, v, ds, false);
        }
    }
    w.step();
    w.rebuild_neighbors();
    let nl = &w.neighbors;
    let (len, first) = (
        |i: usize| (nl.start[i + 1] - nl.start[i]) as usize,
        |i: usize| (nl.mid[i] - nl.start[i]) as usize,
    );
    let [a, b, c] = [centres[0], centres[1], centres[2]];
    assert!(len(a) > LANES_BATCH, "row {a}: {} partners", len(a));
    assert!(first(a) > LANES_BATCH, "row {a}: {} touching", first(a));
    assert!(len(b) <= LANES_BATCH && len(c) <= LANES_BATCH);
    assert!(
        first(b) + len(c) > LANES_BATCH,
        "rows {b} and {c}: {} + {} pairs fit a batch",
        first(b),
        len(c)
    );
    let builds = w.neighbors.builds;
    let (mut rebuilt, mut late) = (false, [false; 3]);
    compare_worlds(&w, 300, |kept| {
        rebuilt |= kept.neighbors.builds != builds;
        for (seen, &i) in late.iter_mut().zip(&centres) {
            *seen |= kept.neighbors.late_rows.contains(&(i as u32));
        }
    });
    assert!(!rebuilt, "the list was rebuilt");
    assert_eq!(late, [true; 3], "rows {a}, {b}, {c}: late");
}
