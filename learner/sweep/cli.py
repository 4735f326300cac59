"""`learner sweep SPEC.toml --out DIR`: every trial of the grid, resumably, then the aggregate.

Each trial is one training run (`learner train`, or one seed-paper policy) in its own
process, with its own controllers and LCM channels, writing its own store in
DIR/trials/<id>/. Trials already finished are not run again; a crashed or killed one is
resumed from its store. By default the trials are Ray tasks on a Ray instance started on
this machine; --address joins an existing cluster; --local runs them one after another
without Ray. At the end DIR holds sweep.json, sweep.md and the comparison figures.
"""

from __future__ import annotations

import argparse
import shutil
import sys
import time
from pathlib import Path

__all__ = ["add_parser", "main"]

EXAMPLES = """examples:
  learner sweep config/sweeps/toy_gamma.toml --out runs/sweep_toy --local
  learner sweep config/sweeps/wam_gamma.toml --out runs/sweep_wam            # Ray on this machine
  learner sweep config/sweeps/wam_gamma.toml --out runs/sweep_wam --address auto
  learner sweep config/sweeps/wam_gamma.toml --out runs/sweep_wam --check   # check the spec, list the trials
Run inside scripts/netns_run.sh for WAM tasks (LCM multicast on loopback only).
"""


def _progress(i: int, n: int, t, rec: dict, dt: float) -> None:  # type: ignore[no-untyped-def]
    last = rec["attempts"][-1] if rec.get("attempts") else {}
    how = f"{rec.get('state')} after {dt:.1f} s ({last.get('mode', '?')}, attempt {len(rec.get('attempts', []))})"
    extra = f": {last.get('error')}" if rec.get("state") != "finished" and last.get("error") else ""
    print(f"[{i}/{n}] {t.id}: {how}{extra}", flush=True)


def run(args: argparse.Namespace) -> int:
    from learner.sweep.aggregate import write_aggregate
    from learner.sweep.runner import is_finished, run_local, run_ray
    from learner.sweep.spec import SpecError, load_spec

    try:
        spec = load_spec(args.spec)
    except SpecError as exc:
        print(f"learner sweep: {exc}", file=sys.stderr)
        return 2
    out = Path(args.out)
    if out.exists() and not out.is_dir():
        print(f"learner sweep: --out {out}: exists and is not a directory", file=sys.stderr)
        return 2
    trials_dir = out / "trials"
    done = [t for t in spec.trials if is_finished(trials_dir / t.id)]
    todo = [t for t in spec.trials if t not in done]
    print(f"learner sweep: {spec.task.name}: {len(spec.trials)} trials (axes: {', '.join(spec.axes) or 'none'}); "
          f"{len(done)} finished before, {len(todo)} to run", flush=True)
    if args.check:
        for t in spec.trials:
            print(f"  {t.id}  cpus={t.cpus}  {'finished' if t in done else 'to run'}  {t.settings}")
        return 0
    trials_dir.mkdir(parents=True, exist_ok=True)
    shutil.copyfile(spec.path, out / "sweep_spec.toml")
    t0 = time.monotonic()
    try:
        if args.local:
            recs = run_local(todo, trials_dir, _progress)
        elif todo:
            recs = run_ray(todo, trials_dir, _progress, address=args.address, num_cpus=args.num_cpus,
                           shared_fs=True if args.shared_fs else None)
        else:
            recs = []
    except RuntimeError as exc:
        print(f"learner sweep: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"learner sweep: interrupted; finished trials are kept, the others resume with the same command",
              file=sys.stderr)
        return 130
    failed = [r for r in recs if r.get("state") != "finished"]
    from learner.sweep.tasks import sweep_tasks

    task = sweep_tasks()[spec.task.name]
    runs = []
    for t in spec.trials:
        d = trials_dir / t.id
        if is_finished(d):
            runs.append({"id": t.id, "settings": t.settings, "metrics": task.metrics(d, t.settings)})
    doc = write_aggregate(runs, spec.axes, out, spec.task.name,
                          extra={"spec": str(spec.path), "trials_total": len(spec.trials), "trials_finished": len(runs),
                                 "trials_failed": [r["id"] for r in failed], "wall_s": time.monotonic() - t0,
                                 "backend": "local" if args.local else (args.address or "ray (this machine)")})
    from learner.wam.tensorboard_log import write_sweep

    tb = write_sweep(runs, out)  # SWEEP/tensorboard/<trial>/
    print(f"learner sweep: {len(runs)}/{len(spec.trials)} trials finished; wrote {out / 'sweep.json'}, "
          f"{out / 'sweep.md'}" + "".join(f", {v['png']}" for v in doc["figures"].values())
          + (f", {tb}/" if tb is not None else ""), flush=True)
    if failed:
        print(f"learner sweep: {len(failed)} trials failed (see their trial.log): "
              f"{', '.join(r['id'] for r in failed[:5])}; run the same command again to resume them", file=sys.stderr)
        return 1
    return 0


def add_parser(subparsers: argparse._SubParsersAction) -> argparse.ArgumentParser:
    p = subparsers.add_parser("sweep", help="a grid of training runs (any task, any train setting), on Ray or --local",
                              description=__doc__, epilog=EXAMPLES, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("spec", help="sweep spec (TOML; docs/sweeps.md)")
    p.add_argument("--out", required=True, help="sweep folder: trials/<id>/, sweep.json, sweep.md, figures")
    p.add_argument("--local", action="store_true", help="no Ray: the trials one after another in this machine")
    p.add_argument("--address", help="an existing Ray cluster (ray://HOST:10001 or auto) instead of a local one")
    p.add_argument("--num-cpus", dest="num_cpus", type=int,
                   help="CPUs of the local Ray instance (default: this machine's cores)")
    p.add_argument("--shared-fs", dest="shared_fs", action="store_true",
                   help="with --address: every node sees --out at the same path (trials write in place)")
    p.add_argument("--check", action="store_true", help="check the spec and list the trials; run nothing")
    p.set_defaults(func=run)
    return p
