//! Why the bench's 2d_rest scene stays awake after each feed: the scene of `bench` (w = 80 fed at
//! T = 80, the bench's cached state warmed for 400 time units, sleeping on) run for PERIODS feed
//! periods, watched at every integrated step without changing it (it only reads the state).
//!
//! ```sh
//! cargo bench --bench rest_awake -- [PERIODS [TIME [WAKE_FORCE [DETAIL]]]]
//! ```
//! PERIODS: feed periods of 80 to run (default 4, the bench's 320 time units); TIME, WAKE_FORCE:
//! `sleep.time` and `sleep.wake_force` (defaults 1.0 and 0.3, the bench's); DETAIL: 1 (default)
//! prints the per-sample table, 0 only the per-period summaries.
//!
//! Prints, per feed period: a table sampled every 0.1 time units after the feed (all rows for the
//! first 3 time units, then every 1.0) of the awake grains (count, largest speed, how many move
//! faster than `sleep.speed` ("fast"), how many are slower but fail the force/torque test
//! ("unbal"), how many pass every test and wait out their still time ("wait"), their mean still
//! time), the boundary sleepers, and the events since the last row: grains woken by rule (a) (a
//! contact with a grain awake at the step's start began "a+" / ended "a-" in that step), by rule
//! (b) (any other wake of a boundary sleeper: its net force above `wake_force`), grains fallen
//! asleep, awake grains whose still timer was reset (by the speed or by the force test); then
//! where the fastest grain is, the x range of the fast grains and the speed of the grain fed last.
//! At 2, 5, 10, 15 and 20 after the feed: where the awake grains are (burial depth, left / centre /
//! right, table edges; "mov": faster than `sleep.speed`) and how often they were woken in the
//! period. At the period's end: its integrated steps (and how many had one grain awake: the fed
//! grain falling), when the last grain fell asleep, the wakes by rule, and the sampled time by
//! phase (one grain awake, > 5 grains moving, 1-5 moving, none moving) with the awake grain-time
//! by state. The first period is not like the others: the bench state has no saved forces, so
//! its first feed sees no contacts and releases H above the table instead of the pile, and every
//! grain starts awake.

use sandpile::bench::{config_2d, warmed_scene_2d};
use sandpile::dem::dim::Linear;
use sandpile::dem::sleep::{burial_depths, SleepConfig, AWAKE, BOUNDARY, SURFACE_PROBE_RADIUS};
use sandpile::simulate::pile_cache_dir;
use std::collections::HashSet;

/// Events counted between two table rows.
#[derive(Default, Clone, Copy)]
struct Events {
    wake_begin: u64,
    wake_end: u64,
    wake_b: u64,
    wake_other: u64,
    slept: u64,
    reset_speed: u64,
    reset_force: u64,
}

/// Sampled time [sqrt(d/g)] of a period with grains awake, by what the awake grains do: one grain
/// (the fed grain falling, or a lone mover), more than 5 moving (avalanche), 1-5 moving (a few
/// movers keep the rest awake), none moving (all waiting out their still time or unbalanced);
/// and the awake grain-time by state (moving, unbalanced, waiting).
#[derive(Default, Clone, Copy)]
struct Phases {
    lone: f64,
    avalanche: f64,
    few: f64,
    none: f64,
    grain_avalanche: f64,
    grain_few: f64,
    grain_none: f64,
    g_moving: f64,
    g_unbal: f64,
    g_wait: f64,
}

/// Per-grain (by id) record over one period.
#[derive(Default, Clone, Copy)]
struct GrainLog {
    wakes: u32,
    sleeps: u32,
    awake_samples: u32,
    moving_samples: u32,
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let periods: usize = args.first().map(|s| s.parse()).transpose()?.unwrap_or(4);
    let time: f64 = args.get(1).map(|s| s.parse()).transpose()?.unwrap_or(1.0);
    let wake_force: f64 = args.get(2).map(|s| s.parse()).transpose()?.unwrap_or(0.3);
    let detail = args.get(3).map(|s| s != "0").unwrap_or(true);

