"""A contextual strike on rt_ctrl's sim backend over LCM: the sim's vision model
estimates the serve (the task's [vision] table), rt_ctrl adapts the strike of a
contextual sample to the first estimate by its deadline and reports it
(rollout_result_t.context_status, context_used), logs the estimates on
WAM_SERVE_<id>, and takes the abort fallback when no estimate can exist by the
deadline. Runs only inside the private network namespace (scripts/netns_run.sh)."""

from __future__ import annotations

import math
import os
import subprocess

import numpy as np
import pytest

from rt_ctrl_util import ROOT, RT_CTRL, Listener, strike_sample
from wamlcm import channels

pytestmark = [
    pytest.mark.e2e,
    pytest.mark.skipif(os.environ.get("WAM_IN_NETNS") != "1",
                       reason="LCM multicast tests run inside scripts/netns_run.sh"),
]

URL = os.environ.get("LCM_DEFAULT_URL", "udpm://239.255.76.67:7667?ttl=0")
TASK = ROOT / "config" / "tasks" / "wam_badminton.toml"


def serve_truth(t: float) -> np.ndarray:
    """(position, velocity) of the nominal serve t s after its launch: gravity and
    quadratic drag (docs/tasks.md: terminal speed sqrt(g L)), the task's launch."""
    import tomllib

    task = tomllib.loads(TASK.read_text())
    s, g, L = task["serve"], task["shuttle"]["gravity"], task["shuttle"]["aero_length"]
    el, az = s["elevation"], s["azimuth"]
    p = np.array(s["position"], float)
    v = s["speed"] * np.array([math.cos(el) * math.cos(az), math.cos(el) * math.sin(az), math.sin(el)])
    dt, n = 1e-5, int(round((t - s["launch_time"]) / 1e-5))
    for _ in range(n):
        a = np.array([0.0, 0.0, -g]) - np.linalg.norm(v) * v / L
        p, v = p + v * dt, v + a * dt
    return np.concatenate([p, v])


def contextual(sample_id: int, deadline: float, fallback: int, gain_q1: float):
    """The test strike with a context: phi = (x - x_nominal) at phi = 0 the nominal
    serve; a hand-made gain moves q_hit[0] by gain_q1 rad per m of the serve's y."""
    m = strike_sample(sample_id, session="serve")
    np_ = 15 + m.n_weights
    m.n_context = 6
    m.context_mean = [float(v) for v in serve_truth(0.04)]
    m.context_scale = [1.0] * 6
    gain = np.zeros((np_, 6))
    gain[0, 1] = gain_q1
    m.n_gain = np_ * 6
    m.gain = [float(v) for v in gain.ravel()]
    m.estimate_deadline = deadline
    m.fallback = fallback
    return m


def test_contextual_strike_on_the_sim() -> None:
    import wamlcm

    cid = f"s{os.getpid()}"
    lis = Listener(URL, {channels.RESULT: wamlcm.rollout_result_t, channels.STATUS: wamlcm.controller_status_t,
                         channels.SERVE_PREFIX + cid: wamlcm.serve_estimate_t})
    proc = subprocess.Popen([str(RT_CTRL), "--backend", "sim", "--id", cid, "--lcm-url", URL, "--task", str(TASK),
                             "--max-rollouts", "3"], cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        assert lis.wait_for(lambda: any(s.controller_id == cid for s in lis.get(channels.STATUS)), 15)
        ch = channels.SAMPLE_PREFIX + cid
        S = wamlcm.policy_sample_t
        for m in (contextual(1, 0.3, S.FALLBACK_NOMINAL, 0.05),
                  contextual(2, 0.005, S.FALLBACK_ABORT, 0.05),   # before any frame: no estimate can exist
                  strike_sample(3, session="serve")):             # a fixed strike: as before
            lis.publish(ch, m)
            assert lis.wait_for(lambda: any(r.sample_id == m.sample_id for r in lis.get(channels.RESULT)), 60), \
                f"no result for sample {m.sample_id}"
        res = {r.sample_id: r for r in lis.get(channels.RESULT) if r.controller_id == cid}
        R = wamlcm.rollout_result_t
        r1 = res[1]
        assert r1.status == R.STATUS_OK and r1.context_status == R.CONTEXT_APPLIED, (r1.status, r1.reason)
        assert r1.n_context_used == 6 and 0.0 < r1.t_estimate <= 0.3
        # The estimate used is the first one logged for the sample, and close to the true serve.
        logged = [e for e in lis.get(channels.SERVE_PREFIX + cid) if e.sample_id == 1]
        assert logged, "the sim's estimates are logged on WAM_SERVE_<id>"
        first = min(logged, key=lambda e: e.t_obs)
        assert list(first.position) + list(first.velocity) == list(r1.context_used)
        assert r1.t_estimate >= first.t_obs + 0.02 - 1e-9   # the camera's latency
        # Within 4 sigma of the estimate's own covariance (the fit over the first frames
        # is noisy in velocity), plus 1 cm and 0.1 m/s for the launch noise.
        truth = serve_truth(first.t_obs)
        err = np.abs(np.array(list(first.position) + list(first.velocity)) - truth)
        sd = np.sqrt(np.diag(np.array(first.covariance).reshape(6, 6)))
        print(f"first estimate at t_obs = {first.t_obs:.3f} s, applied at {r1.t_estimate:.3f} s: "
              f"position error {err[:3].max() * 1000:.1f} mm (sd {sd[0] * 1000:.1f}), "
              f"velocity error {err[3:].max():.2f} m/s (sd {sd[3]:.2f})")
        assert np.all(err <= 4 * sd + np.array([0.01] * 3 + [0.1] * 3)), (err, sd)
        r2 = res[2]
        assert r2.status == R.STATUS_ABORTED and r2.context_status == R.CONTEXT_ABORTED_NO_ESTIMATE
        assert "estimate_deadline" in r2.reason
        r3 = res[3]
        assert r3.status == R.STATUS_OK and r3.context_status == R.CONTEXT_NONE and r3.n_context_used == 0
        assert not [e for e in lis.get(channels.SERVE_PREFIX + cid) if e.sample_id == 3], \
            "a fixed strike's estimates are not logged"
        assert lis.wait_for(lambda: any(s.controller_id == cid and s.estimates_applied == 1
                                        and s.context_fallbacks == 1 for s in lis.get(channels.STATUS)), 5)
        proc.wait(timeout=30)
        assert proc.returncode == 0, proc.stderr.read() if proc.stderr else ""
    finally:
        if proc.poll() is None:
            proc.kill()
        proc.communicate()
        lis.close()
