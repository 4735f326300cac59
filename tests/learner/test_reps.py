"""Episodic REPS: the NLopt dual solve, its invariances, the M-step and the link γ = −1/η."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.optimize import minimize

from learner.algos import make, rspg
from learner.algos.reps import (ETA_BOUNDS, KL_ACTIVE_RTOL, dual, effective_sample_size, is_constant,
                                sample_kl, sample_weights, solve_dual)
from learner.policy import GaussianPolicy
from learner.risk.entropic import entropic_risk


def _returns(n: int, seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    return rng.normal(2.0, 1.5, n) - rng.exponential(1.0, n)  # skewed, like task returns


def test_analytic_dual_gradient_matches_finite_differences() -> None:
    r = _returns(50, 0)
    for eta in (0.05, 0.7, 3.0, 40.0):
        h = 1e-6 * eta
        fd = (dual(eta + h, r, 0.3)[0] - dual(eta - h, r, 0.3)[0]) / (2 * h)
        assert dual(eta, r, 0.3)[1] == pytest.approx(fd, rel=1e-6, abs=1e-8)


@pytest.mark.parametrize("n", [10, 100, 1000])
@pytest.mark.parametrize("epsilon", [0.05, 0.5, 1.0])
def test_dual_gradient_vanishes_at_the_optimum(n: int, epsilon: float) -> None:
    r = _returns(n, n)
    eta, info = solve_dual(r, epsilon)
    assert ETA_BOUNDS[0] < eta < ETA_BOUNDS[1]
    assert abs(dual(eta, r, epsilon)[1]) < 1e-6
    assert info["dual_grad"] == dual(eta, r, epsilon)[1]
    value = dual(eta, r, epsilon)[0]
    assert value <= dual(eta * 1.001, r, epsilon)[0] and value <= dual(eta / 1.001, r, epsilon)[0]
    # same minimiser as scipy's L-BFGS-B on the same function
    ref = minimize(lambda x: dual(x[0], r, epsilon)[0], [1.0], jac=lambda x: [dual(x[0], r, epsilon)[1]],
                   method="L-BFGS-B", bounds=[ETA_BOUNDS], options={"ftol": 1e-15, "gtol": 1e-12})
    assert eta == pytest.approx(ref.x[0], rel=1e-4)


@pytest.mark.parametrize("n", [100, 300, 1000])
@pytest.mark.parametrize("epsilon", [0.1, 0.5, 1.0])
def test_realised_kl_is_close_to_epsilon(n: int, epsilon: float) -> None:
    r = _returns(n, 7 * n)
    eta, _ = solve_dual(r, epsilon)
    kl = sample_kl(sample_weights(r, eta))
    assert 0.8 * epsilon <= kl <= 1.2 * epsilon


def test_shift_leaves_weights_and_eta_unchanged() -> None:
    r = _returns(200, 1)
    eta, _ = solve_dual(r, 0.5)
    for c in (-1e3, 7.0, 1e4):
        eta_c, _ = solve_dual(r + c, 0.5)
        assert eta_c == pytest.approx(eta, rel=1e-6)
        np.testing.assert_allclose(sample_weights(r + c, eta_c), sample_weights(r, eta), rtol=1e-5, atol=1e-12)


def test_eta_scales_with_the_returns() -> None:
    r = _returns(200, 2)
    eta, _ = solve_dual(r, 0.5)
    for c in (1e-3, 10.0, 1e3):
        eta_c, _ = solve_dual(c * r, 0.5)
        assert eta_c == pytest.approx(c * eta, rel=1e-6)
        np.testing.assert_allclose(sample_weights(c * r, eta_c), sample_weights(r, eta), rtol=1e-5, atol=1e-12)


def test_kl_bound_inactive_gives_the_lower_bound() -> None:
    r = _returns(5, 3)
    eta, info = solve_dual(r, 2.0)  # ε > log 5: no reweighting of 5 samples reaches it
    assert eta == ETA_BOUNDS[0] and info["at_lower_bound"] == 1.0
    assert sample_weights(r, eta).argmax() == r.argmax()


@pytest.mark.parametrize("value", [-2.5, 0.0, 1e6])
def test_equal_returns_do_not_move_the_policy_and_eta_is_undefined(value: float) -> None:
    policy = GaussianPolicy(np.zeros(2), std=np.ones(2))
    thetas = policy.sample(30, np.random.default_rng(4))
    new, info = make("reps").update(policy, thetas, np.full(30, value))
    np.testing.assert_array_equal(new.mean, policy.mean)
    np.testing.assert_array_equal(new.cov, policy.cov)
    assert info["kl"] == 0.0 and info["no_information"] == 1.0 and info["constant_returns"] == 1.0
    assert info["eta"] is None and info["gamma_equiv"] is None and info["eta_defined"] == 0.0
    assert info["kl_active"] == 0.0 and info["ess"] == 30.0


def test_returns_equal_within_rounding_count_as_ties() -> None:
    policy = GaussianPolicy(np.zeros(2), std=np.ones(2))
    thetas = policy.sample(30, np.random.default_rng(4))
    r = np.full(30, 0.7) + np.random.default_rng(1).uniform(-1, 1, 30) * 1e-16  # rounding only
    new, info = make("reps").update(policy, thetas, r)
    assert info["no_information"] == 1.0 and info["gamma_equiv"] is None
    np.testing.assert_array_equal(new.mean, policy.mean)
    assert not is_constant(np.array([0.7, 0.7 + 1e-9]))  # a real difference is information


@pytest.mark.parametrize("epsilon", [0.05, 0.5, 1.0])
def test_kl_bound_binds_on_distinct_returns(epsilon: float) -> None:
    policy = GaussianPolicy(np.zeros(3), std=np.ones(3))
    thetas = policy.sample(30, np.random.default_rng(9))
    r = -np.sum((thetas - 1.0) ** 2, axis=1)  # 30 distinct returns; ε < log 30
    new, info = make("reps", epsilon=epsilon).update(policy, thetas, r)
    assert info["kl_active"] == 1.0 and info["eta_defined"] == 1.0 and info["at_eta_floor"] == 0.0
    assert abs(info["kl_samples"] - epsilon) <= KL_ACTIVE_RTOL * epsilon
    assert ETA_BOUNDS[0] < info["eta"] < ETA_BOUNDS[1] and info["gamma_equiv"] == -1.0 / info["eta"]
    p = sample_weights(r, info["eta"])
    assert info["ess"] == pytest.approx(1.0 / np.sum(p * p), rel=1e-12)
    assert 1.0 < info["ess"] < 30.0
    assert info["no_information"] == 0.0 and info["kl"] > 0.0


def test_unreachable_bound_is_reported_inactive_with_eta_undefined() -> None:
    # 20 of 30 samples tie at the best return: no reweighting can spend ε = 0.5 > log(30/20)
    policy = GaussianPolicy(np.zeros(2), std=np.ones(2))
    thetas = policy.sample(30, np.random.default_rng(3))
    r = np.where(np.arange(30) < 20, 1.0, 0.0)
    new, info = make("reps", epsilon=0.5).update(policy, thetas, r)
    assert info["kl_active"] == 0.0 and info["at_eta_floor"] == 1.0
    assert info["eta"] is None and info["gamma_equiv"] is None
    assert info["kl_samples"] == pytest.approx(np.log(30 / 20), rel=1e-9) and info["kl_samples"] < 0.5
    assert info["ess"] == pytest.approx(20.0)
    np.testing.assert_allclose(new.mean, thetas[:20].mean(axis=0), rtol=1e-9)  # the elite average


def test_effective_sample_size() -> None:
    assert effective_sample_size(np.ones(7)) == pytest.approx(7.0)
    assert effective_sample_size(np.array([0.0, 3.0, 0.0])) == pytest.approx(1.0)
    assert effective_sample_size(np.array([1.0, 1.0, 2.0])) == pytest.approx(16.0 / 6.0)


@pytest.mark.parametrize("diagonal", [True, False], ids=["diag", "full"])
def test_weighted_ml_update_and_diagnostics(diagonal: bool) -> None:
    rng = np.random.default_rng(5)
    policy = (GaussianPolicy(np.zeros(3), std=np.ones(3)) if diagonal
              else GaussianPolicy(np.zeros(3), np.eye(3) + 0.3))
    thetas = policy.sample(150, rng)
    r = -np.sum((thetas - 1.0) ** 2, axis=1)
    new, info = make("reps", epsilon=0.5).update(policy, thetas, r)
    eta = info["eta"]
    p = sample_weights(r, eta)
    mean = p @ thetas
    dev = thetas - mean
    cov = (dev.T * p) @ dev / (1 - p @ p)
    np.testing.assert_allclose(new.mean, mean, rtol=1e-12)
    np.testing.assert_allclose(new.cov, np.diag(np.diag(cov)) if diagonal else cov, rtol=1e-10)
    assert info["gamma_equiv"] == -1.0 / eta
    assert info["J_gamma"] == entropic_risk(r, -1.0 / eta)
    assert info["J_gamma"] > info["mean_return"]  # γ < 0: REPS is risk-seeking
    assert info["kl_samples"] == pytest.approx(0.5, rel=1e-5)
    assert info["kl"] == pytest.approx(new.kl(policy))


def test_wmap_bounds_the_gaussian_kl_with_few_samples() -> None:
    rng = np.random.default_rng(6)
    d = 10
    policy = GaussianPolicy(np.zeros(d), np.eye(d))
    thetas = policy.sample(8, rng)
    r = -np.sum((thetas - 0.5) ** 2, axis=1)
    with pytest.raises(ValueError, match="kl_regularised"):
        make("reps", epsilon=0.5).update(policy, thetas, r)  # ML covariance is singular
    new, info = make("reps", epsilon=0.5, kl_regularised=True).update(policy, thetas, r)
    assert info["kl"] <= 0.5 * (1 + 1e-9)
    assert info["kl"] > 0.4  # the shrinkage is not more than needed
    assert info["eta_reg"] > 0.0
    # the mean still moves towards the better samples
    target = sample_weights(r, info["eta"]) @ thetas - policy.mean
    assert (new.mean - policy.mean) @ target > 0


@pytest.mark.parametrize("diagonal", [True, False], ids=["diag", "full"])
def test_small_epsilon_reps_step_points_along_rspg_with_gamma_minus_one_over_eta(diagonal: bool) -> None:
    rng = np.random.default_rng(8)
    d = 5
    if diagonal:
        policy = GaussianPolicy(np.zeros(d), std=np.linspace(0.5, 2.0, d))
    else:
        a = rng.standard_normal((d, d))
        policy = GaussianPolicy(np.zeros(d), a @ a.T / d + 0.5 * np.eye(d))
    thetas = policy.sample(2000, rng)
    r = -np.sum((thetas - 1.0) ** 2, axis=1) + rng.normal(0.0, 0.5, thetas.shape[0])

    def cosine(epsilon: float) -> float:
        new, info = make("reps", epsilon=epsilon).update(policy, thetas, r)
        reps_step = new.params() - policy.params()
        g = rspg.gradient(policy, thetas, r, info["gamma_equiv"])  # eq. 3, multiplicative baseline
        # mean part: exact identity Δμ_REPS = Σ ĝ_μ / η (the weighted mean is a natural step)
        np.testing.assert_allclose(reps_step[:d], policy.cov @ g[:d] / info["eta"], rtol=1e-9, atol=1e-12)
        nat = policy.natural_gradient(g)
        return float(reps_step @ nat / (np.linalg.norm(reps_step) * np.linalg.norm(nat)))

    small = cosine(0.02)
    assert small > 0.99
    assert small > cosine(0.5)  # the correspondence is a small-step one


@pytest.mark.parametrize("diagonal", [True, False], ids=["diag", "full"])
@pytest.mark.parametrize("rate", [0.2, 0.6])
def test_cov_rate_keeps_the_old_covariance_with_weight_one_minus_rate(diagonal: bool, rate: float) -> None:
    rng = np.random.default_rng(11)
    policy = (GaussianPolicy(np.zeros(3), std=np.array([1.0, 0.5, 2.0])) if diagonal
              else GaussianPolicy(np.zeros(3), np.eye(3) + 0.3))
    thetas = policy.sample(150, rng)
    r = -np.sum((thetas - 1.0) ** 2, axis=1)
    full, info_full = make("reps", epsilon=0.5).update(policy, thetas, r)
    new, info = make("reps", epsilon=0.5, cov_rate=rate).update(policy, thetas, r)
    # the E-step (dual, weights, KL bound) and the mean are those of plain REPS
    assert info["eta"] == info_full["eta"] and info["kl_active"] == 1.0
    np.testing.assert_allclose(new.mean, full.mean, rtol=1e-12)
    np.testing.assert_allclose(new.cov, rate * full.cov + (1 - rate) * policy.cov, rtol=1e-10)
    # the step in covariance is smaller, so is the Gaussian KL of the update
    assert new.kl(policy) < full.kl(policy)


def test_cov_rate_slows_the_collapse_of_the_exploration() -> None:
    # a few dozen weighted ML steps with N near dim θ shrink the std geometrically; rate 0.2 does not
    rng = np.random.default_rng(2)
    d = 20

    def run(**kw: object) -> float:
        policy = GaussianPolicy(np.zeros(d), std=np.ones(d))
        algo = make("reps", epsilon=0.5, kl_regularised=True, **kw)
        for _ in range(15):
            thetas = policy.sample(30, rng)
            policy, info = algo.update(policy, thetas, -np.sum((thetas - 3.0) ** 2, axis=1))
            assert info["kl_active"] == 1.0
        return float(np.mean(policy.std))

    assert run(cov_rate=0.2) > 1.5 * run()


def test_cov_about_old_mean_grows_the_variance_along_the_step() -> None:
    rng = np.random.default_rng(4)
    policy = GaussianPolicy(np.zeros(2), std=np.ones(2))
    thetas = policy.sample(200, rng)
    r = 5.0 * thetas[:, 0]  # pays along dimension 0 only
    centred, _ = make("reps", epsilon=1.0).update(policy, thetas, r)
    old, info = make("reps", epsilon=1.0, cov_about_old_mean=True).update(policy, thetas, r)
    p = sample_weights(r, info["eta"])
    np.testing.assert_allclose(old.mean, centred.mean, rtol=1e-12)
    np.testing.assert_allclose(old.std**2, p @ (thetas - policy.mean) ** 2, rtol=1e-10)
    assert old.std[0] > centred.std[0] and old.std[0] > 0.95  # the paying direction keeps its reach
    assert old.std[1] == pytest.approx(centred.std[1], rel=0.1)  # the other one barely changes


@pytest.mark.parametrize("bad", [0.0, -0.1, 1.5, float("nan")])
def test_cov_rate_outside_0_1_is_refused(bad: float) -> None:
    with pytest.raises(ValueError, match=r"cov_rate = .*must be in \(0, 1\]"):
        make("reps", cov_rate=bad)
    with pytest.raises(ValueError, match="cov_about_old_mean"):
        make("reps", cov_about_old_mean="yes")
