"""`learner compare RUN_OR_SWEEP … --out DIR`: the figures and tables of `learner sweep` for
runs made separately (`learner train` run folders, `learner experiment` folders, sweep folders
or single trials), grouped by their settings without the seed. Runs of different tasks are
refused (their metrics do not compare); groups are labelled by the settings that differ
between them (an algorithm's parameter only where it differs among runs of that algorithm)."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

__all__ = ["add_parser", "differing_settings", "task_mix"]

FIRST = ("gamma", "algo")  # label order: γ first, then the algorithm, then the rest


def differing_settings(runs: list[dict]) -> list[str]:
    """The settings whose values differ between runs (the seed aside). A parameter of one
    algorithm ("reps.epsilon") counts only among the runs of that algorithm, so runs of two
    algorithms are not told apart by every parameter each of them has."""
    keys = sorted({k for r in runs for k in r["settings"] if k != "seed"})
    out = []
    for k in keys:
        scope = k.split(".", 1)[0] if "." in k else None
        members = [r for r in runs if scope is None or r["settings"].get("algo") == scope]
        if len({json.dumps(r["settings"].get(k), sort_keys=True) for r in members}) > 1:
            out.append(k)
    return sorted(out, key=lambda k: (FIRST.index(k) if k in FIRST else len(FIRST), k))


def task_mix(runs: list[dict]) -> str | None:
    """None if every run is of one task, else a line naming each task and where it came from."""
    by_task: dict[str, list[str]] = {}
    for r in runs:
        by_task.setdefault(r.get("task", "?"), []).append(r.get("source", r["id"]))
    if len(by_task) < 2:
        return None
    parts = [f"{t} ({src[0]}{', …' if len(src) > 1 else ''}: {len(src)} run{'s' if len(src) > 1 else ''})"
             for t, src in sorted(by_task.items())]
    return "runs of different tasks: " + "; ".join(parts) + "; compare runs of one task at a time"


def run(args: argparse.Namespace) -> int:
    from learner.files import check_out_dir
    from learner.sweep.aggregate import load_runs, write_aggregate

    try:
        check_out_dir(args.out)  # before anything is read: a folder or nothing yet, never / or a device
        runs, task = load_runs([Path(p) for p in args.runs])
    except (ValueError, OSError, KeyError, TypeError) as exc:
        print(f"learner compare: {exc}", file=sys.stderr)
        return 2
    if not runs:
        print("learner compare: no finished run among the arguments", file=sys.stderr)
        return 2
    mix = task_mix(runs)
    if mix:
        print(f"learner compare: {mix}", file=sys.stderr)
        return 2
    # Runs are grouped by their settings without the seed; the folder a run came from tells
    # runs apart only where two of them have the very same settings (then it is an axis).
    same = len({json.dumps({k: v for k, v in r["settings"].items() if k != "run"}, sort_keys=True) for r in runs}) \
        < len(runs)
    if not same:
        for r in runs:
            r["settings"].pop("run", None)
    axes = differing_settings(runs)
    try:
        doc = write_aggregate(runs, axes, Path(args.out), task, extra={"inputs": list(args.runs)},
                              title=f"Comparison of {len(runs)} runs")
    except (ValueError, OSError) as exc:
        print(f"learner compare: --out {args.out}: cannot write: {exc}", file=sys.stderr)
        return 2
    print(f"learner compare: {len(runs)} runs in {len(doc['rows'])} groups; wrote {Path(args.out) / 'sweep.json'}"
          + "".join(f", {v['png']}" for v in doc["figures"].values()))
    return 0


def add_parser(subparsers: argparse._SubParsersAction) -> argparse.ArgumentParser:
    p = subparsers.add_parser("compare", help="sweep figures and tables for runs made separately",
                              description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter,
                              epilog="examples:\n  learner compare runs/a runs/b runs/c --out runs/cmp\n"
                                     "  learner compare runs/sweep_wam runs/extra_run --out runs/cmp\n")
    p.add_argument("runs", nargs="+", help="run, trial or sweep folders")
    p.add_argument("--out", required=True, help="folder for sweep.json, sweep.md and the figures")
    p.set_defaults(func=run)
    return p
