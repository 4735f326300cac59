"""A contextual task with a closed-form risk-sensitive optimum, to test contextual learners.

Context c ~ N(0, diag(context_std²)) in R^m, parameters θ ∈ R^d, and per rollout a system
noise ξ ~ N(0, I_d) that the policy cannot see:

    R(θ, c, ξ) = θᵀ(A c + a) − ½ θᵀθ + θᵀ S ξ,     S = diag(noise_scale).

For a given c and θ, R is Gaussian with mean θᵀ(Ac + a) − ½θᵀθ and variance θᵀS²θ, so the
entropic risk of a fixed θ is ρ_γ = θᵀ(Ac + a) − ½θᵀ(I + γS²)θ, and for a policy
θ = W c + b + Lz the exploration enters only through terms that do not depend on the mean.
The optimum of E_c[ρ_γ(R | c)] is therefore, for every exploration covariance,

    W* = (I + γ S²)⁻¹ A,   b* = (I + γ S²)⁻¹ a      (needs 1 + γ s_k² > 0),

the risk-neutral optimum (W = A, b = a) at γ = 0, shrunk towards 0 by risk aversion and
stretched by risk seeking. A context-blind policy (W = 0) can only reach b*.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

__all__ = ["ContextualLQTask"]


@dataclass(frozen=True)
class ContextualLQTask:
    gain: np.ndarray                          # A, (d, m)
    offset: np.ndarray                        # a, (d,)
    noise_scale: np.ndarray                   # diag of S, (d,)
    context_std: np.ndarray = field(default_factory=lambda: np.ones(1))

    def __post_init__(self) -> None:
        a = np.atleast_2d(np.asarray(self.gain, dtype=float))
        d, m = a.shape
        for name, arr, n in (("offset", self.offset, d), ("noise_scale", self.noise_scale, d),
                             ("context_std", self.context_std, m)):
            if np.asarray(arr, dtype=float).shape != (n,):
                raise ValueError(f"{name} must have shape ({n},)")

    @property
    def theta_dim(self) -> int:
        return np.atleast_2d(self.gain).shape[0]

    @property
    def context_dim(self) -> int:
        return np.atleast_2d(self.gain).shape[1]

    def contexts(self, n: int, rng: np.random.Generator) -> np.ndarray:
        return rng.standard_normal((n, self.context_dim)) * np.asarray(self.context_std, dtype=float)

    def returns(self, thetas: np.ndarray, contexts: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        t = np.asarray(thetas, dtype=float)
        target = np.asarray(contexts, dtype=float) @ np.atleast_2d(self.gain).T + self.offset
        xi = rng.standard_normal(t.shape)
        return (np.sum(t * target, axis=1) - 0.5 * np.sum(t * t, axis=1)
                + np.sum(t * np.asarray(self.noise_scale) * xi, axis=1))

    def optimum(self, gamma: float) -> tuple[np.ndarray, np.ndarray]:
        """(W*, b*) maximising E_c ρ_γ(R | c)."""
        shrink = 1.0 + gamma * np.asarray(self.noise_scale, dtype=float) ** 2
        if np.any(shrink <= 0.0):
            raise ValueError(f"gamma = {gamma:g} makes 1 + γ s² ≤ 0: the risk is unbounded")
        return np.atleast_2d(self.gain) / shrink[:, None], np.asarray(self.offset, dtype=float) / shrink

    def risk_of_mean(self, weights: np.ndarray, offset: np.ndarray, gamma: float,
                     contexts: np.ndarray) -> float:
        """E_c ρ_γ(R | c) of the deterministic policy θ = W c + b over the given contexts."""
        t = np.asarray(contexts, dtype=float) @ np.asarray(weights).T + offset
        target = np.asarray(contexts, dtype=float) @ np.atleast_2d(self.gain).T + self.offset
        s2 = np.asarray(self.noise_scale, dtype=float) ** 2
        return float(np.mean(np.sum(t * target, axis=1) - 0.5 * np.sum(t * t * (1.0 + gamma * s2), axis=1)))
