//! Physics tests of the 3D engine, each against an analytic result (issue 5, "Must show").

use sandpile::dem::collision::{run_collision, Partner};
use sandpile::dem::config::SceneConfig;
use sandpile::dem::contact::{psi_components, tangent_basis, ContactParams};
use sandpile::dem::integrate::{default_dt, D_MIN};
use sandpile::dem::scene::build_scene_3d;
use sandpile::dem::state::SceneState;
use sandpile::dem::wall::Wall;
use sandpile::dem::{Linear, Vec3, World, D3};
use sandpile::observe::sample_3d;
use std::path::Path;

const P: ContactParams = ContactParams::PAPER_3D;

/// Restitution against the exact solution of the cutoff dashpot ODE (`exact_collision`, closed
/// form, 3D set k_n = 1e4, eta_n = 140: e = 0.2103 for an immovable partner, m_eff = m; 0.1372 for
/// two free diameter-1 grains, m_eff = m/2), at impact speeds 0.1, 1, 10 and three onset phases,
/// within 0.2% at the default dt; no step with an attractive force; the largest overlap within
/// 0.5% of the exact one.
#[test]
fn restitution_matches_exact_ode_at_default_dt() {
    let dt = default_dt(&P, D_MIN);
    let mut worst = 0.0f64;
    for (partner, exact) in [(Partner::Fixed, 0.2103), (Partner::Free, 0.1372)] {
        for speed in [0.1, 1.0, 10.0] {
            for phase in [0.0, 0.37, 0.81] {
                let r = run_collision::<D3>(P, partner, 1.0, speed, dt, phase).unwrap();
                assert!((r.e_exact - exact).abs() < 5e-5);
                worst = worst.max(r.e_rel_error.abs());
                assert!(
                    r.e_rel_error.abs() < 2e-3,
                    "{partner:?} v={speed} phase={phase}: e={} exact={}",
                    r.e,
                    r.e_exact
                );
                assert!(!r.attraction, "{partner:?} v={speed}: attractive step");
                assert!((r.max_overlap / r.max_overlap_exact - 1.0).abs() < 5e-3);
            }
        }
    }
    eprintln!("worst relative error of e (3D set): {worst:.3e}");
}

/// Two free 0.8 d grains under the 3D set are over-damped (eta_n / 2 m_eff = 273 > sqrt(k_n /
/// m_eff) = 198, m_eff = 0.256): the exact ODE gives e = 0.0854. At the default dt (whose
/// t_c / 50 is set by exactly this pair) the collision is stable: finite, no attractive step, the
/// grains separate, and e is within 1% of the exact value.
#[test]
fn overdamped_small_pair_is_stable() {
    let dt = default_dt(&P, D_MIN);
    for speed in [0.1, 1.0, 10.0] {
        for phase in [0.0, 0.5] {
            let r = run_collision::<D3>(P, Partner::Free, 0.8, speed, dt, phase).unwrap();
            assert!((r.e_exact - 0.0854).abs() < 5e-5);
            assert!(r.e.is_finite() && r.e > 0.0, "e = {}", r.e);
            assert!(!r.attraction, "v={speed}: attractive step");
            assert!(
                r.e_rel_error.abs() < 1e-2,
                "v={speed}: e={} exact={}",
                r.e,
                r.e_exact
            );
        }
    }
}

/// A sphere on a flat wall z = 0, diameter 1, launched at v0 along x with spin w_y = w0 (w_y > 0
/// is forward rolling: the contact point's velocity is v - r w_y; w0 < 0 is backspin). Friction
/// acts at the contact point, gravity and the normal force pass through it, so the angular
/// momentum about the contact point, m v r + I w_y with I = 2 m r^2 / 5, is conserved: the sphere
/// ends rolling without slip at v_f = (5 v0 + 2 r w0) / 7 (5/7 v0 without spin; for backspin of
/// magnitude W = -w0, the classic (5 v0 - 2 r W) / 7). Returns (v_f measured, slip, whether the
/// total energy, kinetic + potential + springs, ever rose by more than 1e-7 of its start).
fn roll(v0: f64, w0: f64) -> (f64, f64, f64) {
    let dt = default_dt(&P, D_MIN);
    let mut w = World::<D3>::new(P, dt, true);
    w.add_wall(Wall::new(Vec3::zero(), Vec3::new(0.0, 0.0, 1.0), None));
    let i = w.add_grain(
        Vec3::new(0.0, 0.0, 0.5 - 1.0 / P.k_n),
        Vec3::new(v0, 0.0, 0.0),
        1.0,
        false,
    );
    w.grains.w[i] = Vec3::new(0.0, w0, 0.0);
    let e0 = w.energy().total();
    let mut e_max = e0;
    let mut worst_rise = 0.0f64;
    let (mut v_sum, mut slip_sum, mut n) = (0.0, 0.0, 0);
    let steps = (5.0 / dt) as usize;
    for s in 0..steps {
        w.step();
        let e = w.energy().total();
        worst_rise = worst_rise.max((e - e_max) / e0);
        e_max = e_max.max(e);
        if s > steps * 4 / 5 {
            v_sum += w.grains.v[i].x;
            slip_sum += w.grains.v[i].x - 0.5 * w.grains.w[i].y;
            n += 1;
        }
        assert!(w.grains.v[i].y.abs() < 1e-12 && w.grains.w[i].x.abs() < 1e-12);
    }
    (v_sum / n as f64, slip_sum / n as f64, worst_rise)
}