    let cfg = config_2d(80.0, 80.0);
    let mut scene = warmed_scene_2d(&cfg, 400.0, &pile_cache_dir())?;
    let sc = SleepConfig {
        enabled: true,
        time,
        wake_force,
        ..Default::default()
    };
    scene.world.set_sleep(sc);
    let dt = scene.world.dt;
    let per_sample = (0.1 / dt).round() as u64;
    let steps_per_period = (80.0 / dt).round() as u64;
    let total = steps_per_period * periods as u64;
    println!(
        "rest_awake: t0={:.3} dt={dt:.4e} next_feed={:.3} grains={} sleep.time={time} \
         sleep.wake_force={wake_force} periods={periods}",
        scene.world.t,
        scene.feeder.next_time,
        scene.mobile_count()
    );
    let s2 = sc.speed * sc.speed;

    let mut ev = Events::default();
    let mut ev_period = Events::default();
    let mut ev_row = Events::default();
    let mut ph = Phases::default();
    let mut logs: Vec<GrainLog> = Vec::new();
    let mut feed_t = f64::NAN;
    let mut fed0 = scene.stats.fed;
    let mut taken_period = 0u64;
    let mut lone_period = 0u64;
    let mut awake_steps_period = 0u64;
    let mut last_awake_t = f64::NAN;
    let mut depth = Vec::new();
    let mut printed_header = false;
    let mut still_reported = false;

