"""The sweep aggregate: per grid point mean, sd (ddof = 1) and per-seed values; curves with
bands; `learner compare` draws the same for runs made separately."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np

from learner.sweep.aggregate import aggregate, write_aggregate

ROOT = Path(__file__).resolve().parents[2]


def run(gamma: float, seed: int, final: float, curve: list[float]) -> dict:
    return {"id": f"g{gamma}s{seed}", "settings": {"algo": "rsnpg", "gamma": gamma, "seed": seed},
            "metrics": {"curves": {"J_gamma": curve, "return_rate": [c / 10 for c in curve]},
                        "rollouts_per_iteration": 10, "final": {"J_gamma": final, "return_rate": final / 10,
                                                                "landing_x": None if seed == 2 else 3.0 + seed},
                        "gamma": gamma}}


def test_rows_hold_mean_sd_and_per_seed_values() -> None:
    runs = [run(g, s, f, [f - 1, f]) for g, vals in ((-1.0, (1.0, 2.0, 4.0)), (1.0, (5.0, 5.0, 5.0)))
            for s, f in zip((0, 1, 2), vals)]
    rows = aggregate(runs, ["gamma", "seed"])
    assert [r["point"]["gamma"] for r in rows] == [-1.0, 1.0]
    r = rows[0]
    assert r["n"] == 3 and r["seeds"] == [0, 1, 2]
    assert r["J_gamma"]["per_seed"] == [1.0, 2.0, 4.0]
    assert np.isclose(r["J_gamma"]["mean"], 7 / 3) and np.isclose(r["J_gamma"]["sd"], np.std([1, 2, 4], ddof=1))
    assert r["landing_x"]["per_seed"] == [3.0, 4.0, None] and r["landing_x"]["mean"] == 3.5  # missing: left out
    assert rows[1]["J_gamma"]["sd"] == 0.0
    assert np.allclose(r["curves"]["J_gamma"]["mean"], [4 / 3, 7 / 3])


def test_write_aggregate_writes_json_markdown_and_both_figures(tmp_path: Path) -> None:
    runs = [run(g, s, g + s, [0.0, g + s]) for g in (-2.0, 0.0, 2.0) for s in (0, 1)]
    doc = write_aggregate(runs, ["gamma", "seed"], tmp_path, "toy-badminton")
    assert set(doc["figures"]) == {"learning_curves", "final_vs_gamma"}
    for f in doc["figures"].values():
        assert Path(f["png"]).stat().st_size > 0 and Path(f["pdf"]).stat().st_size > 0
    assert "2 seeds per point" in doc["caption"] and "N = 10" in doc["caption"]
    md = (tmp_path / "sweep.md").read_text()
    assert "γ = -2" in md and md.count("\n| ") == 4  # header + 3 grid points
    assert json.loads((tmp_path / "sweep.json").read_text())["rows"][0]["n"] == 2


def test_compare_groups_separate_experiment_runs_by_their_settings(tmp_path: Path) -> None:
    for seed in (0, 1):
        r = subprocess.run([sys.executable, "-m", "learner", "experiment", "toy-badminton", "--gammas=-2,2",
                            "--seeds", "1", "--first-seed", str(seed), "--iterations", "3", "--rollouts", "40",
                            "--out", str(tmp_path / f"run{seed}"), "--no-plots", "--quiet"],
                           cwd=ROOT, capture_output=True, text=True, timeout=300)
        assert r.returncode == 0, r.stderr
    r = subprocess.run([sys.executable, "-m", "learner", "compare", str(tmp_path / "run0"), str(tmp_path / "run1"),
                        "--out", str(tmp_path / "cmp")], cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    doc = json.loads((tmp_path / "cmp" / "sweep.json").read_text())
    assert [row["point"]["gamma"] for row in doc["rows"]] == [-2.0, 2.0]
    assert all(row["n"] == 2 and sorted(row["seeds"]) == [0, 1] for row in doc["rows"])
    assert (tmp_path / "cmp" / "final_vs_gamma.pdf").is_file()
    bad = subprocess.run([sys.executable, "-m", "learner", "compare", str(tmp_path / "nothing"), "--out",
                          str(tmp_path / "c2")], cwd=ROOT, capture_output=True, text=True, timeout=120)
    assert bad.returncode == 2 and "neither a sweep folder" in bad.stderr
