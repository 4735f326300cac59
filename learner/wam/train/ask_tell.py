"""Ask/tell on the arm: any optimiser drives the simulated (or real) WAM strike.

    import cma
    from learner.wam.train.ask_tell import WamArm

    with WamArm("runs/pycma", batch=12, workers=2, seed=1) as arm:
        es = cma.CMAEvolutionStrategy(arm.theta0, 1.0, {"popsize": 12, "CMA_stds": arm.sigma0, "seed": 1})
        arm.run(es, iterations=20, minimise=True)   # es.ask() -> θ batch; es.tell(θ, -rewards)
        print(arm.evaluate_final(es.result.xfavorite, n=50))

An optimiser is anything with `ask() -> θ batch` (an (M, dim) array or a list of M θ) and
`tell(thetas, rewards)` (pycma's CMAEvolutionStrategy, or a small adapter around
Nevergrad's one-at-a-time ask); `WamArm.evaluate(thetas) -> rewards` is the step between
them, for loops of one's own. Underneath is what `learner train` uses, unchanged: the same
input checks (learner.wam.config; bad input is a UsageError naming the setting), the run's
own config copies, the worker pool over LCM (learner.wam.pool.workers: controllers started and
supervised, results matched by sample and attempt, resends), rt_ctrl's validation of every
sample (a rejected or faulted θ ranks last: the batch's worst valid reward minus the task's
reject_penalty, as `learner train` gives it), and the SQLite run store
(every batch written whole before it is sent, every result as it arrives; serve noise seeded
by the sample's place, so a rerun sees the same serves). Each evaluate() is one training
iteration of the store, with the statistics `learner train` stores (return rate, J_γ, …) and
TensorBoard scalars (RUN/tensorboard/); `learner check-store RUN` checks it (counts,
results, seeds, statistics; there is no policy update of ours to replay: the optimiser's
state is its own). θ is the strike's parameter vector (learner.wam.strike.strike.ThetaMap: DMP
weights, Δq_hit, Δt_hit); `theta0` is the demonstration's, `sigma0` the task's initial
exploration σ per component. Run inside scripts/netns_run.sh (LCM).
"""

from __future__ import annotations

import sqlite3
import sys
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any, Protocol

import numpy as np

from learner.wam.config.options import TrainOptions
from learner.wam.config.usage import UsageError

__all__ = ["AskTell", "WamArm", "DRIVER"]

DRIVER = "ask_tell"  # the store's meta "driver" of these runs (learner train's runs have none)


class AskTell(Protocol):
    """An optimiser the arm can run: pycma's CMAEvolutionStrategy is one as it is."""

    def ask(self) -> Any: ...

    def tell(self, thetas: Any, values: Any) -> Any: ...


