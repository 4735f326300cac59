"""A contextual policy whose gain lies in a fixed subspace: θ = b + ε + A (W φ(c)), A the
(dim θ × k) basis of the adaptation space, W (k × dim c) what the learner fits.

Both updates reduce to the unconstrained one followed by one projection. The weighted
maximum-likelihood fit of (b, W) under the policy's Gaussian, i.e. the weighted least
squares over vec(W) with regressors φᵀ ⊗ A in the metric Σ⁻¹,

    min_{b, W} Σ_i p_i (θ_i − b − A W c_i)ᵀ Σ⁻¹ (θ_i − b − A W c_i),

factorises because every sample has the same metric: with the unconstrained solution
[b_u, W_u] and the weighted mean context c̄,

    W = (Aᵀ Σ⁻¹ A)⁻¹ Aᵀ Σ⁻¹ W_u,    b = b_u + (W_u − A W) c̄.

The same map is the Fisher-metric projection of a natural-gradient step of M = [b, W_full]
onto {[b, A W]} (the Fisher of the linear-Gaussian mean is E[φφᵀ] ⊗ Σ⁻¹), so the
constrained natural gradient is the projected unconstrained one.
"""

from __future__ import annotations

import numpy as np

__all__ = ["check_basis", "project_gain", "reduced_weights"]


def check_basis(basis: np.ndarray, dim: int) -> np.ndarray:
    """A float copy of a (dim, k) basis of full column rank; ValueError otherwise."""
    a = np.array(basis, dtype=float, copy=True)
    if a.ndim != 2 or a.shape[0] != dim or not 1 <= a.shape[1] <= dim:
        raise ValueError(f"adaptation basis must be ({dim}, k) with 1 <= k <= {dim}, got {a.shape}")
    if not np.all(np.isfinite(a)) or np.linalg.matrix_rank(a) < a.shape[1]:
        raise ValueError("adaptation basis must be finite and of full column rank")
    return a


def _metric_projector(basis: np.ndarray, chol: np.ndarray) -> np.ndarray:
    """(Aᵀ Σ⁻¹ A)⁻¹ Aᵀ Σ⁻¹ for Σ = L Lᵀ, via the whitened basis L⁻¹ A (k × dim θ)."""
    wa = np.linalg.solve(chol, basis)                                   # L⁻¹ A
    gram = wa.T @ wa
    return np.linalg.solve(gram, np.linalg.solve(chol.T, wa).T)         # (AᵀΣ⁻¹A)⁻¹ AᵀL⁻ᵀL⁻¹


def project_gain(gain: np.ndarray, basis: np.ndarray, chol: np.ndarray,
                 mean_context: np.ndarray) -> np.ndarray:
    """[b, A W] from an unconstrained M = [b_u, W_u] (dim θ × (1 + dim c)), see the module
    docstring; chol is L of the metric Σ = L Lᵀ, mean_context c̄ the (weighted) mean context."""
    m = np.asarray(gain, dtype=float)
    w_red = _metric_projector(basis, np.asarray(chol, dtype=float)) @ m[:, 1:]
    w_full = basis @ w_red
    out = np.empty_like(m)
    out[:, 1:] = w_full
    out[:, 0] = m[:, 0] + (m[:, 1:] - w_full) @ np.asarray(mean_context, dtype=float)
    return out


def reduced_weights(weights: np.ndarray, basis: np.ndarray) -> np.ndarray:
    """W (k × dim c) with A W = weights (least squares; exact for a gain in the span)."""
    w, *_ = np.linalg.lstsq(np.asarray(basis, dtype=float), np.asarray(weights, dtype=float), rcond=None)
    return w