    let (steps0, skipped0_run) = (scene.world.steps, scene.world.skipped);
    let (woken0, slept0) = (scene.world.sleep.woken, scene.world.sleep.slept);
    let mut s = 0u64;
    while s < total {
        let w = &scene.world;
        let n0 = w.grains.len();
        let skipped0 = w.skipped;
        // (The list is built at the first step of a restored scene.)
        let pre = !w.is_still() && w.neighbors.start.len() == n0 + 1;
        // The state the step starts from (only read).
        let (flag0, asleep0, still0, iface) = if pre {
            let flag0 = w.sleep.flag.clone();
            let mut iface: HashSet<(u32, u32)> = HashSet::new();
            let nl = &w.neighbors;
            for i in 0..n0 {
                for k in nl.start[i] as usize..nl.start[i + 1] as usize {
                    let j = nl.partner[k] as usize;
                    if nl.state[k].touching && (flag0[i] ^ flag0[j]) & AWAKE != 0 {
                        iface.insert((i as u32, j as u32));
                    }
                }
            }
            (flag0, w.sleep.asleep.clone(), w.sleep.still.clone(), iface)
        } else {
            (Vec::new(), Vec::new(), Vec::new(), HashSet::new())
        };

        s += scene.advance(1);

        let w = &scene.world;
        let taken = w.skipped == skipped0;
        if taken {
            taken_period += 1;
            awake_steps_period += w.sleep.moving.len() as u64;
            if w.sleep.moving.len() == 1 {
                lone_period += 1;
            }
        }
        if scene.stats.fed != fed0 {
            // A new period starts with this feed: close the last one.
            if !feed_t.is_nan() {
                summary(
                    &scene,
                    feed_t,
                    (taken_period, lone_period),
                    awake_steps_period,
                    last_awake_t,
                    &ev_period,
                    &logs,
                    &ph,
                );
            }
            ph = Phases::default();
            fed0 = scene.stats.fed;
            feed_t = scene.world.t - dt;
            taken_period = 1;
            lone_period = 0;
            awake_steps_period = scene.world.sleep.moving.len() as u64;
            ev_period = Events::default();
            ev = Events::default();
            ev_row = Events::default();
            logs.clear();
            printed_header = false;
            still_reported = false;
        }
        let w = &scene.world;
        let g = &w.grains;
        let n = g.len();
        if logs.len() < g.id.iter().copied().max().unwrap_or(0) as usize + 1 {
            logs.resize(
                g.id.iter().copied().max().unwrap_or(0) as usize + 1,
                GrainLog::default(),
            );
        }
        if taken && pre && n >= n0 && n0 == flag0.len() {
            let sl = &w.sleep;
            // Slots are unchanged (a fed grain is appended; removal would shift them).
            let mut woken = vec![false; n];
            let mut any = false;
            for i in 0..n0 {
                if asleep0[i] && !sl.asleep[i] {
                    woken[i] = true;
                    any = true;
                    logs[g.id[i] as usize].wakes += 1;
                }
                if !asleep0[i] && sl.asleep[i] {
                    ev.slept += 1;
                    logs[g.id[i] as usize].sleeps += 1;
                }
                if !asleep0[i] && !sl.asleep[i] && still0[i] > 0.0 && sl.still[i] == 0.0 {
                    if g.v[i].norm2() >= s2 || g.w[i] * g.w[i] * g.r[i] * g.r[i] >= s2 {
                        ev.reset_speed += 1;
                    } else {
                        ev.reset_force += 1;
                    }
                }
            }
            if any {
                // Rule (a): a contact between the woken grain and a grain awake at the step's
                // start began or ended in this step.
                let mut begin = vec![false; n];
                let mut end = vec![false; n];
                let nl = &w.neighbors;
                for i in 0..n0 {
                    for k in nl.start[i] as usize..nl.start[i + 1] as usize {
                        let j = nl.partner[k] as usize;
                        if j >= n0 || (flag0[i] ^ flag0[j]) & AWAKE == 0 {
                            continue;
                        }
                        let was = iface.contains(&(i as u32, j as u32));
                        let now = nl.state[k].touching;
                        let sleeper = if flag0[i] & AWAKE == 0 { i } else { j };
                        if !woken[sleeper] {
                            continue;
                        }
                        if now && !was {
                            begin[sleeper] = true;
                        }
                        if was && !now {
                            end[sleeper] = true;
                        }
                    }
                }
                for i in 0..n0 {
                    if !woken[i] {
                        continue;
                    }
                    if begin[i] {
                        ev.wake_begin += 1;
                    } else if end[i] {
                        ev.wake_end += 1;
                    } else if flag0[i] & BOUNDARY != 0 {
                        ev.wake_b += 1;
                    } else {
                        ev.wake_other += 1;
                    }
                }
            }
        }
        if !w.sleep.moving.is_empty() {
            last_awake_t = w.t;
        }
        if s.is_multiple_of(per_sample) && !feed_t.is_nan() {
            let ts = w.t - feed_t;
            let k = (ts / 0.1).round() as u64;
            let sl = &w.sleep;
            let (mut vmax, mut fast, mut unbal, mut waiting) = (0.0f64, 0, 0, 0);
            let mut still_sum = 0.0;
            let (mut x_fastest, mut y_fastest) = (f64::NAN, f64::NAN);
            let (mut fx_lo, mut fx_hi) = (f64::INFINITY, f64::NEG_INFINITY);
            for &i in &sl.moving {
                let i = i as usize;
                let v2 = g.v[i].norm2();
                if v2.sqrt() > vmax {
                    vmax = v2.sqrt();
                    (x_fastest, y_fastest) = (g.x[i].x, g.x[i].y);
                }
                let rim2 = g.w[i] * g.w[i] * g.r[i] * g.r[i];
                let fs = sc.force * g.m[i];
                let forced =
                    g.f[i].norm2() >= fs * fs || g.tau[i] * g.tau[i] >= fs * fs * g.r[i] * g.r[i];
                let log = &mut logs[g.id[i] as usize];
                log.awake_samples += 1;
                if v2 >= s2 || rim2 >= s2 {
                    fast += 1;
                    fx_lo = fx_lo.min(g.x[i].x);
                    fx_hi = fx_hi.max(g.x[i].x);
                    log.moving_samples += 1;
                } else if forced {
                    unbal += 1;
                } else {
                    waiting += 1;
                }
                still_sum += sl.still[i];
            }
            let nb = (0..n)
                .filter(|&i| sl.asleep[i] && sl.flag[i] & BOUNDARY != 0)
                .count();
            let na = sl.moving.len();
            // The grain fed last (the highest id).
            let newest = (0..n).max_by_key(|&i| g.id[i]).unwrap_or(0);
            let q = 0.1 * (na as f64);
            if na == 1 {
                ph.lone += 0.1;
            } else if fast > 5 {
                ph.avalanche += 0.1;
                ph.grain_avalanche += q;
            } else if fast > 0 {
                ph.few += 0.1;
                ph.grain_few += q;
            } else if na > 0 {
                ph.none += 0.1;
                ph.grain_none += q;
            }
            ph.g_moving += 0.1 * fast as f64;
            ph.g_unbal += 0.1 * unbal as f64;
            ph.g_wait += 0.1 * waiting as f64;
            for (a, b) in [
                (&mut ev_period.wake_begin, ev.wake_begin),
                (&mut ev_period.wake_end, ev.wake_end),
                (&mut ev_period.wake_b, ev.wake_b),
                (&mut ev_period.wake_other, ev.wake_other),
                (&mut ev_period.slept, ev.slept),
                (&mut ev_period.reset_speed, ev.reset_speed),
                (&mut ev_period.reset_force, ev.reset_force),
            ] {
                *a += b;
            }
            for (a, b) in [
                (&mut ev_row.wake_begin, ev.wake_begin),
                (&mut ev_row.wake_end, ev.wake_end),
                (&mut ev_row.wake_b, ev.wake_b),
                (&mut ev_row.wake_other, ev.wake_other),
                (&mut ev_row.slept, ev.slept),
                (&mut ev_row.reset_speed, ev.reset_speed),
                (&mut ev_row.reset_force, ev.reset_force),
            ] {
                *a += b;
            }
            let print = detail && !still_reported && (k <= 30 || k.is_multiple_of(10));
            if print {
                if !printed_header {
                    println!(
                        "\n  t_feed  awake  vmax     fast unbal  wait  <still> bndry | \
                         wake_a+ wake_a- wake_b other slept | reset_v reset_F | fastest at (x, y) | fast x range | fed grain |v|"
                    );
                    printed_header = true;
                }
                println!(
                    "  {ts:6.1} {na:6} {vmax:8.2e} {fast:5} {unbal:5} {waiting:5} {:7.3} {nb:5} | \
                     {:7} {:7} {:6} {:5} {:5} | {:7} {:7} | ({x_fastest:5.1}, {y_fastest:5.1}) | {} | {:.2e}{}",
                    if na > 0 { still_sum / na as f64 } else { 0.0 },
                    ev_row.wake_begin,
                    ev_row.wake_end,
                    ev_row.wake_b,
                    ev_row.wake_other,
                    ev_row.slept,
                    ev_row.reset_speed,
                    ev_row.reset_force,
                    if fast > 0 {
                        format!("{fx_lo:.1}..{fx_hi:.1}")
                    } else {
                        "-".to_string()
                    },
                    g.v[newest].norm(),
                    if sl.asleep[newest] { " (asleep)" } else { "" }
                );
            }
            if detail && na == 0 && !still_reported {
                println!("  all asleep at t_feed = {:.3}", last_awake_t - feed_t);
                still_reported = true;
            }
            if detail && na > 0 && [20, 50, 100, 150, 200].contains(&k) {
                where_awake(&scene, &mut depth, ts, &logs, s2);
            }
            ev = Events::default();
            if print {
                ev_row = Events::default();
            }
        }
    }
    summary(
        &scene,
        feed_t,
        (taken_period, lone_period),
        awake_steps_period,
        last_awake_t,
        &ev_period,
        &logs,
        &ph,
    );
    println!(
        "total: integrated {} of {} steps ({:.1}%), woken {}, slept {}",
        (scene.world.steps - steps0) - (scene.world.skipped - skipped0_run),
        scene.world.steps - steps0,
        100.0 * ((scene.world.steps - steps0) - (scene.world.skipped - skipped0_run)) as f64
            / (scene.world.steps - steps0) as f64,
        scene.world.sleep.woken - woken0,
        scene.world.sleep.slept - slept0
    );
    Ok(())
}

