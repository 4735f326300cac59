"""The runner of `learner train`: a batch of θ on the worker pool, every sample stored
before it is sent and every result as it arrives."""

from __future__ import annotations

import math

import numpy as np

from learner.wam.batch.seeds import sample_seed
from learner.wam.pool.workers import Job, WorkerPool
from learner.wam.store.store import RESULT_FIELDS, ResultRow, RunStore
from learner.wam.store.summary import FAULT, REJECTED
from learner.wam.strike.strike import Strike, ThetaMap

__all__ = ["Runner", "strike_dict"]


def strike_dict(s: Strike) -> dict:
    return {"q_start": s.q_start, "q_hit": s.q_hit, "qd_hit": s.qd_hit, "t_hit": s.t_hit, "t_end": s.t_end,
            "weights": s.weights}


def _result_outcome(msg: object) -> dict:
    out = {}
    for k in RESULT_FIELDS:
        v = getattr(msg, k)
        out[k] = (int(v) if isinstance(v, bool) else float(v)) if v is not None else None
        if isinstance(out[k], float) and not math.isfinite(out[k]):
            out[k] = None
    return out


class Runner:
    """Runs batches of θ on the pool and writes everything to the store."""

    def __init__(self, pool: WorkerPool, store: RunStore, tmap: ThetaMap, seed: int, progress: object | None = None):
        self.pool, self.store, self.tmap, self.seed = pool, store, tmap, seed
        self.progress = progress
        self.next_id = store.max_sample_id() + 1
        self.seed_rule = store.get_meta("noise_seeds", "sample_id")

    def _new(self, kind: str, iteration: int, i: int, th: np.ndarray,
             seeds: list[int] | None = None) -> tuple[int, int, int, np.ndarray, dict]:
        sid = self.next_id
        self.next_id += 1
        ns = seeds[i] if seeds is not None else sample_seed(self.seed_rule, self.seed, sid, kind, iteration, i)
        return sid, i, ns, th, strike_dict(self.tmap.strike(th))

    def _job(self, r: dict, kind: str, iteration: int) -> Job:
        """The job of a stored sample (train.contextual_loop adds the contextual fields)."""
        return Job(r["sample_id"], iteration, r["sample_index"], r["noise_seed"], self.tmap.strike(r["theta"]), kind,
                   attempt=r["attempts"] - 1)  # attempt numbers go on across sessions

    def _stored(self, job: Job, msg: object) -> None:
        """After a sample's first result is stored (a contextual run stores its context report)."""

    def run(self, kind: str, iteration: int, thetas: np.ndarray | None = None,
            seeds: list[int] | None = None) -> list[dict]:
        """Run (or finish) the batch `kind`/`iteration`; returns one result row per sample, in order.

        A new batch is stored whole (one transaction) before anything is sent; a short
        batch of an older store is topped up with `thetas` at its missing indices."""
        existing = self.store.samples(kind, iteration)
        if not existing:
            assert thetas is not None
            self.store.add_batch(kind, iteration, [self._new(kind, iteration, i, th, seeds) for i, th in enumerate(thetas)])
            existing = self.store.samples(kind, iteration)
        elif thetas is not None and (len(existing) < len(thetas) or self.store.batch_size(kind, iteration) is None):
            have = {r["sample_index"] for r in existing}
            self.store.top_up_batch(kind, iteration, len(thetas),
                                    [self._new(kind, iteration, i, th, seeds) for i, th in enumerate(thetas)
                                     if i not in have])
            existing = self.store.samples(kind, iteration)
        jobs = [self._job(r, kind, iteration) for r in existing if not self.store.has_result(r["sample_id"])]

        def on_result(job: Job, msg: object) -> None:
            row = ResultRow(job.sample_id, kind, job.iteration, job.sample_index, int(msg.attempt), msg.controller_id,
                            int(msg.status), msg.reason, _result_outcome(msg))
            first = self.store.add_result(row)
            if first:
                self._stored(job, msg)
            if first and msg.status == REJECTED:
                self.store.add_event("rejected", msg.reason, job.sample_id, msg.controller_id)
            elif msg.status == FAULT:
                self.store.add_event("fault", msg.reason, job.sample_id, msg.controller_id)
            if self.progress is not None:
                self.progress.update(1)

        if jobs:
            self.pool.run(jobs, on_result)
        rows = self.store.results(kind, iteration)
        if len(rows) != len(existing):
            raise RuntimeError(f"batch {kind}/{iteration}: {len(rows)} results for {len(existing)} samples")
        return rows

