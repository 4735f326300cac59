#!/usr/bin/env bash
# The long Python part of `make soak`: each Python fuzz target (one per receiver and type of
# lcmtypes/receivers.toml, reported with its channel) for 10^6 inputs (atheris),
# then the kill -9 soak of `learner train` (25 learner kills, 8 controller kills, resume
# each time, store checker, comparison with an uninterrupted run). Prints the figures.
# Runs inside scripts/netns_run.sh (the soak's controllers talk LCM).
set -euo pipefail
cd "$(dirname "$0")/.."
py=.venv/bin/python
runs=${FUZZ_RUNS:-1000000}
kills=${SOAK_KILLS:-25}
out=${SOAK_OUT:-runs/soak_py}
mkdir -p "$out"
targets=$("$py" -c "from tests.fuzz_py.targets import TARGETS; print(*TARGETS)")
for t in $targets; do
    art="$out/fuzz-$t"
    mkdir -p "$art/corpus"
    ch=$("$py" -c "import sys; from tests.fuzz_py.targets import channel_of; print(channel_of(sys.argv[1]))" "$t")
    echo "fuzz $t (channel $ch): $runs inputs"
    max_len=4096; [ "$t" = can_frame ] && max_len=128   # as tests/fuzz_py/test_fuzz_py.py
    LCM_DEFAULT_URL=memq:// "$py" -m tests.fuzz_py.run "$t" -runs="$runs" -max_len="$max_len" -artifact_prefix="$art/" \
        "$art/corpus" 2>&1 | grep -E "^Done|ERROR|crash-" || true
    if ls "$art"/crash-* >/dev/null 2>&1; then
        echo "fuzz $t: CRASH, input kept in $art (copy it to tests/fuzz_py/regressions/$t/)" >&2
        exit 1
    fi
done
scripts/netns_run.sh "$py" -m tests.soak_py.kill_soak --kills "$kills" --worker-kills 8 --out "$out/kills"
