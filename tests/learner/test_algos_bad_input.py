"""Bad input raises ValueError naming the problem; nothing is clipped or mutated."""

from __future__ import annotations

import numpy as np
import pytest

import learner.algos.reps as reps_module
from learner.algos import ALGORITHMS, DualSolveError, PolicyUpdater, make
from learner.algos.reps import solve_dual
from learner.policy import GaussianPolicy
from learner.risk.entropic import entropic_risk, entropic_weights, log_partition

NAMES = sorted(ALGORITHMS)


def _batch(n: int = 30, d: int = 3, seed: int = 0, diagonal: bool = True):
    rng = np.random.default_rng(seed)
    policy = (GaussianPolicy(np.zeros(d), std=np.ones(d)) if diagonal
              else GaussianPolicy(np.zeros(d), np.eye(d) + 0.2))
    thetas = policy.sample(n, rng)
    returns = -np.sum((thetas - 1.0) ** 2, axis=1)
    return policy, thetas, returns


def test_registry_names_and_make() -> None:
    assert set(ALGORITHMS) == {"rspg", "rsnpg", "rsppo", "reps", "vpg", "cmaes"}
    for name in NAMES:
        upd = make(name)
        assert isinstance(upd, PolicyUpdater) and upd.name == name
        assert ALGORITHMS[name].__doc__ and len(ALGORITHMS[name].__doc__) > 100
    with pytest.raises(ValueError, match="unknown algorithm"):
        make("sac")
    with pytest.raises(ValueError, match="bad parameters for rspg"):
        make("rspg", temperature=1.0)
    for name, kw in [("rspg", {"learning_rate": -1.0}), ("rsnpg", {"kl_bound": 0.0}),
                     ("reps", {"epsilon": float("nan")}), ("rsppo", {"epochs": 0}),
                     ("rspg", {"gamma": float("inf")}), ("cmaes", {"sigma0": 0.0})]:
        with pytest.raises(ValueError):
            make(name, **kw)


@pytest.mark.parametrize("name", NAMES)
@pytest.mark.parametrize("case", ["nan", "inf", "empty", "count", "dim", "1d"])
def test_updaters_reject_bad_batches(name: str, case: str) -> None:
    policy, thetas, returns = _batch()
    match = {"nan": "NaN or infinite", "inf": "NaN or infinite", "empty": "empty",
             "count": "30 samples but returns has 29", "dim": "dimension 4 but the policy has dim 3",
             "1d": "must be 2-D"}[case]
    if case == "nan":
        returns[3] = np.nan
    elif case == "inf":
        returns[0] = -np.inf
    elif case == "empty":
        thetas, returns = thetas[:0], returns[:0]
    elif case == "count":
        returns = returns[:-1]
    elif case == "dim":
        thetas = np.hstack([thetas, thetas[:, :1]])
    elif case == "1d":
        thetas = thetas[0]
    with pytest.raises(ValueError, match=match):
        make(name).update(policy, thetas, returns)


def test_nan_in_thetas_is_rejected() -> None:
    policy, thetas, returns = _batch()
    thetas[2, 1] = np.nan
    with pytest.raises(ValueError, match="thetas contains NaN"):
        make("rspg").update(policy, thetas, returns)


@pytest.mark.parametrize("kwargs, match", [
    ({"mean": [0.0, np.nan], "std": [1.0, 1.0]}, "mean contains NaN"),
    ({"mean": [0.0, 0.0], "std": [1.0, 0.0]}, "std must be > 0"),
    ({"mean": [0.0, 0.0], "std": [1.0, -2.0]}, "std must be > 0"),
    ({"mean": [0.0, 0.0], "std": [1.0]}, "std must have shape"),
    ({"mean": [0.0, 0.0], "std": [1.0, np.inf]}, "std contains NaN or infinite"),
    ({"mean": [0.0, 0.0], "cov": [[1.0, 0.5], [0.4, 1.0]]}, "cov is not symmetric"),
    ({"mean": [0.0, 0.0], "cov": [[1.0, 2.0], [2.0, 1.0]]}, "cov is not positive definite"),
    ({"mean": [0.0, 0.0], "cov": [[1.0, 1.0], [1.0, 1.0]]}, "cov is not positive definite"),
    ({"mean": [0.0, 0.0], "cov": np.eye(3)}, "cov must have shape"),
    ({"mean": [0.0, 0.0], "cov": np.eye(2), "std": [1.0, 1.0]}, "exactly one of cov"),
    ({"mean": [0.0, 0.0]}, "exactly one of cov"),
    ({"mean": [], "std": []}, "mean is empty"),
])
def test_policy_constructor_validates(kwargs: dict, match: str) -> None:
    mean = kwargs.pop("mean")
    with pytest.raises(ValueError, match=match):
        GaussianPolicy(np.asarray(mean, dtype=float), **kwargs)


