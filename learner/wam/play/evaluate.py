"""Play given strikes on given serves on simulated controllers, outside a training run.

For evaluations that must share serves across runs (`learner experiment wam-risk`: every
final mean policy on the same fresh serves) and for the task checks (a fixed strike's
landing spread over many serves). Runs inside scripts/netns_run.sh like `learner train`.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from learner.wam.strike.strike import Strike
from learner.wam.pool.workers import Job, WorkerPool, WorkerSpec

__all__ = ["fresh_seeds", "play", "outcome_table"]

FIELDS = ("status", "reason", "hit", "returned", "landing_x", "landing_y", "reward", "impact_speed",
          "max_tracking_error")


def fresh_seeds(seed: int, n: int) -> list[int]:
    """n serve-noise seeds of an evaluation, fixed by `seed`, apart from every training
    seed (their own first key, 11)."""
    ss = np.random.SeedSequence([seed, 11])
    return [int(x >> np.uint64(1)) for x in ss.generate_state(n, dtype=np.uint64)]


def play(strikes: list[Strike], seeds: list[int], rt_ctrl: Path, robot: Path, tool: Path, task: Path,
         workers: int = 2, log_dir: Path | None = None, rate_hz: float = 500.0,
         contexts: list[object | None] | None = None) -> list[list[dict]]:
    """Every strike on every serve seed: out[i][k] = outcome dict of strike i on seed k.
    contexts[i] (a strike.context_map.ContextWire, or None) makes strike i contextual; its
    rows then also hold context_status and context_used (None when no estimate was used)."""
    jobs, where = [], {}
    sid = 0
    for i, s in enumerate(strikes):
        for k, ns in enumerate(seeds):
            jobs.append(Job(sid, 0, sid, int(ns), s, "eval_final",
                            context=contexts[i] if contexts is not None else None))
            where[sid] = (i, k)
            sid += 1
    out: list[list[dict]] = [[{} for _ in seeds] for _ in strikes]

    def on_result(job: Job, msg: object) -> None:
        i, k = where[job.sample_id]
        row = {f: getattr(msg, f) for f in FIELDS}
        for f in ("landing_x", "landing_y", "reward", "impact_speed", "max_tracking_error"):
            v = float(row[f])
            row[f] = v if math.isfinite(v) else None
        row["hit"], row["returned"] = bool(row["hit"]), bool(row["returned"])
        if job.context is not None:
            row["context_status"] = int(msg.context_status)
            row["context_used"] = [float(v) for v in msg.context_used] if int(msg.n_context_used) else None
        out[i][k] = row

    spec = WorkerSpec(Path(rt_ctrl), Path(robot), Path(tool), Path(task), rate_hz=rate_hz, log_dir=log_dir)
    with WorkerPool(depth=2) as pool:
        pool.start(spec, workers)
        pool.run(jobs, on_result)
    return out


def outcome_table(rows: list[dict]) -> dict:
    """Landing x mean/sd over the hits, mean measured impact speed, hit and return rates,
    mean reward; rows that did not run (rejected, fault) count as neither hit nor return."""
    ok = [r for r in rows if r.get("status") == 0]
    hits = [r for r in ok if r["hit"] and r["landing_x"] is not None]
    lx = np.array([r["landing_x"] for r in hits], float)
    sp = np.array([r["impact_speed"] for r in hits if r["impact_speed"] is not None], float)
    rew = np.array([r["reward"] for r in ok if r["reward"] is not None], float)
    n = max(len(rows), 1)
    return {
        "n": len(rows),
        "ran": len(ok),
        "hit_rate": len(hits) / n,
        "return_rate": sum(bool(r["returned"]) for r in ok) / n,
        "landing_x_mean": float(lx.mean()) if lx.size else None,
        "landing_x_sd": float(lx.std(ddof=1)) if lx.size > 1 else None,
        "impact_speed_mean": float(sp.mean()) if sp.size else None,
        "mean_reward": float(rew.mean()) if rew.size else None,
    }
