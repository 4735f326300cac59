"""Rollouts per second through the whole learner loop: sample → LCM → rt_ctrl (sim) →
result → SQLite store, with 1 and 2 controller workers and 1 or 2 samples in flight
per worker. Prints wall-clock rollouts/s and rollouts per CPU-second (learner plus
controllers), i.e. per fully used core. Run inside scripts/netns_run.sh (make bench).
"""

from __future__ import annotations

import os
import resource
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from learner.blas import pin_blas_threads  # noqa: E402
from wampaths import config_file  # noqa: E402
from learner.wam.strike.demo import design_demo  # noqa: E402
from learner.wam.strike.strike import ThetaMap  # noqa: E402
from learner.wam.strike.task_config import TaskConfig, load_task  # noqa: E402
from learner.wam.store.store import RunStore  # noqa: E402
from learner.wam.train.runner import Runner  # noqa: E402
from learner.wam.pool.workers import WorkerPool, WorkerSpec  # noqa: E402

RT_CTRL = Path(os.environ.get("RT_CTRL", ROOT / "build" / "rt_ctrl"))
N_ROLLOUTS = int(os.environ.get("BENCH_TRAIN_ROLLOUTS", "300"))
TICK = os.sysconf("SC_CLK_TCK")


def _cpu_s(pid: int) -> float:
    """utime + stime of a live process (s)."""
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / TICK


def _self_cpu() -> float:
    r = resource.getrusage(resource.RUSAGE_SELF)
    return r.ru_utime + r.ru_stime


def bench(k: int, depth: int, tc: TaskConfig, tmap: ThetaMap, tmp: Path) -> dict:
    rng = np.random.default_rng(0)
    thetas = tmap.theta0() + rng.normal(0, 1, (N_ROLLOUTS, tmap.dim)) * tmap.std(1.0, 0.02, 0.005)
    store = RunStore(tmp / f"bench-{k}-{depth}.sqlite")
    spec = WorkerSpec(RT_CTRL, tc.robot_path, tc.tool_path, tc.path, log_dir=tmp / "workers")
    pool = WorkerPool(depth=depth, on_event=None)
    try:
        pool.start(spec, k)
        runner = Runner(pool, store, tmap, seed=1)
        runner.run("warmup", 0, thetas[: 4 * k])
        pids = [w.proc.pid for w in pool.workers.values() if w.proc is not None]
        c0 = sum(_cpu_s(p) for p in pids) + _self_cpu()
        t0 = time.perf_counter()
        rows = runner.run("bench", 0, thetas)
        wall = time.perf_counter() - t0
        c1 = sum(_cpu_s(p) for p in pids) + _self_cpu()
        sim_wall = float(np.mean([r["wall_time"] for r in rows]))
    finally:
        pool.close()
        store.close()
    return {"workers": k, "depth": depth, "rollouts": len(rows), "wall_s": wall, "rate": len(rows) / wall,
            "per_cpu_s": len(rows) / (c1 - c0), "rollout_wall_ms": 1e3 * sim_wall}


def main() -> int:
    pin_blas_threads()  # as `learner train` runs
    if not RT_CTRL.is_file():
        print(f"bench_train: {RT_CTRL} missing (make build)", file=sys.stderr)
        return 1
    tc = load_task(config_file("tasks/wam_badminton.toml"))
    tmap = ThetaMap(design_demo(tc).strike, tc.dmp.n_basis)
    print(f"{N_ROLLOUTS} rollouts per case around the demonstration, {os.cpu_count()} cores, store in SQLite (WAL)")
    print(f"{'workers':>7} {'in flight':>9} {'rollouts/s':>11} {'per CPU-s':>10} {'ms/rollout in rt_ctrl':>22}")
    with tempfile.TemporaryDirectory() as d:
        for k, depth in ((1, 1), (1, 2), (2, 1), (2, 2)):
            r = bench(k, depth, tc, tmap, Path(d))
            print(f"{r['workers']:>7} {r['depth']:>9} {r['rate']:>11.1f} {r['per_cpu_s']:>10.1f} {r['rollout_wall_ms']:>22.1f}")
    print("rollouts/s: wall clock through the whole loop; per CPU-s: rollouts per CPU-second of "
          "learner + controllers (= per fully used core)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
