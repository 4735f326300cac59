"""Contextual policies and their learners on the contextual LQ task, whose risk-sensitive
optimum W* = (I + γS²)⁻¹A, b* = (I + γS²)⁻¹a is known in closed form (learner/contextual)."""
from __future__ import annotations

import numpy as np
import pytest

from learner.contextual import (ContextFeatures, ContextualLQTask, ContextualREPS, ContextualRiskPG,
                                LinearGaussianPolicy)
from learner.contextual.risk_baseline import fit_risk_baseline, risk_weights
from learner.risk.entropic import entropic_risk

TASK = ContextualLQTask(gain=np.array([[1.0], [-0.5]]), offset=np.array([0.3, 0.2]),
                        noise_scale=np.array([0.6, 0.3]), context_std=np.array([1.0]))
DETERMINISTIC = ContextualLQTask(gain=np.array([[1.0, 0.4], [-0.5, 0.8]]), offset=np.array([0.3, 0.2]),
                                 noise_scale=np.zeros(2), context_std=np.array([1.0, 0.5]))


def train_pg(gamma: float, risk_over: str, seed: int, iterations: int = 150,
             batch: int = 600) -> LinearGaussianPolicy:
    rng = np.random.default_rng(seed)
    pol = LinearGaussianPolicy.from_mean(np.zeros(2), np.full(2, 0.3), 1)
    for it in range(iterations):
        up = ContextualRiskPG(gamma=gamma, natural=True, kl_bound=0.05 * 0.97**it, risk_over=risk_over)
        c = TASK.contexts(batch, rng)
        th, _ = pol.sample(c, rng)
        pol, _ = up.update(pol, c, th, TASK.returns(th, c, rng))
    return pol


@pytest.mark.parametrize("gamma", [-2.0, -0.5, 1e-9, 0.7, 3.0])
def test_constant_baseline_is_the_entropic_risk(gamma: float) -> None:
    r = np.random.default_rng(0).normal(1.0, 2.0, 400)
    v = fit_risk_baseline(np.ones((r.size, 1)), r, gamma)
    assert v[0] == pytest.approx(entropic_risk(r, gamma), rel=1e-7, abs=1e-9)


def test_weights_are_continuous_through_gamma_zero() -> None:
    rng = np.random.default_rng(1)
    c = rng.normal(size=(300, 1))
    r = 2.0 * c[:, 0] + rng.normal(size=300)
    phi = ContextFeatures(1, "quadratic")(c)
    u0, psi0 = risk_weights(phi, r, 0.0)
    u1, psi1 = risk_weights(phi, r, 1e-7)
    assert np.allclose(u0, u1, atol=1e-5) and np.allclose(psi0, psi1, atol=1e-5)
    assert np.allclose(phi.T @ u0, 0.0, atol=1e-8)       # the baseline removes what c explains


def test_per_context_baseline_recovers_the_conditional_risk() -> None:
    """For a fixed θ the per-context risk is θᵀ(Ac + a) − ½θᵀ(I + γS²)θ: the fitted ψ(c)
    (quadratic features) must match it, and not the joint risk, which mixes the contexts."""
    rng = np.random.default_rng(2)
    c = TASK.contexts(20000, rng)
    theta = np.tile([0.5, -0.2], (c.shape[0], 1))
    r = TASK.returns(theta, c, rng)
    gamma = 1.0
    psi = ContextFeatures(1, "quadratic")(c) @ fit_risk_baseline(ContextFeatures(1, "quadratic")(c), r, gamma)
    target = c @ TASK.gain.T + TASK.offset
    exact = np.sum(theta * target, axis=1) - 0.5 * np.sum(
        theta**2 * (1.0 + gamma * TASK.noise_scale**2), axis=1)
    assert np.mean(np.abs(psi - exact)) < 0.01 and np.max(np.abs(psi - exact)) < 0.1
    assert abs(entropic_risk(r, gamma) - np.mean(exact)) > 0.1


@pytest.mark.parametrize("gamma,tol", [(-0.5, 0.12), (0.0, 0.05), (1.0, 0.05)])
def test_natural_gradient_finds_the_risk_sensitive_optimum(gamma: float, tol: float) -> None:
    pol = train_pg(gamma, "serve", seed=3)
    w_star, b_star = TASK.optimum(gamma)
    assert np.max(np.abs(pol.weights - w_star)) < tol
    assert np.max(np.abs(pol.offset - b_star)) < tol


