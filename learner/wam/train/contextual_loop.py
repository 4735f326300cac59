"""`learner train --contextual`'s iterations: the contextual policy's batches on the
worker pool, their updates from what the controllers report, the final mean policy's
evaluation (docs/training.md "Contextual strikes").

The run store is the fixed run's (samples hold the learner's θ at φ = 0 and its nominal
strike, results as always, the policies table the policy at φ = 0: mean b, covariance Σ)
plus the contextual tables of learner.wam.store.context_store: each rollout's
normalisation, context_status, t_estimate and context_used, and each iteration's M = [b, W]
and L. Each iteration's statistics add the counts by context_status ("context_applied",
"context_late_nominal", ..., "context_used", "context_left_out")."""

from __future__ import annotations

import sys

import numpy as np

from learner.contextual.policy import LinearGaussianPolicy
from learner.wam.batch.seeds import sampling_rng
from learner.wam.pool.workers import Job
from learner.wam.store.context_store import (add_context_policy, add_context_result, add_context_sample,
                                             context_policy, contexts, update_inputs)
from learner.wam.store.store import RunStore
from learner.wam.store.summary import batch_inputs, stats
from learner.wam.strike.adaptation import COORDS, Adaptation, adaptation_space, flight_prior
from learner.wam.strike.context_map import CONTEXT_DIM, ContextNorm, ContextWire, contextual_sample
from learner.wam.strike.theta_speed import policy_std
from learner.wam.train.contextual import sample_batch
from learner.wam.train.runner import Runner

__all__ = ["ContextRunner", "context_norm", "make_runner", "adaptation", "initial_policy", "iterate", "evaluate_final"]

FALLBACK = {"nominal": 0, "abort": 1}   # policy_sample_t.FALLBACK_*


class ContextRunner(Runner):
    """A Runner whose samples carry the contextual fields of the policy that sampled them."""

    def __init__(self, *args, norm: ContextNorm, deadline: float, fallback: int, **kw) -> None:
        super().__init__(*args, **kw)
        self.norm, self.deadline, self.fallback = norm, float(deadline), int(fallback)
        self.policy: LinearGaussianPolicy | None = None

    def _job(self, r: dict, kind: str, iteration: int) -> Job:
        job = super()._job(r, kind, iteration)
        assert self.policy is not None
        cs = contextual_sample(self.tmap, r["theta"], self.policy.weights, np.zeros(self.tmap.dim))
        job.context = ContextWire(self.norm, cs.gain, self.deadline, self.fallback)
        return job

    def _stored(self, job: Job, msg: object) -> None:
        add_context_result(self.store, job.sample_id, msg)

    def run_contextual(self, kind: str, iteration: int, policy: LinearGaussianPolicy,
                       thetas_nominal: np.ndarray) -> list[dict]:
        """Run (or finish) a batch of nominal θ (b + ε per rollout) of `policy`."""
        self.policy = policy
        if not self.store.samples(kind, iteration):
            new = [self._new(kind, iteration, i, th) for i, th in enumerate(thetas_nominal)]
            with self.store.transaction():
                self.store.add_batch(kind, iteration, new)
                for sid, _, _, th, _ in new:
                    add_context_sample(self.store, sid, th, self.norm.to_dict())
        return self.run(kind, iteration)


def context_norm(store: RunStore, raw: dict) -> ContextNorm:
    """The run's normalisation: from the task when the run starts, the stored one after."""
    stored = store.get_meta("context_norm")
    if stored is None:
        norm = ContextNorm.from_task(raw)
        store.set_meta("context_norm", norm.to_dict())
        return norm
    return ContextNorm.from_dict(stored)


def make_runner(pool: object, store: RunStore, tmap: object, s: object, raw: dict, progress: object) -> ContextRunner:
    c = s.contextual
    return ContextRunner(pool, store, tmap, s.seed, progress, norm=context_norm(store, raw),
                         deadline=float(c["estimate_deadline"]), fallback=FALLBACK[c["fallback"]])


