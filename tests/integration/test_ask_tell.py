"""Ask/tell on the arm and its Gymnasium environment, end to end on real controllers over
LCM (scripts/netns_run.sh): pycma's own CMA-ES drives the arm through the example of
docs/ask_tell.md (the same file, run with a tiny budget), the run store passes
`learner check-store`, and the Gymnasium env plays one strike per step."""

from __future__ import annotations

import json
import os
import re
import subprocess
import sys
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

from learner.wam.config.settings import UsageError
from learner.wam.store.store import RunStore

pytestmark = pytest.mark.e2e

ROOT = Path(__file__).resolve().parents[2]
RT_CTRL = ROOT / "build" / "rt_ctrl"
EXAMPLE = ROOT / "examples" / "ask_tell_pycma.py"


@pytest.fixture(scope="module", autouse=True)
def _needs_controller_and_lcm() -> None:
    if not (RT_CTRL.is_file() and os.access(RT_CTRL, os.X_OK)):
        pytest.fail(f"{RT_CTRL} missing: build it with `make build`")
    if os.environ.get("WAM_IN_NETNS") != "1":
        pytest.fail("run inside scripts/netns_run.sh (LCM multicast needs the test namespace)")


def test_the_documented_example_is_the_tested_file_and_short() -> None:
    doc = (ROOT / "docs" / "ask_tell.md").read_text()
    blocks = re.findall(r"```python\n(.*?)```", doc, re.S)
    assert EXAMPLE.read_text() in blocks
    code = [ln for ln in EXAMPLE.read_text().splitlines()
            if ln.strip() and not ln.startswith(('"""', "Usage:")) and not ln.lstrip().startswith("#")]
    assert len(code) <= 20, len(code)


def test_pycma_trains_the_arm_through_ask_tell(tmp_path: Path) -> None:
    out = tmp_path / "pycma"
    r = subprocess.run([sys.executable, str(EXAMPLE), str(out), "2", "4", "3"], capture_output=True, text=True,
                       timeout=600, cwd=ROOT, env=dict(os.environ, WAM_RT_CTRL=str(RT_CTRL)))
    assert r.returncode == 0, r.stderr
    lines = r.stdout.strip().splitlines()
    assert [ln.split(":")[0] for ln in lines[:2]] == ["iteration 1", "iteration 2"]
    assert re.fullmatch(r"pycma's mean: \d+% of 3 fresh serves returned", lines[2]), lines
    with RunStore(out / "run.sqlite", readonly=True) as store:
        assert store.get_meta("driver") == "ask_tell"
        assert [len(store.samples("train", i)) for i in range(2)] == [4, 4]
        assert len(store.results("eval_final")) == 3 and len(store.iterations()) == 2
        th0 = np.array([s["theta"] for s in store.samples("train", 0)])
        th1 = np.array([s["theta"] for s in store.samples("train", 1)])
    assert not np.allclose(th0, th1)  # pycma's second batch, not the first again
    summary = json.loads((out / "summary.json").read_text())
    assert summary["optimiser"] == "pycma" and summary["iterations"] == 2 and summary["rollouts_total"] == 11
    chk = subprocess.run([sys.executable, "-m", "learner", "check-store", str(out)], capture_output=True, text=True,
                         timeout=120)
    assert chk.returncode == 0, chk.stdout + chk.stderr
    assert (out / "tensorboard").is_dir()


def test_the_gymnasium_env_plays_one_strike_per_step(tmp_path: Path) -> None:
    import learner.wam.train.gym_env as ge

    env = gym.make(ge.ENV_ID, out=str(tmp_path / "gym"), workers=1, seed=3, rt_ctrl=str(RT_CTRL))
    try:
        base = env.unwrapped
        assert env.action_space.shape == base.theta0.shape and env.observation_space.contains(env.reset(seed=1)[0])
        obs, reward, terminated, truncated, info = env.step(base.theta0)
        assert terminated and not truncated and env.observation_space.contains(obs)
        assert np.isfinite(reward) and info["status"] == 0 and info["strike"] == 0
        assert reward == pytest.approx(info["reward"])
        env.reset()
        wild = base.theta0 + 1e3 * base.sigma0  # far outside what rt_ctrl accepts
        _, reward, terminated, _, info = env.step(wild)
        assert terminated and info["status"] != 0 and info["reason"]
        with RunStore(tmp_path / "gym" / "run.sqlite", readonly=True) as store:
            penalty = float(store.get_meta("settings")["reject_penalty"])
        assert reward == pytest.approx(-penalty)  # a batch of one: no valid reward to rank it under
        arm = base.arm
        with pytest.raises(ValueError, match=r"shape \(1, 3\), must be \(M, \d+\)"):
            arm.evaluate(np.zeros((1, 3)))
        with pytest.raises(ValueError, match="finite"):
            arm.evaluate(np.full((1, base.theta0.size), np.nan))
        with pytest.raises(ValueError, match="batch is 1"):
            arm.evaluate(np.zeros((2, base.theta0.size)))
    finally:
        env.close()


def test_bad_settings_are_refused_before_any_controller_starts(tmp_path: Path) -> None:
    from learner.wam.train.ask_tell import WamArm

    with pytest.raises(UsageError, match=r"batch 0: must be an integer in 1\.\.100000"):
        WamArm(tmp_path / "a", batch=0)
    with pytest.raises(UsageError, match="--workers"):
        WamArm(tmp_path / "b", batch=2, workers=0, rt_ctrl=str(RT_CTRL)).start()
