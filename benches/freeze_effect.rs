//! What sleeping and freezing change on a fed 3D pile: the same warmed state continued three ways
//! (no sleeping; sleeping; sleeping and freezing, the `[sleep]` / `[sleep.freeze]` defaults),
//! run round-robin in chunks so that the three see the same machine load, with their throughput
//! (time units per wall second) and their observables' statistics.
//!
//! ```sh
//! cargo bench --bench freeze_effect -- experiments/scene3d.toml WARMUP DURATION [CHUNK [DEPTH]]
//! ```
//! (CHUNK: time units per round-robin turn, default 10; DEPTH: `freeze.depth` [d], default the
//! config default.)
//! The config's prepared pile (cached in `$SANDPILE_STATE_DIR`; `seed = 0` in the config: the pile
//! the 3D experiments share, `pile3d::pile_seed`, with their `[pile]` settings) is fed for WARMUP [sqrt(d/g)]
//! (sleeping on), then each variant runs DURATION, sampled every 1. Output: one JSON line per
//! variant.

use sandpile::dem::config::SceneConfig;
use sandpile::dem::scene::Scene;
use sandpile::dem::sleep::{FreezeConfig, SleepConfig};
use sandpile::dem::state::SceneState;
use sandpile::dem::D3;
use sandpile::observe::sample_3d;
use sandpile::simulate::{pile_cache_dir, prepared_scene_3d};
use std::path::Path;
use std::time::Instant;

struct Variant {
    name: &'static str,
    scene: Scene<D3>,
    wall: f64,
    cpu: f64,
    steps_taken: u64,
    z_top: Vec<f64>,
    phi: Vec<f64>,
    theta: Vec<f64>,
    n_table: Vec<f64>,
    p_abs: Vec<f64>,
    awake: Vec<f64>,
    frozen: Vec<f64>,
}

/// Mean and its standard error from `blocks` block means (the samples are correlated).
fn mean_block_err(v: &[f64], blocks: usize) -> (f64, f64) {
    let n = v.len();
    let mean = v.iter().sum::<f64>() / n as f64;
    let b = n / blocks;
    if b == 0 || blocks < 2 {
        return (mean, f64::NAN);
    }
    let means: Vec<f64> = (0..blocks)
        .map(|k| v[k * b..(k + 1) * b].iter().sum::<f64>() / b as f64)
        .collect();
    let m = means.iter().sum::<f64>() / blocks as f64;
    let var = means.iter().map(|x| (x - m).powi(2)).sum::<f64>() / (blocks - 1) as f64;
    (mean, (var / blocks as f64).sqrt())
}

/// This thread's CPU time (user + system) [s], from /proc (Linux; NaN elsewhere): the
/// machine is shared, so throughput is measured per CPU second as well as per wall second.
fn thread_cpu_s() -> f64 {
    let Ok(stat) = std::fs::read_to_string("/proc/thread-self/stat") else {
        return f64::NAN;
    };
    // Fields after the parenthesised command name; utime and stime are fields 14 and 15.
    let rest = &stat[stat.rfind(')').map_or(0, |k| k + 2)..];
    let f: Vec<&str> = rest.split_whitespace().collect();
    let ticks = |k: usize| {
        f.get(k)
            .and_then(|x| x.parse::<f64>().ok())
            .unwrap_or(f64::NAN)
    };
    (ticks(11) + ticks(12)) / 100.0
}

