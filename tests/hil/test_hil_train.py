"""Hardware-in-loop: one attached training iteration on the CAN backend, judged by the operator.

can_mock on vcan0, the real rt_ctrl --backend can, `learner observe --operator` whose
answers come from a script through its stdin, and `learner train --attach --workers 1
--iterations 1` with the smallest batch (2 rollouts, no evaluation) over LCM. The run
store must hold exactly the two strikes the controller played, each with the outcome the
operator gave (returned, landing point), nothing counted twice (`learner check-store`),
and the policy update of the iteration.
"""

from __future__ import annotations

import json
import re
import sqlite3
import subprocess
import sys
import time

import numpy as np
import pytest

from can_mock.rig import CONTROLLER_ID, ROOT, Rig
from wampaths import config_file

pytestmark = [pytest.mark.hil, pytest.mark.hil_train, pytest.mark.slow]

MODE_HOLD = 1
# One answer set per strike, in the order the controller plays them (sample order):
# returned with a landing point in the opponent's court; then hit but short of the net.
ANSWERS = [("y", "3.2,0.4"), ("n", "y", "-1.5,0.2")]
EXPECTED = [(1, 3.2, 0.4), (0, -1.5, 0.2)]  # returned, landing_x, landing_y


def _task(dst):
    """The packaged task with the learner's timeouts sized for an emulated guest (a strike
    there takes minutes of wall time); controller and learner both use this file, so
    their config hashes agree."""
    text = config_file("tasks/wam_badminton.toml").read_text()
    for key, value in (("result_timeout_s", "900.0"), ("heartbeat_timeout_s", "30.0"), ("startup_timeout_s", "300.0")):
        text, n = re.subn(rf"^{key}\s*=\s*[0-9.]+", f"{key} = {value}", text, count=1, flags=re.M)
        assert n == 1, key
    dst.write_text(text)
    return dst


def test_one_attached_training_iteration_with_the_operator_observer(vcan, tmp_path):
    task = _task(tmp_path / "task_hil.toml")
    run = tmp_path / "run"
    # A badminton strike is faster than the safety board's power-up velocity limits
    # (VL1 0.5, VL2 1.0 m/s): the lab raises them for the task, as here ([can] safety_vl*).
    with Rig(tmp_path, asleep=False, activate_after=5, rt_args=("--task", str(task)),
             can={"safety_vl1": "7.0", "safety_vl2": "7.99"}) as rig:
        rig.wait(rig.torque_active, "torque after Shift-Activate", 3000)
        rig.wait(lambda: rig.last_status() is not None and rig.last_status().mode == MODE_HOLD, "status HOLD",
                 3000)
        obs_log = open(tmp_path / "observe.out", "w")
        obs = subprocess.Popen([sys.executable, "-m", "learner", "observe", "--operator", "--id", CONTROLLER_ID,
                                "--task", str(task), "--timeout", "900"],
                               stdin=subprocess.PIPE, stdout=obs_log, stderr=subprocess.STDOUT, cwd=ROOT)
        rig.procs.append(obs)
        # typed ahead: the observer uses one line per question, strike by strike
        obs.stdin.write("".join(a + "\n" for ans in ANSWERS for a in ans).encode())
        obs.stdin.flush()
        t0 = time.monotonic()
        train = subprocess.run(
            [sys.executable, "-m", "learner", "train", "--attach", "--workers", "1", "--iterations", "1",
             "--rollouts", "2", "--algo", "rspg", "--eval-rollouts", "0", "--eval-initial", "0",
             "--robot", str(rig.robot_file), "--tool", str(config_file("racket.toml")), "--config", str(task),
             "--out", str(run), "--quiet", "--no-lcm-log"],
            cwd=ROOT, capture_output=True, text=True, timeout=1500)
        train_s = time.monotonic() - t0
        results = [r for r in rig.lcm_log.results]
        obs.stdin.close()
        obs_log.flush()
        (tmp_path / "train.out").write_text(f"{train_s:.1f} s\n{train.stdout}\n{train.stderr}")  # copied out by the rig
    observed = (tmp_path / "observe.out").read_text()
    assert train.returncode == 0, f"learner train exit {train.returncode}:\n{train.stderr[-3000:]}\n{observed[-2000:]}"

    # exactly the two played strikes, each with the operator's outcome, one result each
    db = sqlite3.connect(run / "run.sqlite")
    rows = db.execute("SELECT sample_id, kind, iteration, sample_index, status, returned, hit, landing_x, landing_y, "
                      "reward, controller_id FROM results ORDER BY sample_id").fetchall()
    assert [(r[1], r[2], r[4]) for r in rows] == [("train", 0, 0)] * 2, rows
    assert sorted(r[3] for r in rows) == [0, 1]
    assert [(r[5], round(r[7], 6), round(r[8], 6)) for r in rows] == EXPECTED, rows
    assert [r[6] for r in rows] == [1, 1] and all(r[10] == CONTROLLER_ID for r in rows)
    assert rows[0][9] == pytest.approx(1.0) and rows[1][9] < 0
    ok = [m for m in results if m.status == 0]
    assert sorted(m.sample_id for m in ok) == [r[0] for r in rows], "one OK result per sample on WAM_RESULT"
    assert observed.count("published (reward") == 2 and "sent back to the learner" not in observed, observed

    check = subprocess.run([sys.executable, "-m", "learner", "check-store", "--json", str(run)],
                           cwd=ROOT, capture_output=True, text=True, timeout=300)
    info = json.loads(check.stdout)
    assert check.returncode == 0 and info["defect_list"] == [], check.stdout + check.stderr

    # the iteration's update: its statistics stored and a new policy whose mean moved
    its = db.execute("SELECT iteration FROM iterations").fetchall()
    assert its == [(0,)]
    pol = {i: json.loads(m) for i, m in db.execute("SELECT iteration, mean FROM policies")}
    assert set(pol) == {0, 1}
    assert np.max(np.abs(np.subtract(pol[1], pol[0]))) > 0, "the update did not move the policy"
