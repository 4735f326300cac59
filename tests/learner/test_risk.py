"""Entropic risk, log-partition baseline and weights (seed convention: γ > 0 risk-averse)."""

from __future__ import annotations

from decimal import Decimal, getcontext

import numpy as np
import pytest

from learner.risk.entropic import entropic_risk, entropic_weights, log_partition, transformed_returns


def _reference(returns: np.ndarray, gamma: float) -> float:
    """−(1/γ) log mean exp(−γR) in 60-digit decimal arithmetic."""
    getcontext().prec = 60
    g = Decimal(gamma)
    terms = [(-g * Decimal(float(r))).exp() for r in returns]
    m = sum(terms, Decimal(0)) / len(terms)
    return float(-m.ln() / g)


def test_zero_gamma_is_exactly_the_mean() -> None:
    r = np.random.default_rng(0).normal(3.0, 2.0, 101)
    assert entropic_risk(r, 0.0) == float(np.mean(r))
    np.testing.assert_array_equal(entropic_weights(r, 0.0), np.full(101, 1 / 101))


@pytest.mark.parametrize("gamma", [1e-12, -1e-12, 1e-8, -1e-8, 1e-4, -1e-4, 0.3, -0.3, 5.0, -5.0])
def test_matches_high_precision_reference_through_zero(gamma: float) -> None:
    r = np.random.default_rng(1).normal(10.0, 3.0, 200)
    # absolute error of a few ulps of the returns' magnitude is all double precision allows
    assert entropic_risk(r, gamma) == pytest.approx(_reference(r, gamma), abs=1e-13, rel=1e-13)


def test_small_gamma_keeps_the_variance_term() -> None:
    r = np.random.default_rng(2).normal(0.0, 1.0, 1000)
    gamma = 1e-7
    # the naive log(mean(exp(−γR))) form rounds this shift away; J − R̄ ≈ −γ Var/2
    shift = entropic_risk(r, gamma) - np.mean(r)
    assert shift == pytest.approx(-gamma * np.var(r) / 2, rel=1e-3)


@pytest.mark.parametrize("gamma", [-2.0, -0.5, 0.5, 2.0])
def test_gaussian_returns_give_mean_minus_gamma_var_over_two(gamma: float) -> None:
    mu, sigma, n = 1.0, 0.5, 20_000
    # Delta method: Ĵ = −(1/γ) log M̂ with M̂ = mean exp(−γR), so
    # Var Ĵ ≈ Var(e^{−γR}) / (n γ² M²) = (exp(γ²σ²) − 1)/(n γ²), bias ≈ (exp(γ²σ²) − 1)/(2nγ).
    v = np.expm1(gamma**2 * sigma**2)
    se = np.sqrt(v / (n * gamma**2))
    bias = v / (2 * n * gamma)
    exact = mu - gamma * sigma**2 / 2
    for seed in range(5):
        r = np.random.default_rng(seed).normal(mu, sigma, n)
        assert abs(entropic_risk(r, gamma) - exact - bias) < 4 * se


def test_monotone_non_increasing_in_gamma_with_the_right_limits() -> None:
    r = np.random.default_rng(3).uniform(-1.0, 2.0, 300)
    gammas = np.concatenate([-np.logspace(3, -12, 60), [0.0], np.logspace(-12, 3, 60)])
    j = np.array([entropic_risk(r, g) for g in gammas])
    assert np.all(np.diff(j) <= 1e-12)
    # γ → +∞ tends to min R (risk-averse), γ → −∞ to max R; |J − limit| ≤ log N / |γ|
    assert entropic_risk(r, 1e6) == pytest.approx(r.min(), abs=np.log(r.size) / 1e6 + 1e-12)
    assert entropic_risk(r, -1e6) == pytest.approx(r.max(), abs=np.log(r.size) / 1e6 + 1e-12)


def test_weights_are_the_softmax_of_minus_gamma_r_and_never_overflow() -> None:
    r = np.random.default_rng(4).normal(0.0, 1.0, 50)
    w = entropic_weights(r, 2.0)
    ref = np.exp(-2.0 * r) / np.sum(np.exp(-2.0 * r))
    np.testing.assert_allclose(w, ref, rtol=1e-12)
    big = entropic_weights(1e6 * r, -3.0)
    assert np.all(np.isfinite(big)) and big.sum() == pytest.approx(1.0)
    assert big.argmax() == r.argmax()  # risk-seeking weights favour the best sample
    np.testing.assert_allclose(entropic_weights(r + 1e3, 2.0), w, rtol=1e-10)
    assert np.isfinite(entropic_risk(1e6 * r, 50.0))


def test_log_partition_and_transformed_returns() -> None:
    r = np.random.default_rng(5).normal(2.0, 1.0, 40)
    gamma = 0.7
    psi = log_partition(r, gamma)
    assert psi == entropic_risk(r, gamma)
    literal = -np.exp(-gamma * (r - psi)) / gamma  # the braces of eq. 3
    np.testing.assert_allclose(transformed_returns(r, gamma), literal, rtol=1e-12)
    # exp(−γ(R_i − ψ)) = N w_i
    np.testing.assert_allclose(-gamma * literal, r.size * entropic_weights(r, gamma), rtol=1e-12)
    centred = transformed_returns(r, gamma, additive_baseline=True)
    np.testing.assert_allclose(centred, literal - literal.mean(), atol=1e-12)
    np.testing.assert_allclose(transformed_returns(r, 1e-9, additive_baseline=True),
                               r - r.mean(), atol=1e-8)
    np.testing.assert_allclose(transformed_returns(r, 0.0), r - r.mean(), atol=0)
