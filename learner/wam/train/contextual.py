"""The contextual strike's training step on the WAM (issue 16): one batch of a
LinearGaussianPolicy θ ~ N(W φ + b, Σ) as contextual samples, and the update from what the
controller reports.

A rollout's context is the estimate the controller applied (rollout_result_t.context_used),
not the serve the learner meant: φ = (context_used − mean) / scale, and its θ is the one
played, b + ε + W φ (learner.wam.strike.context_map). A rollout whose estimate was not
applied (late, missing, rejected adapted strike, aborted) played the nominal strike or
none; it is counted by its context_status and left out of the update, since its θ is not
the policy's θ for the serve it met. A sample the controller rejected on arrival (its
nominal strike invalid) enters at φ = 0 with the batch's worst reward minus the penalty,
as a rejected fixed strike does."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from learner.contextual.policy import LinearGaussianPolicy
from learner.wam.store.context_store import CONTEXT_STATUS
from learner.wam.store.summary import REJECTED, batch_returns
from learner.wam.strike.context_map import ContextNorm, ContextualSample, ContextWire, contextual_sample
from learner.wam.strike.strike import ThetaMap

__all__ = ["ContextBatch", "sample_batch", "update_inputs", "APPLIED"]

APPLIED = 1   # rollout_result_t.CONTEXT_APPLIED


@dataclass
class ContextBatch:
    """One iteration's contextual samples: the learner's draws and what goes on the wire."""

    samples: list[ContextualSample]
    wires: list[ContextWire]


def sample_batch(policy: LinearGaussianPolicy, tmap: ThetaMap, norm: ContextNorm, n: int,
                 rng: np.random.Generator, estimate_deadline: float, fallback: int = 0) -> ContextBatch:
    """n rollouts of `policy`: each a draw ε = L z and the sample (S(b + ε), G = J_S W)."""
    z = rng.standard_normal((n, policy.dim))
    eps = z @ policy.chol.T
    samples = [contextual_sample(tmap, policy.offset, policy.weights, e) for e in eps]
    wires = [ContextWire(norm, cs.gain, estimate_deadline, fallback) for cs in samples]
    return ContextBatch(samples, wires)


def update_inputs(policy: LinearGaussianPolicy, rows: list[dict], ctx: dict[int, dict],
                  penalty: float) -> tuple[np.ndarray, np.ndarray, np.ndarray, dict[str, int]]:
    """(φ (n, 6), θ played (n, dim θ), returns (n,), counts by context_status) of one batch's
    result rows (in sample order) and their stored contexts (context_store.contexts)."""
    status = np.array([r["status"] for r in rows])
    rewards = np.array([r["reward"] if r["reward"] is not None else np.nan for r in rows], float)
    R = batch_returns(rewards, status, penalty)
    counts = {name: 0 for name in CONTEXT_STATUS.values()}
    phis, thetas, keep = [], [], []
    for i, r in enumerate(rows):
        c = ctx[int(r["sample_id"])]
        cs = c["context_status"]
        counts[CONTEXT_STATUS.get(cs, "none") if cs is not None else "none"] += 1
        norm = ContextNorm.from_dict(c["norm"])
        if cs == APPLIED and c["context_used"] is not None:
            phi = norm.features(c["context_used"])
        elif int(r["status"]) == REJECTED and cs in (None, 0):
            phi = np.zeros(norm.mean.size)      # the nominal strike itself was invalid
        else:
            continue
        phis.append(phi)
        thetas.append(c["theta_nominal"] + policy.weights @ phi)
        keep.append(i)
    counts["used"] = len(keep)
    counts["left_out"] = len(rows) - len(keep)
    if not keep:
        return np.zeros((0, policy.context_dim)), np.zeros((0, policy.dim)), np.zeros(0), counts
    return np.array(phis), np.array(thetas), R[keep], counts
