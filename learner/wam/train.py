"""`learner train`: risk-sensitive policy search for the WAM badminton return.

One iteration: sample M strikes θ ~ N(μ, Σ) (θ = DMP weights, Δq_hit, Δt_hit; see
learner.wam.task.ThetaMap), run them on the controller workers over LCM, store each
result as it arrives, then update the policy with the chosen algorithm on the rewards
the simulator reports. After the last iteration the final mean policy is evaluated on a
fresh batch of serves; that return rate is `return_rate_final` (docs/training.md).
"""

from __future__ import annotations

import argparse
import inspect
import json
import math
import os
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from learner import algos
from learner.policy import GaussianPolicy
from learner.risk import entropic_risk
from learner.wam.store import RESULT_FIELDS, ResultRow, RunStore
from learner.resources import config_file, rt_ctrl_binary
from learner.wam.task import TASK_FILES, Strike, TaskConfig, ThetaMap, design_demo, load_task, write_configs
from learner.wam.workers import Job, PoolError, WorkerPool, WorkerSpec

__all__ = ["add_parser", "train", "TrainSettings", "batch_returns"]

EXAMPLES = """examples:
  learner train --task wam-badminton --algo cmaes --iterations 30 --rollouts 24 --workers 2 --out runs/cma
  learner train --task wam-badminton --algo rsnpg --gamma 0.5 --iterations 60 --rollouts 40 --workers 2 --out runs/rsnpg
  learner train --task wam-badminton --algo reps --workers 2 --attach --out runs/attached
  learner train --task wam-badminton --out runs/cma --resume          # continue a crashed run

Settings not given on the command line come from the task config's [train] table.
Run inside scripts/netns_run.sh (LCM multicast on loopback only).
"""

OK, REJECTED, FAULT = 0, 1, 2


@dataclass
class TrainSettings:
    algo: str
    gamma: float
    iterations: int
    rollouts: int
    workers: int
    eval_rollouts: int
    eval_initial: int
    seed: int
    algo_params: dict
    reject_penalty: float

    @classmethod
    def resolve(cls, args: argparse.Namespace, table: dict) -> "TrainSettings":
        def pick(name: str, default: object) -> object:
            v = getattr(args, name, None)
            return table.get(name, default) if v is None else v

        algo = str(pick("algo", "cmaes"))
        params = dict(table.get(algo, {}))
        return cls(
            algo=algo,
            gamma=float(pick("gamma", 0.0)),
            iterations=int(pick("iterations", 30)),
            rollouts=int(pick("rollouts", 24)),
            workers=int(pick("workers", 2)),
            eval_rollouts=int(pick("eval_rollouts", 100)),
            eval_initial=int(pick("eval_initial", 0)),
            seed=int(pick("seed", 0)),
            algo_params=params,
            reject_penalty=float(table.get("reject_penalty", 1.0)),
        )


def make_updater(s: TrainSettings) -> algos.PolicyUpdater:
    """The updater with its [train.<algo>] parameters, and γ where the algorithm has one."""
    cls = algos.ALGORITHMS.get(s.algo)
    if cls is None:
        raise ValueError(f"unknown algorithm {s.algo!r}; choose from {sorted(algos.ALGORITHMS)}")
    params = dict(s.algo_params)
    if "gamma" in inspect.signature(cls.__init__).parameters:
        params["gamma"] = s.gamma
    return algos.make(s.algo, **params)


def batch_returns(rewards: np.ndarray, status: np.ndarray, penalty: float) -> np.ndarray:
    """Rewards the update sees: rejected and faulted rollouts get the batch's worst
    valid reward minus `penalty` (so they rank last without setting the reward scale);
    if no rollout in the batch was valid they all get −penalty."""
    r = np.asarray(rewards, float).copy()
    bad = (np.asarray(status) != OK) | ~np.isfinite(r)
    floor = float(r[~bad].min()) if np.any(~bad) else 0.0
    r[bad] = floor - penalty
    return r


