"""`learner train --resume`: what a resumed run continues from.

A resumed run is the same experiment: its store must pass the structure check, it runs on
the config texts it was started with (a flag naming a different file is an error), its
settings are the stored ones with only the free flags applied (check_resume),
its demonstration is the stored one, and a stateful updater (CMA-ES) replays the stored
updates to be where it was.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

from learner.algos import PolicyUpdater
from learner.objective import RiskObjective
from learner.wam.config.algo_flags import algo_overrides
from learner.wam.config.options import TrainOptions
from learner.wam.config.usage import UsageError
from learner.wam.store.store import RunStore
from learner.wam.strike.strike import Strike

__all__ = ["RESUME_FIXED", "RESUME_FREE", "check_resume", "resume_hint", "check_resumable", "resumed_settings",
           "stored_demo", "catch_up"]


# A resumed run is the same experiment: these settings (flags or config) cannot change.
RESUME_FIXED = ("algo", "gamma", "rollouts", "eval_rollouts", "eval_initial", "seed", "algo_params", "reject_penalty",
                "risk_over", "serves_per_sample", "local_width", "local_degree")
# These may: the number of controllers and how they are found change nothing in the results;
# --iterations may grow (the run is extended; the earlier final evaluation stays stored).
RESUME_FREE = ("workers", "attach", "rt_ctrl", "quiet", "verbose", "iterations")


def check_resume(stored: dict, args: TrainOptions, done_iterations: int) -> dict:
    """The settings to continue with: the stored ones, with the allowed flags applied;
    UsageError naming the flag, the stored and the new value for anything else."""
    s = dict(stored)
    for name in RESUME_FIXED:
        v = getattr(args, name, None)
        if v is not None and v != stored.get(name):
            raise UsageError(f"--{name.replace('_', '-')} {v}: the run in --out was made with {stored.get(name)!r}; "
                             "--resume continues the same experiment (start a new --out to change it)")
    if getattr(args, "contextual", False) and not stored.get("contextual"):
        raise UsageError("--contextual: the run in --out is a fixed-strike run; --resume continues the same "
                         "experiment (start a new --out to change it)")
    ctx = stored.get("contextual")
    if ctx:   # the gain's space and prior are the experiment's (runs stored before them: the full gain)
        for flag, v, have in (("context-space", getattr(args, "context_space", None), ctx.get("space", "full")),
                              ("context-prior", getattr(args, "context_prior", None), bool(ctx.get("prior", False)))):
            if v is not None and v != have:
                raise UsageError(f"--{flag} {v}: the run in --out was made with {have!r}; --resume continues the "
                                 "same experiment (start a new --out to change it)")
    measure = stored.get("risk_measure", "entropic")  # runs stored before the measure: entropic
    param = stored.get("risk_param")
    for flag, v, same in (("risk-measure", getattr(args, "risk_measure", None),
                           lambda v: v.replace("-", "_") == measure),
                          ("risk-alpha", getattr(args, "risk_alpha", None), lambda v: measure == "cvar" and v == param),
                          ("risk-lambda", getattr(args, "risk_lambda", None),
                           lambda v: measure == "mean_variance" and v == param)):
        if v is not None and not same(v):
            raise UsageError(f"--{flag} {v}: the run in --out was made with {measure}"
                             f"{'' if param is None else f' ({param:g})'}; --resume continues the same experiment "
                             "(start a new --out to change it)")
    over = algo_overrides(args, str(stored.get("algo")))
    changed = {k: v for k, v in over.items() if stored.get("algo_params", {}).get(k) != v}
    if changed:
        k, v = next(iter(changed.items()))
        raise UsageError(f"train.{stored.get('algo')}.{k} = {v!r}: the run in --out was made with "
                         f"{stored.get('algo_params', {}).get(k)!r}; --resume continues the same experiment "
                         "(start a new --out to change it)")
    if args.iterations is not None:
        if args.iterations < max(done_iterations, 1):
            raise UsageError(f"--iterations {args.iterations}: the run in --out has {done_iterations} iterations done "
                             f"(stored --iterations {stored['iterations']}); --resume can keep or extend it, not cut it")
        s["iterations"] = int(args.iterations)
    if args.workers is not None:
        s["workers"] = int(args.workers)
    return s


def resume_hint(out: Path) -> str:
    return f"learner train --out {out} --resume"


def check_resumable(out: Path, db_path: Path) -> None:
    """--resume needs a store in --out that passes its structure check; one line if not,
    before anything is written to it."""
    if not db_path.is_file():
        raise UsageError(f"--resume: {out} holds no run (no {db_path.name}); start it without --resume")
    from learner.wam.store.store_verify import StoreCorrupt, open_checked

    try:
        open_checked(db_path).close()
    except StoreCorrupt as exc:
        raise UsageError(f"--resume: {exc}") from None


def _config_texts(store: RunStore) -> dict[str, str] | None:
    texts = store.get_meta("config_texts")
    if texts is None:  # stores written before config_texts: config_files in task, robot, tool order
        files = store.get_meta("config_files")
        if not files or len(files) != 3:
            return None
        texts = dict(zip(("task", "robot", "tool"), files.values()))
    return texts


def resumed_settings(args: TrainOptions, store: RunStore, texts: dict[str, str]) -> tuple[dict[str, str], dict]:
    """(the stored config texts, the settings to continue with); UsageError for a store
    without a run or its texts, and for a flag that would change the experiment."""
    db_path = store.path
    if store.get_meta("session") is None:
        raise UsageError(f"--resume: {db_path} holds no run (an empty store); start it without --resume")
    stored_texts = _config_texts(store)
    if stored_texts is None:
        raise UsageError(f"--resume: {db_path} does not hold the config texts of its run")
    for name, flag in (("task", args.config), ("robot", args.robot), ("tool", args.tool)):
        if flag and texts[name] != stored_texts[name]:
            raise UsageError(f"--{'config' if name == 'task' else name} {flag}: differs from the {name} config the run "
                             "in --out was made with; --resume uses the stored one (start a new --out to change it)")
    done = len(store.iterations())
    return stored_texts, check_resume(store.get_meta("settings"), args, done)


def stored_demo(store: RunStore) -> Strike | None:
    """The demonstration designed when the run began (the design takes seconds), if stored."""
    d = store.get_meta("demo_strike")
    if d is None:
        return None
    return Strike(*(np.asarray(d[k], float) for k in ("q_start", "q_hit", "qd_hit")), float(d["t_hit"]),
                  float(d["t_end"]), np.asarray(d["weights"], float))


def catch_up(store: RunStore, settings: dict, risk: RiskObjective, updater: PolicyUpdater, start_it: int) -> None:
    """A stateful updater (CMA-ES) continues where it was: replay the stored updates; a
    warning if they differ (the updater then restarts from the stored policy)."""
    if start_it <= 0 or not hasattr(updater, "reset"):
        return
    from learner.wam.store.store_check import replay_updates

    bad = [r for r in replay_updates(store, settings, updater, start_it, risk) if not r["match"]]
    if bad:
        print(f"learner train: warning: replaying the stored updates differs at iterations "
              f"{[r['iteration'] for r in bad][:5]}; the updater restarts from the stored policy", file=sys.stderr)
