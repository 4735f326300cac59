"""The J_γ figure of `learner sweep` and `learner compare`: the final evaluation's J_γ (of the
final mean policy's rollouts), not the last training batch's; where a run has no final
evaluation the last batch's, and the table says so."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from learner.risk.entropic import entropic_risk
from learner.sweep.aggregate import write_aggregate
from learner.sweep.tasks import final_j_gamma, sweep_tasks
from learner.wam.store.summary import OK, stats

ROOT = Path(__file__).resolve().parents[2]
GAMMA = 0.5


def _rows(rewards: list[float]) -> list[dict]:
    return [{"status": OK, "reward": r, "returned": r > 0, "hit": True, "impact_speed": 5.0} for r in rewards]


def _summary(final: bool) -> dict:
    """A `learner train` summary.json as `learner.wam.store.summary` writes it: the final
    evaluation's statistics come from `stats`, with the key it uses today."""
    batch = [0.1, 0.2, 0.05, 0.15]
    s = {"algo": "rsnpg", "algo_params": {}, "gamma": GAMMA, "seed": 4, "iterations": 2, "rollouts_per_iteration": 4,
         "return_rate_per_iteration": [0.5, 1.0], "J_gamma_per_iteration": [0.0, float(entropic_risk(np.array(batch), GAMMA))],
         "return_rate_final": None}
    if final:
        s["final_evaluation"] = stats(_rows([1.5, 1.9, 1.7, 1.8]), GAMMA, 1.0)
        s["return_rate_final"] = s["final_evaluation"]["return_rate"]
    return s


def test_the_final_evaluations_j_gamma_is_reported_not_the_last_batchs() -> None:
    s = _summary(final=True)
    want = float(entropic_risk(np.array([1.5, 1.9, 1.7, 1.8]), GAMMA))
    assert final_j_gamma(s) == (pytest.approx(want), "final_evaluation")
    assert final_j_gamma(s)[0] != pytest.approx(s["J_gamma_per_iteration"][-1])


def test_without_a_final_evaluation_the_last_batch_and_says_so() -> None:
    s = _summary(final=False)
    assert final_j_gamma(s) == (s["J_gamma_per_iteration"][-1], "last_batch")
    assert final_j_gamma({"J_gamma_per_iteration": []}) == (None, "last_batch")


def _run_folder(d: Path, final: bool) -> Path:
    d.mkdir(parents=True)
    (d / "summary.json").write_text(json.dumps(dict(_summary(final), task="wam-badminton")))
    return d


def test_sweep_md_and_json_carry_the_final_evaluations_figure(tmp_path: Path) -> None:
    task = sweep_tasks()["wam-badminton"]
    runs = []
    for seed, final in ((1, True), (2, False)):
        d = _run_folder(tmp_path / f"t{seed}", final)
        runs.append({"id": d.name, "settings": {"algo": "rsnpg", "gamma": GAMMA, "seed": seed},
                     "metrics": task.metrics(d, {})})
    doc = write_aggregate(runs, ["seed"], tmp_path / "agg", "wam-badminton")
    row = doc["rows"][0]
    assert row["J_gamma_from"] == ["final_evaluation", "last_batch"]
    fe = _summary(True)["final_evaluation"]["J_gamma_batch"]
    assert row["J_gamma"]["per_seed"] == [pytest.approx(fe), pytest.approx(_summary(False)["J_gamma_per_iteration"][-1])]
    md = (tmp_path / "agg" / "sweep.md").read_text()
    assert "(last batch: 1 of 2)" in md and "final evaluation" in md


def test_compare_reports_the_final_evaluations_j_gamma(tmp_path: Path) -> None:
    a = _run_folder(tmp_path / "a", True)
    r = subprocess.run([sys.executable, "-m", "learner", "compare", str(a), "--out", str(tmp_path / "cmp")],
                       cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    doc = json.loads((tmp_path / "cmp" / "sweep.json").read_text())
    fe = _summary(True)["final_evaluation"]["J_gamma_batch"]
    assert doc["rows"][0]["J_gamma"]["mean"] == pytest.approx(fe)
    assert doc["rows"][0]["J_gamma_from"] == ["final_evaluation"]
    assert "last batch" not in (tmp_path / "cmp" / "sweep.md").read_text()
