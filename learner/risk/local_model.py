"""A local model of the system risk ρ(θ) around the policy mean (`risk_over = "local"`).

`risk_over = "system"` optimises E_{θ~π}[ρ(θ)]: ρ smoothed by the search distribution, so
its optimum moves with the exploration width Σ (docs/experiments.md, "Risk over the system
alone"). This estimator optimises ρ near the mean instead, in the spirit of MORE
(Abdolmaleki et al., "Model-Based Relative Entropy Stochastic Search", NeurIPS 2015): it
fits a polynomial model m(θ) of ρ to the batch's (θ_i, ρ̂_i) by weighted least squares and
hands the updater the model's gradient at the mean.

The fit is local through importance weights. With π = N(μ, Σ) and the target
q = N(μ, H), H = diag(h_d²), h_d = min(width, σ_d),

    w_i ∝ q(θ_i) / π(θ_i),

so the weighted design is distributed as q whatever Σ is (once σ_d ≥ width). By Stein's
lemma the least-squares fit of a degree-1 or degree-2 model under a Gaussian design q has
gradient at the mean E_q[∇ρ] = ∇ E_q[ρ](μ): the estimator's objective is

    J_local(μ) = E_{θ~N(μ, H)}[ρ(θ)],

ρ smoothed at the fixed width h instead of at the search width, and ρ(μ) as h → 0. Its
optimum does not depend on Σ for Σ ≥ h² (`exact_objective(..., "local", width=h)` computes
it). The price is the weights' effective sample size, about N·Π_d h_d·sqrt(2σ_d² − h_d²)/σ_d²
(≈ N (√2 h/σ)^d for σ ≫ h): a small width needs many samples.

The updater sees, for every sample, the value of the model linearised at the mean,

    v_i = m(μ) + ∇m(μ)ᵀ(θ_i − μ),

so a risk-neutral policy gradient over the v_i estimates ∇m(μ), REPS and CMA-ES move the
mean along it, and a zero model gradient leaves the mean where it is: the update's fixed
point is the model's optimum at the mean. Degree 2 (the default) fits the curvature too,
which takes the quadratic part of ρ out of the gradient's noise; degree 1 needs only d + 1
samples.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["LOCAL_DEGREES", "LocalModel", "n_coefficients", "check_width", "check_degree", "local_widths",
           "local_weights", "fit_local_model", "local_values", "policy_local_values"]

LOCAL_DEGREES = (1, 2)


@dataclass(frozen=True)
class LocalModel:
    """The fitted model at the mean: m(μ), ∇m(μ), the widths h_d and the weights' ESS."""

    value: float
    gradient: np.ndarray
    widths: np.ndarray
    ess: float


def n_coefficients(dim: int, degree: int) -> int:
    """Coefficients of a full polynomial of `degree` (1 or 2) in `dim` variables."""
    return 1 + dim + (dim * (dim + 1) // 2 if degree == 2 else 0)


def check_width(width: object, name: str = "local_width") -> float:
    """A finite width > 0 (θ units), or a ValueError naming `name`."""
    if isinstance(width, bool) or not isinstance(width, int | float | np.floating) \
            or not np.isfinite(width) or width <= 0:
        raise ValueError(f"{name} must be a finite number > 0 (θ units), got {width!r}")
    return float(width)


def check_degree(degree: object, name: str = "local_degree") -> int:
    """1 or 2, or a ValueError naming `name`."""
    if isinstance(degree, bool) or degree not in LOCAL_DEGREES:
        raise ValueError(f"{name} must be one of {LOCAL_DEGREES}, got {degree!r}")
    return int(degree)  # type: ignore[call-overload]


def local_widths(std: np.ndarray, width: float) -> np.ndarray:
    """h_d = min(width, σ_d): the model's widths per dimension."""
    return np.minimum(np.asarray(std, dtype=float), check_width(width))


def local_weights(thetas: np.ndarray, mean: np.ndarray, policy_log_pdf: np.ndarray,
                  widths: np.ndarray) -> np.ndarray:
    """Normalised importance weights q(θ_i)/π(θ_i) from π's log-density at the θ_i."""
    z = (thetas - mean[None, :]) / widths[None, :]
    log_q = -0.5 * np.sum(z * z, axis=1) - float(np.sum(np.log(widths)))
    log_w = log_q - np.asarray(policy_log_pdf, dtype=float)
    w = np.exp(log_w - np.max(log_w))
    return w / w.sum()


def _features(z: np.ndarray, degree: int) -> np.ndarray:
    n, d = z.shape
    cols = [np.ones((n, 1)), z]
    if degree == 2:
        a, b = np.triu_indices(d)
        cols.append(z[:, a] * z[:, b])
    return np.concatenate(cols, axis=1)


def fit_local_model(thetas: np.ndarray, rho: np.ndarray, mean: np.ndarray, std: np.ndarray,
                    policy_log_pdf: np.ndarray, width: float, degree: int = 2) -> LocalModel:
    """Weighted least-squares fit of m(θ) to (θ_i, ρ_i), importance-weighted to N(μ, H).

    `std` is the policy's per-dimension std and `policy_log_pdf` its log-density at the
    θ_i (any additive constant). Raises ValueError if there are fewer samples than
    coefficients.
    """
    t = np.atleast_2d(np.asarray(thetas, dtype=float))
    r = np.asarray(rho, dtype=float)
    mu = np.asarray(mean, dtype=float)
    n, d = t.shape
    deg = check_degree(degree)
    p = n_coefficients(d, deg)
    if r.shape != (n,):
        raise ValueError(f"rho must hold one value per sample ({n}), got shape {r.shape}")
    if n < p:
        raise ValueError(f"risk_over = \"local\" at local_degree {deg} fits {p} coefficients in {d} "
                         f"dimensions: it needs at least {p} samples per iteration, got {n}")
    h = local_widths(std, width)
    w = local_weights(t, mu, policy_log_pdf, h)
    f = _features((t - mu[None, :]) / h[None, :], deg)
    a = f.T @ (w[:, None] * f)
    ridge = 1e-9 * max(float(np.trace(a)), 1e-300)
    a[np.diag_indices(p)] += ridge
    a[0, 0] -= ridge  # the intercept is not shrunk
    coef = np.linalg.lstsq(a, f.T @ (w * r), rcond=None)[0]
    if np.ptp(r) == 0.0:  # a flat batch has no slope (not a rounding-error one to step along)
        coef = np.zeros(p)
        coef[0] = r[0]
    return LocalModel(value=float(coef[0]), gradient=coef[1:1 + d] / h, widths=h,
                      ess=float(1.0 / np.sum(w * w)))


def local_values(thetas: np.ndarray, model: LocalModel, mean: np.ndarray) -> np.ndarray:
    """v_i = m(μ) + ∇m(μ)ᵀ(θ_i − μ): the model linearised at the mean, one value per sample."""
    t = np.atleast_2d(np.asarray(thetas, dtype=float))
    return model.value + (t - np.asarray(mean, dtype=float)[None, :]) @ model.gradient


def policy_local_values(policy: object, thetas: np.ndarray, rho: np.ndarray, width: float,
                        degree: int = 2) -> tuple[np.ndarray, LocalModel]:
    """(v_i, the model) for a `learner.policy.GaussianPolicy` and its batch's ρ̂_i."""
    t = np.atleast_2d(np.asarray(thetas, dtype=float))
    mean = np.asarray(policy.mean, dtype=float)  # type: ignore[attr-defined]
    model = fit_local_model(t, rho, mean, policy.std, policy.log_pdf(t), width, degree)  # type: ignore[attr-defined]
    return local_values(t, model, mean), model
