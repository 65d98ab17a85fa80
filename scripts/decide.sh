#!/usr/bin/env bash
# The decide campaign: every experiment with a [decide] profile, in dependency order, at the
# lowest priority, resumable, committing what lands.
#
#   scripts/decide.sh                 # run (or resume) the whole queue
#   DECIDE_QUEUE="fig4 fig5" scripts/decide.sh
#   DECIDE_COMMIT=0 scripts/decide.sh # do not commit (e.g. on a cluster copy)
#
# Each experiment runs as `sandpile run NAME --profile decide` under `nice -n 19`, so building and
# testing keep the cores. A finished task is cached in reports/decide/NAME/tasks/*.csv.gz and a
# running one checkpoints there (tasks/*.resume/) every 1/256 of its simulated time (at least 100
# time units). Every DECIDE_COMMIT_EVERY seconds (default 600) the finished tasks are committed,
# and when an experiment ends, all of it; before a sitting ends, `scripts/decide.sh checkpoint`
# commits the running tasks' checkpoints too (they change every interval, so they are not
# committed each time), so the stop loses at most one checkpoint interval and the next sitting
# resumes with the same command. Pause it while anything is timed: kill -STOP -<pid of this
# script>, then kill -CONT -<pid>.
set -u
cd "$(dirname "$0")/.."
QUEUE=${DECIDE_QUEUE:-"fig4 fig5 lifetime fig13 fig14 sleep-effect"}
EVERY=${DECIDE_COMMIT_EVERY:-600}
COMMIT=${DECIDE_COMMIT:-1}
BIN=${SANDPILE_BIN:-target/release/sandpile}
[ -x "$BIN" ] || cargo build --release

# commit WHAT PATHSPEC...: commits what changed under the pathspecs, retrying while another git
# command holds the index lock.
commit() {
  [ "$COMMIT" = 1 ] || return 0
  local what=$1
  shift
  [ -n "$(git status --porcelain -- "$@")" ] || return 0
  for _ in 1 2 3 4 5; do
    if git add -A -- "$@" && git commit -q -m "decide: $what" -- "$@"; then
      return 0
    fi
    sleep 5
  done
  echo "decide.sh: could not commit ($what)" >&2
}
FINISHED=(':(glob)reports/decide/*/tasks/*.csv.gz' ':(glob)reports/decide/*/tasks/cache-stamp.json')

if [ "${1:-}" = checkpoint ]; then
  commit "checkpoints of the running tasks" reports/decide
  exit 0
fi

for name in $QUEUE; do
  start=$(date +%s)
  echo "$(date -u +%FT%TZ) $name: start"
  nice -n 19 "$BIN" run "$name" --profile decide --no-progress &
  pid=$!
  while kill -0 "$pid" 2>/dev/null; do
    for _ in $(seq "$EVERY"); do kill -0 "$pid" 2>/dev/null || break; sleep 1; done
    kill -0 "$pid" 2>/dev/null && commit "$name, finished tasks so far" "${FINISHED[@]}"
  done
  wait "$pid"
  rc=$?
  echo "$(date -u +%FT%TZ) $name: rc=$rc after $(( $(date +%s) - start )) s"
  commit "$name finished (rc=$rc)" reports/decide
  [ "$rc" = 0 ] || { echo "decide.sh: $name failed; fix it and run again to resume" >&2; exit "$rc"; }
done
"$BIN" report --profile decide && commit "report" reports/decide