def noise_seed(seed: int, sample_id: int) -> int:
    """Serve-noise seed of a sample: fixed by the run seed and the sample id, so a resent
    sample sees the same serve."""
    return int(np.random.SeedSequence([seed, sample_id]).generate_state(1, dtype=np.uint64)[0] >> np.uint64(1))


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

    def run(self, kind: str, iteration: int, thetas: np.ndarray | None = None) -> list[dict]:
        """Run (or finish) the batch `kind`/`iteration`; returns one result row per sample, in order."""
        existing = self.store.samples(kind, iteration)
        if not existing:
            assert thetas is not None
            for i, th in enumerate(thetas):
                sid = self.next_id
                self.next_id += 1
                s = self.tmap.strike(th)
                self.store.add_sample(sid, kind, iteration, i, noise_seed(self.seed, sid), th, strike_dict(s))
            existing = self.store.samples(kind, iteration)
        jobs = [
            Job(r["sample_id"], iteration, r["sample_index"], r["noise_seed"], self.tmap.strike(r["theta"]), kind)
            for r in existing if not self.store.has_result(r["sample_id"])
        ]

        def on_result(job: Job, msg: object) -> None:
            row = ResultRow(job.sample_id, kind, job.iteration, job.sample_index, int(msg.attempt), msg.controller_id,
                            int(msg.status), msg.reason, _result_outcome(msg))
            if self.store.add_result(row) and msg.status == REJECTED:
                self.store.add_event("rejected", msg.reason, job.sample_id, msg.controller_id)
            elif msg.status == FAULT:
                self.store.add_event("fault", msg.reason, job.sample_id, msg.controller_id)
            if self.progress is not None:
                self.progress.update(1)

        if jobs:
            self.pool.run(jobs, on_result)
        rows = self.store.results(kind, iteration)
        assert len(rows) == len(existing), "every sample of the batch has exactly one result"
        return rows


def _stats(rows: list[dict], gamma: float, penalty: float) -> dict:
    status = np.array([r["status"] for r in rows])
    rewards = np.array([r["reward"] if r["reward"] is not None else np.nan for r in rows], float)
    returned = np.array([bool(r["returned"]) and r["status"] == OK for r in rows])
    hit = np.array([bool(r["hit"]) and r["status"] == OK for r in rows])
    R = batch_returns(rewards, status, penalty)
    return {
        "n": len(rows),
        "return_rate": float(returned.mean()),
        "hit_rate": float(hit.mean()),
        "mean_reward": float(R.mean()),
        "J_gamma_batch": float(entropic_risk(R, gamma)),
        "rejected": int((status == REJECTED).sum()),
        "faults": int((status == FAULT).sum()),
    }


