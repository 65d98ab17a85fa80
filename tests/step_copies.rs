//! The integrator's step is compiled three times, for x86-64's baseline SSE2, for AVX and for
//! AVX-512 (the widest the CPU has is chosen at run time, `World::step`): all copies do the same
//! IEEE operations, so they must give the same bits. Fed 2D (sleeping on) and 3D (sleeping and
//! freezing on, a wall table) runs are continued for the same steps through the chosen copy and
//! through each narrower one the CPU runs, and compared grain by grain, bit for bit. On a CPU
//! without AVX there is no other copy and the test checks nothing more than determinism (it says
//! so).
//!
//! The force evaluation is compiled twice as well: with the sleeper tests, and without them for a
//! scene where sleeping is off and every mobile grain is awake. Fed 2D and 3D runs with sleeping
//! off are continued through each (`SleepState::sleeper_tests_always`) and compared the same way.

use sandpile::dem::scene::{Scene, TableDim};
mod compare_runs;
use compare_runs::{config, fed, grains_and_contacts as state, sleeping_pile_2d, wall_table_3d};
use sandpile::dem::{Isa, World, D2};

/// Continues `a` with `World::step` and `b` with `step_b` for `steps` steps, and compares them
/// grain by grain and contact by contact, bit for bit, every 100 steps and at the end (`what`
/// names the two in the messages). `after` sees `a` after each step (with the step's index).
fn continue_both<D: TableDim>(
    (mut a, mut b): (World<D>, World<D>),
    steps: usize,
    step_b: impl Fn(&mut World<D>),
    what: &str,
    mut after: impl FnMut(usize, &World<D>),
) -> World<D> {
    for k in 0..steps {
        a.step();
        step_b(&mut b);
        after(k, &a);
        if k % 100 == 99 {
            assert_eq!(
                state(&a),
                state(&b),
                "the {what} differ after {} steps",
                k + 1
            );
        }
    }
    assert_eq!(state(&a), state(&b), "the {what} differ at the end");
    a
}

/// Continues `scene` for `steps` steps through each copy of the step; returns how many grains
/// were asleep at some check and how many grain-grain contacts there were at the end.
fn compare<D: TableDim>(scene: &Scene<D>, steps: usize) -> (usize, usize) {
    let mut slept = 0;
    let best = Isa::best();
    let mut narrower: Vec<Isa> = Isa::available().into_iter().filter(|&i| i < best).collect();
    if narrower.is_empty() {
        println!("this CPU has only the baseline copy: both runs took it");
        narrower.push(best);
    }
    let mut a = None;
    for isa in narrower {
        a = Some(continue_both(
            (scene.world.clone(), scene.world.clone()),
            steps,
            move |w: &mut World<D>| w.step_in(isa),
            &format!("{best:?} and {isa:?} copies"),
            |k, a| {
                if k % 100 == 99 {
                    slept = slept.max(a.sleep.asleep.iter().filter(|&&s| s).count());
                }
            },
        ));
    }
    let a = a.expect("at least one comparison");
    (slept, a.neighbors.touching().len())
}

/// 2D, w = 16 fed at T = 2 with sleeping on for 8 time units, then 2000 steps through each copy.
#[test]
fn step_copies_agree_2d() {
    let s = sleeping_pile_2d();
    let (slept, contacts) = compare(&s, 2000);
    assert!(slept > 0, "no grain slept: sleeping was not exercised");
    assert!(contacts > 20, "only {contacts} contacts: not a pile");
}

/// 3D, a small wall table (w = 10), sleeping and freezing on, fed for 3 time units, then 1000
/// steps through each copy.
#[test]
fn step_copies_agree_3d() {
    let s = wall_table_3d(true);
    let (_, contacts) = compare(&s, 1000);
    assert!(contacts > 20, "only {contacts} contacts: not a pile");
}

/// Continues `scene` (sleeping off) for `steps` steps with the evaluation without sleeper tests
/// and with them; returns the number of grain-grain contacts at the end.
fn compare_evaluations<D: TableDim>(scene: &Scene<D>, steps: usize) -> usize {
    let mut b = scene.world.clone();
    b.sleep.sleeper_tests_always = true;
    let premise = |a: &World<D>| {
        assert!(
            a.sleep.sleeper_free(),
            "the run without sleeper tests has a sleeper"
        )
    };
    premise(&scene.world);
    let a = continue_both(
        (scene.world.clone(), b),
        steps,
        World::step,
        "evaluations",
        |_, a| premise(a),
    );
    a.neighbors.touching().len()
}

/// 2D, w = 16 fed at T = 2 with sleeping off for 8 time units, then 2000 steps through each
/// evaluation.
#[test]
fn evaluations_with_and_without_sleeper_tests_agree_2d() {
    let text = "width = 16\nduration = 1\nseed = 4\nfeed_interval = 2\n";
    let s = fed::<D2>(&config(text), 8.0);
    let contacts = compare_evaluations(&s, 2000);
    assert!(contacts > 20, "only {contacts} contacts: not a pile");
}

/// 3D, the small wall table of `step_copies_agree_3d` with sleeping off, then 1000 steps through
/// each evaluation.
#[test]
fn evaluations_with_and_without_sleeper_tests_agree_3d() {
    let s = wall_table_3d(false);
    let contacts = compare_evaluations(&s, 1000);
    assert!(contacts > 20, "only {contacts} contacts: not a pile");
}