/// Sliding without spin: ends rolling at 5/7 v0 (see [`roll`]), within 0.3%, no residual slip,
/// total energy never rising beyond 1e-7 of its initial value (integration noise).
#[test]
fn sliding_sphere_ends_rolling_at_five_sevenths() {
    let (v, slip, rise) = roll(1.0, 0.0);
    assert!((v / (5.0 / 7.0) - 1.0).abs() < 3e-3, "final speed {v}");
    assert!(slip.abs() < 1e-3, "still slipping: {slip}");
    assert!(rise < 1e-7, "energy rose by {rise:e} of its start");
}

/// Backspin W = 1 (w_y = -1) at v0 = 1, r = 0.5: ends rolling at (5 v0 - 2 r W) / 7 = 4/7 (see
/// [`roll`]), within 0.3%; energy never rises.
#[test]
fn backspun_sphere_ends_rolling_at_classic_speed() {
    let (v, slip, rise) = roll(1.0, -1.0);
    assert!((v / (4.0 / 7.0) - 1.0).abs() < 3e-3, "final speed {v}");
    assert!(slip.abs() < 1e-3, "still slipping: {slip}");
    assert!(rise < 1e-7, "energy rose by {rise:e} of its start");
}

/// Rodrigues: v turned by angle `th` about the unit axis `a`.
fn rotate(v: Vec3, a: Vec3, th: f64) -> Vec3 {
    v * th.cos() + a.cross(v) * th.sin() + a * (a.dot(v) * (1.0 - th.cos()))
}

fn angle(a: Vec3, b: Vec3) -> f64 {
    a.cross(b).norm().atan2(a.dot(b))
}

/// What one orbit measured.
struct Orbit {
    /// Largest |Psi . n| / |Psi| over the orbit.
    normal_part: f64,
    /// Largest | |Psi| / |Psi_0| - 1 |.
    length_drift: f64,
    /// Angle between the engine's Psi and the rigidly rotated Psi_0 at the end [rad].
    engine_error: f64,
    /// Largest angle between the paper's literal record (components in (t_1, t_2) held fixed,
    /// since there is no slip) and the rigidly rotated Psi_0 over the orbit [rad].
    literal_error: f64,
}

