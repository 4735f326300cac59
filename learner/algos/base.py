"""The shared updater interface: (policy, θ samples, returns) → (new policy, diagnostics)."""

from __future__ import annotations

from abc import ABC, abstractmethod
from typing import ClassVar

import numpy as np

from learner.policy import GaussianPolicy
from learner.risk.entropic import check_returns, entropic_risk
from learner.risk.measures import CVaR, Entropic, MeanVariance, RiskMeasure

__all__ = ["PolicyUpdater", "check_batch", "apply_step", "batch_diagnostics", "resolve_measure"]

# Halvings tried before giving up on a step that leaves the valid parameter set (σ ≤ 0).
_MAX_HALVINGS = 40


class PolicyUpdater(ABC):
    """One policy-search update per call; the caller samples θ ~ π and evaluates R(θ).

    `update` never mutates its arguments. Diagnostics always hold "J_gamma" (entropic risk
    of the batch's returns at the updater's γ), "mean_return" and "kl" = KL(new ‖ old).
    Values are floats, except where a quantity is undefined for the batch (REPS's "eta"
    and "gamma_equiv" when its KL bound is inactive): None.
    """

    name: str = ""
    # The constructor's keyword parameters other than γ (the [train.<algo>] keys a task file
    # or --set may give) and whether it takes γ: declared, so the settings need not inspect it.
    params: ClassVar[tuple[str, ...]] = ()
    takes_gamma: ClassVar[bool] = False

    @abstractmethod
    def update(self, policy: GaussianPolicy, thetas: np.ndarray,
               returns: np.ndarray) -> tuple[GaussianPolicy, dict[str, float | None]]:
        """Return the updated policy and a dict of diagnostics (floats, None if undefined)."""
        raise NotImplementedError

    def __repr__(self) -> str:
        fields = ", ".join(f"{k}={v!r}" for k, v in vars(self).items() if not k.startswith("_"))
        return f"{type(self).__name__}({fields})"


def check_batch(policy: GaussianPolicy, thetas: np.ndarray,
                returns: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Validated copies of (thetas (n, dim), returns (n,)); ValueError naming the problem."""
    if not isinstance(policy, GaussianPolicy):
        raise ValueError(f"policy must be a GaussianPolicy, got {type(policy).__name__}")
    t = policy.check_thetas(thetas)
    r = check_returns(returns)
    if r.size != t.shape[0]:
        raise ValueError(f"thetas has {t.shape[0]} samples but returns has {r.size}")
    return t, r


def check_positive(value: float, name: str) -> float:
    v = float(value)
    if not np.isfinite(v) or v <= 0.0:
        raise ValueError(f"{name} must be a finite number > 0, got {value!r}")
    return v


def apply_step(policy: GaussianPolicy, step: np.ndarray) -> tuple[GaussianPolicy, float]:
    """policy.with_params(ω + s·step) with the largest s in {1, ½, ¼, …} that keeps σ > 0.

    Gradient steps in the std (or Cholesky-diagonal) coordinates can cross zero; halving
    the whole step keeps its direction instead of clipping single coordinates. Returns
    the policy and the scale s used.
    """
    omega = policy.params()
    idx = policy.scale_index
    scale = 1.0
    for _ in range(_MAX_HALVINGS):
        candidate = omega + scale * step
        if np.all(candidate[idx] > 0.0):
            return policy.with_params(candidate), scale
        scale *= 0.5
    raise ValueError("update step leaves the valid parameter set (σ ≤ 0) even after "
                     f"{_MAX_HALVINGS} halvings; lower the learning rate")


def batch_diagnostics(old: GaussianPolicy, new: GaussianPolicy, returns: np.ndarray,
                      gamma: float, measure: RiskMeasure | None = None) -> dict[str, float]:
    """The diagnostics every updater reports (and "J_measure" for a CVaR / mean–variance one)."""
    info = {
        "J_gamma": entropic_risk(returns, gamma),
        "mean_return": float(np.mean(returns)),
        "kl": new.kl(old),
    }
    if measure is not None:
        info["J_measure"] = measure.value(returns)
    return info


def resolve_measure(gamma: float, measure: RiskMeasure | None) -> RiskMeasure | None:
    """The non-entropic measure an updater optimises instead of J_γ, or None for J_γ itself.

    γ and a measure are exclusive: a CVaR or mean–variance updater has γ = 0 (its J_gamma
    diagnostic is then the batch mean); an Entropic measure is the same as giving its γ.
    """
    if measure is None:
        return None
    if not isinstance(measure, (Entropic, CVaR, MeanVariance)):
        raise ValueError(f"measure must be a learner.risk.measures measure, got {type(measure).__name__}")
    if isinstance(measure, Entropic):
        if gamma not in (0.0, measure.gamma):
            raise ValueError(f"gamma = {gamma:g} and an entropic measure at γ = {measure.gamma:g}: give one")
        return None
    if gamma != 0.0:
        raise ValueError(f"gamma = {gamma:g} with the {measure.name} measure: γ belongs to the entropic one")
    return measure
