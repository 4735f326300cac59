"""A flood of samples (probing saw 10,000 in 0.85 s get 65 answers): every sample id
gets exactly one result (REJECTED "busy: queue full" is an answer), or its loss is
counted: by rt_ctrl in controller_status_t (samples_dropped, rx_dropped) or by the
kernel at this test's own socket. Runs only inside scripts/netns_run.sh."""

from __future__ import annotations

import os
import subprocess
import threading
import time
from collections import Counter
from pathlib import Path

import pytest

from rt_ctrl_util import ROOT, RT_CTRL, strike_sample
from wamlcm import channels

pytestmark = [
    pytest.mark.e2e,
    pytest.mark.skipif(os.environ.get("WAM_IN_NETNS") != "1",
                       reason="LCM multicast tests run inside scripts/netns_run.sh"),
]

N = 10_000
# Large kernel buffers on both sides (capped by net.core.rmem_max); losses beyond
# them are counted, not hidden.
URL = "udpm://239.255.76.67:7667?ttl=0&recv_buf_size=4194304"


def own_udp_drops() -> int:
    """Kernel receive-buffer drops at this process's UDP sockets (/proc/self/net/udp)."""
    inodes = set()
    for fd in Path("/proc/self/fd").iterdir():
        try:
            link = os.readlink(fd)
        except OSError:
            continue
        if link.startswith("socket:["):
            inodes.add(link[8:-1])
    total = 0
    for line in Path("/proc/self/net/udp").read_text().splitlines()[1:]:
        f = line.split()
        if len(f) >= 13 and f[9] in inodes:
            total += int(f[12])
    return total


def test_flood_every_sample_answered_or_counted():
    import lcm
    import wamlcm

    assert RT_CTRL.exists(), f"{RT_CTRL} not built (run make)"
    cid = f"flood{os.getpid()}"
    lc = lcm.LCM(URL)
    results: list = []
    status: list = []
    lock = threading.Lock()

    def on_result(_c, data):
        m = wamlcm.rollout_result_t.decode(data)
        if m.controller_id == cid:
            with lock:
                results.append(m)

    def on_status(_c, data):
        m = wamlcm.controller_status_t.decode(data)
        if m.controller_id == cid:
            with lock:
                status.append(m)

    lc.subscribe(channels.RESULT, on_result).set_queue_capacity(0)
    lc.subscribe(channels.STATUS, on_status).set_queue_capacity(0)
    stop = threading.Event()

    def spin():
        while not stop.is_set():
            lc.handle_timeout(20)

    th = threading.Thread(target=spin, daemon=True)
    th.start()
    proc = subprocess.Popen([str(RT_CTRL), "--backend", "sim", "--id", cid, "--lcm-url", URL],
                            cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        end = time.monotonic() + 15
        while time.monotonic() < end and not status:
            time.sleep(0.05)
        assert status, "no status from rt_ctrl"
        # The flood: pre-encoded, published as fast as this process can (a
        # separate publisher socket, so the sender does not wait on the receiver).
        pub = lcm.LCM(URL)
        ch = f"{channels.SAMPLE_PREFIX}{cid}"
        packets = []
        for i in range(N):
            m = strike_sample(i, session="flood", seed=i)
            packets.append(m.encode())
        t0 = time.monotonic()
        for p in packets:
            pub.publish(ch, p)
        t_send = time.monotonic() - t0

        def settled():
            with lock:
                answered = {r.sample_id for r in results}
                st = status[-1]
            counted = st.samples_dropped + st.rx_dropped + own_udp_drops()
            return len(answered) + counted >= N and not st.busy

        end = time.monotonic() + 120
        while time.monotonic() < end and not settled():
            time.sleep(0.2)
        time.sleep(0.5)                      # the last status after the last result
        with lock:
            per_id = Counter(r.sample_id for r in results if r.session == "flood")
            st = status[-1]
        mine = own_udp_drops()
        answered = len(per_id)
        missing = N - answered
        busy = sum(1 for r in results if r.status == wamlcm.rollout_result_t.STATUS_REJECTED
                   and r.reason.startswith("busy: queue full"))
        ok = sum(1 for r in results if r.status == wamlcm.rollout_result_t.STATUS_OK)
        print(f"flood: {N} samples sent in {t_send:.2f} s; answered {answered} "
              f"({ok} OK, {busy} busy), missing {missing}; rt_ctrl samples_dropped "
              f"{st.samples_dropped}, rx_dropped {st.rx_dropped}; this receiver's kernel "
              f"drops {mine}")
        assert set(per_id) <= set(range(N))
        dup = [i for i, k in per_id.items() if k != 1]
        assert not dup, f"samples answered more than once: {dup[:10]}"
        assert missing <= st.samples_dropped + st.rx_dropped + mine, (
            f"{missing} samples neither answered nor counted")
        assert ok >= 1 and busy >= 1
        assert st.samples_rejected >= busy
    finally:
        stop.set()
        proc.terminate()
        try:
            proc.wait(timeout=20)
        except subprocess.TimeoutExpired:
            proc.kill()
        th.join(timeout=2)