/// A pair turning rigidly about the unit `axis` at rate omega = 1 for one full turn, the contact
/// normal starting at `n0`: grain A (diameter 1) at the origin, grain B (diameter 1) fixed, moved
/// on the circle |x_B| = 1 - 1e-5 with the prescribed velocity omega axis x x_B; both spin at
/// omega s axis with s = |x_B| / (r_A + r_B), which makes the slip exactly zero (A's inverse mass
/// is made negligible so that only the prescribed kinematics act). With no slip, the physical
/// tangential displacement turns rigidly with the pair: Psi(t) = R(axis, omega t) Psi_0, exactly
/// tangent and of constant length. Psi_0 = 4e-6 d (spring 0.01 m g, below the Coulomb bound 0.02).
fn orbit(axis: Vec3, n0: Vec3, psi_dir: Vec3) -> Orbit {
    let dt = default_dt(&P, D_MIN);
    let omega = 1.0;
    let dist = 1.0 - 1e-5;
    let spin = axis * (omega * dist);
    let mut w = World::<D3>::new(P, dt, false);
    let a = w.add_grain(Vec3::zero(), Vec3::zero(), 1.0, false);
    let b = w.add_grain(n0 * dist, Vec3::zero(), 1.0, true);
    w.grains.inv_m[a] = 1e-15;
    w.grains.inv_i[a] = 1e-15;
    let psi0 = {
        let t = psi_dir - n0 * psi_dir.dot(n0);
        t * (4e-6 / t.norm())
    };
    let (ida, idb) = (w.grains.id[a], w.grains.id[b]);
    w.neighbors.preload(&[((ida, idb), psi0)]);
    let (t1, t2) = tangent_basis(n0);
    let c = [psi0.dot(t1), psi0.dot(t2)];
    let steps = (2.0 * std::f64::consts::PI / (omega * dt)).round() as usize;
    let mut out = Orbit {
        normal_part: 0.0,
        length_drift: 0.0,
        engine_error: 0.0,
        literal_error: 0.0,
    };
    for k in 0..steps {
        // The forces of step k are evaluated at its end, t_{k+1}: B is placed there.
        let th = omega * dt * (k + 1) as f64;
        let xb = rotate(n0, axis, th) * dist;
        let g = &mut w.grains;
        g.x[a] = Vec3::zero();
        g.v[a] = Vec3::zero();
        g.w[a] = spin;
        g.x[b] = xb;
        g.v[b] = axis.cross(xb) * omega;
        g.w[b] = spin;
        w.step();
        let n = (w.grains.x[b] - w.grains.x[a]) * (1.0 / (w.grains.x[b] - w.grains.x[a]).norm());
        let nl = &w.neighbors;
        let ks: Vec<usize> = (0..nl.len()).filter(|&k| nl.state[k].touching).collect();
        assert_eq!(ks.len(), 1, "the contact was lost at step {k}");
        let psi = nl.state[ks[0]].psi;
        out.normal_part = out.normal_part.max(psi.dot(n).abs() / psi.norm());
        out.length_drift = out.length_drift.max((psi.norm() / psi0.norm() - 1.0).abs());
        let rigid = rotate(psi0, axis, th);
        out.engine_error = angle(psi, rigid);
        let (t1, t2) = tangent_basis(n);
        let literal = t1 * c[0] + t2 * c[1];
        out.literal_error = out.literal_error.max(angle(literal, rigid));
        // The record the paper keeps is available on demand, and consistent with the vector.
        let pc = psi_components(psi, n);
        assert!((t1 * pc[0] + t2 * pc[1] - psi).norm() < 1e-12 * psi.norm().max(1e-300) + 1e-20);
    }
    out
}

/// Two grains in sustained contact turning as a rigid pair (see [`orbit`]): Psi stays tangent
/// (|Psi . n| < 1e-9 |Psi|), its length does not drift (1e-9), and after a full turn it is back at
/// Psi_0 within 2e-3 rad (the transport is first order per step: measured 7e-4 rad at
/// omega dt = 1.8e-4), for four orbits: the equator (n horizontal), a cone at 0.5 rad from e_z
/// (which needs the twist by the mean spin), a great circle through both poles n = +-e_z, and one
/// passing 0.01 rad from the pole. The paper's literal record (components held in the (t_1, t_2)
/// basis) is rigid on the first two but turns Psi by about pi on the last two: the measurement
/// that motivates storing Psi as a transported vector.
#[test]
fn orbiting_pair_keeps_psi_tangent_and_rigid_through_the_pole() {
    let ez = Vec3::new(0.0, 0.0, 1.0);
    let ex = Vec3::new(1.0, 0.0, 0.0);
    let ey = Vec3::new(0.0, 1.0, 0.0);
    let eps = 0.01f64;
    let cases = [
        ("equator", ez, ex, Vec3::new(0.3, 0.5, 0.8), false),
        (
            "cone 0.5 rad",
            ez,
            Vec3::new(0.5f64.sin(), 0.0, 0.5f64.cos()),
            Vec3::new(0.2, 1.0, -0.4),
            false,
        ),
        ("through the poles", ex, ey, Vec3::new(1.0, 0.0, 0.3), true),
        (
            "0.01 rad from the pole",
            Vec3::new(eps.cos(), 0.0, eps.sin()),
            ey,
            Vec3::new(1.0, 0.0, 0.3),
            true,
        ),
    ];
    for (name, axis, n0, psi_dir, pole) in cases {
        let o = orbit(axis, n0, psi_dir);
        eprintln!(
            "{name}: |Psi.n|/|Psi| <= {:.1e}, length drift {:.1e}, engine error after a turn {:.2e} rad, literal (t1,t2) record error up to {:.3} rad",
            o.normal_part, o.length_drift, o.engine_error, o.literal_error
        );
        assert!(
            o.normal_part < 1e-9,
            "{name}: Psi.n = {:e} |Psi|",
            o.normal_part
        );
        assert!(
            o.length_drift < 1e-9,
            "{name}: length drift {:e}",
            o.length_drift
        );
        assert!(
            o.engine_error < 2e-3,
            "{name}: Psi off by {} rad",
            o.engine_error
        );
        if pole {
            assert!(o.literal_error > 2.0, "{name}: literal {}", o.literal_error);
        } else {
            assert!(
                o.literal_error < 1e-6,
                "{name}: literal {}",
                o.literal_error
            );
        }
    }
}

