"""summary.json's `worker_ids` name the controllers a run ended with: a worker killed
mid-run is named by its replacement, not by its own id. Real LCM and rt_ctrl (inside
scripts/netns_run.sh)."""

from __future__ import annotations

import json
import os
import signal
from pathlib import Path

import pytest

from learner import cli
from learner.wam.pool import workers as workers_mod

pytestmark = pytest.mark.e2e

ROOT = Path(__file__).resolve().parents[2]
RT_CTRL = Path(os.environ.get("RT_CTRL", ROOT / "build" / "rt_ctrl"))


def test_a_replaced_worker_is_named_by_its_replacement(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    if os.environ.get("WAM_IN_NETNS") != "1":
        pytest.fail("run inside scripts/netns_run.sh (LCM multicast needs the test namespace)")
    killed: list[str] = []
    orig_run = workers_mod.WorkerPool.run

    def run_and_kill(self, jobs, on_result, tick=None):  # type: ignore[no-untyped-def]
        def kill_tick() -> None:
            if not killed and any(self.in_flight(w.id) for w in self.workers.values()):
                w = next(w for w in self.workers.values() if w.alive and w.proc is not None)
                os.kill(w.proc.pid, signal.SIGKILL)
                killed.append(w.id)
            if tick is not None:
                tick()

        return orig_run(self, jobs, on_result, kill_tick)

    monkeypatch.setattr(workers_mod.WorkerPool, "run", run_and_kill)
    out = tmp_path / "run"
    code = cli.main(["train", "--rt-ctrl", str(RT_CTRL), "--out", str(out), "--quiet", "--no-lcm-log", "--iterations",
                     "1", "--rollouts", "2", "--workers", "1", "--eval-initial", "0", "--eval-rollouts", "1"])
    assert code == 0 and len(killed) == 1
    s = json.loads((out / "summary.json").read_text())
    assert killed[0] not in s["worker_ids"], s["worker_ids"]
    assert s["worker_ids"] == [f"{killed[0]}-r1"], s["worker_ids"]
