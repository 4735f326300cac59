"""Measure the control-cycle rate over vcan: rt_ctrl --backend can holding against can_mock.

Prints one JSON object (cycle rate from candump timestamps, period percentiles,
the mock's reply latency). Run where vcan0 exists (bench/bench_hil.sh boots the
VM otherwise). In the emulated VM these numbers are NOT representative of a
real bus or host; they show the path works and how slow the emulation is.
Usage: python bench/bench_hil_rig.py [CYCLES]
"""

import json
import sys
import tempfile
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from can_mock.rig import Rig, vcan_ready  # noqa: E402


def main() -> int:
    cycles = int(sys.argv[1]) if len(sys.argv) > 1 else 300
    if not vcan_ready():
        print("bench_hil_rig: no vcan0 here", file=sys.stderr)
        return 1
    with tempfile.TemporaryDirectory() as d:
        with Rig(Path(d), asleep=False, activate_after=5) as rig:
            rig.wait(rig.torque_active, "torque", 3000)
            rig.wait_cycles(cycles)
        timing = json.loads((Path(d) / "timing.json").read_text())
    timing["note"] = "emulated VM (QEMU TCG) unless run on a host with vcan: not representative"
    print(json.dumps(timing, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
