"""rt_ctrl over LCM (sim backend): one result per accepted sample, rejection with a
reason, duplicates ignored, status/state published, clean exit on --max-rollouts and
on SIGTERM. Runs only inside the private network namespace (scripts/netns_run.sh)."""

from __future__ import annotations

import os
import signal
import subprocess
import time

import pytest

from rt_ctrl_util import ROOT, RT_CTRL, Listener, strike_sample
from wamlcm import channels

from learner.wam.pool.command import command_for

pytestmark = [
    pytest.mark.e2e,
    pytest.mark.skipif(os.environ.get("WAM_IN_NETNS") != "1",
                       reason="LCM multicast tests run inside scripts/netns_run.sh"),
]

URL = os.environ.get("LCM_DEFAULT_URL", "udpm://239.255.76.67:7667?ttl=0")


def start(cid: str, *extra: str) -> subprocess.Popen:
    assert RT_CTRL.exists(), f"{RT_CTRL} not built (run make)"
    return subprocess.Popen([str(RT_CTRL), "--backend", "sim", "--id", cid, "--lcm-url", URL,
                             *extra], cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True)


@pytest.fixture
def listener():
    import wamlcm

    cid = f"t{os.getpid()}"
    lis = Listener(URL, {channels.RESULT: wamlcm.rollout_result_t,
                         channels.STATUS: wamlcm.controller_status_t,
                         f"{channels.STATE_PREFIX}{cid}": wamlcm.arm_state_t})
    lis.cid = cid
    yield lis
    lis.close()


def wait_up(lis, proc) -> None:
    ok = lis.wait_for(lambda: any(s.controller_id == lis.cid for s in lis.get(channels.STATUS)), 10)
    if not ok:
        proc.kill()
        out, err = proc.communicate()
        pytest.fail(f"no status from rt_ctrl: {err}")


def results_for(lis, sid):
    return [r for r in lis.get(channels.RESULT) if r.sample_id == sid and r.controller_id == lis.cid]


def test_accept_reject_dedupe_and_exit(listener):
    lis = listener
    proc = start(lis.cid, "--max-rollouts", "2")
    try:
        wait_up(lis, proc)
        ch = f"{channels.SAMPLE_PREFIX}{lis.cid}"
        a = strike_sample(1, seed=5)
        lis.publish(ch, a)
        lis.publish(ch, a)                       # duplicate while queued/running: ignored
        bad = strike_sample(2)
        bad.n_weights = 30
        bad.weights = [0.0] * 30
        lis.publish(ch, bad)
        far = strike_sample(3)
        far.q_start = [0.0, 0.6, 0.0, 3.1, 0.0, 0.2, 0.0]
        lis.publish(ch, far)
        lis.publish(ch, strike_sample(4, seed=6))
        assert lis.wait_for(lambda: results_for(lis, 1) and results_for(lis, 4), 60)
        proc.wait(timeout=20)
        assert proc.returncode == 0, proc.stderr.read()
    finally:
        if proc.poll() is None:
            proc.kill()
    time.sleep(0.2)
    r1, r2, r3, r4 = (results_for(lis, i) for i in (1, 2, 3, 4))
    assert len(r1) == 1 and len(r4) == 1, "exactly one result per accepted sample"
    assert r1[0].status == 0 and r1[0].reason == ""
    assert r1[0].session == "test" and r1[0].attempt == 0
    assert r1[0].sim_time >= 0.8 and r1[0].wall_time > 0
    assert r1[0].max_tracking_error < 0.03
    assert len(r2) == 1 and r2[0].status == 1 and "n_weights: 30 != 7 * n_basis (35)" in r2[0].reason
    assert len(r3) == 1 and r3[0].status == 1 and "q_start[4]" in r3[0].reason
    st = [s for s in lis.get(channels.STATUS) if s.controller_id == lis.cid]
    assert any(s.busy for s in st) and not st[-1].busy
    assert st[-1].backend == "sim" and st[-1].rate_hz == 500
    assert st[-1].rollouts_done == 2 and st[-1].samples_rejected == 2
    assert st[-1].cycles > 0 and st[-1].compute_median_us > 0
    states = lis.get(f"{channels.STATE_PREFIX}{lis.cid}")
    assert states and any(s.mode == 3 for s in states)


def test_sigterm_aborts_running_sample(listener):
    lis = listener
    proc = start(lis.cid, "--realtime")   # real time, so the rollout is still running
    try:
        wait_up(lis, proc)
        lis.publish(f"{channels.SAMPLE_PREFIX}{lis.cid}", strike_sample(10))
        assert lis.wait_for(lambda: any(s.busy for s in lis.get(channels.STATUS)
                                        if s.controller_id == lis.cid), 10)
        proc.send_signal(signal.SIGTERM)
        proc.wait(timeout=10)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 128 + signal.SIGTERM
    assert lis.wait_for(lambda: results_for(lis, 10), 5)
    r = results_for(lis, 10)
    assert len(r) == 1 and r[0].status == 3 and "shutting down" in r[0].reason


def test_reactivate_command_is_refused_without_the_capability(listener):
    """The sim backend needs no re-activation (each rollout resets the plant): it does
    not advertise CAP_REACTIVATE, refuses the command with a line on stderr, ignores a
    command for another controller, and goes on serving samples."""
    import wamlcm

    lis = listener
    S, C = wamlcm.controller_status_t, wamlcm.controller_command_t
    proc = start(lis.cid, "--max-rollouts", "1")
    try:
        wait_up(lis, proc)
        st = [s for s in lis.get(channels.STATUS) if s.controller_id == lis.cid][-1]
        assert not st.capabilities & S.CAP_REACTIVATE and st.capabilities & S.CAP_RESET
        for cid, command in ((lis.cid, C.COMMAND_REACTIVATE), ("someone-else", C.COMMAND_REACTIVATE), (lis.cid, 9)):
            m = command_for(st, command)
            m.controller_id = cid
            lis.publish(f"{channels.COMMAND_PREFIX}{lis.cid}", m)
        lis.lc.publish(f"{channels.COMMAND_PREFIX}{lis.cid}", b"\x00" * 300)  # not a command
        time.sleep(0.3)
        lis.publish(f"{channels.SAMPLE_PREFIX}{lis.cid}", strike_sample(21))
        assert lis.wait_for(lambda: results_for(lis, 21), 20)
        proc.wait(timeout=10)
    finally:
        if proc.poll() is None:
            proc.kill()
    err = proc.stderr.read()
    assert proc.returncode == 0, err
    assert results_for(lis, 21)[0].status == 0
    assert "command refused: reactivate: this backend cannot be re-activated (no CAP_REACTIVATE)" in err
    assert "command refused: command 9: unknown" in err
    assert f"{channels.COMMAND_PREFIX}{lis.cid}: malformed packet: fingerprint 0x0000000000000000 is not controller_command_t" in err
    assert err.count("refused") == 2  # the other controller's command is ignored silently