/// Where the awake grains are now and what they do.
fn where_awake(
    scene: &sandpile::dem::scene::Scene<sandpile::dem::D2>,
    depth: &mut Vec<f64>,
    ts: f64,
    logs: &[GrainLog],
    s2: f64,
) {
    let g = &scene.world.grains;
    let sl = &scene.world.sleep;
    burial_depths(g, SURFACE_PROBE_RADIUS, depth);
    let half = 0.5 * scene.width;
    // Depth classes [d]: surface grain (< 1.5), second / third layer (1.5-3), deeper.
    let mut by_depth = [[0usize; 2]; 4];
    // x: left edge (< -half + 5), left flank, centre (|x| < 5), right flank, right edge.
    let mut by_x = [[0usize; 2]; 5];
    let mut wakes_hist = [0usize; 6];
    let (mut awake_frac_moving, mut na) = (0.0, 0);
    for &i in &sl.moving {
        let i = i as usize;
        let moving = (g.v[i].norm2() >= s2) as usize;
        let d = depth[i];
        let dc = if !d.is_finite() {
            3
        } else if d < 1.5 {
            0
        } else if d < 3.0 {
            1
        } else {
            2
        };
        by_depth[dc][moving] += 1;
        let x = g.x[i].x;
        let xc = if x < -half + 5.0 {
            0
        } else if x < -5.0 {
            1
        } else if x <= 5.0 {
            2
        } else if x <= half - 5.0 {
            3
        } else {
            4
        };
        by_x[xc][moving] += 1;
        let log = logs[g.id[i] as usize];
        wakes_hist[(log.wakes as usize).min(5)] += 1;
        if log.awake_samples > 0 {
            awake_frac_moving += log.moving_samples as f64 / log.awake_samples as f64;
            na += 1;
        }
    }
    let fmt = |c: [usize; 2]| format!("{}({} mov)", c[0] + c[1], c[1]);
    let mut all_depth = [0usize; 4];
    for (i, &d) in depth.iter().enumerate().take(g.len()) {
        if g.is_fixed(i) {
            continue;
        }
        all_depth[if !d.is_finite() {
            3
        } else if d < 1.5 {
            0
        } else if d < 3.0 {
            1
        } else {
            2
        }] += 1;
    }
    println!(
        "  where@{ts:.0}: depth<1.5 {} | 1.5-3 {} | >3 {} | airborne {}  (all grains: {:?})",
        fmt(by_depth[0]),
        fmt(by_depth[1]),
        fmt(by_depth[2]),
        fmt(by_depth[3]),
        all_depth
    );
    println!(
        "           x: left edge {} | left {} | centre {} | right {} | right edge {}",
        fmt(by_x[0]),
        fmt(by_x[1]),
        fmt(by_x[2]),
        fmt(by_x[3]),
        fmt(by_x[4])
    );
    println!(
        "           wakes this period (0,1,2,3,4,5+): {wakes_hist:?}; mean fraction of their \
         awake samples moving: {:.3}",
        awake_frac_moving / na.max(1) as f64
    );
}

