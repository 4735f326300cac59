"""The run store's contextual part (issue 16): each contextual rollout's serve estimate and
what the controller did with it, and each iteration's contextual policy θ ~ N(M φ, L Lᵀ).

Two tables, created on first use, so a fixed-strike run's store is what it was (a reader of
such a store sees no contextual rows). `contexts` holds one row per contextual sample as
it is sent (the learner's θ at φ = 0 and the normalisation it was sent with) and fills
the controller's report in when the result arrives (context_status, t_estimate,
context_used: x = (position, velocity) of the estimate applied, NULL when none was)."""

from __future__ import annotations

import json
import time

import numpy as np

from learner.contextual.policy import LinearGaussianPolicy
from learner.wam.store.store import RunStore
from learner.wam.store.summary import REJECTED, batch_returns
from learner.wam.strike.context_map import ContextNorm

__all__ = ["CONTEXT_STATUS", "add_context_sample", "add_context_result", "contexts", "add_context_policy",
           "context_policy", "has_context_tables", "update_inputs", "APPLIED", "CONTEXT_ABORTS"]

# rollout_result_t.CONTEXT_* by value (lcmtypes/rollout_result_t.lcm).
CONTEXT_STATUS = {0: "none", 1: "applied", 2: "late_nominal", 3: "missing_nominal", 4: "aborted_no_estimate",
                  5: "rejected_adapted"}
APPLIED, ABORTED_NO_ESTIMATE, REJECTED_ADAPTED = 1, 4, 5
# context_status of a STATUS_ABORTED result the sample's FALLBACK_ABORT caused: a final result
CONTEXT_ABORTS = (ABORTED_NO_ESTIMATE, REJECTED_ADAPTED)

_SCHEMA = """
CREATE TABLE IF NOT EXISTS contexts (
    sample_id INTEGER PRIMARY KEY REFERENCES samples (sample_id),
    theta_nominal TEXT NOT NULL,        -- JSON: the learner's θ at φ = 0 (b + ε)
    norm TEXT NOT NULL,                 -- JSON: {"mean": [6], "scale": [6]} as sent
    context_status INTEGER,             -- rollout_result_t.CONTEXT_*, NULL until the result
    t_estimate REAL,
    context_used TEXT                   -- JSON [6] or NULL (no estimate applied)
);
CREATE TABLE IF NOT EXISTS context_policies (
    iteration INTEGER PRIMARY KEY,      -- the policy that sampled this iteration
    gain TEXT NOT NULL,                 -- JSON: M = [b, W], (dim θ, 7)
    chol TEXT NOT NULL,                 -- JSON: L, (dim θ, dim θ)
    created REAL NOT NULL
);
"""


def _ensure(store: RunStore) -> None:
    # one statement at a time: executescript would commit an open transaction first
    for stmt in _SCHEMA.split(";"):
        if stmt.strip():
            store.db.execute(stmt)


def has_context_tables(store: RunStore) -> bool:
    return store.db.execute("SELECT 1 FROM sqlite_master WHERE type = 'table' AND name = 'contexts'").fetchone() is not None


def add_context_sample(store: RunStore, sample_id: int, theta_nominal: np.ndarray, norm: dict) -> None:
    _ensure(store)
    store.db.execute("INSERT OR IGNORE INTO contexts (sample_id, theta_nominal, norm) VALUES (?, ?, ?)",
                     (int(sample_id), json.dumps([float(v) for v in theta_nominal]), json.dumps(norm)))


def add_context_result(store: RunStore, sample_id: int, msg: object) -> None:
    """The controller's report of a result (first result only, like the results table)."""
    _ensure(store)
    used = [float(v) for v in msg.context_used] if int(msg.n_context_used) > 0 else None
    store.db.execute("UPDATE contexts SET context_status = ?, t_estimate = ?, context_used = ? "
                     "WHERE sample_id = ? AND context_status IS NULL",
                     (int(msg.context_status), float(msg.t_estimate), json.dumps(used) if used else None,
                      int(sample_id)))


