"""Malformed packets against a running rt_ctrl (sim backend, real LCM): the 25-byte
command of issue 23 (a negative string length that the lcm-gen decoder turned into a
SIGSEGV) and the positive huge lengths (a malloc of up to 2 GB each, locked by
mlockall) are refused before any decoder. rt_ctrl stays alive, keeps its heartbeat,
counts them per channel in its status (malformed_commands, malformed_samples), writes
at most one stderr line a second per channel, does not grow (VmLck, VmRSS), and still
serves a sample. Runs only inside the private network namespace (scripts/netns_run.sh)."""

from __future__ import annotations

import os
import re
import struct
import subprocess
import time
from pathlib import Path

import pytest

from rt_ctrl_util import ROOT, RT_CTRL, Listener, strike_sample
from wamlcm import channels

pytestmark = [
    pytest.mark.e2e,
    pytest.mark.skipif(os.environ.get("WAM_IN_NETNS") != "1",
                       reason="LCM multicast tests run inside scripts/netns_run.sh"),
]

URL = os.environ.get("LCM_DEFAULT_URL", "udpm://239.255.76.67:7667?ttl=0")
# The packet of issue 23 (the command layout of then: utime, controller_id, command) and
# the same attack, a negative controller_id length, in today's layout (built below).
ISSUE_23_PACKET = bytes.fromhex("c97d3bdc3ec1b7cf000000000000007b9c0a1ee96366300001")
N_HUGE = 400  # commands with a huge positive string length
N_SAMPLES = 200  # malformed samples (fingerprint right, session length negative)
GROWTH_KB = 20_000  # VmLck / VmRSS growth allowed over the flood (one leaked packet was 2 GB)


def vm_kb(pid: int) -> dict[str, int]:
    text = Path(f"/proc/{pid}/status").read_text()
    return {k: int(v) for k, v in re.findall(r"^(VmLck|VmRSS):\s+(\d+) kB", text, flags=re.M)}


def test_issue_23_command_packet_and_a_flood_leave_rt_ctrl_alive_and_counted() -> None:
    import wamlcm

    S = wamlcm.controller_status_t
    cid = f"cp{os.getpid()}"
    lis = Listener(URL, {channels.RESULT: wamlcm.rollout_result_t, channels.STATUS: S})
    proc = subprocess.Popen([str(RT_CTRL), "--backend", "sim", "--id", cid, "--lcm-url", URL, "--max-rollouts", "1"],
                            cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        mine = lambda: [s for s in lis.get(channels.STATUS) if s.controller_id == cid]  # noqa: E731
        assert lis.wait_for(lambda: mine(), 15), "no status from rt_ctrl"
        time.sleep(0.5)  # past start-up allocations
        before = vm_kb(proc.pid)
        cmd_ch, sample_ch = channels.COMMAND_PREFIX + cid, channels.SAMPLE_PREFIX + cid
        lis.lc.publish(cmd_ch, ISSUE_23_PACKET)
        time.sleep(0.2)
        assert proc.poll() is None, f"rt_ctrl died on the issue 23 packet: exit {proc.returncode}"
        good = wamlcm.controller_command_t()
        good.utime, good.controller_id, good.command = 1, cid, good.COMMAND_REACTIVATE
        enc = good.encode()
        lis.lc.publish(cmd_ch, enc[:16] + struct.pack(">i", -1677058327) + enc[20:])
        time.sleep(0.2)
        assert proc.poll() is None, f"rt_ctrl died on a negative controller_id length: exit {proc.returncode}"
        huge = enc[:16] + struct.pack(">i", 0x7FFFFFF0) + enc[20:]
        sample = strike_sample(7).encode()
        bad_sample = sample[:16] + struct.pack(">i", -5) + sample[20:]
        t0 = time.monotonic()
        for i in range(max(N_HUGE, N_SAMPLES)):
            if i < N_HUGE:
                lis.lc.publish(cmd_ch, huge)
            if i < N_SAMPLES:
                lis.lc.publish(sample_ch, bad_sample)
            if i % 10 == 9:
                # Within LCM's queue of the command subscription (30 messages, its
                # default; a flood beyond it is dropped by LCM before any handler):
                # every packet reaches the check and is counted.
                time.sleep(0.02)
        want_cmd, want_samples = 2 + N_HUGE, N_SAMPLES
        assert lis.wait_for(lambda: mine() and mine()[-1].malformed_commands >= want_cmd
                            and mine()[-1].malformed_samples >= want_samples, 10), \
            f"status counts: {[(s.malformed_commands, s.malformed_samples) for s in mine()[-1:]]}"
        flood_s = time.monotonic() - t0
        st = mine()[-1]
        assert (st.malformed_commands, st.malformed_samples) == (want_cmd, want_samples)
        assert st.samples_dropped == want_samples  # no ids readable: nobody to answer
        assert proc.poll() is None
        # The heartbeat went on through the flood (10 Hz): no gap of a second.
        stamps = [s.utime / 1e6 for s in mine()]
        assert max(b - a for a, b in zip(stamps, stamps[1:])) < 1.0
        after = vm_kb(proc.pid)
        for k in ("VmLck", "VmRSS"):
            assert after[k] - before[k] < GROWTH_KB, (k, before, after)
        # Still serving.
        lis.publish(sample_ch, strike_sample(8))
        assert lis.wait_for(lambda: any(r.sample_id == 8 and r.controller_id == cid
                                        for r in lis.get(channels.RESULT)), 20)
        proc.wait(timeout=10)
    finally:
        if proc.poll() is None:
            proc.kill()
        lis.close()
    err = proc.stderr.read()
    assert proc.returncode == 0, err
    lines = [ln for ln in err.splitlines() if f"{cmd_ch}: malformed packet" in ln]
    assert lines and "is not controller_command_t's" in lines[0]   # the old layout: not even the type
    assert len(lines) <= 2 + flood_s, lines  # at most one a second, with the count
    assert "in all)" in lines[-1]
    assert sum(f"{sample_ch}: malformed packet" in ln for ln in err.splitlines()) <= 2 + flood_s
    print(f"rt_ctrl alive after {want_cmd} malformed commands and {want_samples} malformed samples; "
          f"VmLck {before['VmLck']} -> {after['VmLck']} kB, VmRSS {before['VmRSS']} -> {after['VmRSS']} kB; "
          f"{len(lines)} command log line(s)")
