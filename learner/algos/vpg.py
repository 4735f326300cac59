"""Vanilla episodic policy gradient without baseline (the seed's ∇J = E[∇log π · R])."""

from __future__ import annotations

import numpy as np

from learner.algos.base import PolicyUpdater, apply_step, batch_diagnostics, check_batch, check_positive
from learner.algos.rspg import restrict_to_mean
from learner.policy import GaussianPolicy

__all__ = ["VPG", "gradient"]


def gradient(policy: GaussianPolicy, thetas: np.ndarray, returns: np.ndarray) -> np.ndarray:
    """ĝ = mean_i ∇log π(θ_i) R_i: unbiased, but its variance grows with |E[R]|."""
    t, r = check_batch(policy, thetas, returns)
    return policy.score(t).T @ r / r.size


class VPG(PolicyUpdater):
    """Vanilla likelihood-ratio policy gradient over the search distribution, no baseline.

    R. J. Williams, "Simple Statistical Gradient-Following Algorithms for Connectionist
    Reinforcement Learning", Machine Learning 8, 1992 (REINFORCE), in its episodic
    parameter-space form; the comparison point of the seed paper's eq. 4 (Nass, Belousov,
    Peters, IROS 2019). Risk-neutral: "J_gamma" is the batch mean.

    Args:
        learning_rate (float): α in ω ← ω + α ĝ (halved if σ would become ≤ 0).
        update_std (bool): also update the std / Cholesky parameters.
    """

    name = "vpg"
    params = ("learning_rate", "update_std")
    takes_gamma = False
    gamma = 0.0

    def __init__(self, learning_rate: float = 0.01, update_std: bool = True) -> None:
        self.learning_rate = check_positive(learning_rate, "learning_rate")
        self.update_std = bool(update_std)

    def update(self, policy: GaussianPolicy, thetas: np.ndarray,
               returns: np.ndarray) -> tuple[GaussianPolicy, dict[str, float]]:
        t, r = check_batch(policy, thetas, returns)
        grad = gradient(policy, t, r)
        if not self.update_std:
            grad = restrict_to_mean(policy, grad)
        new, scale = apply_step(policy, self.learning_rate * grad)
        info = batch_diagnostics(policy, new, r, 0.0)
        info.update(grad_norm=float(np.linalg.norm(grad)), step_scale=scale)
        return new, info
