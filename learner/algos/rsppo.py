"""Episodic PPO with the clipped surrogate on the entropic (eq. 3) transformed reward."""

from __future__ import annotations

import numpy as np

from learner.algos.base import PolicyUpdater, batch_diagnostics, check_batch, check_positive, resolve_measure
from learner.policy import GaussianPolicy
from learner.risk.entropic import check_gamma, transformed_returns
from learner.risk.measures import RiskMeasure

__all__ = ["RSPPO"]

_ADAM_B1, _ADAM_B2, _ADAM_EPS = 0.9, 0.999, 1e-8


class _Whitened:
    """Coordinates x = [u, vec(M)] relative to the old policy: μ = μ₀ + L₀u, L = L₀M.

    Adam then takes steps in units of the old policy's own spread, so one learning rate
    serves tasks whose θ live on different scales. x = [0, vec(I)] is the old policy.
    """

    def __init__(self, old: GaussianPolicy) -> None:
        self.old = old
        self.d = old.dim
        self.chol0 = np.array(old.chol)
        self.scale_index = old.scale_index
        start = old.params()
        start[: self.d] = 0.0
        if old.diagonal:
            start[self.d:] = 1.0
        else:
            self.rows, self.cols = np.triu_indices(self.d)[::-1]
            start[self.d:] = (self.rows == self.cols).astype(float)
        self.start = start

    def policy(self, x: np.ndarray) -> GaussianPolicy:
        d = self.d
        mean = self.old.mean + self.chol0 @ x[:d]
        if self.old.diagonal:
            return GaussianPolicy(mean, std=self.old.std * x[d:])
        m = np.zeros((d, d))
        m[self.rows, self.cols] = x[d:]
        return GaussianPolicy._from_chol(mean, self.chol0 @ m)

    def pullback(self, grad_omega: np.ndarray) -> np.ndarray:
        """Chain rule from the policy's own `params` gradient to x."""
        d = self.d
        out = np.empty_like(grad_omega)
        out[:d] = self.chol0.T @ grad_omega[:d]
        if self.old.diagonal:
            out[d:] = self.old.std * grad_omega[d:]
        else:
            g = np.zeros((d, d))
            g[self.rows, self.cols] = grad_omega[d:]
            out[d:] = (self.chol0.T @ g)[self.rows, self.cols]
        return out


class RSPPO(PolicyUpdater):
    """Risk-sensitive episodic PPO.

    Clipped surrogate of J. Schulman et al., "Proximal Policy Optimization Algorithms",
    arXiv:1707.06347, 2017, in its episodic (parameter-space) form: ρ_i = π_new(θ_i) /
    π_old(θ_i) over the search distribution, maximising mean_i min(ρ_i A_i,
    clip(ρ_i, 1 − clip, 1 + clip) A_i). The advantage A_i is the exponentially transformed
    reward of D. Nass, B. Belousov, J. Peters, "Entropic Risk Measure in Policy Search",
    IROS 2019 (the braces of eq. 3), centred by its mean; at ρ = 1 the surrogate gradient is
    exactly the rspg estimator. Full-batch Adam in coordinates scaled by the old policy
    (μ = μ_old + L_old u, L = L_old M), so `learning_rate` is in units of the old std.

    Args:
        gamma (float): risk parameter, > 0 risk-averse, < 0 risk-seeking.
        clip (float): PPO clip range ε on the density ratio.
        epochs (int): full-batch Adam steps on the surrogate.
        learning_rate (float): Adam step size (in old-policy std units).
        update_std (bool): also update the std / Cholesky parameters.
        measure (RiskMeasure | None): the advantage of CVaR or mean–variance instead of J_γ (γ = 0).
    """

    name = "rsppo"
    params = ("clip", "epochs", "learning_rate", "update_std", "measure")
    takes_gamma = True

    def __init__(self, gamma: float = 0.0, clip: float = 0.2, epochs: int = 10,
                 learning_rate: float = 0.05, update_std: bool = True,
                 measure: RiskMeasure | None = None) -> None:
        self.gamma = check_gamma(gamma)
        self.measure = resolve_measure(self.gamma, measure)
        self.clip = check_positive(clip, "clip")
        if int(epochs) != epochs or epochs < 1:
            raise ValueError(f"epochs must be a positive integer, got {epochs!r}")
        self.epochs = int(epochs)
        self.learning_rate = check_positive(learning_rate, "learning_rate")
        self.update_std = bool(update_std)

    def _surrogate(self, policy: GaussianPolicy, thetas: np.ndarray, logp_old: np.ndarray,
                   adv: np.ndarray) -> tuple[float, np.ndarray, float]:
        """(surrogate value, its gradient over policy.params(), fraction of clipped terms)."""
        ratio = np.exp(policy.log_pdf(thetas) - logp_old)
        clipped = np.clip(ratio, 1.0 - self.clip, 1.0 + self.clip)
        value = float(np.mean(np.minimum(ratio * adv, clipped * adv)))
        # a term's gradient vanishes where the clipped branch is the smaller one
        active = ~(((adv > 0) & (ratio > 1.0 + self.clip)) | ((adv < 0) & (ratio < 1.0 - self.clip)))
        coeff = np.where(active, ratio * adv, 0.0)
        grad = policy.score(thetas).T @ coeff / thetas.shape[0]
        return value, grad, float(np.mean(~active))

    def update(self, policy: GaussianPolicy, thetas: np.ndarray,
               returns: np.ndarray) -> tuple[GaussianPolicy, dict[str, float]]:
        t, r = check_batch(policy, thetas, returns)
        adv = (self.measure.advantages(r) if self.measure is not None
               else transformed_returns(r, self.gamma, additive_baseline=True))
        logp_old = policy.log_pdf(t)
        coords = _Whitened(policy)
        x = coords.start.copy()
        m = np.zeros_like(x)
        v = np.zeros_like(x)
        current = policy
        grad_norm = 0.0
        clip_frac = 0.0
        surrogate = 0.0
        halvings = 0
        for k in range(1, self.epochs + 1):
            surrogate, g_omega, clip_frac = self._surrogate(current, t, logp_old, adv)
            if k == 1:
                grad_norm = float(np.linalg.norm(g_omega))
            g = coords.pullback(g_omega)
            if not self.update_std:
                g[policy.dim:] = 0.0
            m = _ADAM_B1 * m + (1 - _ADAM_B1) * g
            v = _ADAM_B2 * v + (1 - _ADAM_B2) * g * g
            step = self.learning_rate * (m / (1 - _ADAM_B1**k)) / (np.sqrt(v / (1 - _ADAM_B2**k)) + _ADAM_EPS)
            # ascent; halve a step that would make a scale factor non-positive
            for _ in range(40):
                cand = x + step
                if np.all(cand[coords.scale_index] > 0.0):
                    break
                step = 0.5 * step
                halvings += 1
            else:
                break
            x = cand
            current = coords.policy(x)
        surrogate, _, clip_frac = self._surrogate(current, t, logp_old, adv)
        info = batch_diagnostics(policy, current, r, self.gamma, self.measure)
        info.update(grad_norm=grad_norm, surrogate=surrogate, clip_fraction=clip_frac,
                    step_halvings=float(halvings))
        return current, info
