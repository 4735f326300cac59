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
import contextlib
import io
import os
import signal
import sys
import time
from pathlib import Path
from typing import TYPE_CHECKING, Iterator

from learner.cli_args import count_arg, cpus_arg, seconds_arg

if TYPE_CHECKING:
    from learner.sweep.spec import Spec

__all__ = ["add_parser", "main"]

EXAMPLES = """examples:
  learner sweep config/sweeps/toy_gamma.toml --out runs/sweep_toy --local
  learner sweep config/sweeps/wam_gamma.toml --out runs/sweep_wam            # Ray on this machine
  learner sweep config/sweeps/wam_gamma.toml --out runs/sweep_wam --address auto
  learner sweep config/sweeps/wam_gamma.toml --out runs/sweep_wam --check   # check the spec, list the trials
Run inside scripts/netns_run.sh for WAM tasks (LCM multicast on loopback only).
"""


def _progress(i: int, n: int, t, rec: dict, dt: float, out=None) -> None:  # type: ignore[no-untyped-def]
    last = rec["attempts"][-1] if rec.get("attempts") else {}
    how = f"{rec.get('state')} after {dt:.1f} s ({last.get('mode', '?')}, attempt {len(rec.get('attempts', []))})"
    extra = f": {last.get('error')}" if rec.get("state") != "finished" and last.get("error") else ""
    print(f"[{i}/{n}] {t.id}: {how}{extra}", file=out or sys.stdout, flush=True)


@contextlib.contextmanager
def _ray_output_to_log(log_path: Path) -> Iterator[tuple[io.TextIOWrapper, io.TextIOWrapper]]:
    """Ray's own output (its C++ core's warnings and state dumps, its Python logging, token and
    usage notices, crash banners) goes to the sweep's log; the sweep's lines stay on the terminal.

    File descriptors 1 and 2 of this process, sys.stdout and sys.stderr point at the log while
    Ray runs (what Ray's core and its Python code write, from any thread, lands in it); the
    streams yielded, (out, err), are the terminal's, for the sweep's own lines."""
    log_path.parent.mkdir(parents=True, exist_ok=True)
    sys.stdout.flush()
    sys.stderr.flush()
    term_out, term_err = os.dup(1), os.dup(2)
    log_fd = os.open(log_path, os.O_WRONLY | os.O_CREAT | os.O_APPEND, 0o644)
    old_out, old_err = sys.stdout, sys.stderr
    log_stream = io.TextIOWrapper(io.FileIO(os.dup(log_fd), "w"), line_buffering=True)
    log_stream.write(f"--- {time.strftime('%Y-%m-%d %H:%M:%S')} learner sweep {' '.join(sys.argv[1:])}\n")
    terminal_out = io.TextIOWrapper(io.FileIO(term_out, "w"), line_buffering=True)
    terminal_err = io.TextIOWrapper(io.FileIO(term_err, "w"), line_buffering=True)
    import logging

    ray_logger = logging.getLogger("ray")  # Ray's Python logging (its handlers are set at import)
    own = logging.StreamHandler(log_stream)
    os.dup2(log_fd, 1)
    os.dup2(log_fd, 2)
    os.close(log_fd)
    sys.stdout = sys.stderr = log_stream
    try:  # from here on the terminal comes back whatever ends it (a SIGTERM during Ray's import too)
        from learner.sweep.cluster.connect import use_own_sigterm

        use_own_sigterm()
        try:
            import ray  # noqa: F401
        except ImportError:
            pass
        for h in ray_logger.handlers:
            if isinstance(h, logging.StreamHandler) and not isinstance(h, logging.FileHandler):
                h.setStream(log_stream)
        ray_logger.addHandler(own)
        ray_logger.propagate = False
        yield terminal_out, terminal_err
    finally:
        terminal_out.flush()
        terminal_err.flush()
        log_stream.flush()
        os.dup2(terminal_out.fileno(), 1)
        os.dup2(terminal_err.fileno(), 2)
        ray_logger.removeHandler(own)
        sys.stdout, sys.stderr = old_out, old_err


INTERRUPTED = "learner sweep: interrupted; finished trials are kept, the others resume with the same command"


def _sigterm_as_interrupt(signum: int, frame: object) -> None:
    raise KeyboardInterrupt