class WamArm:
    """The WAM strike as a black box of θ batches -> rewards, on a run store in `out`.

    batch: θ per evaluate() (every batch of a run has this size, as in `learner train`);
    workers: simulated controllers started (or, with attach=True, running ones used);
    seed: the serve-noise seed; task, config, robot, tool, rt_ctrl, lcm_url: as the flags of
    `learner train`. `optimiser` names the optimiser in the store and summary.json.
    """

    def __init__(self, out: str | Path, *, batch: int, workers: int | None = None, seed: int = 0,
                 eval_rollouts: int = 0, task: str = "wam-badminton", config: str | Path | None = None,
                 robot: str | Path | None = None, tool: str | Path | None = None, rt_ctrl: str | Path | None = None,
                 attach: bool = False, lcm_url: str | None = None, no_lcm_log: bool = False,
                 optimiser: str = "external") -> None:
        if isinstance(batch, bool) or not isinstance(batch, (int, np.integer)) or not 1 <= batch <= 100_000:
            raise UsageError(f"batch {batch!r}: must be an integer in 1..100000 (θ per evaluate())")
        self.out, self.batch, self.optimiser = Path(out), int(batch), str(optimiser)
        opts: dict[str, Any] = dict(task=task, config=config, robot=robot, tool=tool, algo=None, iterations=1,
                                    rollouts=max(2, int(batch)), workers=workers, attach=attach,
                                    eval_rollouts=eval_rollouts, eval_initial=0, seed=seed, risk_over="joint",
                                    serves_per_sample=1, out=str(out), quiet=True, lcm_url=lcm_url,
                                    no_lcm_log=no_lcm_log)
        if rt_ctrl is not None:
            opts["rt_ctrl"] = str(rt_ctrl)
        self.options = TrainOptions(**opts)
        self._pool: Any = None
        self._store: Any = None
        self._tb: Any = None
        self._lcm_log: Any = None
        self.iteration = 0
        self.last_stats: dict = {}  # the statistics of the last evaluate() (return_rate, J_gamma, …)
        self.last_rows: list[dict] = []  # its result rows (outcome of each θ), in order
        self._t0 = time.monotonic()

    # ---- life cycle ----
    def start(self) -> "WamArm":
        """Check everything, design the demonstration, open the store, start the workers."""
        from learner.wam.train.prepare import prepare, run_config_hash
        from learner.wam.train.runner import Runner
        from learner.wam.store.lcm_log import LcmLogger
        from learner.wam.store.tensorboard_log import RunLog
        from learner.wam.pool.workers import WorkerPool, WorkerSpec

        ctx = prepare(self.options)  # learner train's checks, config copies, demonstration, store
        store = ctx["store"]
        self._ctx, self._store = ctx, store
        try:
            settings = dict(ctx["settings"], algo=DRIVER, algo_params={"optimiser": self.optimiser},
                            rollouts=self.batch, iterations=0)
            with store.transaction():
                store.set_meta("driver", DRIVER)
                store.set_meta("settings", settings)
            self.settings = settings
            self.tmap = ctx["tmap"]
            self.theta0 = np.asarray(self.tmap.theta0(), float)
            _, var0, diag0 = store.policy(0)  # learner train's initial policy: the task's [policy] σ
            self.sigma0 = np.sqrt(np.asarray(var0, float) if diag0 else np.diag(np.asarray(var0, float)))
            table = ctx["task"].table("train")
            args = self.options
            ws = WorkerSpec(Path(args.rt_ctrl), ctx["paths"]["robot"], ctx["paths"]["tool"], ctx["paths"]["task"],
                            rate_hz=float(table["rate_hz"]), realtime=bool(table.get("realtime", False)),
                            log_dir=self.out / "workers",
                            extra_args=["--lcm-url", args.lcm_url] if args.lcm_url else [])
            self._pool = WorkerPool(
                ctx["session"], lcm_url=args.lcm_url, heartbeat_timeout=float(table["heartbeat_timeout_s"]),
                startup_timeout=float(table["startup_timeout_s"]), result_timeout=float(table["result_timeout_s"]),
                max_attempts=int(table["max_attempts"]), depth=int(table["depth"]),
                on_event=lambda kind, detail, sid, wid: (
                    store.mark_sent(sid) if kind == "sent" else store.add_event(kind, detail, sid, wid)),
                config_hash=run_config_hash(ctx["paths"]),
                config_desc=", ".join(str(ctx["paths"][k]) for k in ("robot", "tool", "task")))
            if not args.no_lcm_log:
                self._lcm_log = LcmLogger(self.out, args.lcm_url)
                if self._lcm_log.start() is None:
                    print("WamArm: warning: no lcm-logger found; the run's LCM log is not written", file=sys.stderr)
            n = int(settings["workers"])
            self.worker_ids = self._pool.attach(n) if args.attach else self._pool.start(ws, n)
            self._runner = Runner(self._pool, store, self.tmap, int(settings["seed"]))
            self._tb = RunLog.start(self.out, store, settings)
        except BaseException:
            self.close(state="failed")
            raise
        return self

    def close(self, state: str = "finished") -> None:
        """Stop the workers, record the session, write summary.json; idempotent."""
        if self._store is None:
            return
        store, self._store = self._store, None
        try:
            if self._pool is not None:
                self._pool.close()
            if self._lcm_log is not None:
                self._lcm_log.stop()
            counters = dict(self._pool.counters, respawns=self._pool.respawns, store_dropped=store.dropped) \
                if self._pool is not None else {}
            try:
                store.update_session(self._ctx["sess_id"], counters, state)
                if hasattr(self, "settings"):
                    from learner.wam.store.summary import build_summary, write_json

                    summary = build_summary(store, self.settings, {
                        "driver": DRIVER, "optimiser": self.optimiser, "out": str(self.out),
                        "workers": int(self.settings["workers"]), "wall_s": time.monotonic() - self._t0})
                    write_json(self.out / "summary.json", summary)
                    if self._tb is not None:
                        self._tb.finish(summary)
                        self._tb = None
            except (sqlite3.Error, OSError) as exc:
                print(f"WamArm: {self.out}: cannot finish the store: {exc}", file=sys.stderr)
        finally:
            if self._tb is not None:
                self._tb.close()
            store.close()

    def __enter__(self) -> "WamArm":
        return self.start()

    def __exit__(self, exc_type: object, *_: object) -> None:
        self.close("finished" if exc_type is None else "interrupted" if exc_type is KeyboardInterrupt else "failed")

    # ---- the black box ----
    def _thetas(self, thetas: Any, n: int | None) -> np.ndarray:
        try:
            th = np.array([np.asarray(t, float).ravel() for t in thetas], float) if isinstance(thetas, Sequence) \
                else np.asarray(thetas, float)
        except (TypeError, ValueError):
            raise ValueError("thetas: must be numbers, an (M, dim) array or a list of M θ") from None
        dim = self.theta0.size
        if th.ndim != 2 or th.shape[1] != dim:
            raise ValueError(f"thetas: shape {th.shape}, must be (M, {dim}) (θ dimension {dim})")
        if n is not None and th.shape[0] != n:
            raise ValueError(f"thetas: {th.shape[0]} θ, this run's batch is {n} (WamArm(batch=...))")
        if not np.isfinite(th).all():
            raise ValueError("thetas: every component must be finite")
        return th

    def evaluate(self, thetas: Any) -> np.ndarray:
        """Play a batch of `batch` θ (one serve each) and return their rewards (M,), in
        order: the task's reward; where rt_ctrl refused the θ or the rollout faulted, the
        batch's worst valid reward minus reject_penalty (−reject_penalty if none is valid),
        the rule of `learner train`. Stored as the next training iteration."""
        if self._store is None:
            raise RuntimeError("WamArm: not started (use `with WamArm(...) as arm:` or arm.start())")
        from learner.wam.store.summary import batch_inputs, stats

        th = self._thetas(thetas, self.batch)
        it, store, s = self.iteration, self._store, self.settings
        self._runner.run("train", it, th)
        _, R, rows = batch_inputs(store, it, float(s["reject_penalty"]))
        st = stats(rows, float(s["gamma"]), float(s["reject_penalty"]))
        st["J_gamma"] = st["J_gamma_batch"]
        with store.transaction():
            store.add_iteration(it, st)
            self.settings = dict(s, iterations=it + 1)
            store.set_meta("settings", self.settings)
        self.iteration = it + 1
        self.last_stats, self.last_rows = st, rows
        if self._tb is not None:
            self._tb.iteration(store, it, st)
        return R

    def tell_rewards(self, optimiser: AskTell, minimise: bool = False) -> np.ndarray:
        """One round: θ = optimiser.ask(), rewards = evaluate(θ), optimiser.tell(θ, rewards)
        (or the costs −rewards with minimise=True, for minimisers such as pycma)."""
        asked = optimiser.ask()
        R = self.evaluate(asked)
        optimiser.tell(asked, list(-R if minimise else R))
        return R

    def run(self, optimiser: AskTell, iterations: int, minimise: bool = False) -> list[np.ndarray]:
        """`iterations` rounds of tell_rewards(); the rewards of each."""
        if isinstance(iterations, bool) or not isinstance(iterations, (int, np.integer)) or iterations < 0:
            raise ValueError(f"iterations {iterations!r}: must be an integer >= 0")
        return [self.tell_rewards(optimiser, minimise) for _ in range(int(iterations))]

    def evaluate_final(self, theta: Any, n: int | None = None) -> dict:
        """Play one θ (the optimiser's answer) on n fresh serves (default: eval_rollouts of
        the constructor), stored as the run's final evaluation; returns its statistics
        (return_rate, hit_rate, J_gamma, mean_reward, …). Once per run."""
        if self._store is None:
            raise RuntimeError("WamArm: not started")
        from learner.wam.store.summary import stats

        n = int(self.settings["eval_rollouts"]) if n is None else int(n)
        if not 1 <= n <= 100_000:
            raise ValueError(f"n {n}: must be in 1..100000 serves")
        if self._store.samples("eval_final", self.iteration):
            raise RuntimeError("WamArm: the final evaluation is done already")
        th = self._thetas([theta], 1)[0]
        self.settings = dict(self.settings, eval_rollouts=n)
        self._store.set_meta("settings", self.settings)
        rows = self._runner.run("eval_final", self.iteration, np.repeat(th[None], n, axis=0))
        return stats(rows, float(self.settings["gamma"]), float(self.settings["reject_penalty"]))
