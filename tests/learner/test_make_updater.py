"""One updater factory (learner.objective.make_updater) for the WAM run, its store check
and the seed experiments: γ reaches exactly the algorithms that weight by it."""

from __future__ import annotations

import inspect

import pytest

from learner import algos
from learner.experiments import seed_sweep as experiment
from learner.objective import GAMMA_ALGOS, RiskObjective, make_updater
from learner.wam.config.settings import TrainSettings


def test_gamma_algos_are_those_whose_updater_takes_gamma() -> None:
    takes = {n for n, cls in algos.ALGORITHMS.items() if "gamma" in inspect.signature(cls.__init__).parameters}
    assert takes == set(GAMMA_ALGOS)


@pytest.mark.parametrize("algo", sorted(algos.ALGORITHMS))
def test_each_algorithm_declares_its_constructor_parameters(algo: str) -> None:
    """The settings read `params` and `takes_gamma` (no inspect); they must say what the
    constructor takes."""
    cls = algos.ALGORITHMS[algo]
    sig = [n for n in inspect.signature(cls.__init__).parameters if n != "self"]
    assert cls.params == tuple(n for n in sig if n != "gamma")
    assert cls.takes_gamma == ("gamma" in sig)


def _settings(algo: str, gamma: float = 0.7, **params: object) -> TrainSettings:
    return TrainSettings(algo=algo, gamma=gamma, iterations=1, rollouts=8, workers=1, eval_rollouts=0,
                         eval_initial=0, seed=0, algo_params=dict(params), reject_penalty=1.0)


@pytest.mark.parametrize("algo", sorted(algos.ALGORITHMS))
def test_wam_settings_updater_gets_the_run_gamma_and_params(algo: str) -> None:
    u = _settings(algo).updater()
    assert isinstance(u, algos.ALGORITHMS[algo])
    if algo in GAMMA_ALGOS:
        assert u.gamma == 0.7
    assert type(u) is type(make_updater(algo, RiskObjective(0.7)))


def test_wam_settings_updater_passes_algo_params_and_names_bad_ones() -> None:
    assert _settings("reps", epsilon=0.25).updater().epsilon == 0.25
    with pytest.raises(ValueError, match="bad parameters for reps"):
        _settings("reps", nope=1).updater()
    with pytest.raises(ValueError, match="unknown algorithm 'ppo'"):
        _settings("ppo").updater()


def test_sweep_value_is_epsilon_for_reps_at_risk_over_joint() -> None:
    s = experiment.Settings(algo="reps", values=(0.3,), seeds=(0,), iterations=1, rollouts=4,
                            algo_params={"epsilon": 0.9})
    assert make_updater(s.algo, s.objective(0.3), s.updater_params(0.3)).epsilon == 0.3
    s = experiment.Settings(algo="rspg", values=(2.0,), seeds=(0,), iterations=1, rollouts=4)
    assert make_updater(s.algo, s.objective(2.0), s.updater_params(2.0)).gamma == 2.0
