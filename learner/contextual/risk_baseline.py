"""The entropic risk of each context, ψ(c) ≈ ρ_γ(R | c), fitted to one sample per context.

ρ_γ(R | c) = −(1/γ) log E[exp(−γR) | c] is the stationary point in ψ of
E[ψ − (1/γ)(exp(−γ(R − ψ)) − 1) | c] (its derivative 1 − E[exp(−γ(R − ψ))] vanishes exactly
at ψ = ρ_γ). Over a batch with ψ(c) = vᵀφ(c) the same condition is met by the minimiser of

    H(v) = mean_i (expm1(x_i) − x_i)/γ²,   x_i = −γ (R_i − vᵀφ(c_i)),

which is convex for either sign of γ (H'' = mean e^{x} φφᵀ) and tends to least squares
½ mean (R_i − vᵀφ_i)² as γ → 0, so ψ is continuous through γ = 0 (the conditional mean).
With φ = [1] (one context) ψ is the batch's entropic risk itself. H is minimised by damped
Newton steps from the least-squares fit (its Hessian is closed form and cheap).
"""

from __future__ import annotations

import numpy as np

from learner.risk.entropic import check_gamma, check_returns

__all__ = ["fit_risk_baseline", "risk_weights", "BaselineFitError"]


class BaselineFitError(ValueError):
    """The per-context risk baseline could not be fitted (no convergence)."""


def _objective(v: np.ndarray, phi: np.ndarray, r: np.ndarray, g: float) -> tuple[float, np.ndarray]:
    resid = r - phi @ v
    if g == 0.0:
        return 0.5 * float(np.mean(resid**2)), -(phi.T @ resid) / r.size
    x = np.clip(-g * resid, -700.0, 700.0)
    e = np.expm1(x)
    value = float(np.mean(e - x)) / (g * g)
    grad = (phi.T @ e) / (r.size * g)
    return value, grad


def _newton(v: np.ndarray, phi: np.ndarray, r: np.ndarray, g: float, reg: float,
            max_iter: int = 100) -> np.ndarray:
    """Damped Newton on the convex H + ½ reg |v|² (Hessian mean e^{x} φφᵀ + reg I)."""
    def total(x: np.ndarray) -> float:
        return _objective(x, phi, r, g)[0] + 0.5 * reg * float(x @ x)

    for _ in range(max_iter):
        value, grad = _objective(v, phi, r, g)
        grad = grad + reg * v
        if float(np.max(np.abs(grad))) < 1e-10:
            return v
        x = np.clip(-g * (r - phi @ v), -700.0, 700.0)
        hess = (phi.T * np.exp(x)) @ phi / r.size + reg * np.eye(v.size)
        step = np.linalg.solve(hess, grad)
        f0, t = value + 0.5 * reg * float(v @ v), 1.0
        while total(v - t * step) > f0 - 1e-4 * t * float(grad @ step) and t > 1e-12:
            t *= 0.5
        v = v - t * step
    _, grad = _objective(v, phi, r, g)
    if not np.all(np.isfinite(v)) or float(np.max(np.abs(grad + reg * v))) > 1e-6:
        raise BaselineFitError(f"risk baseline not solved at γ·spread = {g:g}: gradient "
                               f"{float(np.max(np.abs(grad + reg * v))):.2e}")
    return v


def fit_risk_baseline(features: np.ndarray, returns: np.ndarray, gamma: float,
                      ridge: float = 1e-9) -> np.ndarray:
    """Coefficients v of ψ(c) = vᵀφ(c) (see the module docstring); features (n, k), returns (n,).

    Works in units of the returns' spread (ρ_γ(a + sX) = a + s·ρ_{γs}(X)), starting from the
    least-squares fit; a tiny ridge keeps H strictly convex when features are collinear.
    """
    r = check_returns(returns)
    g = check_gamma(gamma)
    phi = np.asarray(features, dtype=float)
    if phi.ndim != 2 or phi.shape[0] != r.size:
        raise ValueError(f"features must be (n, k) with n = {r.size}, got {phi.shape}")
    scale = float(np.std(r)) or 1.0
    shift = float(np.mean(r))
    unit = (r - shift) / scale
    gu = g * scale
    reg = ridge * float(np.mean(np.sum(phi * phi, axis=1)))
    v0, *_ = np.linalg.lstsq(phi, unit, rcond=None)
    if gu == 0.0:
        v = v0
    else:
        v = _newton(v0, phi, unit, gu, reg)
    out = v * scale
    out[0] += shift   # φ's first feature is the constant 1
    return out


def risk_weights(features: np.ndarray, returns: np.ndarray, gamma: float) -> tuple[np.ndarray, np.ndarray]:
    """(u, ψ): per-sample weights of the per-context entropic-risk gradient and the baseline.

    u_i = −expm1(−γ(R_i − ψ(c_i)))/γ, the risk-sensitive advantage (R_i − ψ(c_i) at γ = 0):
    ∇ E_c ρ_γ(R | c) = E[u ∇ log π(θ | c)]. At the fitted ψ, Σ u_i φ(c_i) = 0, so the
    weights carry no part that a context alone explains.
    """
    r = check_returns(returns)
    g = check_gamma(gamma)
    phi = np.asarray(features, dtype=float)
    v = fit_risk_baseline(phi, r, g)
    psi = phi @ v
    if g == 0.0:
        return r - psi, psi
    return -np.expm1(np.clip(-g * (r - psi), -700.0, 700.0)) / g, psi
