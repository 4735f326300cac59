"""Gaussian upper-level policy N(μ, Σ) over a lower-level parameter vector θ.

Two parameterisations, chosen at construction:

* diagonal (give `std`): parameter vector ω = [μ, σ] with σ the per-dimension std;
* full (give `cov`): ω = [μ, vec(L)] with L the lower Cholesky factor (Σ = L Lᵀ, L_kk > 0)
  and vec(L) its lower-triangle entries taken column by column (L_00, L_10, …, L_{d−1,0},
  L_11, …). Column order makes the closed-form Fisher block-diagonal in ω's own order.

Both score functions, the Fisher matrix and the natural gradient are closed form.
"""

from __future__ import annotations

import numpy as np
from scipy.linalg import cho_solve, solve_triangular

__all__ = ["GaussianPolicy"]

_LOG_2PI = float(np.log(2.0 * np.pi))


def _frozen(a: np.ndarray) -> np.ndarray:
    a.flags.writeable = False
    return a


def _as_finite(x: np.ndarray | float, name: str, ndim: int) -> np.ndarray:
    try:
        a = np.array(x, dtype=float, copy=True)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{name} must be numeric: {exc}") from exc
    if a.ndim != ndim:
        raise ValueError(f"{name} must be {ndim}-D, got shape {a.shape}")
    if a.size == 0:
        raise ValueError(f"{name} is empty")
    if not np.all(np.isfinite(a)):
        raise ValueError(f"{name} contains NaN or infinite values")
    return a


