//! Replicas branched from one grown (steady) pile: the pile is grown once and shared, each
//! replica's fed grains are its own, and a branched run is as deterministic as any other.

use sandpile::dem::config::FeedPoint;
use sandpile::experiments::common::PileRun;

fn run() -> PileRun {
    PileRun {
        width: 10.0,
        release_height: 10.0,
        feed_interval: 2.0,
        feed: FeedPoint::Point { x: 0.0 },
        warmup: 4.0,
        duration: 20.0,
        sample_dt: 1.0,
        dt: None,
        sleep: false,
    }
}

#[test]
fn replicas_branch_from_one_grown_pile() {
    let state = std::env::temp_dir().join(format!("sandpile-steady-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&state);
    std::fs::create_dir_all(&state).unwrap();
    // The only test of this binary: the pile cache folder is read from the environment.
    std::env::set_var("SANDPILE_STATE_DIR", &state);
    let resume = |r: usize| {
        let d = state.join(format!("resume{r}"));
        std::fs::create_dir_all(&d).unwrap();
        d
    };
    let pile = run();
    let a = pile.observables_grown(11, &resume(0), Some(30.0)).unwrap();
    let b = pile.observables_grown(12, &resume(1), Some(30.0)).unwrap();
    let steady: Vec<_> = std::fs::read_dir(&state)
        .unwrap()
        .filter_map(|e| e.ok())
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .filter(|n| n.starts_with("steady-"))
        .collect();
    assert_eq!(
        steady.len(),
        1,
        "one steady pile for both replicas: {steady:?}"
    );
    // Both start from the same grown pile: the same grain count at the branch, which the
    // 4 time units of decorrelation (two feeds) change by at most a few grains.
    let (na, nb) = (a.values("n_grains").unwrap(), b.values("n_grains").unwrap());
    assert!((na[0] - nb[0]).abs() <= 3.0, "{} vs {}", na[0], nb[0]);
    // Their own seeds: the series differ.
    assert_ne!(a.values("x_top").unwrap(), b.values("x_top").unwrap());
    // Deterministic: the same replica again, from the cached pile, gives the same bits.
    let a2 = pile.observables_grown(11, &resume(2), Some(30.0)).unwrap();
    assert_eq!(a.values("x_top").unwrap(), a2.values("x_top").unwrap());
    // Without `grow`, the plain run (each replica grows its own pile in its warm-up).
    let plain = pile.observables(11, &resume(3)).unwrap();
    let plain2 = pile.observables_grown(11, &resume(4), None).unwrap();
    assert_eq!(
        plain.values("x_top").unwrap(),
        plain2.values("x_top").unwrap()
    );
    let _ = std::fs::remove_dir_all(&state);
}
