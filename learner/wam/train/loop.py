"""`learner train`'s loop: one iteration samples M strikes θ ~ N(μ, Σ), runs them on the
controller workers (train.runner), stores each result as it arrives and updates the policy
with the run's algorithm and risk estimator; after the last iteration the final mean policy
is evaluated on fresh serves, the store checked and summary.json and the figures written.
Ctrl-C and SIGTERM leave a consistent store that `--resume` continues."""

from __future__ import annotations

import signal
import sqlite3
import sys
import time
from pathlib import Path

import numpy as np

from learner.objective import RiskObjective
from learner.wam.batch import risk_batch
from learner.wam.batch.seeds import sampling_rng
from learner.wam.config.options import TrainOptions
from learner.wam.config.settings import TrainSettings
from learner.wam.config.usage import UsageError
from learner.wam.pool.workers import PoolError, WorkerPool, WorkerSpec
from learner.wam.store.lcm_log import LcmLogger
from learner.wam.store.store import RunStore, policy_from_store
from learner.wam.store.summary import batch_inputs, build_summary, headline, stats, write_json
from learner.wam.store.tensorboard_log import RunLog
from learner.wam.strike.strike import ThetaMap
from learner.wam.strike.task_config import TaskConfig
from learner.wam.train.plots import draw_plots
from learner.wam.train.prepare import lab_key, prepare, run_config_hash, store_message
from learner.wam.train.resume import catch_up, resume_hint
from learner.wam.train.runner import Runner

__all__ = ["train"]


class _Stop(Exception):
    """SIGTERM: stop like Ctrl-C."""

    def __init__(self, signum: int) -> None:
        super().__init__(signum)
        self.signum = signum


def train(options: TrainOptions) -> int:
    """One training run (`learner train`, or a library call); returns the exit code (0; 1
    for a store that fails its check; 2 for bad input or a store that cannot be written;
    128 + the signal after Ctrl-C or SIGTERM). Messages go to stderr, the headline to
    stdout, the results to options.out (run.sqlite, summary.json, plots)."""
    t_start = time.monotonic()

    def on_term(signum: int, _frame: object) -> None:
        raise _Stop(signum)

    old_term = signal.signal(signal.SIGTERM, on_term) if _main_thread() else None
    try:
        try:
            ctx = prepare(options)
        except UsageError as exc:
            print(f"learner train: {exc}", file=sys.stderr)
            return 2
        return _run(options, ctx, t_start)
    except (KeyboardInterrupt, _Stop) as exc:
        code = 128 + (exc.signum if isinstance(exc, _Stop) else signal.SIGINT)
        print(f"learner train: interrupted; every completed rollout is stored; resume with: {resume_hint(Path(options.out))}",
              file=sys.stderr)
        return code
    finally:
        if old_term is not None:
            signal.signal(signal.SIGTERM, old_term)


def _main_thread() -> bool:
    import threading

    return threading.current_thread() is threading.main_thread()


def _after_iteration(args: TrainOptions, store: RunStore, tb: RunLog | None, bar: object, it: int, st: dict) -> None:
    """An iteration's report: TensorBoard, the progress bar, the --verbose line."""
    from tqdm import tqdm

    if tb is not None:
        tb.iteration(store, it, st)
    bar.set_postfix(ret=f"{100 * st['return_rate']:.0f}%", J=f"{st['J_gamma']:.3f}", hit=f"{100 * st['hit_rate']:.0f}%")
    if args.verbose:
        ctx_note = (f"  estimate applied {st['context_applied']}/{st['n']}" if "context_applied" in st else "")
        tqdm.write(f"iteration {it:3d}: return rate {100 * st['return_rate']:5.1f} %  hit "
                   f"{100 * st['hit_rate']:5.1f} %  J_γ {st['J_gamma']:+.3f}  mean R {st['mean_reward']:+.3f}{ctx_note}",
                   file=sys.stderr)


