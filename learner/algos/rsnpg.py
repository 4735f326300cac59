"""Risk-sensitive natural policy gradient: eq. 3 preconditioned by the Gaussian Fisher."""

from __future__ import annotations

import numpy as np

from learner.algos.base import (PolicyUpdater, apply_step, batch_diagnostics, check_batch, check_positive,
                                resolve_measure)
from learner.algos.rspg import gradient, restrict_to_mean
from learner.policy import GaussianPolicy
from learner.risk.entropic import check_gamma
from learner.risk.measures import RiskMeasure

__all__ = ["RSNPG"]


class RSNPG(PolicyUpdater):
    """Natural gradient ascent on the entropic risk J_γ with a KL-bounded step.

    Natural policy gradient (S. Kakade, "A Natural Policy Gradient", NIPS 2001) applied to
    the risk-sensitive gradient of D. Nass, B. Belousov, J. Peters, "Entropic Risk Measure
    in Policy Search", IROS 2019 (eq. 3), as the seed suggests. Direction x = F⁻¹ĝ with the
    closed-form Gaussian Fisher F; step α = sqrt(2·kl_bound / ĝᵀx), so the quadratic KL
    ½ α² xᵀFx equals kl_bound. The realised KL is reported as "kl", the quadratic one as
    "kl_quadratic" (they differ at large bounds or when the step had to be halved).

    Args:
        gamma (float): risk parameter, > 0 risk-averse, < 0 risk-seeking.
        kl_bound (float): target KL(new ‖ old) of one step, in nats.
        additive_baseline (bool): subtract the mean transformed reward (see rspg).
        update_std (bool): also update the std / Cholesky parameters.
        measure (RiskMeasure | None): optimise CVaR or mean–variance instead of J_γ (γ = 0).
    """

    name = "rsnpg"
    params = ("kl_bound", "additive_baseline", "update_std", "measure")
    takes_gamma = True

    def __init__(self, gamma: float = 0.0, kl_bound: float = 0.05,
                 additive_baseline: bool = True, update_std: bool = True,
                 measure: RiskMeasure | None = None) -> None:
        self.gamma = check_gamma(gamma)
        self.measure = resolve_measure(self.gamma, measure)
        self.kl_bound = check_positive(kl_bound, "kl_bound")
        self.additive_baseline = bool(additive_baseline)
        self.update_std = bool(update_std)

    def update(self, policy: GaussianPolicy, thetas: np.ndarray,
               returns: np.ndarray) -> tuple[GaussianPolicy, dict[str, float]]:
        t, r = check_batch(policy, thetas, returns)
        grad = gradient(policy, t, r, self.gamma, self.additive_baseline, self.measure)
        if not self.update_std:
            grad = restrict_to_mean(policy, grad)
        direction = policy.natural_gradient(grad)
        if not self.update_std:
            direction = restrict_to_mean(policy, direction)  # F is block-diagonal in (μ, Σ)
        quad = float(grad @ direction)
        if quad > 0.0 and np.isfinite(quad):
            alpha = float(np.sqrt(2.0 * self.kl_bound / quad))
        else:
            alpha = 0.0  # flat batch (e.g. all returns equal): no information, no step
        new, scale = apply_step(policy, alpha * direction)
        info = batch_diagnostics(policy, new, r, self.gamma, self.measure)
        info.update(grad_norm=float(np.linalg.norm(grad)), step_size=alpha * scale,
                    kl_quadratic=0.5 * (alpha * scale) ** 2 * quad, step_scale=scale)
        return new, info
