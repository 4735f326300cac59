"""CMA-ES (pycma) behind the shared updater interface, as a black-box baseline."""

from __future__ import annotations

import warnings

from typing import TYPE_CHECKING

import numpy as np
from scipy.linalg import solve_triangular

from learner.algos.base import PolicyUpdater, batch_diagnostics, check_batch, check_positive
from learner.policy import GaussianPolicy

if TYPE_CHECKING:  # cma pulls in matplotlib.pyplot: import it only when CMA-ES runs
    import cma

__all__ = ["CMAES"]


SIGMA0_MAX = 1e6


class CMAES(PolicyUpdater):
    """Covariance Matrix Adaptation Evolution Strategy, via the `cma` package.

    N. Hansen, A. Ostermeier, "Completely Derandomized Self-Adaptation in Evolution
    Strategies", Evolutionary Computation 9(2), 2001 (pycma's current active CMA).

    Mapping onto the shared interface. CMA-ES is stateful (evolution paths, step size σ,
    covariance C), so this updater keeps a `cma.CMAEvolutionStrategy` between calls. It is
    run in coordinates whitened by the policy it was started from, y = L₀⁻¹(θ − μ₀), so it
    begins at N(μ₀, sigma0²·Σ₀) whatever the policy's scale. Each `update` tells it the
    caller's θ (sampled from the returned policy, in place of `ask()`) with fitness −R (pycma
    minimises) and returns GaussianPolicy(μ₀ + L₀m, σ²·L₀CL₀ᵀ), diagonal-only if the input
    was diagonal (sqrt of the diagonal of that covariance). If the caller passes a policy
    other than the last one returned, or a batch of another size, the strategy restarts from
    that policy. Global numpy random state is saved and restored around pycma calls.

    Args:
        sigma0 (float): initial step size, relative to the starting policy's spread.
        options (dict | None): extra `cma.CMAOptions` (popsize is always the batch size).
    """

    name = "cmaes"
    params = ("sigma0", "options")
    takes_gamma = False
    gamma = 0.0

    def __init__(self, sigma0: float = 1.0, options: dict | None = None) -> None:
        self.sigma0 = check_positive(sigma0, "sigma0")
        if self.sigma0 > SIGMA0_MAX:  # sigma0² · Σ₀ must stay a finite covariance
            raise ValueError(f"sigma0 must be at most {SIGMA0_MAX:g} (relative to the policy's spread), got {sigma0!r}")
        self.options = dict(options or {})
        self._es: cma.CMAEvolutionStrategy | None = None
        self._frame: GaussianPolicy | None = None
        self._last: GaussianPolicy | None = None

    def reset(self) -> None:
        """Forget the strategy; the next update starts afresh from its policy."""
        self._es = self._frame = self._last = None

    def _matches_last(self, policy: GaussianPolicy, n: int) -> bool:
        last = self._last
        return (self._es is not None and last is not None and last.dim == policy.dim
                and last.diagonal == policy.diagonal and self._es.popsize == n
                and np.array_equal(last.mean, policy.mean) and np.array_equal(last.cov, policy.cov))

    def _start(self, policy: GaussianPolicy, n: int) -> None:
        opts = {"popsize": n, "seed": np.nan, "verbose": -9, "verb_log": 0, "verb_disp": 0,
                "CMA_diagonal": False, "tolfun": 0.0, "tolx": 0.0, "tolfunhist": 0.0,
                "tolstagnation": np.inf, "tolflatfitness": np.inf}
        opts.update(self.options)
        opts["popsize"] = n
        import cma

        self._es = cma.CMAEvolutionStrategy(np.zeros(policy.dim), self.sigma0, opts)
        self._frame = policy

    def update(self, policy: GaussianPolicy, thetas: np.ndarray,
               returns: np.ndarray) -> tuple[GaussianPolicy, dict[str, float]]:
        t, r = check_batch(policy, thetas, returns)
        if r.size < 4:
            raise ValueError(f"CMA-ES needs at least 4 samples per update, got {r.size}")
        state = np.random.get_state()
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                if not self._matches_last(policy, r.size):
                    self._start(policy, r.size)
                frame = self._frame
                es = self._es
                y = solve_triangular(frame.chol, (t - frame.mean).T, lower=True).T
                es.ask()  # pycma insists on ask before tell; its samples are discarded
                es.tell(list(y), list(-r))
                scale = es.sigma * np.asarray(es.sigma_vec.scaling) * np.ones(policy.dim)
                cov_y = scale[:, None] * np.asarray(es.sm.C) * scale[None, :]
                mean = frame.mean + frame.chol @ np.asarray(es.mean)
                cov = frame.chol @ cov_y @ frame.chol.T
        finally:
            np.random.set_state(state)
        if policy.diagonal:
            new = GaussianPolicy(mean, std=np.sqrt(np.diag(cov)))
        else:
            new = GaussianPolicy(mean, 0.5 * (cov + cov.T))
        self._last = new
        info = batch_diagnostics(policy, new, r, 0.0)
        info.update(sigma=float(es.sigma), iteration=float(es.countiter))
        return new, info
