#!/bin/sh
# make bench: our engine against LAMMPS on the standard scenes (see src/bench.rs).
# Installs Debian's lammps package if `lmp` is missing. BENCH_REPEATS=5 runs every scene five
# times and ends with the medians of the goal ratios. Each goal scene's run is cut into slices,
# ours and LAMMPS's alternating (BENCH_SLICES, default 8). BENCH_SCALE=0.25 shortens every run
# (scenes: 2d_flow, 2d_flow_sleep, 2d_rest, 3d_flow; the first run also prepares and caches the
# warmed states in $SANDPILE_STATE_DIR or state/: on a fresh machine on 2026-12-24 the 3D pile
# took 85 s of one core and the 2D ones 17 s).
set -e
cd "$(dirname "$0")/.."
if ! command -v lmp >/dev/null 2>&1; then
    echo "bench: installing LAMMPS (apt-get install lammps)" >&2
    SUDO=""
    [ "$(id -u)" = 0 ] || SUDO="sudo"
    $SUDO apt-get update -qq
    DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq lammps >/dev/null
fi
export OMP_NUM_THREADS=1
${CARGO:-cargo} build --release --quiet --bin bench
if [ -n "${BENCH_REPEATS:-}" ]; then
    # BENCH_REPEATS=N: all scenes N times, ending with the medians of the goal ratios.
    exec "${CARGO_TARGET_DIR:-target}/release/bench" repeat "$BENCH_REPEATS"
fi
exec "${CARGO_TARGET_DIR:-target}/release/bench"