def _run(args: TrainOptions, ctx: dict, t_start: float) -> int:
    store: RunStore = ctx["store"]
    out: Path = ctx["out"]
    settings: dict = ctx["settings"]
    s = TrainSettings(**settings)
    task: TaskConfig = ctx["task"]
    tmap: ThetaMap = ctx["tmap"]
    risk: RiskObjective = ctx["risk"]
    updater = ctx["updater"]
    sess_id: int = ctx["sess_id"]
    table = task.table("train")
    start_it = store.last_policy_iteration()
    if args.resume:
        print(f"resuming session {ctx['session']} at iteration {start_it}", file=sys.stderr)
    auth, key_file = lab_key(args)
    ws = WorkerSpec(Path(args.rt_ctrl), ctx["paths"]["robot"], ctx["paths"]["tool"], ctx["paths"]["task"],
                    rate_hz=float(table["rate_hz"]), realtime=bool(table.get("realtime", False)), log_dir=out / "workers",
                    extra_args=(["--lcm-url", args.lcm_url] if getattr(args, "lcm_url", None) else [])
                    + (["--lab-key", str(Path(key_file).resolve())] if key_file else []))
    pool = WorkerPool(
        ctx["session"],
        auth=auth,
        lcm_url=getattr(args, "lcm_url", None),
        heartbeat_timeout=float(table["heartbeat_timeout_s"]),
        startup_timeout=float(table["startup_timeout_s"]),
        result_timeout=float(table["result_timeout_s"]),
        max_attempts=int(table["max_attempts"]),
        depth=int(table["depth"]),
        on_event=lambda kind, detail, sid, wid: (
            store.mark_sent(sid) if kind == "sent" else store.add_event(kind, detail, sid, wid)),
        config_hash=run_config_hash(ctx["paths"]),
        config_desc=", ".join(str(ctx["paths"][k]) for k in ("robot", "tool", "task")),
    )

    def counters() -> dict:
        return dict(pool.counters, respawns=pool.respawns, store_dropped=store.dropped)

    def save_counters(state: str | None = None) -> None:
        try:
            store.update_session(sess_id, counters(), state)
        except sqlite3.Error:
            pass  # the store cannot be written (full disk): the message says so already

    from tqdm import tqdm

    extra: dict = {"task_config": str(ctx["given"]["task"]), "out": str(out), "workers": s.workers}
    state, code = "failed", 2
    tb: RunLog | None = None
    lcm_log = None if getattr(args, "no_lcm_log", False) else LcmLogger(out, getattr(args, "lcm_url", None))
    try:
        if lcm_log is not None and lcm_log.start() is None:
            print("learner train: warning: no lcm-logger found; the run's LCM log is not written", file=sys.stderr)
        catch_up(store, settings, risk, updater, start_it)
        ids = pool.attach(s.workers) if args.attach else pool.start(ws, s.workers)
        extra["worker_ids"] = ids
        total = s.eval_initial + s.iterations * s.rollouts * s.serves_per_sample + s.eval_rollouts
        bar = tqdm(total=total, initial=min(total, store.count_results()), desc="rollouts", unit="ro", file=sys.stderr,
                   dynamic_ncols=True, disable=bool(args.quiet))
        if s.contextual is not None:
            from learner.wam.train import contextual_loop

            runner = contextual_loop.make_runner(pool, store, tmap, s, task.raw, bar)
            adapt = contextual_loop.adaptation(store, tmap, task.robot, task.raw, s.contextual)
            contextual_loop.initial_policy(store, tmap, task.table("policy"), adapt)
            cupdater = s.contextual_updater(None if adapt is None else adapt.basis)
        else:
            runner = Runner(pool, store, tmap, s.seed, bar)
        tb = RunLog.start(out, store, settings)  # OUT/tensorboard/, rebuilt from the store

        if s.eval_initial > 0:
            bar.set_description("demo eval")
            runner.run("eval_demo", 0, np.repeat(tmap.theta0()[None], s.eval_initial, axis=0))

        for it in range(start_it, s.iterations):
            bar.set_description(f"iter {it + 1}/{s.iterations}")
            if s.contextual is not None:
                st = contextual_loop.iterate(runner, store, s, it, cupdater)
                save_counters()
                _after_iteration(args, store, tb, bar, it, st)
                continue
            policy = policy_from_store(store, it)
            batch, seeds = risk_batch.expand(policy.sample(s.rollouts, sampling_rng(s.seed, it)), risk, s.seed, it)
            runner.run("train", it, batch, seeds)
            thetas, R, rows = batch_inputs(store, it, s.reject_penalty)  # as stored (resume-safe)
            new_policy, diag = risk_batch.update(risk, updater, policy, thetas, R)
            st = stats(rows, s.gamma, s.reject_penalty)
            st.update({f"algo_{k}" if k == "J_gamma" else k: float(v) for k, v in diag.items()
                       if isinstance(v, (int, float, np.floating))})
            st["J_gamma"] = st["J_gamma_batch"]  # at the run's γ, whatever the updater uses
            st["mean_std"] = float(np.mean(policy.std))
            store.finish_iteration(it, st, new_policy.mean, new_policy.cov, new_policy.diagonal)
            save_counters()
            _after_iteration(args, store, tb, bar, it, st)

        if s.eval_rollouts > 0:
            bar.set_description("final eval")
            if s.contextual is not None:
                contextual_loop.evaluate_final(runner, store, s.iterations, s.eval_rollouts)
            else:
                final_policy = policy_from_store(store, s.iterations)
                runner.run("eval_final", s.iterations, np.repeat(final_policy.mean[None], s.eval_rollouts, axis=0))
        bar.close()
        state, code = "finished", 0
        # The controllers that ran the run's end (a worker that died was replaced by one of
        # another id); every id the run used is in the store's results and events.
        extra["worker_ids"] = pool.live_workers() or ids
    except (KeyboardInterrupt, _Stop):
        state = "interrupted"
        raise
    except PoolError as exc:
        print(f"learner train: {exc}", file=sys.stderr)
        return 2
    except (ValueError, ArithmeticError, np.linalg.LinAlgError) as exc:
        # An update that cannot go on (a step size or a bound that makes the policy non-finite):
        # every rollout so far is stored; one line, not a traceback.
        print(f"learner train: the policy update failed: {' '.join(str(exc).split())}; every completed "
              f"rollout is stored in {ctx['db_path']}", file=sys.stderr)
        return 2
    except (sqlite3.Error, OSError) as exc:
        print(f"learner train: {store_message(exc, ctx['db_path'])}", file=sys.stderr)
        return 2
    finally:
        pool.close()
        if tb is not None and code != 0:
            tb.close()
        if lcm_log is not None:
            lcm_log.stop()
        save_counters(state)
        if code != 0:
            try:
                store.close()
            except sqlite3.Error:
                pass

    from learner.wam.store.store_check import check_store

    try:
        defects = check_store(store, replay=False)
        extra["wall_s"] = time.monotonic() - t_start
        summary = build_summary(store, settings, extra)
        summary["plots"] = draw_plots(out, store, task, summary)
        write_json(out / "summary.json", summary)
        if tb is not None:
            tb.finish(summary)
    except (sqlite3.Error, OSError) as exc:
        print(f"learner train: {store_message(exc, ctx['db_path'])}", file=sys.stderr)
        return 2
    finally:
        store.close()
    if defects:
        print(f"learner train: the store fails its check: {defects[0]} ({len(defects)} defects; "
              f"learner check-store {out})", file=sys.stderr)
        return 1
    print(headline(summary, out))
    return 0

