"""The runs of `learner experiment serve-aware`: one `learner train` per (task, policy,
seed) with the same budget, and the strikes each run's mean policies play.

A fixed run's mean policy is its strike S(μ); a contextual run's is the sample at ε = 0,
the strike S(b) with the gain J_S(b) W that the controller applies to its serve estimate
(learner.wam.strike.context_map)."""

from __future__ import annotations

import contextlib
from dataclasses import dataclass
from pathlib import Path

import numpy as np

__all__ = ["Budget", "MeanStrike", "train_run", "mean_strike", "TASKS", "POLICIES"]

# The shipped targeted task and the varied serve machine (config/tasks/).
TASKS = {"targeted": "tasks/wam_badminton_target.toml", "varied": "tasks/wam_badminton_varied.toml"}
POLICIES = ("fixed", "contextual")


@dataclass(frozen=True)
class Budget:
    """What every run gets alike."""

    algo: str = "reps"
    iterations: int = 60
    rollouts: int = 30
    workers: int = 2


@dataclass
class MeanStrike:
    """A mean policy's strike, and for a contextual one its wire fields (None: fixed)."""

    strike: object
    context: object | None


def train_run(task: Path, policy: str, seed: int, budget: Budget, out: Path, rt_ctrl: str) -> Path:
    """One `learner train` (no evaluation inside it: the experiment evaluates); a stored
    run is continued, not repeated."""
    from learner.wam.config.options import TrainOptions
    from learner.wam.train import loop as train_mod

    resume = (out / "run.sqlite").is_file()
    args = TrainOptions(config=None if resume else task, rt_ctrl=rt_ctrl, out=out, quiet=True, resume=resume,
                        workers=budget.workers, no_lcm_log=True, **({} if resume else dict(
                            algo=budget.algo, contextual=policy == "contextual", iterations=budget.iterations,
                            rollouts=budget.rollouts, seed=seed, eval_rollouts=0, eval_initial=0)))
    out.mkdir(parents=True, exist_ok=True)
    with open(out / "train.log", "a") as log, contextlib.redirect_stdout(log):
        code = train_mod.train(args)
    if code != 0:
        raise RuntimeError(f"learner train ({policy}, seed {seed}) failed (exit {code}); see {out}")
    return out


def mean_strike(run: Path, task: Path, iteration: int | None = None) -> MeanStrike:
    """The mean policy of `iteration` (default: the last) of a stored run."""
    from learner.wam.store.context_store import context_policy
    from learner.wam.store.store import RunStore, policy_from_store
    from learner.wam.strike.context_map import ContextNorm, ContextWire, contextual_sample
    from learner.wam.strike.strike import Strike
    from learner.wam.strike.task_config import load_task
    from learner.wam.strike.theta_speed import theta_map

    store = RunStore(run / "run.sqlite", readonly=True)
    try:
        it = store.last_policy_iteration() if iteration is None else iteration
        settings = store.get_meta("settings")
        d = store.get_meta("demo_strike")
        ctx_pol = context_policy(store, it) if settings.get("contextual") else None
        norm = store.get_meta("context_norm")
        pol = policy_from_store(store, it)
    finally:
        store.close()
    demo = Strike(*(np.asarray(d[k], float) for k in ("q_start", "q_hit", "qd_hit")), float(d["t_hit"]),
                  float(d["t_end"]), np.asarray(d["weights"], float))
    tc = load_task(task)
    tm = theta_map(demo, tc.dmp.n_basis, tc.table("policy"))
    if ctx_pol is None:
        return MeanStrike(tm.strike(pol.mean), None)
    cs = contextual_sample(tm, ctx_pol.offset, ctx_pol.weights, np.zeros(tm.dim))
    c = settings["contextual"]
    wire = ContextWire(ContextNorm.from_dict(norm), cs.gain, float(c["estimate_deadline"]),
                       {"nominal": 0, "abort": 1}[c["fallback"]])
    return MeanStrike(cs.strike, wire)
