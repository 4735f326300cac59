"""rt_ctrl over LCM (sim backend) and what proves a message: the sample's token echoed in
its result (OK and REJECTED) and never in the status; with --lab-key, every message out
sealed, every message in without a valid trailer dropped and counted; commands refused
unless they name the controller's instance and command_seq, are fresh and, with a key,
sealed. Runs only inside the private network namespace (scripts/netns_run.sh)."""

from __future__ import annotations

import os
import secrets
import signal
import subprocess
import threading
import time
from pathlib import Path

import pytest

from rt_ctrl_util import ROOT, RT_CTRL, Listener, strike_sample
from wamlcm import channels

from learner.wam.pool.command import command_for
from wamlcm.auth import MsgAuth

pytestmark = [
    pytest.mark.e2e,
    pytest.mark.skipif(os.environ.get("WAM_IN_NETNS") != "1",
                       reason="LCM multicast tests run inside scripts/netns_run.sh"),
]

URL = os.environ.get("LCM_DEFAULT_URL", "udpm://239.255.76.67:7667?ttl=0")
KEY = b"5d1c" * 16


def start(cid: str, *extra: str) -> subprocess.Popen:
    assert RT_CTRL.exists(), f"{RT_CTRL} not built (run make)"
    return subprocess.Popen([str(RT_CTRL), "--backend", "sim", "--id", cid, "--lcm-url", URL, *extra], cwd=ROOT,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


class Raw:
    """Every raw packet on a channel (what a sniffer sees)."""

    def __init__(self, channel: str) -> None:
        import lcm

        self.lc = lcm.LCM(URL)
        self.packets: list[bytes] = []
        self.channels: list[str] = []
        self.lc.subscribe(channel, self._on)
        self.stop = False
        self.th = threading.Thread(target=self._run, daemon=True)
        self.th.start()

    def _on(self, channel: str, data: bytes) -> None:
        self.channels.append(channel)
        self.packets.append(data)

    def _run(self) -> None:
        while not self.stop:
            self.lc.handle_timeout(50)

    def close(self) -> None:
        self.stop = True
        self.th.join(timeout=2)


def listener(cid: str, auth: MsgAuth | None = None) -> Listener:
    import wamlcm

    return Listener(URL, {channels.RESULT: wamlcm.rollout_result_t, channels.STATUS: wamlcm.controller_status_t},
                    auth=auth)


def statuses(lis: Listener, cid: str) -> list:
    return [s for s in lis.get(channels.STATUS) if s.controller_id == cid]


def results(lis: Listener, cid: str, sid: int) -> list:
    return [r for r in lis.get(channels.RESULT) if r.controller_id == cid and r.sample_id == sid]


def stop(proc: subprocess.Popen) -> str:
    if proc.poll() is None:
        proc.send_signal(signal.SIGTERM)
    try:
        _, err = proc.communicate(timeout=10)
    except subprocess.TimeoutExpired:
        proc.kill()
        _, err = proc.communicate()
    return err


def test_the_token_is_echoed_and_never_in_the_status() -> None:
    cid = f"tok{os.getpid()}"
    lis, raw = listener(cid), Raw(channels.STATUS)
    proc = start(cid, "--max-rollouts", "1")
    try:
        assert lis.wait_for(lambda: statuses(lis, cid), 10), "no status"
        t_bad, t_ok = secrets.token_bytes(16), secrets.token_bytes(16)
        bad = strike_sample(1, token=t_bad)
        bad.n_weights, bad.weights = 30, [0.0] * 30
        lis.publish(channels.SAMPLE_PREFIX + cid, bad)
        lis.publish(channels.SAMPLE_PREFIX + cid, strike_sample(2, token=t_ok))
        assert lis.wait_for(lambda: results(lis, cid, 1) and results(lis, cid, 2), 60)
        proc.wait(timeout=20)
    finally:
        err = stop(proc)
        lis.close()
        raw.close()
    assert proc.returncode == 0, err
    from wamlcm.checks import token_of

    r1, r2 = results(lis, cid, 1)[0], results(lis, cid, 2)[0]
    assert r1.status == 1 and token_of(r1) == t_bad, "a REJECTED result echoes the token too"
    assert r2.status == 0 and token_of(r2) == t_ok
    st = statuses(lis, cid)
    assert any(s.busy for s in st), "statuses while the sample ran were seen"
    assert raw.packets and not any(t_ok in p or t_bad in p for p in raw.packets), "the status never holds a token"


def test_with_a_lab_key_only_sealed_messages_count(tmp_path: Path) -> None:
    import wamlcm

    key = tmp_path / "lab.key"
    key.write_bytes(KEY + b"\n")
    key.chmod(0o600)
    cid = f"key{os.getpid()}"
    auth, wrong = MsgAuth(KEY), MsgAuth(b"f" * 32)
    lis, plain, raw = listener(cid, auth), listener(cid), Raw(f"({channels.STATUS}|{channels.RESULT}|{channels.STATE_PREFIX}{cid})")
    proc = start(cid, "--lab-key", str(key), "--max-rollouts", "1")
    C = wamlcm.controller_command_t
    ch_cmd = channels.COMMAND_PREFIX + cid
    try:
        assert lis.wait_for(lambda: statuses(lis, cid), 10), "no sealed status"
        st = statuses(lis, cid)[-1]
        assert st.command_seq == 0 and st.auth_dropped == 0
        # Samples: unsealed, sealed with another key, then sealed with the lab key.
        plain.publish(channels.SAMPLE_PREFIX + cid, strike_sample(1))
        wrong.publish(lis.lc, channels.SAMPLE_PREFIX + cid, strike_sample(2).encode())
        # Commands: unsealed; sealed but stale, old, for an earlier run; then right (sim cannot).
        plain.publish(ch_cmd, command_for(st, C.COMMAND_REACTIVATE))
        for change in ({"seq": st.command_seq + 1}, {"instance": st.instance ^ 1},
                       {"utime": int(time.time() * 1e6) - 6_000_000}, {}):
            m = command_for(st, C.COMMAND_REACTIVATE)
            for k, v in change.items():
                setattr(m, k, v)
            lis.publish(ch_cmd, m)
        time.sleep(0.3)
        lis.publish(channels.SAMPLE_PREFIX + cid, strike_sample(3))
        assert lis.wait_for(lambda: results(lis, cid, 3), 60)
        proc.wait(timeout=20)
    finally:
        err = stop(proc)
        lis.close()
        plain.close()
        raw.close()
    assert proc.returncode == 0, err
    assert not results(lis, cid, 1) and not results(lis, cid, 2)
    assert results(lis, cid, 3)[0].status == 0
    mine = [(c, p) for c, p in zip(raw.channels, raw.packets) if cid.encode() in p]
    assert {c for c, _ in mine} == {channels.STATUS, channels.RESULT, channels.STATE_PREFIX + cid}
    assert all(auth.check(c, p)[0] is not None for c, p in mine), "everything rt_ctrl sends is sealed"
    last = statuses(lis, cid)[-1]
    assert last.auth_dropped == 3, last.auth_dropped            # 2 samples, 1 command
    assert last.commands_refused == 4 and last.command_seq == 0
    assert "messages authenticated with the lab key" in err
    assert f"packet on {channels.SAMPLE_PREFIX}{cid} dropped: not authenticated (missing trailer" in err
    assert "dropped: not authenticated (bad MAC" in err
    assert f"packet on {ch_cmd} dropped: not authenticated (missing trailer" in err
    assert "command refused: seq: 1 is not the next command's 0 (a replay or a copy)" in err
    assert "command refused: instance:" in err and "(a command for an earlier run)" in err
    assert "command refused: utime: 6.0 s from this controller's clock (limit 5 s)" in err
    assert "command refused: reactivate: this backend cannot be re-activated (no CAP_REACTIVATE)" in err


def test_a_bad_key_file_is_refused_with_one_line(tmp_path: Path) -> None:
    key = tmp_path / "lab.key"
    key.write_bytes(KEY)
    key.chmod(0o644)
    r = subprocess.run([str(RT_CTRL), "--backend", "sim", "--lab-key", str(key)], capture_output=True, text=True,
                       timeout=30)
    assert r.returncode == 2 and r.stderr.strip().endswith(
        f"--lab-key {key}: mode 0644 lets group or others read it; chmod 600 {key}"), r.stderr
    key.chmod(0o600)
    key.write_bytes(b"short")
    r = subprocess.run([str(RT_CTRL), "--backend", "sim", "--lab-key", str(key)], capture_output=True, text=True,
                       timeout=30)
    assert r.returncode == 2 and "5 bytes of key, need at least 32" in r.stderr, r.stderr


def test_learner_reactivate_says_when_a_controller_does_not_accept() -> None:
    cid = f"rea{os.getpid()}"
    proc = start(cid)
    try:
        time.sleep(0.5)
        r = subprocess.run([str(ROOT / ".venv/bin/learner"), "reactivate", "--id", cid, "--timeout", "3"],
                           capture_output=True, text=True, timeout=60)
        none = subprocess.run([str(ROOT / ".venv/bin/learner"), "reactivate", "--id", "nobody", "--timeout", "0.5"],
                              capture_output=True, text=True, timeout=60)
    finally:
        err = stop(proc)
    assert r.returncode == 1 and f"controller '{cid}' did not accept command 0" in r.stderr, r.stderr
    assert "command refused: reactivate: this backend cannot be re-activated" in err
    assert none.returncode == 1 and "no heartbeat from controller 'nobody' within 0.5 s" in none.stderr
