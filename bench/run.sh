#!/usr/bin/env bash
# Run every benchmark and print its figures; called by `make bench` inside the LCM
# network namespace. Figures are measurements, never pass/fail.
# Usage: bench/run.sh [BUILD_DIR]
set -uo pipefail
cd "$(dirname "$0")/.."
build=${1:-build}
py=.venv/bin/python
status=0
section() { printf '\n==== %s ====\n' "$1"; }
run() { "$@" || { echo "benchmark failed: $*"; status=1; }; }

section "simulator throughput (bench/bench_sim.c)"
run "$build/bench/bench_sim"
section "simulator vs MuJoCo, same arm, 1 ms step, same control (bench/bench_mujoco.sh)"
run bash bench/bench_mujoco.sh "$build"
section "CAN bus budget per control cycle (bench/can_budget.c)"
run "$build/bench/can_budget"
section "learner updates and REPS dual (bench/bench_learner.py)"
run $py bench/bench_learner.py
section "BLAS threads: default vs pinned (bench/bench_blas.py)"
run $py bench/bench_blas.py
section "learner start-up: demonstration design (bench/bench_startup.py)"
run $py bench/bench_startup.py
section "controller: rollouts, per-cycle compute, wake-up latency vs cyclictest (bench/bench_rt.py)"
run $py bench/bench_rt.py
for extra in bench/bench_train.py bench/bench_efficiency.py bench/bench_hil.sh; do
  [ -e "$extra" ] || continue
  section "$extra"
  case "$extra" in *.py) run $py "$extra" ;; *) run bash "$extra" ;; esac
done
exit $status