def contexts(store: RunStore, sample_ids: list[int]) -> dict[int, dict]:
    """sample_id -> {theta_nominal, norm, context_status, t_estimate, context_used} (numpy arrays)."""
    if not has_context_tables(store):
        return {}
    out: dict[int, dict] = {}
    for sid in sample_ids:
        r = store.db.execute("SELECT theta_nominal, norm, context_status, t_estimate, context_used FROM contexts "
                             "WHERE sample_id = ?", (int(sid),)).fetchone()
        if r is not None:
            out[int(sid)] = {"theta_nominal": np.asarray(json.loads(r[0]), float), "norm": json.loads(r[1]),
                             "context_status": r[2], "t_estimate": r[3],
                             "context_used": np.asarray(json.loads(r[4]), float) if r[4] else None}
    return out


def add_context_policy(store: RunStore, iteration: int, policy: LinearGaussianPolicy) -> None:
    _ensure(store)
    store.db.execute("INSERT OR REPLACE INTO context_policies (iteration, gain, chol, created) VALUES (?, ?, ?, ?)",
                     (int(iteration), json.dumps(policy.gain.tolist()), json.dumps(policy.chol.tolist()), time.time()))


def context_policy(store: RunStore, iteration: int) -> LinearGaussianPolicy | None:
    if not has_context_tables(store):
        return None
    r = store.db.execute("SELECT gain, chol FROM context_policies WHERE iteration = ?", (int(iteration),)).fetchone()
    if r is None:
        return None
    gain = np.asarray(json.loads(r[0]), float)
    return LinearGaussianPolicy(gain, np.asarray(json.loads(r[1]), float), gain.shape[1] - 1)


def update_inputs(policy: LinearGaussianPolicy, rows: list[dict], ctx: dict[int, dict],
                  penalty: float) -> tuple[np.ndarray, np.ndarray, np.ndarray, dict[str, int]]:
    """(φ (n, 6), θ (n, dim θ), returns (n,), counts by context_status) of one batch's
    result rows (in sample order) and their stored contexts (`contexts`), for the policy
    that sampled the batch: the one definition of what a contextual update sees (training
    and check-store's replay; learner.wam.train.contextual says why some rows are left out).
    An adapted strike the controller rejected (REJECTED_ADAPTED) enters as a rejected
    sample at the θ it would have played: the batch's worst reward minus `penalty`, also
    when its fallback aborted the rollout (STATUS_ABORTED); an abort for want of an estimate
    (ABORTED_NO_ESTIMATE) is left out, like the nominal fallbacks."""
    status = np.array([r["status"] for r in rows])
    rewards = np.array([r["reward"] if r["reward"] is not None else np.nan for r in rows], float)
    counts = {name: 0 for name in CONTEXT_STATUS.values()}
    phis, thetas, keep = [], [], []
    for i, r in enumerate(rows):
        c = ctx[int(r["sample_id"])]
        cs = c["context_status"]
        counts[CONTEXT_STATUS.get(cs, "none") if cs is not None else "none"] += 1
        norm = ContextNorm.from_dict(c["norm"])
        if cs in (APPLIED, REJECTED_ADAPTED) and c["context_used"] is not None:
            phi = norm.features(c["context_used"])
            if cs == REJECTED_ADAPTED:
                status[i] = REJECTED
        elif int(r["status"]) == REJECTED and cs in (None, 0):
            phi = np.zeros(norm.mean.size)      # the nominal strike itself was invalid
        else:
            continue
        phis.append(phi)
        thetas.append(c["theta_nominal"] + policy.weights @ phi)
        keep.append(i)
    R = batch_returns(rewards, status, penalty)
    counts["used"] = len(keep)
    counts["left_out"] = len(rows) - len(keep)
    if not keep:
        return np.zeros((0, policy.context_dim)), np.zeros((0, policy.dim)), np.zeros(0), counts
    return np.array(phis), np.array(thetas), R[keep], counts
