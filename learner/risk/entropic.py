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
    "entropic_risk_rows",
    "plugin_bias_correction",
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


def _check_matrix(returns: np.ndarray, name: str = "returns") -> np.ndarray:
    r = np.array(returns, dtype=float, copy=True)
    if r.ndim != 2 or r.shape[0] == 0 or r.shape[1] == 0:
        raise ValueError(f"{name} must be a non-empty 2-D array (samples × serves), got shape {r.shape}")
    bad = ~np.isfinite(r)
    if bad.any():
        i, k = np.argwhere(bad)[0]
        raise ValueError(f"{name} contains NaN or infinite values (first at sample {i}, serve {k})")
    return r


def _row_log_mean_exp_centred(y: np.ndarray) -> np.ndarray:
    """Row-wise `_log_mean_exp_centred` for an (N, K) matrix of near-zero-mean rows."""
    top = np.max(y, axis=1)
    small = top <= _SERIES_LIMIT
    out = np.empty(y.shape[0])
    if small.any():
        out[small] = np.log1p(np.mean(np.expm1(y[small]), axis=1))
    if (~small).any():
        big = y[~small]
        t = top[~small]
        out[~small] = t + np.log(np.mean(np.exp(big - t[:, None]), axis=1))
    return out


def entropic_risk_rows(returns: np.ndarray, gamma: float) -> np.ndarray:
    """`entropic_risk` of every row of an (N, K) matrix: ρ_i = −(1/γ) log mean_k exp(−γ R_ik).

    The plug-in estimate of J_γ from the K returns of one sample; same stable form as
    `entropic_risk` (row i gives exactly entropic_risk(returns[i], γ) up to rounding).
    """
    r = _check_matrix(returns)
    g = check_gamma(gamma)
    mean = np.mean(r, axis=1)
    if g == 0.0:
        return mean
    return mean - _row_log_mean_exp_centred(-g * (r - mean[:, None])) / g


def plugin_bias_correction(returns: np.ndarray, gamma: float) -> np.ndarray:
    """First-order (delta-method) bias of the plug-in J_γ of each row, to subtract from it.

    E[Ĵ_K] = J_γ + (1/(2γK))·(E[e^{−2γR}]/E[e^{−γR}]² − 1) + O(1/K²). With the normalised
    weights w_k = softmax(−γR_ik) the plug-in of that term is Σ_k (w_k − 1/K)²/(2γ)
    (= (1/ESS − 1/K)/(2γ)), ≈ γ s²/(2K) for small γ (s² the row's 1/K variance), 0 at γ = 0.
    Computed through expm1 so it keeps its digits as γ → 0. Shape (N,).
    """
    r = _check_matrix(returns)
    g = check_gamma(gamma)
    if g == 0.0:
        return np.zeros(r.shape[0])
    k = r.shape[1]
    y = -g * (r - np.mean(r, axis=1, keepdims=True))
    top = np.max(y, axis=1, keepdims=True)
    # w − 1/K = (e^y − mean e^y)/(K mean e^y); expm1 around 0 (small) or around the max (large)
    shift = np.where(top <= _SERIES_LIMIT, 0.0, top)
    e = np.expm1(y - shift)
    dev = (e - np.mean(e, axis=1, keepdims=True)) / (k * (1.0 + np.mean(e, axis=1, keepdims=True)))
    return np.sum(dev * dev, axis=1) / (2.0 * g)
