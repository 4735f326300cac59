#!/usr/bin/env bash
# The project's simulator vs MuJoCo on the same arm (bench/mujoco/bench_vs_mujoco.c).
# MuJoCo comes from PyPI into a bench-only venv (BUILD/bench-venv), never the
# project's: `bench_mujoco.sh --setup [BUILD]` creates it (needs the network; `make
# bench` runs it before entering the loopback-only namespace) and
# `bench_mujoco.sh [BUILD] [reps rollouts seconds]` generates the MJCF from
# config/wam7.toml (bench/wam_mjcf.py), builds the comparison against the venv's
# libmujoco and runs it. Without MuJoCo it says so and exits 0.
set -uo pipefail
cd "$(dirname "$0")/.."
setup=0
if [ "${1:-}" = "--setup" ]; then setup=1; shift; fi
build=${1:-build}
[ $# -gt 0 ] && shift
venv=$build/bench-venv
py=$venv/bin/python

if [ $setup = 1 ]; then
  if [ -x "$py" ] && "$py" -c 'import mujoco' 2>/dev/null; then exit 0; fi
  mkdir -p "$build"
  { python3 -m venv "$venv" && "$py" -m pip install -q --retries 1 --timeout 15 mujoco; } >"$build/bench-venv.log" 2>&1 \
    || echo "bench_mujoco: could not install mujoco from PyPI into $venv (see $build/bench-venv.log); the comparison will be skipped"
  exit 0
fi

mj=$("$py" -c 'import mujoco, os; print(os.path.dirname(mujoco.__file__))' 2>/dev/null) || {
  echo "bench_mujoco: skipped: MuJoCo is not installed in $venv (run bench/bench_mujoco.sh --setup $build; needs PyPI)"
  exit 0
}
lib=$(ls "$mj"/libmujoco.so.* 2>/dev/null | head -1)
if [ -z "$lib" ] || [ ! -f "$mj/include/mujoco/mujoco.h" ]; then
  echo "bench_mujoco: skipped: the mujoco wheel in $venv has no libmujoco or headers"
  exit 0
fi
out=$build/bench/mujoco
mkdir -p "$out"
set -e
"$py" bench/wam_mjcf.py -o "$out/wam7_friction.xml"
"$py" bench/wam_mjcf.py --no-friction -o "$out/wam7_nofriction.xml"
"$py" bench/wam_mjcf.py --world -o "$out/wam7_world.xml"
cflags=$(pkg-config --cflags ode orocos-kdl eigen3)
libs=$(pkg-config --libs ode orocos-kdl)
${CC:-cc} -std=c11 -D_GNU_SOURCE -O2 -Wall -Wextra -Werror -Isim -Irt_ctrl -I"$mj/include" $cflags \
  -c bench/mujoco/bench_vs_mujoco.c -o "$out/bench_vs_mujoco.o"
${CXX:-g++} -o "$out/bench_vs_mujoco" "$out/bench_vs_mujoco.o" "$build/obj/rt_ctrl/kdl_dyn.o" \
  "$build/libwamsim.a" "$lib" -Wl,-rpath,"$mj" $libs -lpthread -lm
"$out/bench_vs_mujoco" "$out/wam7_friction.xml" "$out/wam7_nofriction.xml" "$out/wam7_world.xml" "$@"