class GaussianPolicy:
    """Gaussian search distribution N(μ, Σ), diagonal (`std`) or full (`cov`).

    Immutable: every array it exposes is read-only and updates return new policies.
    """

    __slots__ = ("_mean", "_std", "_chol", "_cov")

    def __init__(self, mean: np.ndarray, cov: np.ndarray | None = None, *,
                 std: np.ndarray | None = None) -> None:
        mu = _as_finite(mean, "mean", 1)
        d = mu.size
        if (cov is None) == (std is None):
            raise ValueError("give exactly one of cov (full covariance) or std (diagonal)")
        self._mean = _frozen(mu)
        if std is not None:
            s = _as_finite(std, "std", 1)
            if s.shape != (d,):
                raise ValueError(f"std must have shape ({d},) like mean, got {s.shape}")
            if np.any(s <= 0.0):
                raise ValueError(f"std must be > 0 in every dimension, got min {s.min():g}")
            self._std = _frozen(s)
            self._chol = None
            self._cov = _frozen(np.diag(s * s))
        else:
            c = _as_finite(cov, "cov", 2)
            if c.shape != (d, d):
                raise ValueError(f"cov must have shape ({d}, {d}) to match mean, got {c.shape}")
            scale = float(np.max(np.abs(c)))
            if not np.allclose(c, c.T, rtol=1e-10, atol=1e-12 * scale):
                raise ValueError("cov is not symmetric")
            c = 0.5 * (c + c.T)
            try:
                chol = np.linalg.cholesky(c)
            except np.linalg.LinAlgError as exc:
                raise ValueError("cov is not positive definite (Cholesky failed)") from exc
            self._set_full(c, chol)

    def _set_full(self, cov: np.ndarray, chol: np.ndarray) -> None:
        self._std = None
        self._chol = _frozen(chol)
        self._cov = _frozen(cov)

    @classmethod
    def _from_chol(cls, mean: np.ndarray, chol: np.ndarray) -> GaussianPolicy:
        """Build a full policy from a Cholesky factor without refactorising Σ."""
        self = cls.__new__(cls)
        self._mean = _frozen(np.array(mean, dtype=float))
        chol = np.tril(np.array(chol, dtype=float))
        diag = np.diag(chol)
        if not np.all(np.isfinite(chol)):
            raise ValueError("Cholesky factor contains NaN or infinite values")
        if np.any(diag == 0.0):
            raise ValueError("Cholesky factor has a zero diagonal entry: covariance is singular")
        chol = chol * np.sign(diag)[None, :]  # flipping a column's sign leaves Σ unchanged
        self._set_full(chol @ chol.T, chol)
        return self

    # ---- properties -------------------------------------------------------------------
    @property
    def mean(self) -> np.ndarray:
        return self._mean

    @property
    def cov(self) -> np.ndarray:
        return self._cov

    @property
    def std(self) -> np.ndarray:
        """Per-dimension standard deviation sqrt(diag Σ)."""
        if self._std is not None:
            return self._std
        return _frozen(np.sqrt(np.diag(self._cov)))

    @property
    def chol(self) -> np.ndarray:
        """Lower Cholesky factor L of Σ (diagonal matrix of std for a diagonal policy)."""
        if self._chol is not None:
            return self._chol
        return _frozen(np.diag(self._std))

    @property
    def dim(self) -> int:
        return self._mean.size

    @property
    def diagonal(self) -> bool:
        return self._std is not None

    @property
    def n_params(self) -> int:
        d = self.dim
        return 2 * d if self.diagonal else d + d * (d + 1) // 2

    @property
    def scale_index(self) -> np.ndarray:
        """Positions in `params()` of σ_k (diagonal) or L_kk (full): these must stay > 0."""
        d = self.dim
        if self.diagonal:
            return np.arange(d, 2 * d)
        rows, cols = self._tril_index()
        return d + np.flatnonzero(rows == cols)

    def __repr__(self) -> str:
        kind = "diagonal" if self.diagonal else "full"
        return f"GaussianPolicy(dim={self.dim}, {kind})"

    # ---- sampling and densities -------------------------------------------------------
    def _tril_index(self) -> tuple[np.ndarray, np.ndarray]:
        cols, rows = np.triu_indices(self.dim)  # column-major walk of the lower triangle
        return rows, cols

    def check_thetas(self, thetas: np.ndarray, name: str = "thetas") -> np.ndarray:
        """Return `thetas` as a new (n, dim) float array; raise ValueError on bad shape/values."""
        t = np.array(thetas, dtype=float, copy=True)
        if t.ndim != 2:
            raise ValueError(f"{name} must be 2-D (n, {self.dim}), got shape {t.shape}")
        if t.shape[0] == 0:
            raise ValueError(f"{name} is empty: need at least one sample")
        if t.shape[1] != self.dim:
            raise ValueError(f"{name} has dimension {t.shape[1]} but the policy has dim {self.dim}")
        if not np.all(np.isfinite(t)):
            raise ValueError(f"{name} contains NaN or infinite values")
        return t

    def sample(self, n: int, rng: np.random.Generator) -> np.ndarray:
        """Draw n parameter vectors, shape (n, dim), from `rng` only."""
        if int(n) != n or n < 1:
            raise ValueError(f"n must be a positive integer, got {n!r}")
        z = rng.standard_normal((int(n), self.dim))
        if self.diagonal:
            return self._mean + z * self._std
        return self._mean + z @ self._chol.T

    def _whiten(self, t: np.ndarray) -> np.ndarray:
        """z = L⁻¹(θ − μ), row-wise."""
        delta = t - self._mean
        if self.diagonal:
            return delta / self._std
        return solve_triangular(self._chol, delta.T, lower=True).T

    def _log_det(self) -> float:
        """log det Σ."""
        diag = self._std if self.diagonal else np.diag(self._chol)
        return 2.0 * float(np.sum(np.log(diag)))

    def log_pdf(self, thetas: np.ndarray) -> np.ndarray:
        """log N(θ_i; μ, Σ) for each row, shape (n,)."""
        t = self.check_thetas(thetas)
        z = self._whiten(t)
        return -0.5 * (self.dim * _LOG_2PI + self._log_det() + np.sum(z * z, axis=1))

    # ---- parameter vector ---------------------------------------------------------------
    def params(self) -> np.ndarray:
        """ω: [μ, σ] (diagonal) or [μ, vec(L)] with L's lower triangle column by column."""
        if self.diagonal:
            return np.concatenate([self._mean, self._std])
        rows, cols = self._tril_index()
        return np.concatenate([self._mean, self._chol[rows, cols]])

    def with_params(self, vec: np.ndarray) -> GaussianPolicy:
        """A new policy of the same kind with parameter vector `vec` (see `params`)."""
        v = _as_finite(vec, "params", 1)
        d = self.dim
        if v.size != self.n_params:
            raise ValueError(f"params must have {self.n_params} entries, got {v.size}")
        if self.diagonal:
            return GaussianPolicy(v[:d], std=v[d:])
        rows, cols = self._tril_index()
        chol = np.zeros((d, d))
        chol[rows, cols] = v[d:]
        return GaussianPolicy._from_chol(v[:d], chol)

    def score(self, thetas: np.ndarray) -> np.ndarray:
        """∇_ω log π(θ_i), shape (n, n_params), in the order of `params`.

        Diagonal: ∂/∂μ = (θ−μ)/σ², ∂/∂σ = ((θ−μ)² − σ²)/σ³.
        Full: ∂/∂μ = Σ⁻¹(θ−μ), ∂/∂L = tril(Σ⁻¹(θ−μ) zᵀ − L⁻ᵀ) with z = L⁻¹(θ−μ).
        """
        t = self.check_thetas(thetas)
        z = self._whiten(t)
        if self.diagonal:
            s = self._std
            return np.hstack([z / s, (z * z - 1.0) / s])
        u = solve_triangular(self._chol.T, z.T, lower=False).T  # Σ⁻¹(θ−μ) = L⁻ᵀ z
        rows, cols = self._tril_index()
        linv_t = solve_triangular(self._chol, np.eye(self.dim), lower=True).T  # L⁻ᵀ
        d_chol = u[:, rows] * z[:, cols] - linv_t[rows, cols]
        return np.hstack([u, d_chol])

    # ---- information geometry ---------------------------------------------------------
    def _precision(self) -> np.ndarray:
        if self.diagonal:
            return np.diag(1.0 / self._std**2)
        return cho_solve((self._chol, True), np.eye(self.dim))

    def _chol_blocks(self) -> list[np.ndarray]:
        """Fisher blocks for the Cholesky columns: Σ⁻¹[j:, j:] + e₀e₀ᵀ / L_jj²."""
        prec = self._precision()
        blocks = []
        for j in range(self.dim):
            b = prec[j:, j:].copy()
            b[0, 0] += 1.0 / self._chol[j, j] ** 2
            blocks.append(b)
        return blocks

    def fisher(self) -> np.ndarray:
        """Closed-form Fisher information E[score scoreᵀ] in the `params` coordinates.

        Diagonal: diag(1/σ², 2/σ²). Full: Σ⁻¹ for μ and, per Cholesky column j, the block
        Σ⁻¹[j:, j:] + e₀e₀ᵀ/L_jj² (from F(dL) = ‖L⁻¹dL‖²_F + Σ_k (dL_kk/L_kk)²).
        """
        d = self.dim
        if self.diagonal:
            inv_var = 1.0 / self._std**2
            return np.diag(np.concatenate([inv_var, 2.0 * inv_var]))
        f = np.zeros((self.n_params, self.n_params))
        f[:d, :d] = self._precision()
        start = d
        for b in self._chol_blocks():
            k = b.shape[0]
            f[start:start + k, start:start + k] = b
            start += k
        return f

    def natural_gradient(self, grad: np.ndarray) -> np.ndarray:
        """F⁻¹ grad using the block structure of the Fisher (no dense n_params² solve)."""
        g = _as_finite(grad, "grad", 1)
        if g.size != self.n_params:
            raise ValueError(f"grad must have {self.n_params} entries, got {g.size}")
        d = self.dim
        if self.diagonal:
            var = self._std**2
            return np.concatenate([var * g[:d], 0.5 * var * g[d:]])
        out = np.empty_like(g)
        out[:d] = self._cov @ g[:d]
        start = d
        for b in self._chol_blocks():
            k = b.shape[0]
            out[start:start + k] = np.linalg.solve(b, g[start:start + k])
            start += k
        return out

    def kl(self, other: GaussianPolicy) -> float:
        """KL(self ‖ other) = ½[tr(Σo⁻¹Σs) + ΔμᵀΣo⁻¹Δμ − d + log det Σo − log det Σs]."""
        if not isinstance(other, GaussianPolicy):
            raise ValueError(f"other must be a GaussianPolicy, got {type(other).__name__}")
        if other.dim != self.dim:
            raise ValueError(f"dimension mismatch: {self.dim} vs {other.dim}")
        dmu = other._mean - self._mean
        if other.diagonal and self.diagonal:
            ratio = (self._std / other._std) ** 2
            maha = float(np.sum((dmu / other._std) ** 2))
            return 0.5 * float(np.sum(ratio - 1.0 - np.log(ratio)) + maha)
        lo = other.chol
        a = solve_triangular(lo, self.chol, lower=True)  # Lo⁻¹ Ls
        m = solve_triangular(lo, dmu, lower=True)
        trace = float(np.sum(a * a))
        return 0.5 * (trace + float(m @ m) - self.dim + other._log_det() - self._log_det())

    def copy(self) -> GaussianPolicy:
        """An independent policy with bit-identical mean and covariance."""
        if self.diagonal:
            return GaussianPolicy(self._mean, std=self._std)
        new = GaussianPolicy.__new__(GaussianPolicy)
        new._mean = _frozen(self._mean.copy())
        new._set_full(self._cov.copy(), self._chol.copy())
        return new

    def entropy(self) -> float:
        return 0.5 * (self.dim * (1.0 + _LOG_2PI) + self._log_det())
