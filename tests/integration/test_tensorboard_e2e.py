"""TensorBoard event files of a real `learner train` run (real LCM and rt_ctrl, inside
scripts/netns_run.sh) and of a `learner sweep`, read back with TensorBoard's EventAccumulator
and compared with what the run store and sweep.json hold."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

from learner.wam.store.store import RunStore

pytestmark = pytest.mark.e2e

ROOT = Path(__file__).resolve().parents[2]
RT_CTRL = ROOT / "build" / "rt_ctrl"


def _events(logdir: Path) -> EventAccumulator:
    assert list(logdir.glob("events.out.tfevents.*")), f"no event file in {logdir}"
    ea = EventAccumulator(str(logdir), size_guidance={"scalars": 0, "tensors": 0})
    ea.Reload()
    return ea


def _series(ea: EventAccumulator, tag: str) -> tuple[list[int], list[float]]:
    ev = ea.Scalars(tag)
    return [e.step for e in ev], [e.value for e in ev]


def test_a_train_run_writes_its_scalars_and_hparams(tmp_path: Path) -> None:
    if not (RT_CTRL.is_file() and os.access(RT_CTRL, os.X_OK)):
        pytest.fail(f"{RT_CTRL} missing: build it with `make build`")
    if os.environ.get("WAM_IN_NETNS") != "1":
        pytest.fail("run inside scripts/netns_run.sh (LCM multicast needs the test namespace)")
    out = tmp_path / "run"
    r = subprocess.run([sys.executable, "-m", "learner", "train", "--rt-ctrl", str(RT_CTRL), "--out", str(out), "--quiet",
                        "--algo", "reps", "--iterations", "2", "--rollouts", "6", "--workers", "1", "--eval-initial", "0",
                        "--eval-rollouts", "2", "--seed", "4", "--no-lcm-log"],
                       capture_output=True, text=True, timeout=600, cwd=ROOT)
    assert r.returncode == 0, r.stderr
    ea = _events(out / "tensorboard")
    with RunStore(out / "run.sqlite", readonly=True) as store:
        its = store.iterations()
        stds = [float(np.sqrt(store.policy(i)[1]).mean()) for i in range(2)]
    summary = json.loads((out / "summary.json").read_text())
    for key, tag in (("return_rate", "train/return_rate"), ("J_gamma", "train/J_gamma"),
                     ("mean_reward", "train/mean_reward"), ("kl", "update/kl"), ("ess", "update/ess")):
        steps, vals = _series(ea, tag)
        assert steps == [1, 2], tag
        assert vals == pytest.approx([st[key] for st in its], rel=1e-6), tag
    assert _series(ea, "policy/sigma_mean")[1] == pytest.approx(stds, rel=1e-6)
    steps, vals = _series(ea, "final/return_rate")
    assert steps == [2] and vals == pytest.approx([summary["return_rate_final"]])
    hp = ea.PluginTagToContent("hparams")
    assert hp, "no hparams"


SPEC = """task = "toy-badminton"
[base]
seed = 0
iterations = 3
rollouts = 30
eval_rollouts = 100
curve_samples = 50
[[grid]]
algo = "rsnpg"
gamma = [-2.0, 2.0]
"""


def test_a_sweep_writes_one_run_per_trial(tmp_path: Path) -> None:
    spec = tmp_path / "spec.toml"
    spec.write_text(SPEC)
    out = tmp_path / "sweep"
    r = subprocess.run([sys.executable, "-m", "learner", "sweep", str(spec), "--out", str(out), "--local"],
                       capture_output=True, text=True, timeout=600, cwd=ROOT)
    assert r.returncode == 0, r.stderr
    assert f"{out / 'tensorboard'}/" in r.stdout
    ids = sorted(d.name for d in (out / "trials").iterdir())
    assert len(ids) == 2
    assert sorted(d.name for d in (out / "tensorboard").iterdir()) == ids
    for tid in ids:
        trial = json.loads((out / "trials" / tid / "summary.json").read_text())
        curve = trial["rows"][0]["learning_curve"]
        steps, vals = _series(_events(out / "tensorboard" / tid), "train/J_gamma")
        assert steps == list(range(1, len(curve) + 1)) and vals == pytest.approx(curve, rel=1e-6)
