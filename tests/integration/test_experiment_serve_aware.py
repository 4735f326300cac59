"""`learner experiment serve-aware` on a tiny budget: real controllers in the test namespace,
both policies on the varied serve machine, the summary's rows as issue 16 names them."""

from __future__ import annotations

import argparse
import json
import os
from pathlib import Path

import pytest

from learner.experiments.serve_aware.experiment import run

pytestmark = pytest.mark.e2e

ROOT = Path(__file__).resolve().parents[2]
RT_CTRL = Path(os.environ.get("RT_CTRL", ROOT / "build" / "rt_ctrl"))


def test_tiny_comparison_writes_the_summary(tmp_path: Path) -> None:
    if os.environ.get("WAM_IN_NETNS") != "1":
        pytest.fail("run inside scripts/netns_run.sh (LCM multicast needs the test namespace)")
    args = argparse.Namespace(out=str(tmp_path), eval_seed=3, seeds=1, iterations=2, rollouts=10, algo="reps",
                              workers=2, eval_serves=6, checkpoint_every=1, checkpoint_serves=4, tasks="varied",
                              rt_ctrl=str(RT_CTRL), quiet=True)
    assert run(args) == 0
    s = json.loads((tmp_path / "summary.json").read_text())
    assert [(r["task"], r["policy"]) for r in s["rows"]] == [("varied", "fixed"), ("varied", "contextual")]
    for r in s["rows"]:
        assert set(r) >= {"task", "policy", "seeds", "return_rate", "return_rate_per_seed", "landing_x_sd",
                          "rollouts_to_95"}
        assert r["seeds"] == [1] and len(r["return_rate_per_seed"]) == 1 and 0.0 <= r["return_rate"] <= 1.0
        assert r["rollouts_to_95"] is None or r["rollouts_to_95"] in (10, 20)
    assert "| varied | contextual |" in (tmp_path / "summary.md").read_text()
    # a second call continues the stored runs (nothing retrained) and writes the same rows
    assert run(args) == 0
    assert json.loads((tmp_path / "summary.json").read_text())["rows"] == s["rows"]
