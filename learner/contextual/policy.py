"""Linear-Gaussian upper-level policy over context features: θ ~ N(M φ(c), Σ).

The context c is what the learner knows of a rollout before it acts (on the arm, the serve
estimate). φ(c) is a feature vector with a constant first entry, so M = [b, W] holds the
offset b and the gain W of θ = W c + b + ε. Σ is full (a Cholesky factor L, Σ = L Lᵀ);
the exploration draw ε = L z, z ~ N(0, I), is the same in every context.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["ContextFeatures", "LinearGaussianPolicy", "check_contexts", "check_batch"]


def check_contexts(contexts: np.ndarray, dim: int, name: str = "contexts") -> np.ndarray:
    """(n, dim) float copy of `contexts`; ValueError naming the problem."""
    c = np.array(contexts, dtype=float, copy=True)
    if c.ndim == 1 and dim == 1:
        c = c[:, None]
    if c.ndim != 2 or c.shape[1] != dim:
        raise ValueError(f"{name} must have shape (n, {dim}), got {c.shape}")
    if c.shape[0] == 0:
        raise ValueError(f"{name} is empty")
    if not np.all(np.isfinite(c)):
        raise ValueError(f"{name} contains NaN or infinite values")
    return c


@dataclass(frozen=True)
class ContextFeatures:
    """φ(c): "linear" = [1, c]; "quadratic" = [1, c, c_i c_j (i ≤ j)]; "constant" = [1].

    The policy's mean uses linear features (θ = W c + b); the value baselines of contextual
    REPS and of the per-context risk use quadratic ones, since a context's value is rarely
    linear in it (for the contextual LQ task it is exactly quadratic).
    """

    context_dim: int
    kind: str = "linear"

    def __post_init__(self) -> None:
        if self.kind not in ("constant", "linear", "quadratic"):
            raise ValueError(f"features kind {self.kind!r}: choose constant, linear or quadratic")
        if int(self.context_dim) < 1:
            raise ValueError(f"context_dim must be >= 1, got {self.context_dim}")

    @property
    def dim(self) -> int:
        m = self.context_dim
        return {"constant": 1, "linear": 1 + m, "quadratic": 1 + m + m * (m + 1) // 2}[self.kind]

    def __call__(self, contexts: np.ndarray) -> np.ndarray:
        c = check_contexts(contexts, self.context_dim)
        ones = np.ones((c.shape[0], 1))
        if self.kind == "constant":
            return ones
        if self.kind == "linear":
            return np.hstack([ones, c])
        i, j = np.triu_indices(self.context_dim)
        return np.hstack([ones, c, c[:, i] * c[:, j]])


class LinearGaussianPolicy:
    """θ ~ N(M φ(c), L Lᵀ) with linear features φ(c) = [1, c]. Immutable."""

    __slots__ = ("_gain", "_chol", "features")

    def __init__(self, gain: np.ndarray, chol: np.ndarray, context_dim: int) -> None:
        self.features = ContextFeatures(context_dim, "linear")
        m = np.array(gain, dtype=float, copy=True)
        if m.ndim != 2 or m.shape[1] != self.features.dim:
            raise ValueError(f"gain must have shape (dim θ, {self.features.dim}) = [b, W], got {m.shape}")
        L = np.tril(np.array(chol, dtype=float, copy=True))
        if L.shape != (m.shape[0], m.shape[0]):
            raise ValueError(f"chol must be ({m.shape[0]}, {m.shape[0]}), got {L.shape}")
        if not (np.all(np.isfinite(m)) and np.all(np.isfinite(L))):
            raise ValueError("gain and chol must be finite")
        if np.any(np.diag(L) <= 0.0):
            raise ValueError("chol must have a positive diagonal (Σ positive definite)")
        m.flags.writeable = False
        L.flags.writeable = False
        self._gain, self._chol = m, L

    @classmethod
    def from_mean(cls, mean: np.ndarray, std: np.ndarray, context_dim: int) -> LinearGaussianPolicy:
        """The context-blind policy N(mean, diag std²) as a contextual one (W = 0)."""
        mu = np.asarray(mean, dtype=float)
        gain = np.zeros((mu.size, 1 + context_dim))
        gain[:, 0] = mu
        return cls(gain, np.diag(np.asarray(std, dtype=float)), context_dim)

    @property
    def gain(self) -> np.ndarray:
        """M = [b, W], shape (dim θ, 1 + dim c)."""
        return self._gain

    @property
    def offset(self) -> np.ndarray:
        return self._gain[:, 0]

    @property
    def weights(self) -> np.ndarray:
        """W, shape (dim θ, dim c)."""
        return self._gain[:, 1:]

    @property
    def chol(self) -> np.ndarray:
        return self._chol

    @property
    def cov(self) -> np.ndarray:
        return self._chol @ self._chol.T

    @property
    def dim(self) -> int:
        return self._gain.shape[0]

    @property
    def context_dim(self) -> int:
        return self.features.context_dim

    def mean(self, contexts: np.ndarray) -> np.ndarray:
        """M φ(c) for each context row: (n, dim θ)."""
        return self.features(contexts) @ self._gain.T

    def sample(self, contexts: np.ndarray, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
        """(θ, z): one θ per context and its standard-normal exploration draw z (θ = Mφ + L z)."""
        mu = self.mean(contexts)
        z = rng.standard_normal(mu.shape)
        return mu + z @ self._chol.T, z

    def whiten(self, thetas: np.ndarray, contexts: np.ndarray) -> np.ndarray:
        """z = L⁻¹(θ − M φ(c)) per row."""
        resid = np.asarray(thetas, dtype=float) - self.mean(contexts)
        return np.linalg.solve(self._chol, resid.T).T

    def log_pdf(self, thetas: np.ndarray, contexts: np.ndarray) -> np.ndarray:
        z = self.whiten(thetas, contexts)
        log_det = 2.0 * float(np.sum(np.log(np.diag(self._chol))))
        return -0.5 * (np.sum(z * z, axis=1) + log_det + self.dim * np.log(2.0 * np.pi))

    def kl(self, old: LinearGaussianPolicy, contexts: np.ndarray) -> float:
        """E_c KL(self(·|c) ‖ old(·|c)) over the given contexts (closed form per context)."""
        if old.dim != self.dim or old.context_dim != self.context_dim:
            raise ValueError("policies of different shapes")
        phi = self.features(contexts)
        d_mean = phi @ (self._gain - old._gain).T                     # (n, d)
        a = np.linalg.solve(old._chol, self._chol)                   # L_old⁻¹ L_new
        trace = float(np.sum(a * a))
        u = np.linalg.solve(old._chol, d_mean.T)                     # L_old⁻¹ Δμ per column
        maha = float(np.mean(np.sum(u * u, axis=0)))
        log_det = 2.0 * float(np.sum(np.log(np.diag(old._chol))) - np.sum(np.log(np.diag(self._chol))))
        return 0.5 * (trace + maha - self.dim + log_det)

    def __repr__(self) -> str:
        return f"LinearGaussianPolicy(dim={self.dim}, context_dim={self.context_dim})"


def check_batch(policy: LinearGaussianPolicy, contexts: np.ndarray, thetas: np.ndarray,
                returns: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Validated copies of one batch for `policy`: contexts (n, dim c), thetas (n, dim θ),
    returns (n,); ValueError naming what does not fit."""
    from learner.risk.entropic import check_returns

    c = check_contexts(contexts, policy.context_dim)
    t = np.array(thetas, dtype=float)
    r = check_returns(returns)
    if t.shape != (c.shape[0], policy.dim) or r.size != c.shape[0]:
        raise ValueError(f"contexts {c.shape}, thetas {t.shape} and returns {r.shape} do not match")
    if not np.all(np.isfinite(t)):
        raise ValueError("thetas contains NaN or infinite values")
    return c, t, r
