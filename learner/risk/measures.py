"""Risk measures of a return distribution beside the entropic one: CVaR and mean–variance.

Each measure ρ maps the returns of a batch to one number (higher is better, like R) and
gives the per-sample weights u_i of its likelihood-ratio gradient, ∇ρ ≈ mean_i u_i ∇log π(θ_i),
centred so that they carry no constant part:

* ``entropic`` (γ): ρ = −(1/γ) log E[exp(−γR)] (the seed's; `learner.risk.entropic`), u from eq. 3.
* ``cvar`` (α ∈ (0, 1]): the mean of the worst α-fraction of returns (lower tail),
  ρ = E[R | R ≤ q_α], q_α the α-quantile. Gradient (Tamar, Glassner, Mannor 2015):
  ∇ρ = (1/α) E[1{R ≤ q_α}(R − q_α) ∇log π], so u_i = 1{R_i ≤ q̂}(R_i − q̂)/α.
  α = 1 is the mean.
* ``mean_variance`` (λ ≥ 0): ρ = E[R] − λ Var[R]. ∇Var = E[∇log π (R − μ)²], so
  u_i = R_i − λ(R_i − R̄)². λ = 0 is the mean.

Plug-in estimators and their bias on N samples (stated, tested in tests/learner/test_risk_measures.py):
the entropic plug-in is biased by (1/(2γN))(E e^{−2γR}/(E e^{−γR})² − 1) + O(1/N²) (low for
γ > 0); the CVaR plug-in (mean of the ⌈αN⌉ lowest returns) is biased high by O(1/N) for a
continuous distribution, i.e. it understates the tail (0.12 at N = 20, α = 0.1, standard
normal); mean–variance uses the unbiased sample variance (ddof = 1) and is unbiased.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Protocol

import numpy as np

from learner.risk.entropic import check_gamma, check_returns, entropic_risk, entropic_risk_rows, transformed_returns

__all__ = ["RiskMeasure", "Entropic", "CVaR", "MeanVariance", "MEASURES", "make_measure",
           "risk_summary"]


class RiskMeasure(Protocol):
    name: str

    @property
    def neutral(self) -> bool: ...

    def value(self, returns: np.ndarray) -> float: ...

    def rows(self, returns: np.ndarray) -> np.ndarray: ...

    def advantages(self, returns: np.ndarray) -> np.ndarray: ...


def _matrix(returns: np.ndarray) -> np.ndarray:
    r = np.asarray(returns, dtype=float)
    if r.ndim != 2 or r.size == 0 or not np.all(np.isfinite(r)):
        raise ValueError(f"returns must be a finite, non-empty (N, K) matrix, got shape {r.shape}")
    return r


@dataclass(frozen=True)
class Entropic:
    gamma: float = 0.0
    name: str = "entropic"

    def __post_init__(self) -> None:
        object.__setattr__(self, "gamma", check_gamma(self.gamma))

    @property
    def neutral(self) -> bool:
        return self.gamma == 0.0

    def value(self, returns: np.ndarray) -> float:
        return entropic_risk(returns, self.gamma)

    def rows(self, returns: np.ndarray) -> np.ndarray:
        return entropic_risk_rows(_matrix(returns), self.gamma)

    def advantages(self, returns: np.ndarray) -> np.ndarray:
        return transformed_returns(returns, self.gamma, additive_baseline=True)


@dataclass(frozen=True)
class CVaR:
    alpha: float = 0.1
    name: str = "cvar"

    def __post_init__(self) -> None:
        a = float(self.alpha)
        if not (math.isfinite(a) and 0.0 < a <= 1.0):
            raise ValueError(f"cvar alpha = {self.alpha!r}: must be in (0, 1] (the tail fraction; 1 = the mean)")
        object.__setattr__(self, "alpha", a)

    @property
    def neutral(self) -> bool:
        return self.alpha == 1.0

    def _tail_count(self, n: int) -> int:
        return max(1, math.ceil(self.alpha * n - 1e-12))

    def value(self, returns: np.ndarray) -> float:
        r = np.sort(check_returns(returns))
        return float(np.mean(r[: self._tail_count(r.size)]))

    def rows(self, returns: np.ndarray) -> np.ndarray:
        r = np.sort(_matrix(returns), axis=1)
        return np.mean(r[:, : self._tail_count(r.shape[1])], axis=1)

    def advantages(self, returns: np.ndarray) -> np.ndarray:
        r = check_returns(returns)
        q = float(np.sort(r)[self._tail_count(r.size) - 1])    # the empirical α-quantile
        u = np.where(r <= q, r - q, 0.0) / self.alpha
        return u - np.mean(u)


@dataclass(frozen=True)
class MeanVariance:
    lam: float = 0.0
    name: str = "mean_variance"

    def __post_init__(self) -> None:
        lam = float(self.lam)
        if not (math.isfinite(lam) and lam >= 0.0):
            raise ValueError(f"mean_variance lambda = {self.lam!r}: must be a finite number >= 0")
        object.__setattr__(self, "lam", lam)

    @property
    def neutral(self) -> bool:
        return self.lam == 0.0

    def value(self, returns: np.ndarray) -> float:
        r = check_returns(returns)
        var = float(np.var(r, ddof=1)) if r.size > 1 else 0.0
        return float(np.mean(r)) - self.lam * var

    def rows(self, returns: np.ndarray) -> np.ndarray:
        r = _matrix(returns)
        var = np.var(r, axis=1, ddof=1) if r.shape[1] > 1 else np.zeros(r.shape[0])
        return np.mean(r, axis=1) - self.lam * var

    def advantages(self, returns: np.ndarray) -> np.ndarray:
        r = check_returns(returns)
        u = r - self.lam * (r - np.mean(r)) ** 2
        return u - np.mean(u)


MEASURES = ("entropic", "cvar", "mean_variance")


def make_measure(kind: str, param: float) -> RiskMeasure:
    """The measure `kind` ("entropic" γ, "cvar" α, "mean_variance" λ) at `param`."""
    if kind == "entropic":
        return Entropic(param)
    if kind == "cvar":
        return CVaR(param)
    if kind == "mean_variance":
        return MeanVariance(param)
    raise ValueError(f"risk measure {kind!r}: choose from {', '.join(MEASURES)}")


def risk_summary(returns: np.ndarray, gamma: float) -> dict[str, float]:
    """The figures every run logs per iteration: J_γ at the run's γ, CVaR_0.1 and the mean."""
    r = check_returns(returns)
    return {"J_gamma": entropic_risk(r, gamma), "CVaR_0.1": CVaR(0.1).value(r), "mean": float(np.mean(r))}
