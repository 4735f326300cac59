"""The external observer contract, kept by `learner observe --operator`: after a strike
ends (the controller's heartbeat showed it running, then not), the operator's scripted
answers become one result on WAM_RESULT with the sample's ids and the task's reward; a
strike that faulted gets nothing (the controller reports it); no answer in time gives
STATUS_ABORTED (the learner resends). Real LCM (scripts/netns_run.sh), a scripted
controller heartbeat, the operator's answers from a pipe."""

from __future__ import annotations

import io
import os
import sys
import time
from pathlib import Path

import pytest
from wamlcm import channels as CH

sys.path.insert(0, str(Path(__file__).resolve().parent))
from rt_ctrl_util import Listener, strike_sample  # noqa: E402

from wampaths import config_file
from learner.wam.pool.observer import OperatorObserver, Verdict, operator_reward

pytestmark = pytest.mark.e2e
TASK = config_file("tasks/wam_badminton.toml")


@pytest.fixture(scope="module", autouse=True)
def _needs_lcm() -> None:
    if os.environ.get("WAM_IN_NETNS") != "1":
        pytest.fail("run inside scripts/netns_run.sh (LCM multicast needs the test namespace)")


def _status(cid: str, mode: int, sample: int):
    import wamlcm

    m = wamlcm.controller_status_t()
    m.utime, m.controller_id, m.backend, m.mode = int(time.time() * 1e6), cid, "can", mode
    m.busy, m.current_sample_id, m.fault_reason = sample >= 0, sample, "joint 2 velocity" if mode == 4 else ""
    m.rate_hz, m.config_hash = 500.0, "0123456789abcdef"
    return m


def test_operator_answers_become_results() -> None:
    import wamlcm

    rd, wr = os.pipe()
    inp = rd
    out = io.StringIO()
    obs = OperatorObserver("arm7", TASK, timeout=1.5, inp=inp, out=out)
    lis = Listener(os.environ.get("LCM_DEFAULT_URL"), {CH.RESULT: wamlcm.rollout_result_t})

    def pump(seconds: float) -> None:
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            obs.step(0.02)

    tokens: dict[int, list[int]] = {}

    def strike(sid: int, attempt: int, fault: bool = False) -> None:
        m = strike_sample(sid, session="obs-test", attempt=attempt)
        tokens[sid] = list(m.token)
        lis.publish(CH.SAMPLE_PREFIX + "arm7", m)
        pump(0.2)
        for mode in (2, 3, 3):
            lis.publish(CH.STATUS, _status("arm7", mode, sid))
            pump(0.1)
        lis.publish(CH.STATUS, _status("arm7", 4 if fault else 1, sid if fault else -1))
        pump(0.1)
        lis.publish(CH.STATUS, _status("arm7", 4 if fault else 1, -1))

    try:
        os.write(wr, b"y\n\n")  # returned; landing point not seen
        strike(1, 0)
        pump(0.5)
        os.write(wr, b"n\nmaybe\ny\n8.0, 0.5\n")
        strike(2, 1)
        pump(0.5)
        strike(3, 0, fault=True)  # no answers needed: nothing is asked
        pump(0.5)
        strike(4, 0)              # nobody answers
        pump(3.0)
        lis.publish(CH.STATUS, _status("other", 3, 9))  # another controller: ignored
        pump(0.3)
        assert lis.wait_for(lambda: len(lis.get(CH.RESULT)) >= 3, 5)
        time.sleep(0.3)
        res = {m.sample_id: m for m in lis.get(CH.RESULT)}
    finally:
        lis.close()
        os.close(wr)
        os.close(rd)
    assert sorted(res) == [1, 2, 4], out.getvalue()
    r1, r2, r4 = res[1], res[2], res[4]
    assert (r1.session, r1.attempt, r1.controller_id, r1.status) == ("obs-test", 0, "arm7", 0)
    assert all(list(res[i].token) == tokens[i] for i in (1, 2, 4)), "each result echoes its sample's token"
    assert r1.returned and r1.hit and r1.reward == 1.0
    assert r2.attempt == 1 and r2.status == 0 and r2.hit and not r2.returned
    assert (r2.landing_x, r2.landing_y) == (8.0, 0.5) and not r2.landed_in
    assert r2.reward == pytest.approx(-1.0), "−min(P, shortfall 1.3 m) with P = 1"
    assert r4.status == wamlcm.rollout_result_t.STATUS_ABORTED and "no answer within 1.5 s" in r4.reason
    assert "answer y or n" in out.getvalue()
    assert [p[:2] for p in obs.published] == [(1, 0), (2, 1), (4, 0)]


def test_operator_reward_follows_the_task() -> None:
    import tomllib

    task = tomllib.loads(TASK.read_text())
    P = task["reward"]["miss_penalty"]
    assert operator_reward(task, Verdict(True, True, (3.0, 0.0))) == 1.0
    assert operator_reward(task, Verdict(True, False, (-0.5, 0.0))) == pytest.approx(-0.5)
    assert operator_reward(task, Verdict(True, False, None)) == -P
    assert operator_reward(task, Verdict(False, False)) == -2 * P < operator_reward(task, Verdict(True, False, None))
    dist = dict(task, reward=dict(task["reward"], kind="distance"))
    assert operator_reward(dist, Verdict(True, True, (3.0, 0.0))) == pytest.approx(-abs(task["reward"]["x_des"] - 3.0))
