//! The 3D neighbour list keeps each row as two runs, the partners that touched at the build first
//! (so that the touching test's branch is predictable), and the force evaluation sums every
//! grain's contacts in partner slot order all the same: a row whose second run has a contact since
//! the build (a late row) is merged. So the results cannot depend on when the list was built. Fed
//! 3D (a wall table, sleeping and freezing on) and 2D (sleeping on; one run per row, so no late
//! rows) runs are continued twice, once as they are and once with the list rebuilt before every
//! step (its rows then hold every contact in their first run, in slot order), and compared grain
//! by grain and contact by contact, bit for bit. A four-grain case sets up the rare step the
//! fed runs may not meet: new contacts in both runs of one row at once.

use sandpile::dem::scene::{Scene, TableDim};
mod compare_runs;
use compare_runs::{grains_and_contacts as state, sleeping_pile_2d, wall_table_3d};

/// Continues `scene` for `steps` steps both ways; returns the largest number of late rows seen in
/// the run that keeps its list.
fn compare<D: TableDim>(scene: &Scene<D>, steps: usize) -> usize {
    let (mut kept, mut rebuilt) = (scene.world.clone(), scene.world.clone());
    let mut late = 0;
    for k in 0..steps {
        kept.step();
        rebuilt.rebuild_neighbors();
        rebuilt.step();
        late = late.max(kept.neighbors.late_rows.len());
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
    late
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
    use sandpile::dem::{ContactParams, Linear, Vec3, World, D3};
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