fn scene_config(width: f64, seed: u64, pile: &str) -> SceneConfig {
    SceneConfig::from_toml(
        &format!(
            "dim = 3\nwidth = {width}\nrelease_height = 30\nrelease = \"above_table\"\n\
             duration = 1\nseed = {seed}\n[pile]\nfill_angle_deg = 25\n{pile}"
        ),
        Path::new("test"),
    )
    .unwrap()
}

/// A settled pile left without feeding for 500 time units stays put: static friction (the
/// tangential springs, capped at mu |F_n|) holds every grain of the pile. Asserted: no grain that
/// touches at least two bodies (grains, rim or table) moves more than 0.01 d, the largest speed of
/// any grain stays below 1e-3, no grain is lost. A grain alone on the table (one contact) is not
/// held: the model has no rolling or twisting resistance (`docs/model.md`, What the law leaves out), so pure rolling and spinning
/// about the vertical are undamped, and such a grain keeps whatever motion below the settling
/// threshold (1e-3) it had (measured on w = 12: three lone grains near the rim moved 0.005 to
/// 0.11 d in 500 time units at speeds up to 4.7e-4). Sleeping is off (a sleeper cannot creep by
/// construction). This test runs a w = 12 table (134 grains) for 100 time units (the settling
/// alone takes about 40 s); the full 500 time units on w = 12 are
/// [`settled_pile_does_not_creep_500`], on the paper's w = 30 (about 2200 grains, 2.8e6 steps:
/// about half an hour of one core) [`settled_paper_pile_does_not_creep_500`], both ignored by
/// default (run with --ignored).
#[test]
fn settled_pile_does_not_creep() {
    let cfg = scene_config(12.0, 3, "");
    creep(build_scene_3d(&cfg).unwrap(), 100.0);
}

/// [`settled_pile_does_not_creep`] over the full 500 time units (a few minutes).
#[test]
#[ignore]
fn settled_pile_does_not_creep_500() {
    let cfg = scene_config(12.0, 3, "");
    creep(build_scene_3d(&cfg).unwrap(), 500.0);
}

/// [`settled_pile_does_not_creep`] on the paper's table, w = 30, for 500 time units: the prepared
/// pile every 3D experiment starts from (`pile3d::Pile3dRun`, cached in `$SANDPILE_STATE_DIR`;
/// settling it costs about ten minutes of one core if it is not there), sleeping off. Measured
/// 2026-12-17 (26 CPU minutes): 2170 mobile grains, 2129 held; largest displacement of a held
/// grain 8.0e-7 d, of a lone grain on the table 0.148 d; largest speed 7.75e-4.
#[test]
#[ignore]
fn settled_paper_pile_does_not_creep_500() {
    let run = sandpile::experiments::pile3d::Pile3dRun {
        width: 30.0,
        release_height: 30.0,
        feed_interval: 2.0,
        warmup: 0.0,
        duration: 1.0,
        sample_dt: 1.0,
        dt: None,
        settle_max_time: 500.0,
        sleep: false,
        freeze: false,
    };
    let cfg = run.config().unwrap();
    let scene =
        sandpile::simulate::prepared_scene_3d(&cfg, &sandpile::simulate::pile_cache_dir()).unwrap();
    assert!(
        scene.mobile_count() > 2000,
        "{} grains",
        scene.mobile_count()
    );
    creep(scene, 500.0);
}