def _plots(out: Path, store: RunStore, task: TaskConfig, summary: dict) -> dict[str, str]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    its = store.iterations()
    x = [s["iteration"] for s in its]
    paths: dict[str, str] = {}
    fig, ax = plt.subplots(2, 1, figsize=(7, 6), sharex=True)
    ax[0].plot(x, [100 * s["return_rate"] for s in its], "o-", label="sampled policy")
    ax[0].plot(x, [100 * s["hit_rate"] for s in its], "--", color="grey", label="hit rate (sampled)")
    if summary.get("return_rate_final") is not None:
        ax[0].axhline(100 * summary["return_rate_final"], color="green", ls=":", label="final mean policy (evaluation)")
    ax[0].axhline(95, color="red", lw=0.8, label="95 % (seed paper)")
    ax[0].set_ylabel("return rate [%]")
    ax[0].set_ylim(-2, 102)
    ax[0].legend(fontsize=8, loc="lower right")
    ax[1].plot(x, [s["J_gamma"] for s in its], "o-", label="J_γ (batch)")
    ax[1].plot(x, [s["mean_reward"] for s in its], "--", label="mean reward")
    ax[1].set_xlabel("iteration")
    ax[1].set_ylabel(f"J_γ, γ = {summary['gamma']:g}")
    ax[1].legend(fontsize=8)
    fig.suptitle(f"WAM badminton, {summary['algo']}")
    fig.tight_layout()
    p = out / "learning_curve.png"
    fig.savefig(p, dpi=110)
    plt.close(fig)
    paths["learning_curve"] = str(p)

    court = task.court
    fig, ax = plt.subplots(figsize=(7, 5))
    L, W, nx = court["half_length"], court["half_width"], court["net_x"]
    ax.plot([nx, nx + L, nx + L, nx, nx], [-W, -W, W, W, -W], "k-", lw=1)
    ax.plot([nx, nx], [-W - 0.3, W + 0.3], "k-", lw=3, label="net")
    rows = store.results("train")
    pts = [(r["iteration"], r["landing_x"], r["landing_y"]) for r in rows
           if r["status"] == OK and r["hit"] and r["landing_x"] is not None]
    if pts:
        a = np.array(pts, float)
        sc = ax.scatter(a[:, 1], a[:, 2], c=a[:, 0], s=8, cmap="viridis")
        fig.colorbar(sc, ax=ax, label="iteration")
    ev = [(r["landing_x"], r["landing_y"]) for r in store.results("eval_final")
          if r["status"] == OK and r["hit"] and r["landing_x"] is not None]
    if ev:
        e = np.array(ev, float)
        ax.scatter(e[:, 0], e[:, 1], marker="x", color="red", s=14, label="final evaluation")
    ax.set_xlabel("x [m] (net at 0, opponent side > 0)")
    ax.set_ylabel("y [m]")
    ax.set_title("landing points of hit shuttles")
    ax.set_aspect("equal", adjustable="datalim")
    ax.legend(fontsize=8, loc="upper right")
    fig.tight_layout()
    p = out / "landing_points.png"
    fig.savefig(p, dpi=110)
    plt.close(fig)
    paths["landing_points"] = str(p)
    return paths


def _task_path(args: argparse.Namespace) -> Path:
    if args.config:
        return Path(args.config)
    if args.task not in TASK_FILES:
        raise SystemExit(f"unknown task {args.task!r}; known: {sorted(TASK_FILES)}")
    return config_file(TASK_FILES[args.task])


