"""The default task's REPS step is a real REPS step: with the graded return reward
(config/tasks/wam_badminton.toml, [reward] kind = "return_graded") returns differ among
successful strikes, so the KL bound binds in (nearly) every iteration, where with the
plain return reward most batches tie at 1 and it cannot. Real controllers over LCM in the
test namespace."""

from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np
import pytest

from wampaths import config_file
from learner.wam.train import loop as train_mod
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


def _train(out: Path, config: Path) -> dict:
    opts = TrainOptions(config=config, rt_ctrl=RT_CTRL, iterations=40, eval_initial=0, eval_rollouts=0, quiet=True,
                        out=out)
    assert train_mod.train(opts) == 0
    return json.loads((out / "summary.json").read_text())


def test_default_reward_lets_the_kl_bound_bind(tmp_path: Path) -> None:
    default = config_file("tasks/wam_badminton.toml")
    assert 'kind = "return_graded"' in default.read_text()
    s = _train(tmp_path / "graded", default)
    assert s["algo"] == "reps"
    active = np.array(s["kl_active_per_iteration"], float)
    assert active.size == 40 and active.mean() >= 0.9, active
    gam = s["gamma_equiv_per_iteration"]
    assert all(g is not None and g < 0 for g, a in zip(gam, active) if a)  # η finite where the bound binds

    plain = tmp_path / "plain.toml"
    plain.write_text(default.read_text().replace('kind = "return_graded"', 'kind = "return"'))
    p = _train(tmp_path / "plain", plain)
    # the same runs with the plain return reward: once most strikes return, ties at 1 keep
    # the bound from binding
    assert np.mean(p["kl_active_per_iteration"]) < active.mean()
