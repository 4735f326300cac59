"""Portfolio task (seed paper section III): invest a unit of capital in N Gaussian assets.

Asset returns are r ~ N(μ_r, Σ_r). The policy samples θ ∈ R^N and the portfolio is
x = softmax(θ), so x ≥ 0 and Σx = 1 for every θ (no short selling, no constraint handling
in the learner; the price is that a corner portfolio is only reached as θ → ∞). Each
rollout draws one return vector r, so a fixed θ has R = rᵀx ~ N(μ_rᵀx, xᵀΣ_r x).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np
from scipy.optimize import minimize

__all__ = ["PortfolioTask", "softmax"]


def softmax(thetas: np.ndarray) -> np.ndarray:
    """Row-wise softmax: the portfolio weights of each θ (shift by the max for stability)."""
    t = np.asarray(thetas, dtype=float)
    e = np.exp(t - np.max(t, axis=-1, keepdims=True))
    return e / np.sum(e, axis=-1, keepdims=True)


def _vector(table: Mapping, key: str, n: int | None = None) -> np.ndarray:
    if key not in table:
        raise ValueError(f"[assets] {key} is missing")
    try:
        v = np.array(table[key], dtype=float)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"[assets] {key} must be a list of numbers: {exc}") from exc
    if v.ndim != 1 or v.size < 2:
        raise ValueError(f"[assets] {key} must be a list of at least 2 numbers, got shape {v.shape}")
    if n is not None and v.size != n:
        raise ValueError(f"[assets] {key} has {v.size} entries but mean has {n}")
    if not np.all(np.isfinite(v)):
        raise ValueError(f"[assets] {key} contains NaN or infinite values")
    return v


def _correlation(value: object, n: int) -> np.ndarray:
    """A common scalar correlation or a full N×N matrix; must give a valid correlation matrix."""
    try:
        c = np.array(value, dtype=float)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"[assets] correlation must be a number or an N×N matrix: {exc}") from exc
    if c.ndim == 0:
        c = np.full((n, n), float(c))
        np.fill_diagonal(c, 1.0)
    if c.shape != (n, n):
        raise ValueError(f"[assets] correlation must be a number or a {n}×{n} matrix, got shape {c.shape}")
    if not np.all(np.isfinite(c)) or not np.allclose(c, c.T) or not np.allclose(np.diag(c), 1.0):
        raise ValueError("[assets] correlation matrix must be finite, symmetric, with unit diagonal")
    if np.min(np.linalg.eigvalsh(c)) <= 0.0:
        raise ValueError("[assets] correlation matrix is not positive definite "
                         f"(a common correlation must lie in (−1/(N−1), 1) = ({-1.0 / (n - 1):.3g}, 1))")
    return c


@dataclass(frozen=True)
class PortfolioTask:
    """N Gaussian assets; θ → x = softmax(θ) → one draw R = rᵀx per rollout."""

    asset_mean: np.ndarray
    asset_cov: np.ndarray
    names: tuple[str, ...]

    name = "portfolio"

    @classmethod
    def from_config(cls, config: Mapping) -> PortfolioTask:
        """Build from the `[assets]` table: mean, std, correlation, optional names."""
        table = config.get("assets")
        if not isinstance(table, Mapping):
            raise ValueError("portfolio config needs an [assets] table")
        mean = _vector(table, "mean")
        n = mean.size
        std = _vector(table, "std", n)
        if np.any(std <= 0.0):
            raise ValueError(f"[assets] std must be > 0 for every asset, got min {std.min():g}")
        corr = _correlation(table.get("correlation", 0.0), n)
        names = table.get("names", [f"asset{i}" for i in range(n)])
        if not isinstance(names, list) or len(names) != n or not all(isinstance(s, str) for s in names):
            raise ValueError(f"[assets] names must be a list of {n} strings")
        cov = std[:, None] * corr * std[None, :]
        return cls(asset_mean=mean, asset_cov=cov, names=tuple(names))

    @property
    def dim(self) -> int:
        return int(self.asset_mean.size)

    def weights(self, thetas: np.ndarray) -> np.ndarray:
        """Portfolio x = softmax(θ) for one θ (dim,) or a batch (n, dim)."""
        t = np.asarray(thetas, dtype=float)
        if t.shape[-1] != self.dim:
            raise ValueError(f"θ has dimension {t.shape[-1]} but there are {self.dim} assets")
        return softmax(t)

    def analytic(self, weights: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Exact (mean, variance) of R = rᵀx for portfolio(s) x: μ_rᵀx and xᵀΣ_r x."""
        x = np.asarray(weights, dtype=float)
        mean = x @ self.asset_mean
        var = np.einsum("...i,ij,...j->...", x, self.asset_cov, x)
        return mean, var

    def returns(self, thetas: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        """One return per θ: an independent asset-return draw r_i, R_i = r_iᵀ softmax(θ_i)."""
        t = np.atleast_2d(thetas)
        return self.returns_with_noise(t, self.draw_noise(t.shape[0], rng))

    def draw_noise(self, n: int, rng: np.random.Generator) -> np.ndarray:
        """n system-noise draws: asset-return vectors r ~ N(μ_r, Σ_r), shape (n, N)."""
        return rng.multivariate_normal(self.asset_mean, self.asset_cov, size=int(n), method="cholesky")

    def returns_with_noise(self, thetas: np.ndarray, noise: np.ndarray) -> np.ndarray:
        """R_i = r_iᵀ softmax(θ_i) for given asset-return draws r_i (n, N)."""
        x = self.weights(np.atleast_2d(thetas))
        r = np.asarray(noise, dtype=float)
        if r.shape != x.shape:
            raise ValueError(f"noise must have shape {x.shape}, got {r.shape}")
        return np.sum(r * x, axis=1)

    def system_risk(self, thetas: np.ndarray, gamma: float) -> np.ndarray:
        """Exact ρ(θ) = J_γ(R | θ) = μ_rᵀx − (γ/2) xᵀΣ_r x (R is Gaussian for a fixed θ)."""
        mean, var = self.analytic(self.weights(np.atleast_2d(thetas)))
        return mean - 0.5 * float(gamma) * var

    def optimal_weights(self, gamma: float) -> np.ndarray:
        """argmax over the simplex of J_γ = μᵀx − (γ/2) xᵀΣx (exact for Gaussian R).

        For γ ≤ 0 the objective is convex, so the optimum is the best single asset; for
        γ > 0 it is a concave QP, solved with SLSQP. Used for reference curves, not training.
        """
        n = self.dim

        def objective(x: np.ndarray) -> float:
            return float(x @ self.asset_mean - 0.5 * gamma * x @ self.asset_cov @ x)

        if gamma <= 0.0:
            return np.eye(n)[int(np.argmax([objective(e) for e in np.eye(n)]))]
        res = minimize(lambda x: -objective(x), np.full(n, 1.0 / n),
                       jac=lambda x: -(self.asset_mean - gamma * self.asset_cov @ x),
                       bounds=[(0.0, 1.0)] * n,
                       constraints=[{"type": "eq", "fun": lambda x: np.sum(x) - 1.0,
                                     "jac": lambda x: np.ones(n)}],
                       method="SLSQP", options={"ftol": 1e-12, "maxiter": 500})
        x = np.clip(res.x, 0.0, None)
        return x / x.sum()
