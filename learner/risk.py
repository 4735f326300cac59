"""Entropic risk J_γ(R) = −(1/γ) log E[exp(−γR)] on a batch of returns (seed paper eq. 1).

γ > 0 is risk-averse, γ < 0 risk-seeking and γ = 0 the plain mean. The sample estimate is
a log-mean-exp written around the batch mean, so it stays accurate when |γ| is tiny (where
the naive form loses every digit of the variance term) and it never overflows for large |γ|.
"""

from __future__ import annotations

import numpy as np

__all__ = [
    "check_returns",
    "check_gamma",
    "entropic_risk",
    "log_partition",
    "entropic_weights",
    "transformed_returns",
]

# Below this spread of −γ(R − R̄) the expm1/log1p form is exact enough and cannot overflow.
_SERIES_LIMIT = 1.0


def check_returns(returns: np.ndarray, name: str = "returns") -> np.ndarray:
    """Return `returns` as a new 1-D float array; raise ValueError if empty or not finite."""
    r = np.array(returns, dtype=float, copy=True)
    if r.ndim != 1:
        raise ValueError(f"{name} must be 1-D (one return per sample), got shape {r.shape}")
    if r.size == 0:
        raise ValueError(f"{name} is empty: need at least one return")
    bad = ~np.isfinite(r)
    if bad.any():
        idx = np.flatnonzero(bad)[:5].tolist()
        raise ValueError(f"{name} contains NaN or infinite values (at indices {idx})")
    return r


def check_gamma(gamma: float) -> float:
    """Return γ as a float; raise ValueError if it is not a finite real number."""
    try:
        g = float(gamma)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"gamma must be a real number, got {gamma!r}") from exc
    if not np.isfinite(g):
        raise ValueError(f"gamma must be finite, got {g}")
    return g


def _log_mean_exp_centred(y: np.ndarray) -> float:
    """log mean exp(y) for y with (near) zero mean, accurate for tiny and huge |y|."""
    top = float(np.max(y))
    if top <= _SERIES_LIMIT:
        # mean(exp(y)) = 1 + mean(expm1(y)); keeps the O(y²) part that log(mean(exp)) rounds off
        return float(np.log1p(np.mean(np.expm1(y))))
    return top + float(np.log(np.mean(np.exp(y - top))))


def entropic_risk(returns: np.ndarray, gamma: float) -> float:
    """Sample entropic risk −(1/γ) log mean exp(−γ R_i); exactly the mean at γ = 0.

    Written as R̄ − (1/γ) log mean exp(−γ(R_i − R̄)) so that the result is continuous
    through γ = 0 (≈ R̄ − γ Var/2 for small |γ|) without cancellation.
    """
    r = check_returns(returns)
    g = check_gamma(gamma)
    mean = float(np.mean(r))
    if g == 0.0:
        return mean
    return mean - _log_mean_exp_centred(-g * (r - mean)) / g


def log_partition(returns: np.ndarray, gamma: float) -> float:
    """The log-partition baseline ψ_γ = −(1/γ) log E[exp(−γR)] of eq. 3 (sample estimate).

    In the seed's sign convention ψ_γ equals the entropic risk itself; it is kept as its own
    name because eq. 3 uses it as the multiplicative baseline.
    """
    return entropic_risk(returns, gamma)


def entropic_weights(returns: np.ndarray, gamma: float) -> np.ndarray:
    """Normalised sample weights softmax(−γR): w_i ∝ exp(−γ R_i), uniform at γ = 0."""
    r = check_returns(returns)
    g = check_gamma(gamma)
    if g == 0.0:
        return np.full(r.size, 1.0 / r.size)
    y = -g * r
    e = np.exp(y - np.max(y))
    return e / np.sum(e)


def transformed_returns(returns: np.ndarray, gamma: float, additive_baseline: bool = False) -> np.ndarray:
    """The exponentially transformed reward in the braces of eq. 3, −(1/γ) exp(−γ(R_i − ψ_γ)).

    Computed as −1/γ + A_i with A_i = −expm1(−γ(R_i − ψ_γ))/γ, which tends to R_i − R̄ as
    γ → 0. With `additive_baseline` the batch mean is subtracted (the −1/γ disappears); that
    centred form is also what γ = 0 returns exactly (R_i − R̄), since without a baseline the
    transformed reward has no limit at γ = 0.
    """
    r = check_returns(returns)
    g = check_gamma(gamma)
    if g == 0.0:
        return r - np.mean(r)
    psi = entropic_risk(r, g)
    a = -np.expm1(-g * (r - psi)) / g
    if additive_baseline:
        return a - np.mean(a)
    return a - 1.0 / g
