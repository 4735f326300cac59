"""`learner play` replays a stored strike on a traced simulator and writes the trace and
its figures; the trace has the full control rate (one sample per cycle of the rollout);
without --trace rt_ctrl sends no trace. Real LCM and rt_ctrl (scripts/netns_run.sh)."""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from wamlcm import channels as CH

sys.path.insert(0, str(Path(__file__).resolve().parent))
from rt_ctrl_util import Listener, strike_sample  # noqa: E402

from learner.wam.train import cli as train_mod
from learner.wam.config.options import TrainOptions

pytestmark = pytest.mark.e2e

ROOT = Path(__file__).resolve().parents[2]
RT_CTRL = Path(os.environ.get("RT_CTRL", ROOT / "build" / "rt_ctrl"))


@pytest.fixture(scope="module", autouse=True)
def _needs_controller_and_lcm() -> None:
    if not (RT_CTRL.is_file() and os.access(RT_CTRL, os.X_OK)):
        pytest.fail(f"{RT_CTRL} missing: build it with `make build`")
    if os.environ.get("WAM_IN_NETNS") != "1":
        pytest.fail("run inside scripts/netns_run.sh (LCM multicast needs the test namespace)")


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("play") / "run"
    p = argparse.ArgumentParser()
    train_mod.add_parser(p.add_subparsers())
    args = p.parse_args(["train", "--rt-ctrl", str(RT_CTRL), "--out", str(out), "--quiet", "--algo", "cmaes",
                         "--iterations", "1", "--rollouts", "4", "--workers", "1", "--eval-initial", "1",
                         "--eval-rollouts", "1", "--seed", "2"])
    assert train_mod.train(TrainOptions.from_namespace(args)) == 0
    return out


def test_play_writes_trace_and_figures_at_the_full_rate(run_dir: Path, tmp_path: Path) -> None:
    out = tmp_path / "play"
    r = subprocess.run([sys.executable, "-m", "learner", "play", str(run_dir), "--serves", "2", "--rt-ctrl", str(RT_CTRL),
                        "--out", str(out)], capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    for name in ("trace.npz", "play.json", "strike_3d.png", "strike_3d.pdf", "strike.gif", "tracking.png", "tracking.pdf"):
        assert (out / name).stat().st_size > 1000, name
    s = json.loads((out / "play.json").read_text())
    stored = s["stored_outcome"]
    d = np.load(out / "trace.npz")
    dt = float(d["dt"])
    assert dt == pytest.approx(0.002)
    n = len(d["t"])
    # one sample per control cycle over the whole rollout (playback and flight)
    assert abs(n - stored["sim_time"] / dt) <= 2, (n, stored["sim_time"], dt)
    assert np.allclose(np.diff(d["t"]), dt)
    for k in ("q", "qd", "q_des", "qd_des", "tau_cmd", "tau_meas"):
        assert d[k].shape == (n, 7) and np.isfinite(d[k]).all(), k
    for k in ("racket_pos", "racket_vel", "racket_normal", "shuttle_pos"):
        assert d[k].shape == (n, 3), k
    assert bool(d["has_scene"]) and not bool(d["truncated"])
    assert np.allclose(np.linalg.norm(d["racket_normal"], axis=1), 1.0, atol=1e-9)
    # the racket velocity is the derivative of its path; the shuttle ends on the floor
    v = np.gradient(d["racket_pos"], dt, axis=0)
    assert np.abs(d["racket_vel"][5:-5] - v[5:-5]).max() < 0.05 * max(1.0, np.abs(v).max())
    assert d["shuttle_pos"][-1, 2] == pytest.approx(0.0, abs=0.05)
    # the first serve is the stored one: same outcome
    first = s["serves"][0]
    assert first["returned"] == bool(stored["returned"]) and first["landing_x"] == pytest.approx(stored["landing_x"], abs=1e-9)
    assert "serve1_q" in d.files and len(s["serves"]) == 2
    # a serve the racket missed says why (learner.wam.play.miss), in play.json and its line
    from learner.wam.play.show import cause

    missed = [(k, o) for k, o in enumerate(s["serves"]) if cause(o) == "no_hit"]
    assert missed  # the one-iteration policy of seed 2 misses
    for k, o in missed:
        m = o["miss"]
        assert m["timing"] in ("early", "late", "on time") and m["place"] in ("over", "under", "wide", "in front", "behind")
        assert m["distance"] == pytest.approx(o["min_racket_distance"], abs=2e-3)  # the simulator's own measure
        assert m["edge_distance"] > 0 or abs(m["normal_distance"]) == pytest.approx(m["distance"], abs=1e-9)
        line = next(ln for ln in r.stdout.splitlines() if ln.startswith(f"serve {k}: "))
        assert line.startswith(f"serve {k}: missed, {m['text']}; closest approach "), line
        assert " ms, shuttle " in m["text"] or m["text"].startswith("on time, shuttle ")
    assert all(o["miss"] is None for o in s["serves"] if cause(o) != "no_hit")
    assert "2 serves" in r.stdout or "of 2 serves returned" in r.stdout


def test_no_trace_without_the_flag() -> None:
    import wamlcm

    from learner.wam.play.play import trace_url

    # a trace is a burst of a few hundred kB: the listener needs a large receive buffer
    lis = Listener(trace_url(None), {CH.RESULT: wamlcm.rollout_result_t, CH.TRACE_PREFIX + "notrace": wamlcm.rollout_trace_t,
                         CH.TRACE_PREFIX + "traced": wamlcm.rollout_trace_t})
    procs = [subprocess.Popen([str(RT_CTRL), "--id", i, *extra], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
             for i, extra in (("notrace", []), ("traced", ["--trace"]))]
    try:
        import time

        time.sleep(1.0)
        for k, i in enumerate(("notrace", "traced")):
            m = strike_sample(10 + k, session="trace-test")
            lis.publish(CH.SAMPLE_PREFIX + i, m)
        assert lis.wait_for(lambda: len([m for m in lis.get(CH.RESULT) if m.session == "trace-test"]) == 2, 30)
        assert lis.wait_for(lambda: len(lis.get(CH.TRACE_PREFIX + "traced")) == 1, 5)
        time.sleep(0.5)
        assert lis.get(CH.TRACE_PREFIX + "notrace") == []
        tr = lis.get(CH.TRACE_PREFIX + "traced")[0]
        assert tr.sample_id == 11 and tr.n == len(tr.t) and tr.n > 100
    finally:
        for p in procs:
            p.terminate()
            p.wait(timeout=10)
        lis.close()
