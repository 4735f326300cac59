"""`learner experiment serve-aware`: does seeing the serve pay? (issue 16, item 5)

On each of the shipped targeted task and the varied serve machine, a fixed and a
contextual policy (learner train, and learner train --contextual) are trained with the same
algorithm, budget and seeds. Every final mean policy is then played on the same fresh
serves (chosen by --eval-seed), and each run's mean policies at checkpoints on a smaller
set of other fresh serves, for the training rollouts until the mean policy returns ≥ 95 %.
Outputs in --out:

* summary.json  {"settings", "rows": [{"task", "policy", "seeds", "return_rate",
                "return_rate_per_seed", "landing_x_sd", "rollouts_to_95",
                "rollouts_to_95_per_seed"}, ...]}, one row per (task, policy);
* summary.md    the rows as a table;
* serve_<task>.png  return rate per serve parameter (speed, direction, height of the serve
                estimate): where each policy misses.

Runs inside scripts/netns_run.sh. The full comparison (5 seeds, 60 × 30 rollouts per run,
4 runs per seed) takes hours on two cores; a stored run in --out/runs is continued, not repeated.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

from learner.experiments.serve_aware.report import write_report
from learner.experiments.serve_aware.runs import POLICIES, TASKS, Budget, mean_strike, train_run

__all__ = ["register", "run", "NAME", "row_of"]

NAME = "serve-aware"
GOAL = 0.95   # the return rate of "rollouts to 95 %"


def _play(strikes: list, seeds: list[int], task: Path, workers: int, rt_ctrl: str, log_dir: Path) -> list[list[dict]]:
    from learner.wam.play.evaluate import play
    from learner.wam.strike.task_config import load_task

    tc = load_task(task)
    return play([m.strike for m in strikes], seeds, Path(rt_ctrl), tc.robot_path, tc.tool_path, task,
                workers=workers, log_dir=log_dir, contexts=[m.context for m in strikes])


def row_of(task: str, policy: str, seeds: list[int], final: list[list[dict]], to_95: list[int | None]) -> dict:
    """One summary row from the final evaluation rows (one list per seed) and the rollouts
    to 95 % per seed (None: not reached)."""
    from learner.wam.play.evaluate import outcome_table

    tables = [outcome_table(rows) for rows in final]
    rates = [t["return_rate"] for t in tables]
    sds = [t["landing_x_sd"] for t in tables if t["landing_x_sd"] is not None]
    return {"task": task, "policy": policy, "seeds": list(seeds), "return_rate": float(np.mean(rates)),
            "return_rate_per_seed": rates, "landing_x_sd": float(np.mean(sds)) if sds else None,
            "rollouts_to_95": float(np.mean(to_95)) if to_95 and all(v is not None for v in to_95) else None,
            "rollouts_to_95_per_seed": list(to_95)}


def _checkpoints(iterations: int, every: int) -> list[int]:
    return sorted(set(list(range(every, iterations + 1, every)) + [iterations]))


def _check(args: argparse.Namespace) -> None:
    """Every flag before any run (ValueError naming the flag)."""
    import os

    from learner.files import FileError, make_out_dir
    from learner.wam.config.usage import MAX_EVAL, MAX_ITERATIONS, MAX_ROLLOUTS, max_workers

    def within(flag: str, v: int, lo: int, hi: int) -> None:
        if not lo <= v <= hi:
            raise ValueError(f"--{flag} {v}: must be in {lo}..{hi}")

    within("eval-seed", args.eval_seed, 0, 2**63 - 1 - 7919)
    within("seeds", args.seeds, 1, 100)
    within("iterations", args.iterations, 1, MAX_ITERATIONS)
    within("rollouts", args.rollouts, 2, MAX_ROLLOUTS)
    within("workers", args.workers, 1, max_workers())
    within("eval-serves", args.eval_serves, 1, MAX_EVAL)
    within("checkpoint-serves", args.checkpoint_serves, 1, MAX_EVAL)
    if args.checkpoint_every is not None:
        within("checkpoint-every", args.checkpoint_every, 1, args.iterations)
    for t in args.tasks.split(","):
        if t not in TASKS:
            raise ValueError(f"--tasks {args.tasks}: each of {', '.join(TASKS)}")
    rt = str(args.rt_ctrl)
    if not (os.path.isfile(rt) and os.access(rt, os.X_OK)):
        raise ValueError(f"--rt-ctrl {rt}: controller binary missing or not executable (run `make build`)")
    try:
        make_out_dir(args.out)   # an existing parent folder, never / (learner.files)
    except FileError as exc:
        raise ValueError(str(exc)) from None


def run(args: argparse.Namespace) -> int:
    """The CLI: 0 when the summary is written, 2 for bad flags, 1 for a run that failed."""
    try:
        _check(args)
    except ValueError as exc:
        print(f"learner experiment {NAME}: error: {exc}", file=sys.stderr)
        return 2
    try:
        return _run(args)
    except (RuntimeError, OSError) as exc:
        print(f"learner experiment {NAME}: {exc}", file=sys.stderr)
        return 1


def _run(args: argparse.Namespace) -> int:
    from learner.wam.play.evaluate import fresh_seeds
    from wampaths import config_file

    out = Path(args.out)
    budget = Budget(algo=args.algo, iterations=args.iterations, rollouts=args.rollouts, workers=args.workers)
    seeds = list(range(1, args.seeds + 1))
    eval_seeds = fresh_seeds(args.eval_seed, args.eval_serves)
    check_seeds = fresh_seeds(args.eval_seed + 7919, args.checkpoint_serves)   # apart from the final serves
    every = args.checkpoint_every or max(1, args.iterations // 10)
    tasks = args.tasks.split(",")
    rows, serves = [], {}
    for t in tasks:
        task = config_file(TASKS[t])
        runs = {}
        for policy in POLICIES:
            for seed in seeds:
                d = out / "runs" / f"{t}_{policy}_s{seed}"
                if not args.quiet:
                    print(f"{NAME}: training {t} {policy} seed {seed} -> {d}", file=sys.stderr, flush=True)
                runs[(policy, seed)] = train_run(task, policy, seed, budget, d, args.rt_ctrl)
        keys = list(runs)
        final = _play([mean_strike(runs[k], task) for k in keys], eval_seeds, task, budget.workers, args.rt_ctrl,
                      out / "eval_workers")
        cps = _checkpoints(budget.iterations, every)
        cp_keys = [(k, c) for k in keys for c in cps]
        cp = _play([mean_strike(runs[k], task, c) for k, c in cp_keys], check_seeds, task, budget.workers,
                   args.rt_ctrl, out / "eval_workers")
        reached: dict = {}
        for (k, c), res in zip(cp_keys, cp):
            rate = sum(bool(r.get("returned")) and r.get("status") == 0 for r in res) / max(len(res), 1)
            if rate >= GOAL and k not in reached:
                reached[k] = c * budget.rollouts
        by_key = dict(zip(keys, final))
        for policy in POLICIES:
            rows.append(row_of(t, policy, seeds, [by_key[(policy, s)] for s in seeds],
                               [reached.get((policy, s)) for s in seeds]))
        serves[t] = {policy: [by_key[(policy, s)] for s in seeds] for policy in POLICIES}
    settings = {"algo": budget.algo, "iterations": budget.iterations, "rollouts": budget.rollouts,
                "seeds": seeds, "eval_seed": args.eval_seed, "eval_serves": args.eval_serves,
                "checkpoint_every": every, "checkpoint_serves": args.checkpoint_serves, "goal": GOAL}
    for p in write_report(out, settings, rows, serves):
        print(p)
    return 0


def register(sub: argparse._SubParsersAction) -> argparse.ArgumentParser:
    """Register `serve-aware` under `learner experiment`."""
    from wampaths import rt_ctrl_binary

    e = sub.add_parser(NAME, help="fixed against contextual (serve-aware) strikes on the targeted task and the "
                                  "varied serve machine", description=__doc__,
                       formatter_class=argparse.RawDescriptionHelpFormatter,
                       epilog="examples (inside scripts/netns_run.sh):\n"
                              "  learner experiment serve-aware --out runs/serve_aware\n"
                              "  learner experiment serve-aware --seeds 2 --iterations 10 --out runs/serve_small\n")
    e.add_argument("--out", required=True, help="output folder (runs/, summary.json, summary.md, figures)")
    e.add_argument("--eval-seed", dest="eval_seed", type=int, default=1, help="seed of the fresh evaluation serves")
    e.add_argument("--seeds", type=int, default=5, help="training seeds per (task, policy) (default 5)")
    e.add_argument("--iterations", type=int, default=60, help="policy updates per run (default 60)")
    e.add_argument("--rollouts", type=int, default=30, help="rollouts per iteration (default 30)")
    e.add_argument("--algo", choices=("reps", "rspg", "rsnpg"), default="reps", help="the learner of every run")
    e.add_argument("--workers", type=int, default=2, help="controllers (default 2)")
    e.add_argument("--eval-serves", dest="eval_serves", type=int, default=200,
                   help="fresh serves of the final evaluation (default 200)")
    e.add_argument("--checkpoint-every", dest="checkpoint_every", type=int,
                   help="iterations between the checkpoints of rollouts-to-95 %% (default: a tenth of the run)")
    e.add_argument("--checkpoint-serves", dest="checkpoint_serves", type=int, default=50,
                   help="fresh serves per checkpoint (default 50)")
    e.add_argument("--tasks", default=",".join(TASKS), help=f"comma-separated, of {', '.join(TASKS)} (default both)")
    e.add_argument("--rt-ctrl", dest="rt_ctrl", default=rt_ctrl_binary(), help="controller binary")
    e.add_argument("--quiet", action="store_true", help="no progress lines")
    e.set_defaults(func=run)
    return e