fn creep(mut scene: sandpile::dem::scene::Scene<D3>, duration: f64) {
    assert!(!scene.world.sleep.enabled());
    scene.feeder.enabled = false;
    // A few steps first, so that the contact counts are those of the current positions: a pile
    // loaded from its state file carries none until the first force evaluation (the w = 30 run
    // of 2026-12-17 counted 0 held grains before this and so checked only the lone-grain bound).
    scene.run(1e-3, 1e-3, |_| {}).unwrap();
    let x0 = scene.world.grains.x.clone();
    let held: Vec<bool> = scene
        .world
        .grains
        .n_contacts
        .iter()
        .map(|&c| c >= 2)
        .collect();
    let n0 = scene.world.grains.len();
    let n_held = held.iter().filter(|&&h| h).count();
    assert!(
        2 * n_held > scene.mobile_count(),
        "only {n_held} of {} mobile grains touch two bodies: the test would check nothing",
        scene.mobile_count()
    );
    let mut max_speed = 0.0f64;
    scene
        .run(duration, 10.0, |s| max_speed = max_speed.max(s.max_speed()))
        .unwrap();
    assert_eq!(scene.world.grains.len(), n0, "grains were lost");
    let moved = |keep: bool| {
        x0.iter()
            .zip(&scene.world.grains.x)
            .zip(&held)
            .filter(|(_, &h)| h == keep)
            .map(|((a, b), _)| (*a - *b).norm())
            .fold(0.0, f64::max)
    };
    let (pile, lone) = (moved(true), moved(false));
    eprintln!(
        "{} mobile grains, {} held by >= 2 contacts; largest displacement {pile:.2e} (pile), \
         {lone:.2e} (lone grains on the table, fixed grains); largest speed {max_speed:.2e}",
        scene.mobile_count(),
        n_held
    );
    assert!(pile < 0.01, "a pile grain moved {pile}");
    assert!(max_speed < 1e-3, "max speed {max_speed}");
}

fn fed_series(seed: u64) -> Vec<u64> {
    let cfg = scene_config(8.0, seed, "settle_max_time = 5\n");
    let mut scene = build_scene_3d(&cfg).unwrap();
    let mut out = Vec::new();
    scene
        .run(20.0, 0.5, |s| {
            let smp = sample_3d(&s.world.grains, s.world.t, s.table_top, 0.5 * s.width);
            out.extend(smp.values().iter().map(|v| v.to_bits()));
        })
        .unwrap();
    out
}

/// Determinism: the same seed gives bit-identical 3D series (a w = 8 table fed at T = 2 from
/// H = 30 for 20 time units); another seed gives different ones.
#[test]
fn same_seed_same_bits_other_seed_differs() {
    let a = fed_series(11);
    assert_eq!(a, fed_series(11));
    assert_ne!(a, fed_series(12));
}

/// A 3D state file keeps the whole scene: grains, walls, grain and wall contact histories, table
/// and removal heights, feeder and random stream come back bit for bit (floats are written in
/// their shortest round-trip form and parsed exactly), walls re-added before their histories.
/// The continuation agrees with the uninterrupted run to 1e-6 d after 2 time units, not bit for
/// bit: the integrator re-evaluates the forces of a loaded state from the end-of-step velocities,
/// while the uninterrupted run carries those of the last evaluation, made with the predicted ones
/// (the state file does not store forces).
#[test]
fn state_file_round_trip_keeps_the_scene() {
    let cfg = scene_config(8.0, 4, "settle_max_time = 5\n");
    let mut a = build_scene_3d(&cfg).unwrap();
    a.run(10.0, 1.0, |_| {}).unwrap();
    let saved = SceneState::capture(&a, &cfg);
    let text = saved.to_json();
    let state = SceneState::<D3>::from_json(&text, Path::new("mem")).unwrap();
    assert!(!state.wall_contacts.is_empty() && state.walls.len() == 1);
    let mut c = state.restore();
    let again = SceneState::capture(&c, &cfg);
    assert_eq!(
        again.to_json(),
        text,
        "the restored scene differs from the saved one"
    );
    assert_eq!(c.world.wall_contacts(), a.world.wall_contacts());
    assert_eq!((c.table_top, c.kill_height), (a.table_top, a.kill_height));
    a.run(2.0, 1.0, |_| {}).unwrap();
    c.run(2.0, 1.0, |_| {}).unwrap();
    assert_eq!(a.world.grains.len(), c.world.grains.len());
    let worst = (0..a.world.grains.len())
        .map(|i| (a.world.grains.x[i] - c.world.grains.x[i]).norm())
        .fold(0.0, f64::max);
    assert!(worst < 1e-6, "continuation off by {worst}");
}
