"""Contextual episodic REPS: the dual with a context baseline V(c), solved with NLopt.

Deisenroth, Neumann, Peters, "A Survey on Policy Search for Robotics" (2013), §2.4.2;
Kupcsik et al., "Model-based contextual policy search for data-efficient generalization of
robot skills" (AIJ 2017). Maximise E[R] over the joint p(c, θ) subject to KL(p ‖ q) ≤ ε and
to keeping the context distribution (feature expectations E_p[φ(c)] = φ̂). The dual

    g(η, v) = η ε + vᵀφ̂ + η log mean_i exp((R_i − vᵀφ(c_i))/η)

is minimised over η > 0 and v with NLopt (LD_LBFGS, analytic gradient, in units of the
returns' spread); the samples get weights p_i ∝ exp((R_i − V(c_i))/η) — the advantage over
what the context alone predicts — and the new policy is the weighted linear regression of θ
on φ(c) with the weighted scatter of its residuals as Σ (cov_rate as in REPS). With a
`basis` A the gain is constrained to θ = b + A W φ: the weighted ML fit of (b, W) in the
old policy's metric Σ⁻¹ (learner.contextual.subspace), Σ from its residuals.

Honest reporting as for REPS: "kl_active" when η is interior and the realised sample KL is
within 1e-3·ε of ε, "ess" the weights' effective sample size, "eta" and "gamma_equiv" = −1/η
only where the bound is active.
"""

from __future__ import annotations

import nlopt
import numpy as np

from learner.algos.reps import ETA_BOUNDS, KL_ACTIVE_RTOL, DualSolveError, effective_sample_size, sample_kl
from learner.contextual.policy import ContextFeatures, LinearGaussianPolicy, check_batch
from learner.contextual.subspace import check_basis, project_gain

__all__ = ["ContextualREPS", "contextual_dual"]


def contextual_dual(x: np.ndarray, phi: np.ndarray, returns: np.ndarray,
                    epsilon: float) -> tuple[float, np.ndarray]:
    """g(η, v) and its gradient at x = [η, v] (max-shifted, so nothing overflows)."""
    eta, v = float(x[0]), x[1:]
    adv = returns - phi @ v
    top = float(np.max(adv))
    e = np.exp((adv - top) / eta)
    a = float(np.mean(e))
    p = e / np.sum(e)
    phi_hat = np.mean(phi, axis=0)
    value = eta * epsilon + float(v @ phi_hat) + top + eta * np.log(a)
    d_eta = epsilon + np.log(a) - float(p @ (adv - top)) / eta
    d_v = phi_hat - p @ phi
    return float(value), np.concatenate([[d_eta], d_v])


