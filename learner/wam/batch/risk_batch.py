"""`--risk-over joint|system` for the WAM: how a training batch is laid out and updated.

joint (the seed paper's estimator, and the default with one serve per sample): N samples
θ_i ~ π, each on its own serve; the updater weights the N returns at its γ.

system: N samples θ_i, each played on the same K serves of the iteration (common random
numbers: serve k has one noise seed for every θ_i), so the batch holds N·K rollouts,
stored at sample_index i·K + k. The update sees ρ_i = J_γ of sample i's K returns and is
risk-neutral over the ρ_i (learner.objective.RiskObjective): exploration is search, not
risk. joint with K > 1 pools the N·K pairs (θ_i repeated), each with a fresh serve.

local: laid out as system; the update fits a model of ρ near the mean to the (θ_i, ρ_i)
(learner.risk.local_model, [train] local_width and local_degree).

The estimator is the run's `RiskObjective` (learner.objective), built once from its
settings (learner.wam.config.settings.TrainSettings.risk) and passed in.
"""

from __future__ import annotations

import numpy as np

from learner import algos
from learner.objective import CRN_MODES, RiskObjective
from learner.policy import GaussianPolicy
from learner.wam.batch.seeds import crn_seed

__all__ = ["expand", "update"]


def expand(thetas: np.ndarray, risk: RiskObjective, seed: int, iteration: int) -> tuple[np.ndarray, list[int] | None]:
    """The batch to run for N sampled θ: (θ repeated K times per sample, their noise seeds
    or None for the position rule). joint with K = 1 is the batch itself."""
    k = risk.serves_per_sample
    t = np.repeat(np.atleast_2d(thetas), k, axis=0)
    if risk.risk_over not in CRN_MODES:
        return t, None
    seeds = [crn_seed(int(seed), iteration, j) for j in range(k)]
    return t, seeds * int(np.atleast_2d(thetas).shape[0])


def _split(thetas: np.ndarray, returns: np.ndarray, k: int) -> tuple[np.ndarray, np.ndarray]:
    n = thetas.shape[0] // k
    if n * k != thetas.shape[0]:
        raise ValueError(f"a batch of {thetas.shape[0]} rollouts is not N samples × {k} serves")
    return thetas[::k], np.asarray(returns, float).reshape(n, k)


def update(risk: RiskObjective, updater: algos.PolicyUpdater, policy: GaussianPolicy, thetas: np.ndarray,
           returns: np.ndarray) -> tuple[GaussianPolicy, dict]:
    """One policy update from a stored batch (N·K rows in sample order) under the run's
    estimator; info gains J_objective (J_γ pooled for joint, mean ρ_i for system)."""
    k = risk.serves_per_sample
    if risk.risk_over == "joint" and k == 1:
        return updater.update(policy, thetas, returns)
    t, r = _split(np.asarray(thetas, float), returns, k)
    return risk.update(updater, policy, t, r)