def adaptation(store: RunStore, tmap: object, robot: object, raw: dict, contextual: dict) -> Adaptation | None:
    """The run's adaptation space (learner.wam.strike.adaptation; None: the full gain), made
    from the demonstration when the run starts and stored (meta context_adaptation), so a
    resumed run and `learner check-store` use the same A and prior."""
    if contextual.get("space", "full") != "hit":
        return None
    stored = store.get_meta("context_adaptation")
    if stored is not None:
        return Adaptation.from_dict(stored)
    basis = adaptation_space(tmap, robot)
    prior = flight_prior(tmap, robot, context_norm(store, raw), raw) if contextual.get("prior") else None
    adapt = Adaptation(COORDS, basis, prior)
    store.set_meta("context_adaptation", adapt.to_dict())
    return adapt


def initial_policy(store: RunStore, tmap: object, pol_table: dict,
                   adapt: Adaptation | None = None) -> LinearGaussianPolicy:
    """Policy 0 of a contextual run (the fixed run's first policy, W = 0 or the adaptation
    space's prior A W0), stored once."""
    p0 = context_policy(store, 0)
    if p0 is None:
        p0 = LinearGaussianPolicy.from_mean(tmap.theta0(), policy_std(tmap, pol_table), CONTEXT_DIM)
        if adapt is not None and adapt.prior is not None:
            p0 = LinearGaussianPolicy(np.hstack([p0.offset[:, None], adapt.initial_weights()]), p0.chol, CONTEXT_DIM)
        add_context_policy(store, 0, p0)
    return p0


def iterate(runner: ContextRunner, store: RunStore, s: object, it: int, updater: object) -> dict:
    """One iteration: sample, run, update; returns the iteration's statistics."""
    policy = context_policy(store, it)
    if policy is None:
        raise ValueError(f"iteration {it}: the contextual policy is missing from the store")
    batch = sample_batch(policy, runner.tmap, runner.norm, s.rollouts, sampling_rng(s.seed, it),
                         runner.deadline, runner.fallback)
    runner.run_contextual("train", it, policy, np.array([cs.theta_nominal for cs in batch.samples]))
    _, _, rows = batch_inputs(store, it, s.reject_penalty)
    phi, thetas, R, counts = update_inputs(policy, rows, contexts(store, [r["sample_id"] for r in rows]),
                                           s.reject_penalty)
    st = stats(rows, s.gamma, s.reject_penalty)
    st.update({f"context_{k}": int(v) for k, v in counts.items()})
    if len(R) >= 2:
        new, diag = updater.update(policy, phi, thetas, R)
        st.update({f"algo_{k}" if k == "J_gamma" else k: float(v) for k, v in diag.items()
                   if isinstance(v, (int, float, np.floating))})
    else:   # nothing the update may use (no estimate applied): the policy stays, and says so
        new = policy
        print(f"learner train: iteration {it}: {counts['used']} of {len(rows)} rollouts usable (estimate applied "
              f"to {counts['applied']}); the policy is not updated", file=sys.stderr)
    st["J_gamma"] = st["J_gamma_batch"]
    st["mean_std"] = float(np.mean(np.sqrt(np.diag(policy.cov))))
    with store.transaction():
        store.finish_iteration(it, st, new.offset, new.cov, False)
        add_context_policy(store, it + 1, new)
    return st


def evaluate_final(runner: ContextRunner, store: RunStore, iterations: int, n: int) -> list[dict]:
    """The final mean policy (ε = 0: the strike b + W φ for each serve) on n fresh serves."""
    policy = context_policy(store, iterations)
    if policy is None:
        raise ValueError(f"the final contextual policy {iterations} is missing from the store")
    return runner.run_contextual("eval_final", iterations, policy, np.repeat(policy.offset[None], n, axis=0))