def test_risk_orders_the_learned_gain() -> None:
    """Risk aversion shrinks the gain on the noisy dimension, risk seeking stretches it."""
    gains = [train_pg(g, "serve", seed=4).weights[0, 0] for g in (-0.5, 0.0, 1.0)]
    assert gains[0] > gains[1] > gains[2]
    w = [TASK.optimum(g)[0][0, 0] for g in (-0.5, 0.0, 1.0)]
    assert np.allclose(gains, w, atol=0.12)


def test_plain_gradient_improves_the_objective() -> None:
    rng = np.random.default_rng(5)
    pol = LinearGaussianPolicy.from_mean(np.zeros(2), np.full(2, 0.3), 1)
    eval_c = TASK.contexts(5000, np.random.default_rng(6))
    before = TASK.risk_of_mean(pol.weights, pol.offset, 1.0, eval_c)
    up = ContextualRiskPG(gamma=1.0, natural=False, learning_rate=0.1)
    for _ in range(60):
        c = TASK.contexts(400, rng)
        th, _ = pol.sample(c, rng)
        pol, info = up.update(pol, c, th, TASK.returns(th, c, rng))
    after = TASK.risk_of_mean(pol.weights, pol.offset, 1.0, eval_c)
    best = TASK.risk_of_mean(*TASK.optimum(1.0), 1.0, eval_c)
    assert after > before + 0.5 * (best - before)
    assert info["kl"] >= 0.0


def test_contextual_reps_reaches_the_optimum_with_the_bound_active() -> None:
    rng = np.random.default_rng(7)
    pol = LinearGaussianPolicy.from_mean(np.zeros(2), np.full(2, 0.3), 2)
    up = ContextualREPS(epsilon=0.5, cov_rate=0.5)
    active = []
    for _ in range(30):
        c = DETERMINISTIC.contexts(60, rng)
        th, _ = pol.sample(c, rng)
        pol, info = up.update(pol, c, th, DETERMINISTIC.returns(th, c, rng))
        active.append(info["kl_active"])
        assert 1.0 <= info["ess"] <= 60.0
    w_star, b_star = DETERMINISTIC.optimum(0.0)
    assert np.max(np.abs(pol.weights - w_star)) < 2e-3
    assert np.max(np.abs(pol.offset - b_star)) < 2e-3
    assert sum(active) == len(active)
    assert info["gamma_equiv"] is not None and info["gamma_equiv"] < 0.0   # REPS seeks risk


def test_a_context_blind_policy_cannot_follow_the_serve() -> None:
    """The best W = 0 policy (b*) against the contextual optimum on the same contexts."""
    c = DETERMINISTIC.contexts(5000, np.random.default_rng(8))
    w_star, b_star = DETERMINISTIC.optimum(0.0)
    blind = DETERMINISTIC.risk_of_mean(np.zeros_like(w_star), b_star, 0.0, c)
    aware = DETERMINISTIC.risk_of_mean(w_star, b_star, 0.0, c)
    assert aware > blind + 0.1


def test_kl_matches_monte_carlo() -> None:
    rng = np.random.default_rng(9)
    old = LinearGaussianPolicy(np.array([[0.1, 1.0], [0.0, -0.3]]), np.array([[0.3, 0.0], [0.1, 0.2]]), 1)
    new = LinearGaussianPolicy(np.array([[0.2, 0.8], [0.1, -0.2]]), np.array([[0.25, 0.0], [0.05, 0.3]]), 1)
    c = rng.normal(size=(200000, 1))
    th, _ = new.sample(c, rng)
    mc = float(np.mean(new.log_pdf(th, c) - old.log_pdf(th, c)))
    assert new.kl(old, c) == pytest.approx(mc, abs=5e-3)
    assert old.kl(old, c) == pytest.approx(0.0, abs=1e-12)


def test_bad_input_names_the_problem() -> None:
    pol = LinearGaussianPolicy.from_mean(np.zeros(2), np.full(2, 0.3), 1)
    with pytest.raises(ValueError, match="risk_over"):
        ContextualRiskPG(risk_over="serves")
    with pytest.raises(ValueError, match="contexts"):
        ContextualRiskPG().update(pol, np.zeros((3, 2)), np.zeros((3, 2)), np.zeros(3))
    with pytest.raises(ValueError, match="NaN"):
        ContextualREPS().update(pol, np.zeros((3, 1)), np.full((3, 2), np.nan), np.zeros(3))
    with pytest.raises(ValueError, match="epsilon"):
        ContextualREPS(epsilon=-1.0)
