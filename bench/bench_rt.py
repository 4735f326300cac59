"""rt_ctrl benchmark: simulation throughput and control-loop timing.

Run inside the LCM network namespace:

    scripts/netns_run.sh .venv/bin/python bench/bench_rt.py [--rollouts N] [--rt-seconds S]

1. One `build/rt_ctrl --backend sim` process (fast lockstep, no sleeping while a
   rollout runs) gets N valid strike samples, kept two in flight (its queue depth).
   Reported: simulated seconds per wall second of a whole rollout (sim_time/wall_time
   from each result), rollouts per wall second, rollouts per CPU-second of the
   process (= per core), and the per-cycle compute time (median, p99) from its status.
2. `rt_ctrl --backend sim --realtime` at 500 Hz holding for S seconds: wake-up latency
   (median, p99, max) from its status, next to `cyclictest -m -p 80 -i 2000 -l 5000 -q`
   (plus -h for a histogram, so median and p99 exist) at the same 2 ms period, and
   the ratio rt_ctrl / cyclictest.
Prints a plain-text table. No pass/fail: timing here is a measurement, not a test.
"""

from __future__ import annotations

import argparse
import os
import re
import select
import shutil
import signal
import statistics
import subprocess
import sys
import threading
import time
from pathlib import Path
from wamlcm import channels

ROOT = Path(__file__).resolve().parents[1]
RT_CTRL = Path(os.environ.get("RT_CTRL", ROOT / "build" / "rt_ctrl"))
URL = os.environ.get("LCM_DEFAULT_URL", "udpm://239.255.76.67:7667?ttl=0")

Q_START = [0.0, 0.6, 0.0, 1.6, 0.0, 0.2, 0.0]
Q_HIT = [0.5, 0.9, 0.2, 1.0, 0.3, -0.2, 0.5]  # inside the validation margin (docs/rt_ctrl.md)
QD_HIT = [1.2, 0.8, 0.4, -1.5, 1.0, -0.8, 1.0]


def sample(sid: int, n_basis: int = 5):
    import wamlcm

    m = wamlcm.policy_sample_t()
    m.utime = int(time.time() * 1e6)
    m.session = "bench"
    m.iteration, m.sample_index, m.sample_id, m.attempt = 0, sid, sid, 0
    m.noise_seed = 1000 + sid
    m.q_start, m.q_hit, m.qd_hit = list(Q_START), list(Q_HIT), list(QD_HIT)
    m.t_hit, m.t_end = 0.5, 0.8
    m.n_basis, m.n_weights = n_basis, 7 * n_basis
    m.weights = [0.0] * m.n_weights
    return m


class Bus:
    def __init__(self, cid: str):
        import lcm
        import wamlcm

        self.lc = lcm.LCM(URL)
        self.cid = cid
        self.results: list = []
        self.status: list = []
        self.lock = threading.Lock()
        self.lc.subscribe(channels.RESULT, lambda c, d: self._add(self.results, wamlcm.rollout_result_t, d))
        self.lc.subscribe(channels.STATUS, lambda c, d: self._add(self.status, wamlcm.controller_status_t, d))
        self.stop = False
        self.th = threading.Thread(target=self._run, daemon=True)
        self.th.start()

    def _add(self, lst, cls, data):
        from wamlcm.wire import WireError, decode

        try:
            msg = decode(cls, data)  # the layout check first: other traffic on the group is not ours
        except WireError:
            return
        if msg.controller_id == self.cid:
            with self.lock:
                lst.append(msg)

    def _run(self):
        while not self.stop:
            if select.select([self.lc.fileno()], [], [], 0.05)[0]:
                self.lc.handle()

    def wait(self, pred, timeout):
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            with self.lock:
                if pred():
                    return True
            time.sleep(0.005)
        return False

    def close(self):
        self.stop = True
        self.th.join(timeout=2)


def cpu_seconds(pid: int) -> float:
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def start(cid: str, *extra: str) -> subprocess.Popen:
    if not RT_CTRL.exists():
        sys.exit(f"{RT_CTRL} not built: run make")
    return subprocess.Popen([str(RT_CTRL), "--backend", "sim", "--id", cid, "--lcm-url", URL, *extra],
                            cwd=ROOT, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)


def bench_throughput(n: int) -> dict:
    cid = "bench0"
    bus = Bus(cid)
    proc = start(cid)
    try:
        if not bus.wait(lambda: bus.status, 10):
            sys.exit("rt_ctrl sent no status")
        cpu0, t0 = cpu_seconds(proc.pid), time.monotonic()
        sent = 0
        while sent < min(2, n):
            bus.lc.publish(f"{channels.SAMPLE_PREFIX}{cid}", sample(sent).encode())
            sent += 1
        while True:
            done = len(bus.results)
            if done >= n:
                break
            if not bus.wait(lambda: len(bus.results) > done, 60):
                sys.exit("rt_ctrl stopped answering")
            while sent < n and sent - len(bus.results) < 2:
                bus.lc.publish(f"{channels.SAMPLE_PREFIX}{cid}", sample(sent).encode())
                sent += 1
        wall, cpu = time.monotonic() - t0, cpu_seconds(proc.pid) - cpu0
        bus.wait(lambda: bus.status and not bus.status[-1].busy, 2)
        time.sleep(0.15)
        st = bus.status[-1]
    finally:
        proc.send_signal(signal.SIGINT)
        proc.wait(timeout=10)
        bus.close()
    res = bus.results
    bad = [r for r in res if r.status != 0]
    ratios = [r.sim_time / r.wall_time for r in res if r.wall_time > 0]
    return {
        "n": len(res), "bad": len(bad),
        "sim_per_wall_median": statistics.median(ratios), "sim_per_wall_min": min(ratios),
        "sim_s_per_rollout": statistics.mean(r.sim_time for r in res),
        "rollouts_per_s": len(res) / wall, "rollouts_per_cpu_s": len(res) / cpu if cpu > 0 else float("nan"),
        "compute_median_us": st.compute_median_us, "compute_p99_us": st.compute_p99_us,
        "cycles": st.cycles,
    }


