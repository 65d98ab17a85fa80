#!/usr/bin/env bash
# The decide campaign: every experiment with a [decide] profile, in dependency order, at the
# lowest priority, resumable, committing what lands.
#
#   scripts/decide.sh                 # run (or resume) the whole queue
#   DECIDE_QUEUE="fig4 fig5" scripts/decide.sh
#   DECIDE_COMMIT=0 scripts/decide.sh # do not commit (e.g. on a cluster copy)
#
# Each experiment runs as `sandpile run NAME --profile decide` under `nice -n 19`, so building and
# testing keep the cores; every 300 s (SANDPILE_PROGRESS_EVERY) it logs each running task's
# simulated time, rate and ETA. A finished task is cached in reports/decide/NAME/tasks/*.csv.gz and a
# running one checkpoints there (tasks/*.resume/) every 1/256 of its simulated time (at least 100
# time units). Every DECIDE_COMMIT_EVERY seconds (default 600) the finished tasks are committed,
# and when an experiment ends, all of it; before a sitting ends, `scripts/decide.sh checkpoint`
# commits the running tasks' checkpoints too (they change every interval, so they are not
# committed each time), so the stop loses at most one checkpoint interval and the next sitting
# resumes with the same command. Pause it while anything is timed: kill -STOP -<pid of this
# script>, then kill -CONT -<pid>.
#
#   scripts/decide.sh stop            # end a sitting: SIGTERM to the campaign, then commit
#
# `stop` sends SIGTERM to the running campaign (its pid is in reports/decide/.campaign.pid, not
# committed): the running experiment checkpoints every task in flight at its next unit of
# simulated time and exits 143, this script commits those checkpoints and stops the queue, so a
# sitting's end costs nothing computed. (`checkpoint` commits whatever checkpoints are on disk
# without stopping anything.)
set -u
cd "$(dirname "$0")/.."
# `checks/<experiment>__<variant>` runs the artefact check experiments/checks/<...>.toml into
# reports/decide/checks/<...>/ (src/experiment/checks.rs).
CHECKS=$(for f in experiments/checks/*.toml; do [ -e "$f" ] && echo "checks/$(basename "$f" .toml)"; done)
QUEUE=${DECIDE_QUEUE:-"fig4 fig5 sleep-effect lifetime fig13 fig14 fig10 $CHECKS modes"}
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
  # Only the pathspecs that match a change: git add and commit refuse one that matches nothing
  # (no check has run yet, say).
  local specs=() s
  for s in "$@"; do
    [ -n "$(git status --porcelain -- "$s" 2>/dev/null)" ] && specs+=("$s")
  done
  [ ${#specs[@]} -gt 0 ] || return 0
  for _ in 1 2 3 4 5; do
    if git add -A -- "${specs[@]}" && git commit -q -m "decide: $what" -- "${specs[@]}"; then
      return 0
    fi
    sleep 5
  done
  echo "decide.sh: could not commit ($what)" >&2
}
FINISHED=(':(glob)reports/decide/*/tasks/*.csv.gz' ':(glob)reports/decide/*/tasks/*.receipt.json'
  ':(glob)reports/decide/*/tasks/cache-stamp.json' ':(glob)reports/decide/checks/*/tasks/*.csv.gz'
  ':(glob)reports/decide/checks/*/tasks/*.receipt.json'
  ':(glob)reports/decide/checks/*/tasks/cache-stamp.json')

PIDFILE=reports/decide/.campaign.pid
if [ "${1:-}" = checkpoint ]; then
  commit "checkpoints of the running tasks" reports/decide
  exit 0
fi
if [ "${1:-}" = stop ]; then
  pid=$(cat "$PIDFILE" 2>/dev/null) || { echo "decide.sh: no campaign running ($PIDFILE)" >&2; exit 1; }
  # A stale pid file (the campaign died) must not signal whatever process has that pid now.
  if ! tr '\0' ' ' < "/proc/$pid/cmdline" 2>/dev/null | grep -q decide.sh; then
    echo "decide.sh: process $pid is not a campaign; removing the stale $PIDFILE" >&2
    rm -f "$PIDFILE"
    exit 1
  fi
  kill -CONT -- "-$pid" 2>/dev/null # in case it was paused
  kill -TERM "$pid" || exit 1
  while kill -0 "$pid" 2>/dev/null; do sleep 1; done
  echo "decide.sh: campaign $pid stopped"
  exit 0
fi

mkdir -p reports/decide
echo $$ > "$PIDFILE"
trap 'rm -f "$PIDFILE"' EXIT
child=
name=
# SIGTERM (`decide.sh stop`, a scheduler) is passed on to the running experiment; SIGINT (Ctrl-C)
# already reached it with the terminal's process group, and a second signal would make it exit
# before its checkpoint, so it is only waited for.
on_stop() {
  echo "$(date -u +%FT%TZ) stop requested ($1)"
  if [ -n "$child" ]; then
    [ "$1" = TERM ] && kill -TERM "$child" 2>/dev/null
    # `wait` returns early when a trapped signal arrives; loop until the child has gone.
    while kill -0 "$child" 2>/dev/null; do wait "$child"; done
    echo "$(date -u +%FT%TZ) ${name:-?}: stopped"
  fi
  commit "checkpoints at a stop (${name:-no experiment})" reports/decide
  exit 143
}
trap 'on_stop TERM' TERM
trap 'on_stop INT' INT

for name in $QUEUE; do
  start=$(date +%s)
  echo "$(date -u +%FT%TZ) $name: start"
  case $name in
    checks/*)
      c=${name#checks/}
      args=(run "${c%%__*}" --profile decide --config "experiments/checks/$c.toml"
        --out "reports/decide/checks/$c")
      ;;
    *) args=(run "$name" --profile decide) ;;
  esac
  SANDPILE_PROGRESS_EVERY=${SANDPILE_PROGRESS_EVERY:-300} nice -n 19 "$BIN" "${args[@]}" &
  child=$!
  while kill -0 "$child" 2>/dev/null; do
    for _ in $(seq "$EVERY"); do kill -0 "$child" 2>/dev/null || break; sleep 1; done
    kill -0 "$child" 2>/dev/null && commit "$name, finished tasks so far" "${FINISHED[@]}"
  done
  wait "$child"
  rc=$?
  child=
  echo "$(date -u +%FT%TZ) $name: rc=$rc after $(( $(date +%s) - start )) s"
  commit "$name finished (rc=$rc)" reports/decide
  [ "$rc" = 0 ] || { echo "decide.sh: $name failed; fix it and run again to resume" >&2; exit "$rc"; }
done
"$BIN" report --profile decide && commit "report" reports/decide
