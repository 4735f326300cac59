"""The contextual strike's training step on the WAM (issue 16): one batch of a
LinearGaussianPolicy θ ~ N(W φ + b, Σ) as contextual samples, and the update from what the
controller reports.

A rollout's context is the estimate the controller applied (rollout_result_t.context_used),
not the serve the learner meant: φ = (context_used − mean) / scale, and its θ is the one
played, b + ε + W φ (learner.wam.strike.context_map). A rollout whose estimate was not
applied (late, missing, aborted) played the nominal strike or none; it is counted by its
context_status and left out of the update, since its θ is not the policy's θ for the serve
it met. An adapted strike the controller rejected (REJECTED_ADAPTED) and a sample it
rejected on arrival (its nominal strike invalid, at φ = 0) enter as rejected samples do in
a fixed run: the batch's worst reward minus the penalty, so that the policy moves away from
gains and strikes the controller refuses."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from learner.contextual.policy import LinearGaussianPolicy
from learner.wam.store.context_store import APPLIED, update_inputs
from learner.wam.strike.context_map import ContextNorm, ContextualSample, ContextWire, contextual_sample
from learner.wam.strike.strike import ThetaMap

__all__ = ["ContextBatch", "sample_batch", "update_inputs", "APPLIED"]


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