def train(args: argparse.Namespace) -> int:
    t_start = time.monotonic()
    task_path = _task_path(args)
    task = load_task(task_path, args.robot, args.tool)
    table = task.table("train")
    s = TrainSettings.resolve(args, table)
    out = Path(args.out)
    db_path = out / "run.sqlite"
    if db_path.exists() and not args.resume:
        raise SystemExit(f"{db_path} exists: choose a new --out, or pass --resume to continue that run")
    out.mkdir(parents=True, exist_ok=True)
    store = RunStore(db_path)

    if not args.quiet:  # the progress bar starts once the workers are up
        print(f"learner train: {out}: designing the demonstration, then starting {s.workers} workers",
              file=sys.stderr)
    demo = design_demo(task)
    tmap = ThetaMap(demo.strike, task.dmp.n_basis)
    pol = task.table("policy")
    std0 = tmap.std(float(pol["std_weights"]), pol["std_q_hit"], float(pol["std_t_hit"]))

    session = store.get_meta("session") if args.resume else None
    start_it = 0
    if session is None:
        session = f"{time.strftime('%Y%m%d%H%M%S')}-{os.getpid()}"
        store.set_meta("session", session)
        store.set_meta("settings", vars(s))
        store.set_meta("args", {k: v for k, v in vars(args).items() if k != "func"})
        store.set_meta("config_files", {str(p): Path(p).read_text() for p in (task.path, task.robot_path, task.tool_path)})
        write_configs(task, out / "config")
        store.set_meta("demo", demo.summary())
        store.set_meta("theta_layout", {k: [v.start, v.stop] for k, v in tmap.slices.items()})
        policy = GaussianPolicy(tmap.theta0(), std=std0)
        store.add_policy(0, policy.mean, policy.cov, policy.diagonal)
    else:
        start_it = store.last_policy_iteration()
        mean, cov, diag = store.policy(start_it)
        policy = GaussianPolicy(mean, std=np.sqrt(cov)) if diag else GaussianPolicy(mean, cov)
        s = TrainSettings(**store.get_meta("settings"))
        print(f"resuming session {session} at iteration {start_it}", file=sys.stderr)

    updater = make_updater(s)
    rng = np.random.default_rng(np.random.SeedSequence([s.seed, start_it]))
    ws = WorkerSpec(Path(args.rt_ctrl), task.robot_path, task.tool_path, task.path,
                    rate_hz=float(table.get("rate_hz", 500.0)), realtime=bool(table.get("realtime", False)),
                    log_dir=out / "workers")
    pool = WorkerPool(
        session,
        heartbeat_timeout=float(table.get("heartbeat_timeout_s", 2.0)),
        startup_timeout=float(table.get("startup_timeout_s", 30.0)),
        result_timeout=float(table.get("result_timeout_s", 30.0)),
        max_attempts=int(table.get("max_attempts", 5)),
        depth=int(table.get("depth", 1)),
        on_event=lambda kind, detail, sid, wid: (
            store.mark_sent(sid) if kind == "sent" else store.add_event(kind, detail, sid, wid)),
    )
    from tqdm import tqdm

    summary: dict = {"algo": s.algo, "algo_params": dict(s.algo_params), "gamma": s.gamma, "seed": s.seed, "session": session,
                     "task_config": str(task.path), "out": str(out)}
    try:
        ids = pool.attach(s.workers) if args.attach else pool.start(ws, s.workers)
        summary["worker_ids"] = ids
        total = s.eval_initial + max(0, s.iterations - start_it) * s.rollouts + s.eval_rollouts
        bar = tqdm(total=total, desc="rollouts", unit="ro", file=sys.stderr, dynamic_ncols=True,
                   disable=bool(args.quiet))
        runner = Runner(pool, store, tmap, s.seed, bar)

        if s.eval_initial > 0 and start_it == 0:
            bar.set_description("demo eval")
            rows = runner.run("eval_demo", 0, np.repeat(tmap.theta0()[None], s.eval_initial, axis=0))
            summary["demo_evaluation"] = _stats(rows, s.gamma, s.reject_penalty)

        for it in range(start_it, s.iterations):
            bar.set_description(f"iter {it + 1}/{s.iterations}")
            thetas = policy.sample(s.rollouts, rng)
            rows = runner.run("train", it, thetas)
            by_index = {r["sample_index"]: r for r in rows}
            thetas = np.array([sm["theta"] for sm in store.samples("train", it)])  # as stored (resume-safe)
            rewards = np.array([by_index[i]["reward"] if by_index[i]["reward"] is not None else np.nan
                                for i in range(len(thetas))], float)
            status = np.array([by_index[i]["status"] for i in range(len(thetas))])
            R = batch_returns(rewards, status, s.reject_penalty)
            new_policy, diag = updater.update(policy, thetas, R)
            st = _stats(rows, s.gamma, s.reject_penalty)
            st.update({f"algo_{k}" if k == "J_gamma" else k: float(v) for k, v in diag.items()
                       if isinstance(v, (int, float, np.floating))})
            st["J_gamma"] = st["J_gamma_batch"]  # at the run's γ, whatever the updater uses
            st["mean_std"] = float(np.mean(policy.std))
            store.add_iteration(it, st)
            policy = new_policy
            store.add_policy(it + 1, policy.mean, policy.cov, policy.diagonal)
            bar.set_postfix(ret=f"{100 * st['return_rate']:.0f}%", J=f"{st['J_gamma']:.3f}", hit=f"{100 * st['hit_rate']:.0f}%")
            if args.verbose:
                tqdm.write(f"iteration {it:3d}: return rate {100 * st['return_rate']:5.1f} %  hit "
                           f"{100 * st['hit_rate']:5.1f} %  J_γ {st['J_gamma']:+.3f}  mean R {st['mean_reward']:+.3f}",
                           file=sys.stderr)

        final = None
        if s.eval_rollouts > 0:
            bar.set_description("final eval")
            rows = runner.run("eval_final", s.iterations, np.repeat(policy.mean[None], s.eval_rollouts, axis=0))
            final = _stats(rows, s.gamma, s.reject_penalty)
            summary["final_evaluation"] = final
        bar.close()
    except PoolError as exc:
        print(f"learner train: {exc}", file=sys.stderr)
        return 2
    finally:
        pool.close()

    its = store.iterations()
    summary.update(
        iterations=len(its),
        rollouts_per_iteration=s.rollouts,
        rollouts_total=store.count_results(),
        rollouts_train=store.count_results("train"),
        return_rate_final=None if final is None else final["return_rate"],
        return_rate_last_iteration=its[-1]["return_rate"] if its else None,
        return_rate_per_iteration=[st["return_rate"] for st in its],
        J_gamma_per_iteration=[st["J_gamma"] for st in its],
        mean_reward_per_iteration=[st["mean_reward"] for st in its],
        workers=s.workers,
        rejected=sum(st["rejected"] for st in its),
        faults=sum(st["faults"] for st in its),
        pool=dict(pool.counters, respawns=pool.respawns),
        dropped_results=pool.counters["duplicate"] + pool.counters["late"] + pool.counters["foreign"] + store.dropped,
        wall_s=time.monotonic() - t_start,
        store=str(db_path),
    )
    if its and "gamma_equiv" in its[-1]:  # REPS: its temperature as a risk sensitivity, γ = −1/η
        # None where every return was equal: the dual then has no finite optimum (η → 0).
        summary["gamma_equiv_per_iteration"] = [None if st.get("constant_returns") else st.get("gamma_equiv")
                                                for st in its]
    summary["plots"] = _plots(out, store, task, summary)
    (out / "summary.json").write_text(json.dumps(summary, indent=2))
    store.close()
    print(json.dumps(summary, indent=2))
    return 0


