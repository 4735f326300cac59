"""Contextual learners whose gain is constrained to an adaptation space θ = b + A W φ
(learner.contextual.subspace) on contextual LQ tasks of many parameters and few contexts:
the optimum in the span when the task's gain lies in it, the projection A⁺G when it does not."""
from __future__ import annotations

import numpy as np
import pytest

from learner.contextual import ContextualLQTask, ContextualREPS, ContextualRiskPG, LinearGaussianPolicy
from learner.contextual.subspace import check_basis, project_gain, reduced_weights

D, M, K = 12, 2, 2
BASIS = 0.3 * np.random.default_rng(100).normal(size=(D, K))
W_IN = np.array([[0.8, -0.3], [0.2, 0.6]])                      # the in-span task's reduced gain
OFFSET = np.linspace(-0.1, 0.1, D)
IN_SPAN = ContextualLQTask(gain=BASIS @ W_IN, offset=OFFSET, noise_scale=np.zeros(D),
                           context_std=np.array([1.0, 0.5]))
OUT_GAIN = BASIS @ W_IN + 0.1 * np.random.default_rng(101).normal(size=(D, M))
OUT_OF_SPAN = ContextualLQTask(gain=OUT_GAIN, offset=OFFSET, noise_scale=np.zeros(D),
                               context_std=np.array([1.0, 0.5]))
NOISY = ContextualLQTask(gain=BASIS @ W_IN, offset=OFFSET, noise_scale=np.full(D, 0.3),
                         context_std=np.array([1.0, 0.5]))


def train_reps(task: ContextualLQTask, basis: np.ndarray | None, seed: int, iterations: int = 60,
               batch: int = 100, cov_rate: float = 0.3) -> LinearGaussianPolicy:
    rng = np.random.default_rng(seed)
    pol = LinearGaussianPolicy.from_mean(np.zeros(D), np.full(D, 0.3), M)
    up = ContextualREPS(epsilon=0.5, value_features="quadratic", cov_rate=cov_rate, basis=basis)
    for _ in range(iterations):
        c = task.contexts(batch, rng)
        th, _ = pol.sample(c, rng)
        pol, _ = up.update(pol, c, th, task.returns(th, c, rng))
    return pol


def test_projection_is_the_weighted_ml_fit_over_vec_w() -> None:
    """project_gain against the brute-force weighted least squares with regressors
    [I, φᵀ ⊗ A] in the metric Σ⁻¹."""
    rng = np.random.default_rng(0)
    n = 40
    c = rng.normal(size=(n, M))
    th = rng.normal(size=(n, D))
    p = rng.random(n)
    p /= p.sum()
    L = np.tril(rng.normal(size=(D, D)) * 0.2) + np.eye(D)
    phi = np.hstack([np.ones((n, 1)), c])
    gain_u = np.linalg.solve((phi.T * p) @ phi, (phi.T * p) @ th).T
    got = project_gain(gain_u, BASIS, L, p @ c)
    s_inv = np.linalg.inv(L @ L.T)
    rows = [np.hstack([np.eye(D), np.kron(c[i][None, :], BASIS)]) for i in range(n)]   # vec column-major
    lhs = sum(p[i] * rows[i].T @ s_inv @ rows[i] for i in range(n))
    rhs = sum(p[i] * rows[i].T @ s_inv @ th[i] for i in range(n))
    x = np.linalg.solve(lhs, rhs)
    b, w = x[:D], x[D:].reshape(M, K).T
    assert np.allclose(got[:, 0], b, atol=1e-9)
    assert np.allclose(got[:, 1:], BASIS @ w, atol=1e-9)
    assert np.allclose(reduced_weights(got[:, 1:], BASIS), w, atol=1e-9)


def test_reps_in_the_span_reaches_the_optimum() -> None:
    pol = train_reps(IN_SPAN, BASIS, seed=1)
    w_star, b_star = IN_SPAN.optimum(0.0)
    assert np.allclose(pol.weights, BASIS @ reduced_weights(pol.weights, BASIS), atol=1e-9)   # stays in span
    assert np.max(np.abs(pol.weights - w_star)) < 0.01
    assert np.max(np.abs(pol.offset - b_star)) < 0.01


def test_reps_in_the_span_beats_the_full_gain_on_a_small_batch() -> None:
    """30 rollouts a batch and 12 × 2 gain entries: the full regression wanders, the
    two-dimensional adaptation space does not."""
    eval_c = IN_SPAN.contexts(4000, np.random.default_rng(2))
    sub = train_reps(IN_SPAN, BASIS, seed=3, iterations=20, batch=30, cov_rate=0.5)
    full = train_reps(IN_SPAN, None, seed=3, iterations=20, batch=30, cov_rate=0.5)
    r_sub = IN_SPAN.risk_of_mean(sub.weights, sub.offset, 0.0, eval_c)
    r_full = IN_SPAN.risk_of_mean(full.weights, full.offset, 0.0, eval_c)
    assert r_sub > r_full


def test_reps_out_of_the_span_finds_the_projection() -> None:
    """The best in-span gain of −½|θ − Gc − a|² is A A⁺ G (the Euclidean projection,
    whatever Σ); what the span cannot represent stays in Σ, so the fit is noisier."""
    pol = train_reps(OUT_OF_SPAN, BASIS, seed=4)
    w_proj = np.linalg.pinv(BASIS) @ OUT_GAIN
    w = reduced_weights(pol.weights, BASIS)
    assert np.max(np.abs(w - w_proj)) < 0.07
    assert np.max(np.abs(w - w_proj)) < 0.5 * np.max(np.abs(W_IN - w_proj))   # not the generator's W
    assert np.max(np.abs(pol.offset - OFFSET)) < 0.07
    eval_c = OUT_OF_SPAN.contexts(4000, np.random.default_rng(5))
    best = OUT_OF_SPAN.risk_of_mean(BASIS @ w_proj, OFFSET, 0.0, eval_c)
    assert best > OUT_OF_SPAN.risk_of_mean(BASIS @ W_IN, OFFSET, 0.0, eval_c)   # the projection is the best in span


@pytest.mark.parametrize("natural", [True, False])
def test_risk_gradient_in_the_span_finds_the_risk_sensitive_optimum(natural: bool) -> None:
    """Uniform noise: the optimum (I + γS²)⁻¹ G = G / (1 + γ s²) stays in the span."""
    gamma = 1.0
    rng = np.random.default_rng(6)
    pol = LinearGaussianPolicy.from_mean(np.zeros(D), np.full(D, 0.2), M)
    for it in range(150):
        up = ContextualRiskPG(gamma=gamma, natural=natural, kl_bound=0.05 * 0.97**it, learning_rate=0.2,
                              risk_over="serve", basis=BASIS)
        c = NOISY.contexts(300, rng)
        th, _ = pol.sample(c, rng)
        pol, _ = up.update(pol, c, th, NOISY.returns(th, c, rng))
    w_star, b_star = NOISY.optimum(gamma)
    assert np.allclose(pol.weights, BASIS @ reduced_weights(pol.weights, BASIS), atol=1e-9)
    assert np.max(np.abs(pol.weights - w_star)) < 0.08
    assert np.max(np.abs(pol.offset - b_star)) < 0.08


def test_bad_basis_names_the_problem() -> None:
    with pytest.raises(ValueError, match="basis"):
        check_basis(np.zeros((D, K)), D)
    with pytest.raises(ValueError, match="basis"):
        check_basis(np.ones((D + 1, K)), D)
