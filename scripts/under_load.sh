#!/usr/bin/env bash
# Run one command beside a CPU load, and record the load average while it runs.
#
# Starts `stress-ng --cpu N` (default: 4 busy processes per core), runs CMD, then
# stops stress-ng by its PID. stress-ng runs in a session of its own (setsid): with
# the kernel's autogroup scheduling a load in CMD's own session would compete only
# with CMD (as if CMD got 1/(N+1) of one user's share), while a load from elsewhere,
# another user's job on a shared machine, is what this is meant to be. Every INTERVAL seconds the output of `uptime` goes to
# LOG; at the end LOG gets CMD's exit status, its duration and the highest 1-minute
# load average seen. The exit status is CMD's.
#
# Usage: scripts/under_load.sh [-n WORKERS] [-i INTERVAL] [-l LOG] -- CMD [ARGS...]
#   -n WORKERS   stress-ng CPU workers (default 4 x nproc)
#   -i INTERVAL  seconds between uptime samples (default 30)
#   -l LOG       where the samples go (default build/under_load.log)
# Needs stress-ng (Debian package stress-ng, installed by scripts/setup_system.sh).
#
# Examples (docs/hil.md, "Under load"):
#   scripts/under_load.sh -- make test
#   scripts/under_load.sh -l build/hil_load.log -- \
#     scripts/netns_run.sh .venv/bin/python -m pytest -q tests/hil/test_vm.py
set -euo pipefail

WORKERS=$(( 4 * $(nproc) ))
INTERVAL=30
LOG=build/under_load.log
while getopts "n:i:l:h" opt; do
  case $opt in
    n) WORKERS=$OPTARG ;;
    i) INTERVAL=$OPTARG ;;
    l) LOG=$OPTARG ;;
    h) sed -n '2,19p' "$0"; exit 0 ;;
    *) exit 2 ;;
  esac
done
shift $((OPTIND - 1))
[ "${1:-}" = "--" ] && shift
[ $# -gt 0 ] || { echo "under_load: no command (see -h)" >&2; exit 2; }
case $WORKERS in ''|*[!0-9]*) echo "under_load: -n must be a positive integer, got '$WORKERS'" >&2; exit 2 ;; esac
case $INTERVAL in ''|*[!0-9]*|0) echo "under_load: -i must be a positive integer, got '$INTERVAL'" >&2; exit 2 ;; esac
command -v stress-ng >/dev/null || { echo "under_load: stress-ng missing (make sysdeps)" >&2; exit 2; }

mkdir -p "$(dirname "$LOG")"
: > "$LOG"
setsid stress-ng --cpu "$WORKERS" --timeout 0 --quiet </dev/null &
STRESS=$!
(
  while kill -0 "$STRESS" 2>/dev/null; do
    echo "$(date -u +%H:%M:%S) $(uptime)" >> "$LOG"
    sleep "$INTERVAL"
  done
) &
SAMPLER=$!
cleanup() {
  kill "$SAMPLER" 2>/dev/null || true
  kill -TERM "$STRESS" 2>/dev/null || true
  wait "$STRESS" 2>/dev/null || true
}
trap cleanup EXIT
trap 'exit 130' INT TERM

echo "under_load: stress-ng --cpu $WORKERS (pid $STRESS); load samples in $LOG" >&2
t0=$(date +%s)
set +e
"$@"
rc=$?
set -e
t1=$(date +%s)
echo "$(date -u +%H:%M:%S) $(uptime)" >> "$LOG"
peak=$(awk '{for (i = 1; i <= NF; i++) if ($i == "average:") {v = $(i + 1); sub(",", "", v); if (v + 0 > m) m = v + 0}} END {print m + 0}' "$LOG")
{
  echo "command: $*"
  echo "exit status: $rc"
  echo "duration: $(( t1 - t0 )) s"
  echo "peak 1-min load average: $peak ($(nproc) cores, $WORKERS stress-ng workers)"
} | tee -a "$LOG" >&2
exit $rc
