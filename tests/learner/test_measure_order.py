"""`learner experiment measure-order` on small constructed inputs with a known τ."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from learner.experiments import measure_order as mo

ROOT = Path(__file__).resolve().parents[2]


def toy_dir(d: Path, returns: np.ndarray, gammas: list[float]) -> Path:
    d.mkdir(parents=True)
    (d / "summary.json").write_text(json.dumps({"task": "toy-badminton", "rows": []}))
    np.savez_compressed(d / "eval_returns.npz", returns=np.asarray(returns, float),
                        gamma=np.asarray(gammas, float), seed=np.zeros(len(gammas), int))
    return d


def wam_dir(d: Path, returns: list[list[float | None]], gammas: list[float]) -> Path:
    d.mkdir(parents=True)
    rows = [{"gamma": g, "seeds": [1], "per_seed": [{"seed": 1, "returns": r}]} for g, r in zip(gammas, returns)]
    (d / "summary.json").write_text(json.dumps({"experiment": "wam-risk", "rows": rows}))
    return d


def run_cli(*argv: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "learner.cli", "experiment", "measure-order", *argv],
                          cwd=ROOT, capture_output=True, text=True, timeout=120)


def test_kendall_tau_known_values() -> None:
    assert mo.kendall_tau([1, 2, 3, 4], [10, 20, 30, 40]) == pytest.approx(1.0)
    assert mo.kendall_tau([1, 2, 3, 4], [4, 3, 2, 1]) == pytest.approx(-1.0)
    # one swapped pair of 6: (5 − 1)/6
    assert mo.kendall_tau([1, 2, 3, 4], [2, 1, 3, 4]) == pytest.approx(4 / 6)
    assert np.isnan(mo.kendall_tau([1, 2, 3], [5, 5, 5]))
    from scipy.stats import kendalltau  # τ_b with ties, as scipy defines it
    rng = np.random.default_rng(0)
    a, b = rng.integers(0, 4, 12), rng.integers(0, 4, 12)
    assert mo.kendall_tau(a, b) == pytest.approx(kendalltau(a, b).statistic)


def test_shifted_returns_every_measure_agrees(tmp_path: Path) -> None:
    # the same shape shifted up: every measure (translation-equivariant, monotone) orders them alike
    base = np.random.default_rng(1).normal(size=400)
    d = toy_dir(tmp_path / "toy", np.stack([base + c for c in (0.0, 0.3, 0.1, 0.7)]), [0, 1, 2, 3])
    s = mo.order_summary(mo.load_policies([d]), mo.measures([-1, 1], [0.1, 0.25], [0.5, 1]))
    assert s["n_policies"] == 4
    assert np.allclose(np.array(s["tau"]), 1.0)
    assert s["ranks"]["mean"] == [4, 2, 3, 1]


def test_cvar_and_mean_disagree(tmp_path: Path) -> None:
    # policy A: higher mean, a heavy lower tail; policy B: lower mean, no tail; C between, narrow
    a = np.r_[np.full(90, 1.0), np.full(10, -5.0)]   # mean 0.4, CVaR_0.1 −5
    b = np.full(100, 0.0)                            # mean 0,   CVaR_0.1 0
    c = np.r_[np.full(95, 0.5), np.full(5, -2.0)]    # mean 0.375, CVaR_0.1 (5·−2 + 5·0.5)/10 = −0.75
    d = wam_dir(tmp_path / "wam", [list(a), list(b), list(c)], [-1.0, 1.0, 0.0])
    s = mo.order_summary(mo.load_policies([d]), mo.measures([], [0.1], []))
    names = s["measures"]
    tau = dict(zip(names, s["tau"][names.index("mean")]))
    assert s["ranks"]["mean"] == [1, 3, 2]
    assert s["ranks"]["CVaR_0.1"] == [3, 1, 2]
    assert tau["CVaR_0.1"] == pytest.approx(-1.0)
    assert s["tau_min"] == pytest.approx(-1.0)
    assert s["mean_rank_by_training_gamma"]["CVaR_0.1"] == {"-1": 3.0, "+0": 2.0, "+1": 1.0}


def test_failed_serves_left_out_and_counted(tmp_path: Path) -> None:
    d = wam_dir(tmp_path / "wam", [[1.0, None, 2.0], [0.0, 0.5, 0.2]], [0.0, 3.0])
    s = mo.order_summary(mo.load_policies([d]), mo.measures([], [0.5], []))
    assert s["policies"][0]["n_failed"] == 1
    assert s["policies"][0]["scores"]["mean"] == pytest.approx(1.5)


def test_cli_writes_outputs(tmp_path: Path) -> None:
    base = np.linspace(-1, 0, 50)
    d = toy_dir(tmp_path / "toy", np.stack([base, base + 1, base * 2]), [0, 1, 2])
    out = tmp_path / "order"
    r = run_cli("--from", str(d), "--out", str(out))
    assert r.returncode == 0, r.stderr
    s = json.loads((out / "summary.json").read_text())
    assert s["n_policies"] == 3 and len(s["tau"]) == len(s["measures"])
    assert (out / "summary.md").is_file() and (out / "tau.png").is_file()


def test_cli_errors(tmp_path: Path) -> None:
    d = toy_dir(tmp_path / "toy", np.ones((2, 5)) * [[1], [2]], [0, 1])
    for argv, fragment in ((["--alphas", "1.5"], "--alphas 1.5"), (["--lambdas=-1"], "--lambdas -1")):
        r = run_cli("--from", str(d), "--out", str(tmp_path / "o"), *argv)
        assert r.returncode == 2 and fragment in r.stderr and "Traceback" not in r.stderr, r.stderr
    r = run_cli("--from", str(tmp_path), "--out", str(tmp_path / "o"))
    assert r.returncode == 2 and "summary.json" in r.stderr, r.stderr
    no_returns = tmp_path / "old"
    no_returns.mkdir()
    (no_returns / "summary.json").write_text(json.dumps(
        {"experiment": "wam-risk", "rows": [{"gamma": 0, "per_seed": [{"seed": 1}]}]}))
    r = run_cli("--from", str(no_returns), "--out", str(tmp_path / "o"))
    assert r.returncode == 2 and "no per-serve returns" in r.stderr, r.stderr
    one = toy_dir(tmp_path / "one", np.ones((1, 5)), [0])
    r = run_cli("--from", str(one), "--out", str(tmp_path / "o"))
    assert r.returncode == 2 and "at least 2" in r.stderr, r.stderr