def bench_realtime(seconds: float) -> dict:
    cid = "benchrt"
    bus = Bus(cid)
    proc = start(cid, "--realtime", "--rate", "500")
    try:
        if not bus.wait(lambda: bus.status, 10):
            sys.exit("rt_ctrl sent no status")
        time.sleep(seconds)
        st = bus.status[-1]
    finally:
        proc.send_signal(signal.SIGINT)
        proc.wait(timeout=10)
        err = proc.stderr.read()
        bus.close()
    return {"median": st.wake_latency_median_us, "p99": st.wake_latency_p99_us,
            "max": st.wake_latency_max_us, "cycles": st.cycles, "overruns": st.overruns,
            "compute_median_us": st.compute_median_us, "compute_p99_us": st.compute_p99_us,
            "fifo": "SCHED_FIFO" in err}


def bench_cyclictest() -> dict | None:
    exe = shutil.which("cyclictest")
    if not exe:
        return None
    out = subprocess.run([exe, "-m", "-p", "80", "-i", "2000", "-l", "5000", "-q", "-h", "20000"],
                         capture_output=True, text=True, timeout=120).stdout
    hist = []
    for line in out.splitlines():
        m = re.match(r"^(\d+)\s+(\d+)", line)
        if m:
            hist.append((int(m.group(1)), int(m.group(2))))
    total = sum(c for _, c in hist)

    def q(p):
        rank, acc = p * (total - 1) + 1, 0
        for us, c in hist:
            acc += c
            if acc >= rank:
                return us + 0.5   # same bin-centre convention as rt_ctrl's histogram
        return float("nan")

    mx = re.search(r"# Max Latencies:\s*(\d+)", out)
    return {"median": q(0.5), "p99": q(0.99), "max": float(mx.group(1)) if mx else float("nan"),
            "samples": total}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--rollouts", type=int, default=20)
    ap.add_argument("--rt-seconds", type=float, default=10.0)
    a = ap.parse_args()
    if os.environ.get("WAM_IN_NETNS") != "1":
        sys.exit("run inside the LCM namespace: scripts/netns_run.sh .venv/bin/python bench/bench_rt.py")

    tp = bench_throughput(a.rollouts)
    rt = bench_realtime(a.rt_seconds)
    ct = bench_cyclictest()

    print(f"rt_ctrl benchmark ({os.cpu_count()} CPUs, {os.uname().release})")
    print()
    print("Simulation throughput (--backend sim, fast lockstep, 500 Hz control)")
    print(f"  rollouts                      {tp['n']} ({tp['bad']} not OK), {tp['sim_s_per_rollout']:.2f} sim s each")
    print(f"  sim s per wall s (median/min) {tp['sim_per_wall_median']:.1f} / {tp['sim_per_wall_min']:.1f}")
    print(f"  rollouts per wall s           {tp['rollouts_per_s']:.2f}  (one process)")
    print(f"  rollouts per CPU s (per core) {tp['rollouts_per_cpu_s']:.2f}")
    print(f"  compute per cycle median/p99  {tp['compute_median_us']:.1f} / {tp['compute_p99_us']:.1f} us"
          f"  ({tp['cycles']} cycles incl. idle hold)")
    print()
    print(f"Wake-up latency, 500 Hz idle hold for {a.rt_seconds:.0f} s (--realtime"
          f"{', SCHED_FIFO' if rt['fifo'] else ', no SCHED_FIFO'})")
    print(f"  {'':22s} {'median':>10s} {'p99':>10s} {'max':>10s}   (us)")
    print(f"  {'rt_ctrl':22s} {rt['median']:10.1f} {rt['p99']:10.1f} {rt['max']:10.1f}"
          f"   {rt['cycles']} cycles, {rt['overruns']} overruns")
    if ct:
        print(f"  {'cyclictest -i 2000':22s} {ct['median']:10.1f} {ct['p99']:10.1f} {ct['max']:10.1f}"
              f"   {ct['samples']} samples")
        ratio = lambda k: rt[k] / ct[k] if ct[k] > 0 else float("nan")
        print(f"  {'ratio rt_ctrl/cyclic':22s} {ratio('median'):10.2f} {ratio('p99'):10.2f} {ratio('max'):10.2f}")
    else:
        print("  cyclictest not installed (apt-get install rt-tests)")
    print(f"  compute per cycle in hold median/p99: {rt['compute_median_us']:.1f} / {rt['compute_p99_us']:.1f} us")


if __name__ == "__main__":
    main()
