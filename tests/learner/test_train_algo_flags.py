"""A setting the run's algorithm ignores is an error in `learner train` (γ for REPS, CMA-ES
and VPG; ε / kl_bound / sigma0 / --set for an algorithm without that parameter), and the
algorithm-parameter flags reach the run's settings."""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
from pathlib import Path

import pytest

from learner.wam.config.algo_flags import algo_overrides, check_algo_flags, parse_set
from learner.wam.config.settings import TrainSettings
from learner.wam.config.usage import UsageError
from learner.wam.train.resume import check_resume

ROOT = Path(__file__).resolve().parents[2]
RT_CTRL = ROOT / "build" / "rt_ctrl"
TABLE = {"algo": "reps", "gamma": 1.0, "iterations": 3, "rollouts": 10, "workers": 1, "eval_rollouts": 0,
         "eval_initial": 0, "seed": 1, "reject_penalty": 1.0, "reps": {"epsilon": 0.5, "kl_regularised": True},
         "rsnpg": {"kl_bound": 0.05}, "cmaes": {"sigma0": 1.0}}


def ns(**kw: object) -> argparse.Namespace:
    base = dict(algo=None, gamma=None, iterations=None, rollouts=None, workers=None, eval_rollouts=None,
                eval_initial=None, seed=None, epsilon=None, kl_bound=None, sigma0=None, set=None)
    base.update(kw)
    return argparse.Namespace(**base)


def run_train(*argv: str) -> subprocess.CompletedProcess:
    env = dict(os.environ, LCM_DEFAULT_URL="memq://")
    return subprocess.run([sys.executable, "-m", "learner.cli", "train", "--rt-ctrl", str(RT_CTRL), "--quiet", *argv],
                          cwd=ROOT, capture_output=True, text=True, timeout=60, env=env)


CASES = {
    "reps gamma": (["--algo", "reps", "--gamma", "5"], ["--gamma 5", "reps ignores γ", "epsilon"]),
    "config reps gamma": (["--gamma", "5"], ["--gamma 5", "reps ignores γ"]),  # algo from the config
    "cmaes gamma": (["--algo", "cmaes", "--gamma", "0.5"], ["--gamma 0.5", "cmaes ignores γ", "risk-neutral"]),
    "vpg gamma": (["--algo", "vpg", "--gamma", "1"], ["vpg ignores γ"]),
    "rsnpg epsilon": (["--algo", "rsnpg", "--epsilon", "0.3"], ["--epsilon 0.3", "rsnpg has no epsilon", "reps"]),
    "reps kl_bound": (["--algo", "reps", "--kl-bound", "0.1"], ["--kl-bound 0.1", "reps has no kl_bound", "rsnpg"]),
    "rspg sigma0": (["--algo", "rspg", "--sigma0", "2"], ["--sigma0 2", "rspg has no sigma0", "cmaes"]),
    "set other algo": (["--algo", "cmaes", "--set", "train.reps.epsilon=0.3"], ["train.reps.epsilon", "ignores [train.reps]"]),
    "set unknown key": (["--set", "train.reps.foo=1"], ["train.reps.foo=1", "no parameter 'foo'", "allowed: epsilon"]),
    "set unknown algo": (["--set", "train.nope.x=1"], ["unknown algorithm 'nope'"]),
    "set no value": (["--set", "train.reps.epsilon"], ["expected train.ALGO.KEY=VALUE"]),
    "set a flag key": (["--set", "train.iterations=3"], ["expected train.ALGO.KEY=VALUE", "--iterations"]),
    "epsilon negative": (["--algo", "reps", "--epsilon", "-1"], ["--epsilon -1", "> 0"]),
    "set bad value": (["--algo", "reps", "--set", "train.reps.epsilon=-1"], ["train.reps.epsilon=-1", "> 0"]),
}


@pytest.mark.parametrize("case", sorted(CASES))
def test_an_ignored_or_unknown_setting_is_an_error(case: str, tmp_path: Path) -> None:
    argv, want = CASES[case]
    r = run_train("--out", str(tmp_path / "run"), *argv)
    assert r.returncode == 2, (r.returncode, r.stderr)
    assert "Traceback" not in r.stderr
    lines = [x for x in r.stderr.splitlines() if x.strip()]
    assert len(lines) == 1, r.stderr
    for f in want:
        assert f in lines[0], (f, lines[0])
    assert not (tmp_path / "run").exists()  # refused before anything was created


def test_gamma_is_fine_where_the_algorithm_uses_it() -> None:
    for algo in ("rspg", "rsnpg", "rsppo"):
        check_algo_flags(ns(algo=algo, gamma=2.0), algo, TABLE)


def test_flags_and_set_reach_the_settings() -> None:
    s = TrainSettings.resolve(ns(algo="reps", epsilon=0.3, set=["train.reps.kl_regularised=false"]), TABLE)
    assert s.algo_params == {"epsilon": 0.3, "kl_regularised": False}
    s = TrainSettings.resolve(ns(algo="cmaes", sigma0=2.5), TABLE)
    assert s.algo_params == {"sigma0": 2.5}
    s = TrainSettings.resolve(ns(algo="rsnpg", set=["rsnpg.kl_bound=0.2"]), TABLE)
    assert s.algo_params == {"kl_bound": 0.2}
    assert parse_set(["train.reps.algorithm=LN_COBYLA"]) == {("reps", "algorithm"): "LN_COBYLA"}


def test_resume_refuses_a_changed_algorithm_parameter() -> None:
    stored = TrainSettings.resolve(ns(algo="reps"), TABLE).as_dict()
    with pytest.raises(UsageError, match="train.reps.epsilon = 0.3.*made with 0.5"):
        check_resume(stored, ns(epsilon=0.3), 1)
    assert check_resume(stored, ns(epsilon=0.5), 1)["algo_params"]["epsilon"] == 0.5
    assert algo_overrides(ns(epsilon=0.5), "reps") == {"epsilon": 0.5}
