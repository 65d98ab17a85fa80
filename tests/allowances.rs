//! The neighbour list's displacement allowances in a world: a grain with no listed pair is
//! allowed more than half the skin, bounded by its gap to the walls, and a wall added after a
//! build narrows every allowance back to half the skin until the next build (the widened ones
//! knew only the walls of their build). The bound that keeps the list complete is checked pair
//! by pair in `dem::neighbor`'s tests.

use sandpile::dem::dim::{Linear, Vec3};
use sandpile::dem::wall::Wall;
use sandpile::dem::{ContactParams, World, D3};

#[test]
fn a_wall_added_after_a_build_narrows_the_allowances() {
    let mut w: World<D3> = World::new(ContactParams::PAPER_3D, 1e-4, true);
    w.add_grain(Vec3::new(0.0, 0.0, 10.0), Vec3::zero(), 1.0, false);
    w.step();
    let skin = w.neighbors.skin;
    let half2 = 0.25 * skin * skin;
    // Alone, with no wall: nothing bounds its allowance.
    assert_eq!(w.neighbors.allow2(), &[f64::INFINITY]);
    w.add_wall(Wall::new(Vec3::zero(), Vec3::new(0.0, 0.0, 1.0), None));
    assert_eq!(w.neighbors.allow2(), &[half2]);
    w.rebuild_neighbors();
    // After the build: its gap to the floor (its centre's height less its radius) less a skin.
    let z = w.grains.x[0].z;
    let a = (z - 0.5) - skin;
    assert!(
        (w.neighbors.allow2()[0] - a * a).abs() < 1e-9,
        "{:?}",
        w.neighbors.allow2()
    );
}