fn std(v: &[f64]) -> f64 {
    let n = v.len() as f64;
    let m = v.iter().sum::<f64>() / n;
    (v.iter().map(|x| (x - m).powi(2)).sum::<f64>() / n).sqrt()
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    if args.len() < 4 {
        eprintln!("usage: freeze_effect CONFIG.toml WARMUP DURATION [CHUNK [DEPTH]]");
        std::process::exit(2);
    }
    let mut cfg = SceneConfig::load(Path::new(&args[1])).expect("config");
    if cfg.seed == 0 {
        // The prepared pile the 3D experiments share (its seed does not fit a TOML integer).
        cfg.seed = sandpile::experiments::pile3d::pile_seed(cfg.width);
    }
    let warmup: f64 = args[2].parse().expect("WARMUP");
    let duration: f64 = args[3].parse().expect("DURATION");
    let chunk: f64 = args.get(4).map_or(10.0, |c| c.parse().expect("CHUNK"));
    let depth: f64 = args
        .get(5)
        .map_or(FreezeConfig::default().depth, |c| c.parse().expect("DEPTH"));
    let mut base = prepared_scene_3d(&cfg, &pile_cache_dir()).expect("pile");
    // The warm-up sleeps (cheaper); each variant then sets its own sleep state (off wakes all).
    base.world.set_sleep(SleepConfig {
        enabled: true,
        ..Default::default()
    });
    let t = Instant::now();
    base.run(warmup, 1.0, |_| {}).expect("warm-up");
    eprintln!("warm-up {warmup} in {:.0} s", t.elapsed().as_secs_f64());
    let state = SceneState::capture(&base, &cfg);
    let sleep = SleepConfig {
        enabled: true,
        ..Default::default()
    };
    let freeze = SleepConfig {
        enabled: true,
        freeze: FreezeConfig {
            enabled: true,
            depth,
            ..Default::default()
        },
        ..Default::default()
    };
    let mut variants: Vec<Variant> = [
        ("off", SleepConfig::default()),
        ("sleep", sleep),
        ("sleep+freeze", freeze),
    ]
    .into_iter()
    .map(|(name, sc)| {
        let mut scene = state.restore();
        scene.world.set_sleep(sc);
        Variant {
            name,
            scene,
            wall: 0.0,
            cpu: 0.0,
            steps_taken: 0,
            z_top: vec![],
            phi: vec![],
            theta: vec![],
            n_table: vec![],
            p_abs: vec![],
            awake: vec![],
            frozen: vec![],
        }
    })
    .collect();
    let radius = 0.5 * cfg.width;
    let mut done = 0.0;
    while done < duration - 1e-9 {
        let len = chunk.min(duration - done);
        for v in &mut variants {
            let (steps0, skipped0) = (v.scene.world.steps, v.scene.world.skipped);
            let t = Instant::now();
            let c = thread_cpu_s();
            let mut rows = Vec::new();
            v.scene
                .run(len, 1.0, |s| {
                    let smp = sample_3d(&s.world.grains, s.world.t, s.table_top, radius);
                    let sl = &s.world.sleep;
                    rows.push((
                        smp,
                        sl.moving.len() as f64,
                        if sl.enabled() {
                            sl.frozen_count() as f64
                        } else {
                            0.0
                        },
                    ));
                })
                .expect("run");
            v.wall += t.elapsed().as_secs_f64();
            v.cpu += thread_cpu_s() - c;
            v.steps_taken += (v.scene.world.steps - steps0) - (v.scene.world.skipped - skipped0);
            for (s, awake, frozen) in rows {
                v.z_top.push(s.z_top);
                v.phi.push(s.phi);
                v.theta.push(s.theta);
                v.n_table.push(s.n_table);
                v.p_abs.push(s.p_1.hypot(s.p_2));
                v.awake.push(awake);
                v.frozen.push(frozen);
            }
        }
        done += len;
        eprintln!(
            "{done}: {}",
            variants
                .iter()
                .map(|v| format!(
                    "{} {:.0} s wall {:.0} s cpu (awake {}, frozen {})",
                    v.name,
                    v.wall,
                    v.cpu,
                    v.awake.last().unwrap_or(&0.0),
                    v.frozen.last().unwrap_or(&0.0)
                ))
                .collect::<Vec<_>>()
                .join(", ")
        );
    }
    let (wall_off, cpu_off) = (variants[0].wall, variants[0].cpu);
    for v in &variants {
        let (z, z_err) = mean_block_err(&v.z_top, 5);
        let (n, n_err) = mean_block_err(&v.n_table, 5);
        let (p, p_err) = mean_block_err(&v.p_abs, 5);
        let (c, c_err) = mean_block_err(&v.phi.iter().map(|x| x.cos()).collect::<Vec<_>>(), 5);
        let sl = &v.scene.world.sleep;
        println!(
            "{}",
            serde_json::json!({
                "variant": v.name,
                "duration": duration,
                "wall_s": v.wall,
                "time_units_per_wall_s": duration / v.wall,
                "speedup_vs_off": wall_off / v.wall,
                "cpu_s": v.cpu,
                "time_units_per_cpu_s": duration / v.cpu,
                "cpu_speedup_vs_off": cpu_off / v.cpu,
                "particle_steps_per_cpu_s": v.scene.mobile_count() as f64 * (duration / v.scene.world.dt) / v.cpu,
                "steps_taken_fraction": v.steps_taken as f64 / (duration / v.scene.world.dt),
                "mean_awake": v.awake.iter().sum::<f64>() / v.awake.len() as f64,
                "mean_frozen": v.frozen.iter().sum::<f64>() / v.frozen.len() as f64,
                "mobile_end": v.scene.mobile_count(),
                "fed": v.scene.stats.fed,
                "removed": v.scene.stats.removed,
                "z_top": [z, z_err],
                "z_top_std": std(&v.z_top),
                "n_table": [n, n_err],
                "p_abs": [p, p_err],
                "cos_phi": [c, c_err],
                "phi_std": std(&v.phi),
                "theta_std": std(&v.theta),
                "froze": sl.froze,
                "thawed": sl.thawed,
                "woken": sl.woken,
            })
        );
    }
}
