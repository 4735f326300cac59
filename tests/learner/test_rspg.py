"""The eq. 3 risk-sensitive gradient: γ → 0 limit, closed-form check, variance vs vanilla PG."""

from __future__ import annotations

import numpy as np
import pytest

from learner.algos import make
from learner.algos import rspg, vpg
from learner.policy import GaussianPolicy
from learner.risk.entropic import entropic_risk, entropic_weights

A = np.array([[0.8, 0.2], [0.2, 0.5]])
B = np.array([1.0, -0.5])


def quadratic_reward(thetas: np.ndarray, offset: float = 0.0) -> np.ndarray:
    """R(θ) = −θᵀAθ + bᵀθ + offset."""
    return -np.einsum("ni,ij,nj->n", thetas, A, thetas) + thetas @ B + offset


def closed_form_j(policy: GaussianPolicy, gamma: float) -> float:
    """J_γ for θ ~ N(μ, Σ) and quadratic R.

    With Q = γA, c = −γb, h = 2Qμ + c and P = Σ⁻¹ − 2Q ≻ 0:
    log E exp(−γR) = −½ log det(I − 2ΣQ) + ½ hᵀP⁻¹h + μᵀQμ + cᵀμ, and J = −(1/γ)·that.
    """
    mu, cov = policy.mean, policy.cov
    q = gamma * A
    c = -gamma * B
    h = 2 * q @ mu + c
    p = np.linalg.inv(cov) - 2 * q
    _, logdet = np.linalg.slogdet(np.eye(mu.size) - 2 * cov @ q)
    log_m = -0.5 * logdet + 0.5 * h @ np.linalg.solve(p, h) + mu @ q @ mu + c @ mu
    return float(-log_m / gamma)


def _policies() -> list[GaussianPolicy]:
    return [GaussianPolicy(np.array([0.3, -0.2]), std=np.array([0.5, 0.4])),
            GaussianPolicy(np.array([0.3, -0.2]), np.array([[0.25, 0.08], [0.08, 0.16]]))]


@pytest.mark.parametrize("policy", _policies(), ids=["diag", "full"])
@pytest.mark.parametrize("gamma", [1e-6, -1e-6])
def test_eq3_tends_to_mean_baseline_pg_eq4(policy: GaussianPolicy, gamma: float) -> None:
    rng = np.random.default_rng(10)
    thetas = policy.sample(64, rng)
    r = quadratic_reward(thetas, offset=3.0) + rng.normal(0.0, 0.3, 64)
    eq4 = policy.score(thetas).T @ (r - r.mean()) / r.size
    g = rspg.gradient(policy, thetas, r, gamma, additive_baseline=True)
    assert np.linalg.norm(g - eq4) / np.linalg.norm(eq4) < 1e-4
    np.testing.assert_array_equal(rspg.gradient(policy, thetas, r, 0.0), eq4)


@pytest.mark.parametrize("gamma", [0.7, -0.7])
def test_gradient_is_the_literal_eq3_estimator(gamma: float) -> None:
    policy = _policies()[1]
    rng = np.random.default_rng(11)
    thetas = policy.sample(40, rng)
    r = quadratic_reward(thetas)
    s = policy.score(thetas)
    psi = entropic_risk(r, gamma)
    braces = -np.exp(-gamma * (r - psi)) / gamma
    literal = s.T @ braces / r.size
    np.testing.assert_allclose(rspg.gradient(policy, thetas, r, gamma), literal, rtol=1e-10)
    # same thing as the self-normalised form −(1/γ) Σ w_i ∇log π(θ_i)
    np.testing.assert_allclose(literal, -(s.T @ entropic_weights(r, gamma)) / gamma, rtol=1e-10)
    centred = s.T @ (braces - braces.mean()) / r.size
    np.testing.assert_allclose(rspg.gradient(policy, thetas, r, gamma, additive_baseline=True),
                               centred, rtol=1e-10, atol=1e-14)


def test_closed_form_j_agrees_with_monte_carlo() -> None:
    policy = _policies()[1]
    r = quadratic_reward(policy.sample(400_000, np.random.default_rng(12)))
    for gamma in (0.5, -0.5):
        # delta-method standard error of the sample entropic risk
        e = np.exp(-gamma * (r - r.mean()))
        se = e.std() / (abs(gamma) * e.mean() * np.sqrt(r.size))
        assert abs(entropic_risk(r, gamma) - closed_form_j(policy, gamma)) < 5 * se


