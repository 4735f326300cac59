"""Risk-sensitive policy gradient (seed paper eq. 3)."""

from __future__ import annotations

import numpy as np

from learner.algos.base import (PolicyUpdater, apply_step, batch_diagnostics, check_batch, check_positive,
                                resolve_measure)
from learner.policy import GaussianPolicy
from learner.risk.entropic import check_gamma, transformed_returns
from learner.risk.measures import RiskMeasure

__all__ = ["RSPG", "gradient", "restrict_to_mean"]


def gradient(policy: GaussianPolicy, thetas: np.ndarray, returns: np.ndarray, gamma: float,
             additive_baseline: bool = False, measure: RiskMeasure | None = None) -> np.ndarray:
    """Eq. 3 sample estimate ĝ = mean_i ∇log π(θ_i) · {−(1/γ) exp(−γ(R_i − ψ_γ))}.

    ψ_γ is the batch's log-partition estimate. With `additive_baseline` the transformed
    reward's batch mean is subtracted as well, which removes the −(1/γ)·mean(score) term
    whose variance grows like 1/γ². At γ = 0 the estimator is eq. 4,
    mean_i ∇log π(θ_i)(R_i − R̄), for either setting (the limit of the centred form).
    With a `measure` (CVaR, mean–variance; γ must then be 0) the weights are its own
    centred likelihood-ratio weights (`learner.risk.measures`).
    Returns a vector over `policy.params()`.
    """
    t, r = check_batch(policy, thetas, returns)
    g = check_gamma(gamma)
    score = policy.score(t)
    m = resolve_measure(g, measure)
    if m is not None:
        return score.T @ m.advantages(r) / r.size
    if g == 0.0:
        return score.T @ (r - np.mean(r)) / r.size
    centred = transformed_returns(r, g, additive_baseline=True)
    grad = score.T @ centred / r.size
    if not additive_baseline:
        # the transformed reward is centred − 1/γ up to the (zero-mean) constant it lost
        offset = float(np.mean(transformed_returns(r, g, additive_baseline=False)))
        grad = grad + offset * np.mean(score, axis=0)
    return grad


def restrict_to_mean(policy: GaussianPolicy, grad: np.ndarray) -> np.ndarray:
    """Zero the covariance part of a parameter-space vector (updates of μ only)."""
    out = np.array(grad, dtype=float, copy=True)
    out[policy.dim:] = 0.0
    return out


class RSPG(PolicyUpdater):
    """Risk-sensitive (entropic) policy gradient ascent on J_γ.

    D. Nass, B. Belousov, J. Peters, "Entropic Risk Measure in Policy Search", IROS 2019,
    eq. 3: the likelihood-ratio gradient of −(1/γ) log E[exp(−γR)] with the log-partition
    function ψ_γ as multiplicative baseline. ω ← ω + α ĝ; if the step would make a std
    (or Cholesky diagonal) non-positive it is halved until it does not ("step_scale").

    Args:
        gamma (float): risk parameter, > 0 risk-averse, < 0 risk-seeking, 0 risk-neutral.
        learning_rate (float): α, in parameter units per unit of gradient.
        additive_baseline (bool): also subtract the mean transformed reward. On by default
            because without it the estimator's variance grows like 1/γ² for small |γ|.
        update_std (bool): also step the std / Cholesky parameters, not only μ.
        measure (RiskMeasure | None): optimise CVaR or mean–variance instead of J_γ (γ = 0).
    """

    name = "rspg"
    params = ("learning_rate", "additive_baseline", "update_std", "measure")
    takes_gamma = True

    def __init__(self, gamma: float = 0.0, learning_rate: float = 0.01,
                 additive_baseline: bool = True, update_std: bool = True,
                 measure: RiskMeasure | None = None) -> None:
        self.gamma = check_gamma(gamma)
        self.measure = resolve_measure(self.gamma, measure)
        self.learning_rate = check_positive(learning_rate, "learning_rate")
        self.additive_baseline = bool(additive_baseline)
        self.update_std = bool(update_std)

    def update(self, policy: GaussianPolicy, thetas: np.ndarray,
               returns: np.ndarray) -> tuple[GaussianPolicy, dict[str, float]]:
        t, r = check_batch(policy, thetas, returns)
        grad = gradient(policy, t, r, self.gamma, self.additive_baseline, self.measure)
        if not self.update_std:
            grad = restrict_to_mean(policy, grad)
        new, scale = apply_step(policy, self.learning_rate * grad)
        info = batch_diagnostics(policy, new, r, self.gamma, self.measure)
        info.update(grad_norm=float(np.linalg.norm(grad)), step_scale=scale)
        return new, info
