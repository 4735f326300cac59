"""Contextual entropic-risk policy gradient, plain (crspg) and natural (crsnpg).

The objective is J = E_c[ρ_γ(R | c)], the entropic risk of the return *per context*
(`risk_over = "serve"`): a serve that no strike returns lowers J the same whatever the
policy does for it, and the risk is the spread of the outcome for a given serve. Its gradient
is E[u ∇_ω log π(θ | c)] with the weights u of `risk_baseline.risk_weights` (a per-context
risk baseline ψ(c) fitted with quadratic features). `risk_over = "joint"` takes ρ_γ over the
joint distribution of serves and draws instead (ψ a constant), so that hard serves count as
risk. Both reduce to the contextual policy gradient with a value baseline at γ = 0.

Parameters ω: the mean gain M = [b, W] and, with `update_std`, the log of the diagonal of L.
The natural form preconditions by the closed-form Fisher of the linear-Gaussian policy,
F_M = E[φφᵀ] ⊗ Σ⁻¹ (so ΔM = mean_i u_i (θ_i − Mφ_i) φ_iᵀ C⁻¹, C = mean φφᵀ) and 2 for each
log σ_k, and scales the step so that its quadratic KL equals `kl_bound`. With a `basis` A
the gain is A W (W k × dim c): the plain step is the gradient in (b, W), the natural one the
Fisher-metric projection of the unconstrained step (learner.contextual.subspace).
"""

from __future__ import annotations

import numpy as np

from learner.contextual.policy import ContextFeatures, LinearGaussianPolicy, check_batch
from learner.contextual.risk_baseline import risk_weights
from learner.contextual.subspace import check_basis, project_gain
from learner.risk.entropic import check_gamma, entropic_risk

__all__ = ["ContextualRiskPG", "RISK_OVER"]

RISK_OVER = ("serve", "joint")


class ContextualRiskPG:
    """One contextual entropic-risk gradient step per batch of (context, θ, R).

    Args:
        gamma (float): risk parameter, > 0 risk-averse, < 0 risk-seeking, 0 the mean.
        natural (bool): natural gradient with a KL-bounded step (crsnpg) instead of a plain
            gradient step with `learning_rate` (crspg).
        kl_bound (float): quadratic KL of one natural step (nats).
        learning_rate (float): step of the plain gradient.
        risk_over (str): "serve" (ρ per context) or "joint" (ρ over serves and draws).
        update_std (bool): also adapt the exploration (diagonal of L, in log space).
        basis (array | None): the adaptation space A (dim θ × k), the gain A W; None: full.
    """

    def __init__(self, gamma: float = 0.0, natural: bool = True, kl_bound: float = 0.05,
                 learning_rate: float = 0.01, risk_over: str = "serve",
                 update_std: bool = False, basis: np.ndarray | None = None) -> None:
        self.gamma = check_gamma(gamma)
        if risk_over not in RISK_OVER:
            raise ValueError(f"risk_over = {risk_over!r}: choose from {', '.join(RISK_OVER)}")
        for name, value in (("kl_bound", kl_bound), ("learning_rate", learning_rate)):
            if not (np.isfinite(value) and value > 0.0):
                raise ValueError(f"{name} must be a finite number > 0, got {value!r}")
        self.natural = bool(natural)
        self.kl_bound = float(kl_bound)
        self.learning_rate = float(learning_rate)
        self.risk_over = risk_over
        self.update_std = bool(update_std)
        self.basis = None if basis is None else np.array(basis, dtype=float)

    @property
    def name(self) -> str:
        return "crsnpg" if self.natural else "crspg"

    def update(self, policy: LinearGaussianPolicy, contexts: np.ndarray, thetas: np.ndarray,
               returns: np.ndarray) -> tuple[LinearGaussianPolicy, dict[str, float]]:
        c, t, r = check_batch(policy, contexts, thetas, returns)
        kind = "quadratic" if self.risk_over == "serve" else "constant"
        u, psi = risk_weights(ContextFeatures(policy.context_dim, kind)(c), r, self.gamma)
        phi = policy.features(c)
        basis = None if self.basis is None else check_basis(self.basis, policy.dim)
        resid = t - phi @ policy.gain.T                                 # θ − Mφ = L z
        z = np.linalg.solve(policy.chol, resid.T).T
        sigma_inv_resid = np.linalg.solve(policy.chol.T, z.T).T         # Σ⁻¹(θ − Mφ)
        n = r.size
        grad_m = (sigma_inv_resid * u[:, None]).T @ phi / n             # ∂J/∂M
        grad_s = np.mean(u[:, None] * (z * z - 1.0), axis=0) if self.update_std else None
        if self.natural:
            cmat = phi.T @ phi / n
            step_m = ((resid * u[:, None]).T @ phi / n) @ np.linalg.pinv(cmat)   # F⁻¹ ∂J/∂M
            if basis is not None:   # F-orthogonal projection onto {[b, A W]}
                step_m = project_gain(step_m, basis, policy.chol, np.mean(c, axis=0))
            step_s = grad_s / 2.0 if grad_s is not None else None
            quad = float(np.sum(grad_m * step_m)) + (float(grad_s @ step_s) if grad_s is not None else 0.0)
            alpha = float(np.sqrt(2.0 * self.kl_bound / quad)) if quad > 0.0 and np.isfinite(quad) else 0.0
        else:
            step_m, step_s = grad_m, grad_s
            if basis is not None:   # the gradient in (b, W), mapped back to M = [b, A W]
                step_m = np.hstack([grad_m[:, :1], basis @ (basis.T @ grad_m[:, 1:])])
            alpha = self.learning_rate
        gain = policy.gain + alpha * step_m
        chol = policy.chol
        if step_s is not None:
            chol = chol * np.exp(alpha * step_s)[:, None]   # scales row k of L: σ_k ← σ_k e^{α s_k}
        new = LinearGaussianPolicy(gain, chol, policy.context_dim)
        info = {
            "J_gamma": float(np.mean(psi)) if self.risk_over == "serve" else entropic_risk(r, self.gamma),
            "mean_return": float(np.mean(r)),
            "kl": new.kl(policy, c),
            "step_size": alpha,
            "grad_norm": float(np.linalg.norm(grad_m)),
        }
        return new, info