def test_policy_methods_validate() -> None:
    policy = GaussianPolicy(np.zeros(2), std=np.ones(2))
    with pytest.raises(ValueError, match="std must be > 0"):
        policy.with_params(np.array([0.0, 0.0, 1.0, -1.0]))
    with pytest.raises(ValueError, match="params must have 4 entries"):
        policy.with_params(np.zeros(3))
    with pytest.raises(ValueError, match="dimension 3 but the policy has dim 2"):
        policy.log_pdf(np.zeros((4, 3)))
    with pytest.raises(ValueError, match="positive integer"):
        policy.sample(0, np.random.default_rng(0))
    with pytest.raises(ValueError, match="dimension mismatch"):
        policy.kl(GaussianPolicy(np.zeros(3), std=np.ones(3)))


@pytest.mark.parametrize("fn", [entropic_risk, log_partition, entropic_weights])
def test_risk_functions_validate(fn) -> None:
    with pytest.raises(ValueError, match="NaN or infinite"):
        fn(np.array([1.0, np.nan]), 0.5)
    with pytest.raises(ValueError, match="NaN or infinite"):
        fn(np.array([1.0, np.inf]), 0.0)
    with pytest.raises(ValueError, match="empty"):
        fn(np.array([]), 0.5)
    with pytest.raises(ValueError, match="1-D"):
        fn(np.ones((2, 2)), 0.5)
    with pytest.raises(ValueError, match="gamma must be finite"):
        fn(np.ones(3), np.nan)


def test_unsolvable_dual_raises() -> None:
    r = np.random.default_rng(1).normal(0.0, 1.0, 100)
    with pytest.raises(ValueError, match="epsilon must be a finite number > 0"):
        solve_dual(r, 0.0)
    with pytest.raises(DualSolveError, match="above η"):
        solve_dual(1e12 * r, 0.5)  # optimum η ≈ 7e11 lies outside [1e-8, 1e8]
    with pytest.raises(ValueError, match="unknown NLopt algorithm"):
        solve_dual(r, 0.5, algorithm="LD_NOPE")
    assert issubclass(DualSolveError, ValueError)


def test_nlopt_failure_is_reported(monkeypatch: pytest.MonkeyPatch) -> None:
    class Broken:
        def __init__(self, *args) -> None:
            pass

        def __getattr__(self, name: str):
            if name == "optimize":
                def fail(x0):
                    raise RuntimeError("nlopt failure")
                return fail
            return lambda *args: None

    monkeypatch.setattr(reps_module.nlopt, "opt", Broken)
    r = np.random.default_rng(2).normal(0.0, 1.0, 50)
    with pytest.raises(DualSolveError, match="no finite η"):
        solve_dual(r, 0.5)
    policy, thetas, returns = _batch()
    with pytest.raises(DualSolveError):
        make("reps").update(policy, thetas, returns)


def test_reps_and_cmaes_need_enough_samples() -> None:
    policy, thetas, returns = _batch(n=1)
    with pytest.raises(ValueError, match="at least 2 samples"):
        make("reps").update(policy, thetas, returns)
    with pytest.raises(ValueError, match="at least 4 samples"):
        make("cmaes").update(policy, thetas, returns)


@pytest.mark.parametrize("name", NAMES)
@pytest.mark.parametrize("diagonal", [True, False], ids=["diag", "full"])
def test_update_does_not_mutate_and_reports_diagnostics(name: str, diagonal: bool) -> None:
    policy, thetas, returns = _batch(diagonal=diagonal)
    t0, r0, p0 = thetas.copy(), returns.copy(), policy.params()
    state = np.random.get_state()[1].copy()
    new, info = make(name).update(policy, thetas, returns)
    np.testing.assert_array_equal(thetas, t0)
    np.testing.assert_array_equal(returns, r0)
    np.testing.assert_array_equal(policy.params(), p0)
    np.testing.assert_array_equal(np.random.get_state()[1], state)  # global RNG untouched
    assert isinstance(new, GaussianPolicy) and new.diagonal == policy.diagonal and new is not policy
    for key in ("J_gamma", "mean_return", "kl"):
        assert key in info
    assert all(isinstance(v, float) and np.isfinite(v) for v in info.values())
    assert info["kl"] == pytest.approx(new.kl(policy))
    if name == "reps":
        assert {"eta", "gamma_equiv", "kl_samples"} <= set(info)
    elif name != "cmaes":
        assert "grad_norm" in info


@pytest.mark.parametrize("name", NAMES)
def test_every_updater_improves_a_quadratic(name: str) -> None:
    rng = np.random.default_rng(3)
    policy = GaussianPolicy(np.zeros(2), std=np.ones(2))
    upd = make(name)
    first = None
    for _ in range(30):
        thetas = policy.sample(40, rng)
        r = 5.0 - np.sum((thetas - 1.5) ** 2, axis=1)
        policy, info = upd.update(policy, thetas, r)
        first = info["mean_return"] if first is None else first
    assert np.sum((policy.mean - 1.5) ** 2) < 0.5 * np.sum(1.5**2 * np.ones(2))
    assert info["mean_return"] > first