def add_parser(subparsers: argparse._SubParsersAction) -> argparse.ArgumentParser:
    p = subparsers.add_parser(
        "train",
        help="learn the WAM badminton return on simulated controllers over LCM",
        description=__doc__,
        epilog=EXAMPLES,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("--task", default="wam-badminton", help="task name (default: wam-badminton)")
    p.add_argument("--config", help="task config file (default: the task's file in config/tasks/)")
    p.add_argument("--robot", help="robot config (default: config/wam7.toml)")
    p.add_argument("--tool", help="tool config (default: config/racket.toml)")
    p.add_argument("--algo", choices=sorted(algos.ALGORITHMS), help="policy-search algorithm")
    p.add_argument("--gamma", type=float, help="risk sensitivity γ (> 0 risk-averse, < 0 risk-seeking)")
    p.add_argument("--iterations", type=int, help="policy updates")
    p.add_argument("--rollouts", type=int, help="rollouts (samples) per iteration")
    p.add_argument("--workers", type=int, help="controller workers (rt_ctrl --backend sim processes)")
    p.add_argument("--attach", action="store_true", help="use WORKERS controllers already running (by heartbeat)")
    p.add_argument("--eval-rollouts", dest="eval_rollouts", type=int,
                   help="fresh serves for evaluating the final mean policy")
    p.add_argument("--eval-initial", dest="eval_initial", type=int, help="serves for evaluating the demonstration")
    p.add_argument("--rt-ctrl", dest="rt_ctrl", default=rt_ctrl_binary(),
                   help="controller binary (default: $WAM_RT_CTRL, build/rt_ctrl of the checkout, or rt_ctrl on PATH)")
    p.add_argument("--seed", type=int, help="seed of policy sampling and serve noise")
    p.add_argument("--out", required=True, help="run directory (store, plots, summary.json)")
    p.add_argument("--resume", action="store_true", help="continue the run stored in --out")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.add_argument("--verbose", action="store_true", help="one line per iteration")
    p.set_defaults(func=train)
    return p
