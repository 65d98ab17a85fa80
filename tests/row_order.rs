//! The 3D neighbour list keeps each row as two runs, the partners that touched at the build first
//! (so that the touching test's branch is predictable), and the force evaluation sums every
//! grain's contacts in partner slot order all the same: a row whose second run has a contact since
//! the build (a late row) is merged. So the results cannot depend on when the list was built. Fed
//! 3D (a wall table, sleeping and freezing on) and 2D (sleeping on; one run per row, so no late
//! rows) runs are continued twice, once as they are and once with the list rebuilt before every
//! step (its rows then hold every contact in their first run, in slot order), and compared grain
//! by grain and contact by contact, bit for bit.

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