def run(args: argparse.Namespace) -> int:
    from learner.sweep.spec import SpecError, load_spec

    try:
        spec = load_spec(args.spec)
    except SpecError as exc:
        print(f"learner sweep: {exc}", file=sys.stderr)
        return 2
    from learner.files import FileError, check_out_dir

    try:  # a folder or nothing yet, in an existing folder; never / or a device (learner.files)
        out = check_out_dir(args.out)
    except FileError as exc:
        print(f"learner sweep: {exc}", file=sys.stderr)
        return 2
    trials_dir = out / "trials"
    # SIGTERM is an interrupt from before the first line on (a caller may signal once it reads it)
    old_term = signal.signal(signal.SIGTERM, _sigterm_as_interrupt)
    try:
        return _run(args, spec, out, trials_dir)
    except KeyboardInterrupt:
        print(INTERRUPTED, file=sys.stderr)
        return 130
    finally:
        signal.signal(signal.SIGTERM, old_term)


def _run(args: argparse.Namespace, spec: Spec, out: Path, trials_dir: Path) -> int:
    from learner.sweep.aggregate import write_aggregate
    from learner.sweep.runner import is_finished, run_local
    from learner.files import write_atomic

    done = [t for t in spec.trials if is_finished(trials_dir / t.id)]
    todo = [t for t in spec.trials if t not in done]
    print(f"learner sweep: {spec.task.name}: {len(spec.trials)} trials (axes: {', '.join(spec.axes) or 'none'}); "
          f"{len(done)} finished before, {len(todo)} to run", flush=True)
    if args.check:
        for t in spec.trials:
            print(f"  {t.id}  cpus={t.cpus}  {'finished' if t in done else 'to run'}  {t.settings}")
        return 0
    trials_dir.mkdir(parents=True, exist_ok=True)
    write_atomic(out / "sweep_spec.toml", spec.text)
    t0 = time.monotonic()
    try:
        if args.local:
            recs = run_local(todo, trials_dir, _progress)
        elif todo:
            from learner.sweep.cluster.connect import ConnectError
            from learner.sweep.cluster.head import run_ray  # Ray itself only when its tasks run

            with _ray_output_to_log(out / "sweep.log") as (terminal_out, terminal_err):
                try:
                    recs = run_ray(todo, trials_dir,
                                   lambda *a: _progress(*a, out=terminal_out), address=args.address,
                                   num_cpus=args.num_cpus,
                                   shared_fs=True if args.shared_fs else None, retries=args.retries,
                                   trial_timeout_s=args.trial_timeout, node_timeout_s=args.node_timeout,
                                   connect_timeout_s=args.connect_timeout,
                                   say=lambda line: print(line, file=terminal_out, flush=True))
                except ConnectError as exc:
                    if not exc.hard:
                        raise
                    print(f"learner sweep: {exc}", file=terminal_err, flush=True)
                    os._exit(2)  # ray.init hangs in a thread of its own: nothing of the sweep has run
        else:
            recs = []
    except RuntimeError as exc:
        print(f"learner sweep: {exc}", file=sys.stderr)
        return 2
    except Exception as exc:  # noqa: BLE001 - Ray's own (the cluster went away): one line; the sweep resumes
        first = (str(exc).strip().splitlines() or [""])[0][:300]
        print(f"learner sweep: Ray: {type(exc).__name__}: {first}; the trials' records are kept, run the same "
              f"command again to resume", file=sys.stderr)
        return 1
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
    from learner.wam.store.tensorboard_log import write_sweep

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
    p.add_argument("--num-cpus", dest="num_cpus", type=cpus_arg,
                   help="CPUs of the local Ray instance (default: this machine's cores)")
    p.add_argument("--shared-fs", dest="shared_fs", action="store_true",
                   help="with --address: every node sees --out at the same path (trials write in place)")
    p.add_argument("--retries", type=count_arg, default=1, metavar="N",
                   help="on Ray: run a trial whose attempt failed (its node died or went silent, it timed out, "
                        "its task failed) again up to N times in this run (default 1)")
    p.add_argument("--trial-timeout", dest="trial_timeout", type=seconds_arg, default=None, metavar="S",
                   help="on Ray: an attempt still running after S seconds is ended and counts as failed")
    p.add_argument("--node-timeout", dest="node_timeout", type=seconds_arg, default=30.0, metavar="S",
                   help="on Ray: a node that does not answer for S seconds (a partition) fails its attempts "
                        "(default 30)")
    p.add_argument("--connect-timeout", dest="connect_timeout", type=seconds_arg, default=30.0, metavar="S",
                   help="with --address: give up joining the cluster after S seconds (default 30)")
    p.add_argument("--check", action="store_true", help="check the spec and list the trials; run nothing")
    p.set_defaults(func=run)
    return p
