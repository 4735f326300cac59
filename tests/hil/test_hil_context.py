"""Hardware-in-loop: a contextual strike on rt_ctrl --backend can against can_mock.

The outcome stand-in is also the lab's vision system here: it publishes serve_estimate_t
on WAM_SERVE_<id> from the mock's simulated serve (can_mock/vision/serve_camera.py, the task's
[vision] table); rt_ctrl adapts the strike to the first one by the sample's deadline.
Waits are budgeted in control cycles, as in test_hil_can.py.
"""

from __future__ import annotations

import numpy as np
import pytest

from can_mock import candump as cd
from can_mock import protocol as pr
from can_mock.rig import CONTROLLER_ID, Rig
from test_hil_can import ACTIVATE_AT, ARM_TIME, MODE_HOLD, MODE_PLAYBACK, REACT, _sample, _wait_hold

pytestmark = [pytest.mark.hil, pytest.mark.hil_guest, pytest.mark.slow]

SAMPLE_ID = 201
DEADLINE = 0.4     # s after playback start: the first estimate is due at about 0.12 s + the serve's lag
GAIN_Q1 = 0.05     # rad of q_hit[0] per m of the serve's y: a small, non-zero adaptation


def _contextual(wamlcm):
    m = _sample(wamlcm, SAMPLE_ID)
    n_params = 15 + m.n_weights
    m.n_context = 6
    m.context_mean = [0.0] * 6
    m.context_scale = [1.0] * 6
    gain = np.zeros((n_params, 6))
    gain[0, 1] = GAIN_Q1
    m.n_gain = gain.size
    m.gain = [float(v) for v in gain.ravel()]
    m.estimate_deadline = DEADLINE
    m.fallback = wamlcm.policy_sample_t.FALLBACK_NOMINAL
    return m


def test_contextual_strike_applies_the_rig_camera_estimate(vcan, tmp_path):
    with Rig(tmp_path, asleep=False, activate_after=ACTIVATE_AT, outcome=True) as rig:
        _wait_hold(rig, 20)
        from wamlcm import channels

        applied0 = rig.last_status().estimates_applied
        rig.lc.publish(f"{channels.SAMPLE_PREFIX}{CONTROLLER_ID}", _contextual(rig.wamlcm).encode())
        rig.wait(lambda: any(s.mode == MODE_PLAYBACK for s in rig.lcm_log.states), "PLAYBACK", ARM_TIME)
        rig.wait(lambda: rig.standin.estimates_published.get(SAMPLE_ID, 0) > 0, "a serve estimate", ARM_TIME)
        rig.wait(lambda: SAMPLE_ID in rig.standin.published, "stand-in result", ARM_TIME)
        rig.wait(lambda: any(r.sample_id == SAMPLE_ID for r in rig.lcm_log.results), "result over LCM", REACT)
        rig.wait(lambda: rig.last_status().mode == MODE_HOLD, "back to HOLD", ARM_TIME)
        results = [r for r in rig.lcm_log.results if r.sample_id == SAMPLE_ID]
        status = rig.last_status()
        tl1 = rig.arm.board.tl1
        board_torque = rig.arm.board.status["torque"]
    R = rig.wamlcm.rollout_result_t
    assert len(results) == 1, [(r.status, r.reason) for r in results]
    r = results[0]
    assert r.status == R.STATUS_OK and r.context_status == R.CONTEXT_APPLIED, (r.status, r.context_status)
    assert 0.0 < r.t_estimate <= DEADLINE and r.n_context_used == 6
    assert status.estimates_applied == applied0 + 1 and status.context_fallbacks == 0
    assert status.fault_reason == ""
    # the torque stream the pucks saw: well-formed, every command within the safety
    # board's warning level TL1 (the board never even warned)
    _, cycles = cd.cycles(rig.records())
    live = [c for c in cycles[1:-1] if c.torque_frames()]
    assert live, "no torque frames recorded"
    errs = [e for c in live for e in cd.check_cycle(c)]
    assert not errs, "\n".join(errs[:20])
    worst = max(abs(v) for c in live for f in c.torque_frames() for v in cd.torques(f.data)[1])
    assert worst <= tl1, f"torque command {worst} over TL1 {tl1}"
    assert board_torque == pr.PEN_SAFE, f"safety board torque status {board_torque}"
    print(f"context: t_estimate {r.t_estimate:.3f} s, estimates published "
          f"{rig.standin.estimates_published[SAMPLE_ID]}, max |torque command| {worst} (TL1 {tl1})")
