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
"""

from __future__ import annotations

import numpy as np

from learner import algos
from learner.objective import CRN_MODES, RiskObjective, make_updater as objective_updater
from learner.policy import GaussianPolicy

__all__ = ["objective_of", "updater_of", "expand", "crn_seed", "update", "system_values"]


def objective_of(settings: dict, bias_correct: bool = False) -> RiskObjective:
    mode = settings.get("risk_over", "joint")
    return RiskObjective(gamma=float(settings["gamma"]), risk_over=mode,
                         serves_per_sample=int(settings.get("serves_per_sample", 1)),
                         bias_correct=bool(bias_correct) and mode in CRN_MODES,
                         local_width=float(settings.get("local_width", 0.1)),
                         local_degree=int(settings.get("local_degree", 2)))


def updater_of(settings: dict) -> algos.PolicyUpdater:
    """The updater of a system-risk run: γ-algorithms at γ = 0 over the ρ_i."""
    return objective_updater(settings["algo"], objective_of(settings), settings["algo_params"])


def crn_seed(seed: int, iteration: int, k: int) -> int:
    """Noise seed of serve k of a system-risk iteration: the same for every θ_i of it,
    fixed by the run seed (a resumed run sees the same serves), distinct from the
    position seeds of learner.wam.train.serve_seed (its own first key, 7)."""
    ss = np.random.SeedSequence([seed, 7, iteration, k])
    return int(ss.generate_state(1, dtype=np.uint64)[0] >> np.uint64(1))


def expand(thetas: np.ndarray, settings: dict, iteration: int) -> tuple[np.ndarray, list[int] | None]:
    """The batch to run for N sampled θ: (θ repeated K times per sample, their noise seeds
    or None for the position rule). joint with K = 1 is the batch itself."""
    k = int(settings.get("serves_per_sample", 1))
    t = np.repeat(np.atleast_2d(thetas), k, axis=0)
    if settings.get("risk_over", "joint") not in CRN_MODES:
        return t, None
    seeds = [crn_seed(int(settings["seed"]), iteration, j) for j in range(k)]
    return t, seeds * int(np.atleast_2d(thetas).shape[0])


def _split(thetas: np.ndarray, returns: np.ndarray, k: int) -> tuple[np.ndarray, np.ndarray]:
    n = thetas.shape[0] // k
    if n * k != thetas.shape[0]:
        raise ValueError(f"a batch of {thetas.shape[0]} rollouts is not N samples × {k} serves")
    return thetas[::k], np.asarray(returns, float).reshape(n, k)


def system_values(thetas: np.ndarray, returns: np.ndarray, settings: dict) -> tuple[np.ndarray, np.ndarray]:
    """(θ_i (N, d), the (N, K) return matrix) of a stored batch in sample order."""
    return _split(np.asarray(thetas, float), returns, int(settings.get("serves_per_sample", 1)))


def update(settings: dict, updater: algos.PolicyUpdater, policy: GaussianPolicy, thetas: np.ndarray,
           returns: np.ndarray) -> tuple[GaussianPolicy, dict]:
    """One policy update from a stored batch (N·K rows in sample order) under the run's
    estimator; info gains J_objective (J_γ pooled for joint, mean ρ_i for system)."""
    k = int(settings.get("serves_per_sample", 1))
    if settings.get("risk_over", "joint") == "joint" and k == 1:
        return updater.update(policy, thetas, returns)
    t, r = _split(np.asarray(thetas, float), returns, k)
    return objective_of(settings).update(updater, policy, t, r)
