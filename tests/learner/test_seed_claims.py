"""The seed paper's section III claims, reproduced with the default experiment settings.

Nass, Belousov, Peters, "Entropic Risk Measure in Policy Search", IROS 2019. Each sweep
runs through `learner.experiments.seed_sweep.run_experiment` (the code path of `learner experiment`)
with the configs in config/experiments/, 5 seeds per γ, and the claims are checked on
the seed-averaged results (the `aggregate` of summary.json). Seeds are fixed, so the
test is deterministic; the claims were also checked on other seed sets (docs/experiments.md).
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from learner import cli
from learner.experiments import seed_sweep as experiment
from learner.experiments.seed_tasks import seed_experiment
from learner.tasks import TASKS

REPO = Path(__file__).resolve().parents[2]


def _sweep(name: str) -> dict[float, dict]:
    config = experiment.load_config(seed_experiment(name))
    task = TASKS[name].from_config(config)
    settings = experiment.settings_from_config(config, task.dim)
    assert len(settings.seeds) >= 5
    summary, _ = experiment.run_experiment(seed_experiment(name), settings, config)
    assert len(summary["rows"]) == len(settings.values) * len(settings.seeds)
    return {a["gamma"]: a for a in summary["aggregate"]}


@pytest.fixture(scope="module")
def portfolio() -> dict[float, dict]:
    return _sweep("portfolio")


@pytest.fixture(scope="module")
def toy() -> dict[float, dict]:
    return _sweep("toy-badminton")


def test_portfolio_larger_gamma_gives_lower_variance_and_lower_mean(portfolio: dict[float, dict]) -> None:
    """Seed: for γ1 > γ2 the γ1 policy prefers low-risk assets and earns less on average.

    Checked on γ ∈ {−big, 0, +big} and along the whole risk-averse side. Between two
    risk-seeking γ the order is not asserted: both optimise towards the same corner (the
    riskiest asset is also the best-paying one), they only differ in how close they get.
    """
    gammas = sorted(portfolio)
    lo, hi = gammas[0], gammas[-1]
    assert lo < 0.0 < hi and 0.0 in portfolio
    for key in ("mean_return", "std_return"):
        assert portfolio[lo][key] > portfolio[0.0][key] > portfolio[hi][key]
        averse = [portfolio[g][key] for g in gammas if g >= 0.0]
        assert np.all(np.diff(averse) < 0.0), (key, averse)
        for g in gammas:
            if g < 0.0:
                assert portfolio[g][key] > portfolio[0.0][key]
    # the extremes sit where theory puts them: the riskiest asset and near the safest one
    assert portfolio[lo]["weights"][-1] > 0.8
    assert portfolio[hi]["weights"][0] > 0.7


def test_toy_risk_averse_undershoots_with_smaller_speed(toy: dict[float, dict]) -> None:
    """Seed: risk-averse policies hit with smaller velocity and land short of x_des."""
    x_des = toy[0.0]["x_des"]
    averse = [g for g in toy if g > 0.0]
    assert averse
    for g in averse:
        assert toy[g]["mean_landing_x"] < x_des, g
        assert toy[g]["mean_speed"] < toy[0.0]["mean_speed"], g
    assert max(toy[g]["mean_landing_x"] for g in averse) < toy[0.0]["mean_landing_x"]


def test_toy_risk_seeking_overshoots_with_larger_speed(toy: dict[float, dict]) -> None:
    """Seed: risk-seeking policies favour higher velocities and overshoot the target.

    Every γ < 0 hits faster and lands longer than γ = 0. All but the most extreme land
    beyond x_des on average; the most extreme γ is the badly optimised one (next tests)
    and is only required to land beyond the risk-neutral shot, with the γ < 0 runs
    together overshooting.
    """
    x_des = toy[0.0]["x_des"]
    seeking = sorted(g for g in toy if g < 0.0)
    assert len(seeking) >= 2
    for g in seeking:
        assert toy[g]["mean_speed"] > toy[0.0]["mean_speed"], g
        assert toy[g]["mean_landing_x"] > toy[0.0]["mean_landing_x"], g
    for g in seeking[1:]:
        assert toy[g]["mean_landing_x"] > x_des, g
    assert np.mean([toy[g]["mean_landing_x"] for g in seeking]) > x_des
    assert min(toy[g]["mean_speed"] for g in seeking) > max(toy[g]["mean_speed"] for g in toy if g >= 0.0)


def test_toy_extreme_gammas_miss_the_target(toy: dict[float, dict]) -> None:
    """Seed: extreme γ of either sign fail to return the ball to the target.

    Measure: mean |x_des − x1| of the learned shot (20 000 evaluation launches per seed,
    averaged over seeds) is larger at the most negative and the most positive γ than at
    the moderate γ = 0, and at the largest γ also larger than at the smallest γ > 0.
    """
    gammas = sorted(toy)
    lo, hi = gammas[0], gammas[-1]
    err = {g: toy[g]["mean_abs_error"] for g in gammas}
    assert err[lo] > err[0.0]
    assert err[hi] > err[0.0]
    assert err[hi] > err[min(g for g in gammas if g > 0.0)]


def test_toy_large_negative_gamma_optimises_worse(toy: dict[float, dict]) -> None:
    """Seed: large negative γ hurts optimisation (objective (6) becomes delta-like).

    Measure: iterations to converge, i.e. the first iteration after which the smoothed
    learning curve J_γ(π_k) stays within 5 % of its total improvement of its final value
    (learner.experiments.seed_sweep.iterations_to_converge), averaged over seeds. At the most negative γ
    it is larger than at every moderate γ (|γ| ≤ 2) and at every less negative γ, and it
    uses most of the budget: the policy keeps jittering instead of settling.
    """
    gammas = sorted(toy)
    lo = gammas[0]
    conv = {g: toy[g]["iterations_to_converge"] for g in gammas}
    moderate = [g for g in gammas if abs(g) <= 2.0]
    assert moderate and lo < -2.0
    for g in moderate + [g for g in gammas if lo < g < 0.0]:
        assert conv[lo] > conv[g], (lo, g, conv)
    iterations = experiment.settings_from_config(experiment.load_config(seed_experiment("toy-badminton")), 2).iterations
    assert conv[lo] > 0.6 * iterations
    assert max(conv[g] for g in moderate if g <= 0.0) < 0.4 * iterations


def test_cli_smoke_writes_summary(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """`python -m learner.cli experiment ...` end to end with a tiny budget."""
    env = {**os.environ, "MPLBACKEND": "Agg"}
    out = tmp_path / "toy"
    proc = subprocess.run(
        [sys.executable, "-m", "learner.cli", "experiment", "toy-badminton", "--gammas=-2,0,2",
         "--seeds", "2", "--iterations", "4", "--rollouts", "50", "--out", str(out)],
        cwd=REPO, env=env, capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    summary = json.loads((out / "summary.json").read_text())
    assert summary["task"] == "toy-badminton" and summary["algo"] == "rsnpg"
    assert len(summary["rows"]) == 6
    for row in summary["rows"]:
        for key in ("gamma", "seed", "mean_landing_x", "x_des", "mean_speed", "mean_abs_error",
                    "iterations_to_converge"):
            assert key in row, key
    assert {r["gamma"] for r in summary["rows"]} == {-2.0, 0.0, 2.0}
    for name in ("summary.md", "landing.png", "speed.png", "learning_curves.png"):
        assert (out / name).stat().st_size > 0, name

    # the REPS path (ε sweep, γ_equiv reported) in-process through the same parser
    out = tmp_path / "pf"
    code = cli.main(["experiment", "portfolio", "--algo", "reps", "--epsilons", "0.5", "--seeds", "1",
                     "--iterations", "3", "--rollouts", "40", "--quiet", "--out", str(out)])
    assert code == 0
    summary = json.loads((out / "summary.json").read_text())
    assert summary["algo"] == "reps" and summary["sweep"] == "epsilon"
    row = summary["rows"][0]
    for key in ("gamma", "epsilon", "seed", "mean_return", "std_return", "weights"):
        assert key in row, key
    assert row["gamma"] < 0.0  # REPS is risk-seeking by construction (γ_equiv = −1/η)
    assert (out / "frontier.png").exists() and (out / "weights.png").exists()
    assert cli.main(["experiment", "portfolio", "--algo", "reps", "--gammas", "1", "--out", str(out)]) == 2
    assert "--epsilons" in capsys.readouterr().err