@pytest.mark.parametrize("policy", _policies(), ids=["diag", "full"])
@pytest.mark.parametrize("gamma", [0.5, -0.5])
def test_gradient_matches_finite_differences_of_closed_form(policy: GaussianPolicy, gamma: float) -> None:
    omega = policy.params()
    h = 1e-5
    fd = np.empty_like(omega)
    for k in range(omega.size):
        e = np.zeros_like(omega)
        e[k] = h
        fd[k] = (closed_form_j(policy.with_params(omega + e), gamma)
                 - closed_form_j(policy.with_params(omega - e), gamma)) / (2 * h)
    n = 200_000
    thetas = policy.sample(n, np.random.default_rng(13))
    r = quadratic_reward(thetas)
    g = rspg.gradient(policy, thetas, r, gamma, additive_baseline=True)
    # standard error of mean_i s_i A_i (A the centred transformed reward), per component;
    # the self-normalisation bias is O(1/n), far below it
    terms = policy.score(thetas) * (-np.expm1(-gamma * (r - entropic_risk(r, gamma))) / gamma)[:, None]
    se = terms.std(axis=0) / np.sqrt(n)
    assert np.all(np.abs(g - fd) < 5 * se), (g, fd, se)
    # and it is not the risk-neutral gradient: the γ-term is resolved at this sample size
    g0 = rspg.gradient(policy, thetas, r, 0.0)
    assert np.linalg.norm(g - g0) > 10 * np.linalg.norm(se)


def test_variance_is_lower_than_vanilla_pg() -> None:
    policy = _policies()[0]
    rng = np.random.default_rng(14)
    grads = {"vpg": [], "rspg": [], "rspg_additive": []}
    for _ in range(400):
        thetas = policy.sample(20, rng)
        r = quadratic_reward(thetas, offset=5.0) + rng.normal(0.0, 0.2, 20)
        grads["vpg"].append(vpg.gradient(policy, thetas, r))
        grads["rspg"].append(rspg.gradient(policy, thetas, r, 0.5))
        grads["rspg_additive"].append(rspg.gradient(policy, thetas, r, 0.5, additive_baseline=True))
    total = {k: float(np.sum(np.var(np.array(v), axis=0))) for k, v in grads.items()}
    assert total["rspg"] < 0.5 * total["vpg"]
    assert total["rspg_additive"] < total["rspg"]


def test_rspg_update_steps_along_the_gradient_and_reports() -> None:
    policy = _policies()[0]
    rng = np.random.default_rng(15)
    thetas = policy.sample(100, rng)
    r = quadratic_reward(thetas)
    upd = make("rspg", gamma=1.0, learning_rate=0.01)
    new, info = upd.update(policy, thetas, r)
    g = rspg.gradient(policy, thetas, r, 1.0, additive_baseline=True)
    np.testing.assert_allclose(new.params(), policy.params() + 0.01 * g, rtol=1e-12)
    assert info["J_gamma"] == entropic_risk(r, 1.0)
    assert info["grad_norm"] == pytest.approx(np.linalg.norm(g))
    assert info["kl"] == pytest.approx(new.kl(policy))
    mean_only, _ = make("rspg", gamma=1.0, update_std=False).update(policy, thetas, r)
    np.testing.assert_array_equal(mean_only.std, policy.std)


def test_rsnpg_step_has_the_requested_quadratic_kl() -> None:
    policy = _policies()[1]
    rng = np.random.default_rng(16)
    thetas = policy.sample(200, rng)
    r = quadratic_reward(thetas)
    new, info = make("rsnpg", gamma=0.5, kl_bound=0.01).update(policy, thetas, r)
    assert info["kl_quadratic"] == pytest.approx(0.01, rel=1e-9)
    assert info["kl"] == pytest.approx(0.01, rel=0.15)  # quadratic KL ≈ exact KL for small steps
    # direction is F⁻¹ĝ
    step = new.params() - policy.params()
    nat = policy.natural_gradient(rspg.gradient(policy, thetas, r, 0.5, additive_baseline=True))
    assert step @ nat / (np.linalg.norm(step) * np.linalg.norm(nat)) > 1 - 1e-9


def test_rsppo_first_order_step_follows_the_entropic_gradient() -> None:
    policy = _policies()[0]
    rng = np.random.default_rng(17)
    thetas = policy.sample(200, rng)
    r = quadratic_reward(thetas)
    new, info = make("rsppo", gamma=0.5, epochs=1, learning_rate=1e-3).update(policy, thetas, r)
    assert info["clip_fraction"] == 0.0
    # one Adam step is sign(ĝ) in whitened coordinates: compare signs with eq. 3
    g = rspg.gradient(policy, thetas, r, 0.5, additive_baseline=True)
    assert np.array_equal(np.sign(new.params() - policy.params()), np.sign(g))
    # many epochs: the density ratios end up limited by the clip
    _, info = make("rsppo", gamma=0.5, epochs=200, learning_rate=0.05, clip=0.1).update(policy, thetas, r)
    assert info["clip_fraction"] > 0.3
