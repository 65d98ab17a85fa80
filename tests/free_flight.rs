//! A fed grain falling onto a sleeping pile is advanced alone (`World::fly`, through
//! `Scene::advance`): that must give the bits of full steps. 2D and 3D (freezing on, a wall
//! table) piles fed slowly enough to fall asleep between releases are continued through
//! `Scene::advance` and through full steps (skipping only fully still steps, as `advance` does)
//! and compared grain by grain, contact by contact, bit for bit.

use sandpile::dem::dim::{Linear, Vec2};
use sandpile::dem::scene::{Scene, TableDim};
use sandpile::dem::{Dim, World};
#[allow(dead_code)] // the 2D sleeping pile and the 3D wall table are other tests' scenes
mod compare_runs;
use compare_runs::{config, fed, grains_and_contacts};

/// Everything a step changes, as exact text: time, steps, the grains' slot order, every grain,
/// every contact history, the sleep and feed counters.
fn state<D: TableDim>(s: &Scene<D>) -> Vec<String> {
    let w: &World<D> = &s.world;
    let sl = &w.sleep;
    let counters = format!(
        "t {:?} steps {} skipped {} slept {} woken {} froze {} fed {} delayed {} removed {}",
        w.t,
        w.steps,
        w.skipped,
        sl.slept,
        sl.woken,
        sl.froze,
        s.stats.fed,
        s.stats.delayed,
        s.stats.removed
    );
    std::iter::once(counters)
        .chain(std::iter::once(format!("order {:?}", w.grains.id)))
        .chain(grains_and_contacts(w))
        .collect()
}

/// `steps` steps as `Scene::advance` takes them but never in free flight: a fully still scene
/// skips the step, anything else takes a full step.
fn without_flight<D: TableDim>(s: &mut Scene<D>, steps: u64) {
    for _ in 0..steps {
        if s.world.is_still() && !s.feeder.due(s.world.t, s.world.dt) {
            s.world.skip_still_step();
        } else {
            s.step();
        }
    }
}

/// Continues two copies of a scene (`make` is deterministic) for `time` through `Scene::advance`
/// and without flight, comparing every `check` steps; returns the steps flown and the first copy.
fn compare<D: TableDim>(make: impl Fn() -> Scene<D>, time: f64, check: u64) -> (u64, Scene<D>) {
    let (mut a, mut b) = (make(), make());
    let flown0 = a.world.flown;
    let steps = (time / a.world.dt).round() as u64;
    for c in 0..steps.div_ceil(check) {
        let n = check.min(steps - c * check);
        let mut s = 0;
        while s < n {
            s += a.advance(n - s);
        }
        without_flight(&mut b, n);
        let (sa, sb) = (state(&a), state(&b));
        if let Some(k) = (0..sa.len().max(sb.len())).find(|&k| sa.get(k) != sb.get(k)) {
            panic!(
                "flight and full steps differ at step {}, first in\n  flight: {:?}\n  full:   {:?}",
                b.world.steps,
                sa.get(k),
                sb.get(k)
            );
        }
    }
    (a.world.flown - flown0, a)
}

fn assert_flew<D: Dim>(flown: u64, w: &World<D>) {
    let total = (w.t / w.dt) as u64;
    println!("{flown} of ~{total} steps flown");
    assert!(
        flown > 1000,
        "only {flown} of ~{total} steps flown: the free flight was not exercised"
    );
}

/// 2D, w = 16, fed every 12 from 20 d above the surface with sleeping on: the pile sleeps before
/// each release, the grain falls alone for most of its 6 time units of flight. The grains are
/// sorted by cell every 1000 steps, so the flight must stop before each sort.
#[test]
fn flight_matches_full_steps_2d() {
    let cfg = config(
        "width = 16\nduration = 1\nseed = 4\nfeed_interval = 12\nsort_steps = 1000\n\
         [sleep]\nenabled = true\n",
    );
    let (flown, s) = compare(|| fed::<sandpile::dem::D2>(&cfg, 20.0), 40.0, 2_000);
    assert_flew(flown, &s.world);
}

/// 3D, the wall-disc table (w = 8, empty) fed every 20 from 8 d above it with sleeping and
/// freezing on: each grain falls alone onto the wall or onto sleeping grains; the flight keeps
/// its clearance to the wall and stops before every freeze check. The freeze depth (0.3 d, below
/// any grain's radius, so every grain with a contact counts as buried) makes the checks count
/// the sleepers' buried time, so a check flown over would show.
#[test]
fn flight_matches_full_steps_3d() {
    let cfg = config(
        "dim = 3\nwidth = 8\nrelease_height = 8\nrelease = \"above_table\"\nduration = 1\n\
         seed = 2\nfeed_interval = 20\n[pile]\nfill_angle_deg = 0\n\
         [sleep]\nenabled = true\n[sleep.freeze]\nenabled = true\ndepth = 0.3\ntime = 30\n",
    );
    let (flown, s) = compare(|| fed::<sandpile::dem::D3>(&cfg, 1.0), 60.0, 2_000);
    assert!(
        !s.world.walls().is_empty(),
        "no wall: the 3D table is not a wall"
    );
    let records = s.world.sleep.records(&s.world.grains.id);
    assert!(
        records.iter().any(|r| r.buried > 0.0),
        "no grain counted as buried: the freeze checks were not exercised"
    );
    assert_flew(flown, &s.world);
}

/// The flight's stops: a grain dropped alone onto the sleeping 2D pile while a feed falls due in
/// mid-flight, and one dropped past the table's edge, which falls to the removal height in flight
/// and must be removed at the removal check it would meet stepping. Compared every 16 steps.
#[test]
fn flight_stops_for_a_feed_and_a_removal() {
    let cfg =
        config("width = 16\nduration = 1\nseed = 4\nfeed_interval = 12\n[sleep]\nenabled = true\n");
    let cfg = &cfg;
    let make = |x: f64| {
        move || {
            let mut s = fed::<sandpile::dem::D2>(cfg, 20.0);
            s.feeder.enabled = false;
            while !s.world.is_still() {
                s.advance(1);
            }
            let top = s.surface_height(Vec2::new(x, 0.0));
            s.world
                .add_grain(Vec2::new(x, top + 10.0), Vec2::zero(), 0.9, false);
            s.feeder.enabled = true;
            s.feeder.next_time = s.world.t + 1.0;
            s
        }
    };
    let fed0 = make(0.0)().stats.fed;
    let (flown, s) = compare(make(0.0), 4.0, 16);
    assert_flew(flown, &s.world);
    assert_eq!(
        s.stats.fed,
        fed0 + 1,
        "the feed due in mid-flight was not released"
    );
    let (flown, s) = compare(make(12.0), 8.0, 16);
    assert_flew(flown, &s.world);
    assert_eq!(
        s.stats.removed, 1,
        "the grain dropped off the table was not removed"
    );
}
