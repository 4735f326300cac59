"""GaussianPolicy: densities, score functions, Fisher and KL against independent estimates."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.stats import multivariate_normal

from learner.policy import GaussianPolicy


def _full(seed: int = 0, d: int = 3) -> GaussianPolicy:
    rng = np.random.default_rng(seed)
    a = rng.standard_normal((d, d))
    return GaussianPolicy(rng.standard_normal(d), a @ a.T + 0.5 * np.eye(d))


def _diag(seed: int = 0, d: int = 3) -> GaussianPolicy:
    rng = np.random.default_rng(seed)
    return GaussianPolicy(rng.standard_normal(d), std=rng.uniform(0.3, 2.0, d))


POLICIES = [pytest.param(_diag, id="diag"), pytest.param(_full, id="full")]


@pytest.mark.parametrize("make", POLICIES)
def test_log_pdf_matches_scipy(make) -> None:
    pol = make()
    thetas = pol.sample(50, np.random.default_rng(1))
    ref = multivariate_normal(pol.mean, pol.cov).logpdf(thetas)
    np.testing.assert_allclose(pol.log_pdf(thetas), ref, rtol=1e-12, atol=1e-12)


@pytest.mark.parametrize("make", POLICIES)
def test_sampling_is_seeded_and_has_the_right_moments(make) -> None:
    pol = make()
    a = pol.sample(100_000, np.random.default_rng(7))
    b = pol.sample(100_000, np.random.default_rng(7))
    np.testing.assert_array_equal(a, b)
    # standard error of the sample mean is sqrt(diag Σ / n); allow 5 of them
    se = np.sqrt(np.diag(pol.cov) / a.shape[0])
    assert np.all(np.abs(a.mean(axis=0) - pol.mean) < 5 * se)
    np.testing.assert_allclose(np.cov(a.T), pol.cov, atol=0.05 * np.max(np.abs(pol.cov)))


@pytest.mark.parametrize("make", POLICIES)
def test_score_matches_numerical_derivative_of_log_pdf(make) -> None:
    pol = make()
    thetas = pol.sample(7, np.random.default_rng(2))
    omega = pol.params()
    h = 1e-6
    numeric = np.empty((thetas.shape[0], omega.size))
    for k in range(omega.size):
        step = np.zeros_like(omega)
        step[k] = h
        numeric[:, k] = (pol.with_params(omega + step).log_pdf(thetas)
                         - pol.with_params(omega - step).log_pdf(thetas)) / (2 * h)
    np.testing.assert_allclose(pol.score(thetas), numeric, rtol=1e-6, atol=1e-6)


@pytest.mark.parametrize("make", POLICIES)
def test_fisher_matches_empirical_score_outer_product(make) -> None:
    pol = make(3, d=2)
    n = 200_000
    s = pol.score(pol.sample(n, np.random.default_rng(3)))
    outer = s[:, :, None] * s[:, None, :]
    emp = outer.mean(axis=0)
    se = outer.std(axis=0) / np.sqrt(n)  # Monte Carlo standard error per entry
    assert np.all(np.abs(emp - pol.fisher()) <= 5 * se + 1e-12)
    # the score has zero mean under the policy
    assert np.all(np.abs(s.mean(axis=0)) <= 5 * s.std(axis=0) / np.sqrt(n))


@pytest.mark.parametrize("make", POLICIES)
def test_natural_gradient_solves_the_fisher_system(make) -> None:
    pol = make(4, d=4)
    g = np.random.default_rng(4).standard_normal(pol.n_params)
    np.testing.assert_allclose(pol.natural_gradient(g), np.linalg.solve(pol.fisher(), g),
                               rtol=1e-9, atol=1e-12)


@pytest.mark.parametrize("pair", [(_diag, _diag), (_full, _full), (_diag, _full), (_full, _diag)],
                         ids=["diag-diag", "full-full", "diag-full", "full-diag"])
def test_kl_matches_monte_carlo(pair) -> None:
    p, q = pair[0](5), pair[1](6)
    n = 400_000
    t = p.sample(n, np.random.default_rng(5))
    log_ratio = p.log_pdf(t) - q.log_pdf(t)
    se = log_ratio.std() / np.sqrt(n)
    assert abs(p.kl(q) - log_ratio.mean()) < 5 * se
    assert p.kl(p) == pytest.approx(0.0, abs=1e-12)
    assert p.kl(q) > 0.0


def test_diagonal_and_full_forms_of_one_distribution_agree() -> None:
    d = _diag(8)
    f = GaussianPolicy(d.mean, np.diag(d.std**2))
    t = d.sample(20, np.random.default_rng(8))
    np.testing.assert_allclose(d.log_pdf(t), f.log_pdf(t), rtol=1e-12)
    np.testing.assert_array_equal(d.sample(5, np.random.default_rng(9)),
                                  f.sample(5, np.random.default_rng(9)))
    other = _full(9)
    assert d.kl(other) == pytest.approx(f.kl(other), rel=1e-12)
    assert d.diagonal and not f.diagonal


@pytest.mark.parametrize("make", POLICIES)
def test_params_round_trip_and_immutability(make) -> None:
    pol = make()
    omega = pol.params()
    again = pol.with_params(omega)
    np.testing.assert_allclose(again.cov, pol.cov, rtol=1e-13, atol=1e-14)
    np.testing.assert_array_equal(again.mean, pol.mean)
    omega[0] += 1.0  # params() is a copy
    assert pol.params()[0] != omega[0]
    with pytest.raises(ValueError):
        pol.mean[0] = 3.0  # read-only view
    c = pol.copy()
    assert c is not pol and np.array_equal(c.cov, pol.cov)
    assert pol.scale_index.size == pol.dim
    assert np.all(pol.params()[pol.scale_index] > 0)


def test_full_parameter_layout_is_cholesky_by_column() -> None:
    chol = np.array([[2.0, 0.0, 0.0], [0.5, 1.0, 0.0], [-0.3, 0.2, 0.7]])
    pol = GaussianPolicy(np.zeros(3), chol @ chol.T)
    np.testing.assert_allclose(pol.params()[3:], [2.0, 0.5, -0.3, 1.0, 0.2, 0.7], rtol=1e-12)
    np.testing.assert_allclose(pol.chol, chol, rtol=1e-12)