class ContextualREPS:
    """Contextual REPS for a `LinearGaussianPolicy`.

    Args:
        epsilon (float): KL bound (nats).
        value_features (str): features of the context baseline V(c): "quadratic" (default),
            "linear" or "constant" (then it is REPS with a linear-Gaussian M-step).
        cov_rate (float): weight of the new residual scatter in Σ, in (0, 1].
        ridge (float): Tikhonov weight of the weighted regression, relative to its scale.
        basis (array | None): the adaptation space A (dim θ × k): the gain is A W, W k × dim c
            (None: the full gain, dim θ × dim c).
    """

    name = "creps"

    def __init__(self, epsilon: float = 0.5, value_features: str = "quadratic",
                 cov_rate: float = 1.0, ridge: float = 1e-6, basis: np.ndarray | None = None) -> None:
        if not (np.isfinite(epsilon) and epsilon > 0.0):
            raise ValueError(f"epsilon must be a finite number > 0, got {epsilon!r}")
        if not (np.isfinite(cov_rate) and 0.0 < cov_rate <= 1.0):
            raise ValueError(f"cov_rate = {cov_rate!r}: must be in (0, 1]")
        ContextFeatures(1, value_features)   # checks the name
        self.epsilon = float(epsilon)
        self.value_features = value_features
        self.cov_rate = float(cov_rate)
        self.ridge = float(ridge)
        self.basis = None if basis is None else np.array(basis, dtype=float)

    def solve_dual(self, phi: np.ndarray, returns: np.ndarray) -> tuple[float, np.ndarray, dict[str, float]]:
        """(η, v, info) minimising the dual; DualSolveError when NLopt cannot."""
        # Units: the spread of what the context does not explain. g(η, v0 + s v'; φ v0 + s u)
        # = s·g(η/s, v'; u) + v0ᵀφ̂, so the solve is scale-free even when the context explains
        # almost all of the returns (late in learning).
        v_ls, *_ = np.linalg.lstsq(phi, returns, rcond=None)
        resid = returns - phi @ v_ls
        spread = float(np.std(resid))
        if spread <= 1e-12 * max(1.0, float(np.max(np.abs(returns)))):
            return ETA_BOUNDS[0], v_ls, {"constant_returns": 1.0, "at_lower_bound": 1.0}
        unit = resid / spread
        lo, hi = ETA_BOUNDS
        k = phi.shape[1]
        v0 = np.zeros(k)

        best = {"x": None, "value": np.inf}

        def f(x: np.ndarray, grad: np.ndarray) -> float:
            value, g = contextual_dual(x, phi, unit, self.epsilon)
            if grad.size:
                grad[:] = g
            if value < best["value"]:
                best.update(x=np.array(x, dtype=float), value=value)
            return value

        opt = nlopt.opt(nlopt.LD_LBFGS, 1 + k)
        opt.set_lower_bounds([lo / spread] + [-np.inf] * k)
        opt.set_upper_bounds([hi / spread] + [np.inf] * k)
        opt.set_min_objective(f)
        opt.set_xtol_rel(1e-10)
        opt.set_maxeval(2000)
        x0 = np.concatenate([[1.0 / np.sqrt(2.0 * self.epsilon)], v0])
        try:
            x = np.asarray(opt.optimize(x0), dtype=float)
        except (nlopt.RoundoffLimited, nlopt.exception, RuntimeError):
            x = best["x"] if best["x"] is not None else x0   # judged by the gradient test below
        except (nlopt.ForcedStop, ValueError, MemoryError) as exc:
            raise DualSolveError(f"NLopt failed on the contextual REPS dual: {exc}") from exc
        _, g = contextual_dual(x, phi, unit, self.epsilon)
        at_lower = x[0] <= (lo / spread) * (1.0 + 1e-6) and g[0] >= 0.0
        if not np.all(np.isfinite(x)) or (not at_lower and abs(g[0]) > 1e-5) or float(np.max(np.abs(g[1:]))) > 1e-5:
            raise DualSolveError(f"contextual REPS dual not solved: gradient {np.abs(g).max():.2e}")
        return float(x[0] * spread), v_ls + x[1:] * spread, {"constant_returns": 0.0,
                                                            "at_lower_bound": float(at_lower)}

    def update(self, policy: LinearGaussianPolicy, contexts: np.ndarray, thetas: np.ndarray,
               returns: np.ndarray) -> tuple[LinearGaussianPolicy, dict[str, float | None]]:
        c, t, r = check_batch(policy, contexts, thetas, returns)
        phi_v = ContextFeatures(policy.context_dim, self.value_features)(c)
        eta, v, dual_info = self.solve_dual(phi_v, r)
        if dual_info["constant_returns"]:
            return policy, {"J_gamma": float(np.mean(r)), "mean_return": float(np.mean(r)), "kl": 0.0,
                            "eta": None, "gamma_equiv": None, "kl_active": 0.0, "ess": float(r.size),
                            "no_information": 1.0}
        adv = r - phi_v @ v
        w = np.exp((adv - np.max(adv)) / eta)
        p = w / np.sum(w)
        phi = policy.features(c)
        a = (phi.T * p) @ phi
        a += self.ridge * np.trace(a) / a.shape[0] * np.eye(a.shape[0])
        gain = np.linalg.solve(a, (phi.T * p) @ t).T                    # weighted least squares
        if self.basis is not None:   # the ML fit of θ = b + A W φ in the old policy's metric
            gain = project_gain(gain, check_basis(self.basis, policy.dim), policy.chol, p @ c)
        resid = t - phi @ gain.T
        z = 1.0 - float(p @ p)
        scatter = (resid.T * p) @ resid / z
        cov = self.cov_rate * scatter + (1.0 - self.cov_rate) * policy.cov
        try:
            chol = np.linalg.cholesky(0.5 * (cov + cov.T))
        except np.linalg.LinAlgError as exc:
            raise ValueError(f"contextual REPS covariance is singular (ESS {1.0 / float(p @ p):.1f} "
                             f"for dim {policy.dim}); lower cov_rate or use more samples") from exc
        new = LinearGaussianPolicy(gain, chol, policy.context_dim)
        kl_samples = sample_kl(p)
        at_floor = bool(dual_info["at_lower_bound"])
        active = (not at_floor) and abs(kl_samples - self.epsilon) <= KL_ACTIVE_RTOL * self.epsilon
        info: dict[str, float | None] = {
            "J_gamma": float(np.mean(r)),
            "mean_return": float(np.mean(r)),
            "kl": new.kl(policy, c),
            "eta": eta if active else None,
            "gamma_equiv": -1.0 / eta if active else None,
            "kl_active": float(active),
            "kl_samples": kl_samples,
            "ess": effective_sample_size(p),
            "no_information": 0.0,
        }
        return new, info
