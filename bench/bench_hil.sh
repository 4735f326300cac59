#!/usr/bin/env bash
# Cycle rate of rt_ctrl --backend can against can_mock over vcan (bench/bench_hil_rig.py).
# On a host without CAN this boots the VM (scripts/vm_run.sh): the figures then come
# from an emulated CPU and are NOT representative of a real bus; they are reported
# as such. Usage: bench/bench_hil.sh [CYCLES]
set -uo pipefail
cd "$(dirname "$0")/.."
cycles=${1:-300}
py=${VENV:-.venv}/bin/python
if "$py" -c 'import sys; sys.path.insert(0, "."); from can_mock.rig import vcan_ready; sys.exit(0 if vcan_ready() else 1)'; then
  echo "vcan on this host: measuring directly"
  exec "$py" bench/bench_hil_rig.py "$cycles"
fi
echo "no CAN in this kernel: measuring inside the VM (emulated timing, not representative)"
out=$(mktemp -d /tmp/bench_hil.XXXXXX)
scripts/vm_run.sh -o "$out" -t 400 -- python bench/bench_hil_rig.py "$cycles"
rc=$?
rm -rf "$out"
exit $rc