#[allow(clippy::too_many_arguments)]
fn summary(
    scene: &sandpile::dem::scene::Scene<sandpile::dem::D2>,
    feed_t: f64,
    (taken, lone): (u64, u64),
    awake_steps: u64,
    last_awake_t: f64,
    ev: &Events,
    logs: &[GrainLog],
    ph: &Phases,
) {
    let dt = scene.world.dt;
    let woken_grains = logs.iter().filter(|l| l.wakes > 0).count();
    let multi = logs.iter().filter(|l| l.wakes > 1).count();
    let wakes: u64 = logs.iter().map(|l| l.wakes as u64).sum();
    let sleeps: u64 = logs.iter().map(|l| l.sleeps as u64).sum();
    println!(
        "period from t={feed_t:.2}: integrated {taken} steps ({:.2} time units; {:.2} with one grain awake), mean awake {:.0}, \
         last awake at t_feed={:.2}; wakes {wakes} (a+ {} a- {} b {} other {}) of {woken_grains} \
         grains ({multi} woken >1 time), sleeps {sleeps}, still-timer resets v {} F {}",
        taken as f64 * dt,
        lone as f64 * dt,
        awake_steps as f64 / taken.max(1) as f64,
        last_awake_t - feed_t,
        ev.wake_begin,
        ev.wake_end,
        ev.wake_b,
        ev.wake_other,
        ev.reset_speed,
        ev.reset_force
    );
    println!(
        "  phases (sampled): one awake {:.1} | >5 moving {:.1} ({:.0} grain-t) | 1-5 moving {:.1} \
         ({:.0} grain-t) | none moving {:.1} ({:.0} grain-t); awake grain-t: moving {:.0}, \
         unbalanced {:.0}, waiting {:.0}",
        ph.lone,
        ph.avalanche,
        ph.grain_avalanche,
        ph.few,
        ph.grain_few,
        ph.none,
        ph.grain_none,
        ph.g_moving,
        ph.g_unbal,
        ph.g_wait
    );
}
