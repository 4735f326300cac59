"""Sample efficiency on the default task: training rollouts until the mean policy returns
≥ 95 % of a fixed set of serves, per algorithm, same seeds and budget.

Each algorithm trains the default task (config/tasks/wam_badminton.toml, its [train]
rollouts per iteration) for the same number of iterations on each seed. Afterwards the
stored mean policy of every EVERY-th iteration is played on the same fixed serves (the
same for every algorithm and seed), in order, until one returns ≥ 95 %; the figure is the
training rollouts spent before that policy (iteration × rollouts; evaluation rollouts are
not counted). "–" means the budget ran out first. Prints a table; not a timed test.

Environment: BENCH_EFF_ALGOS (default reps,cmaes,rsnpg), BENCH_EFF_SEEDS (1,2,3),
BENCH_EFF_ITERATIONS (150), BENCH_EFF_EVERY (5), BENCH_EFF_SERVES (100), BENCH_EFF_CONFIG (a
task file instead of the default one, e.g. a copy with another reward), RT_CTRL.
Run inside scripts/netns_run.sh (make bench).
"""

from __future__ import annotations

import contextlib
import os
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from wampaths import config_file  # noqa: E402
from learner.wam.train import loop as train_mod  # noqa: E402
from learner.wam.play.evaluate import fresh_seeds, outcome_table, play  # noqa: E402
from learner.wam.config.options import TrainOptions  # noqa: E402
from learner.wam.store.store import RunStore  # noqa: E402
from learner.wam.strike.strike import Strike  # noqa: E402
from learner.wam.strike.task_config import load_task  # noqa: E402
from learner.wam.strike.theta_speed import theta_map  # noqa: E402

RT_CTRL = Path(os.environ.get("RT_CTRL", ROOT / "build" / "rt_ctrl"))
ALGOS = os.environ.get("BENCH_EFF_ALGOS", "reps,cmaes,rsnpg").split(",")
SEEDS = [int(s) for s in os.environ.get("BENCH_EFF_SEEDS", "1,2,3").split(",")]
ITERATIONS = int(os.environ.get("BENCH_EFF_ITERATIONS", "150"))
EVERY = int(os.environ.get("BENCH_EFF_EVERY", "5"))
SERVES = int(os.environ.get("BENCH_EFF_SERVES", "100"))
CONFIG = Path(os.environ["BENCH_EFF_CONFIG"]) if os.environ.get("BENCH_EFF_CONFIG") else None
TARGET = 0.95
EVAL_SEED = 95


def _train(algo: str, seed: int, out: Path) -> None:
    opts = TrainOptions(config=CONFIG, algo=algo, seed=seed, iterations=ITERATIONS, eval_initial=0, eval_rollouts=0,
                        rt_ctrl=RT_CTRL, quiet=True, out=out)
    with open(out.parent / f"{out.name}.log", "w") as log, contextlib.redirect_stdout(log):
        code = train_mod.train(opts)
    if code != 0:
        raise RuntimeError(f"{algo} seed {seed}: learner train exit {code}")


def _rollouts_to_target(out: Path, task, serves: list[int]) -> tuple[int | None, list[tuple[int, float]]]:
    store = RunStore(out / "run.sqlite", readonly=True)
    try:
        d = store.get_meta("demo_strike")
        rollouts = int(store.get_meta("settings")["rollouts"]) * int(store.get_meta("settings").get("serves_per_sample", 1))
        means = {it: store.policy(it)[0] for it in range(0, store.last_policy_iteration() + 1, EVERY)}
    finally:
        store.close()
    demo = Strike(*(np.asarray(d[k], float) for k in ("q_start", "q_hit", "qd_hit")), float(d["t_hit"]),
                  float(d["t_end"]), np.asarray(d["weights"], float))
    tm = theta_map(demo, task.dmp.n_basis, task.table("policy"))
    curve = []
    for it, mean in sorted(means.items()):
        (rows,) = play([tm.strike(np.asarray(mean, float))], serves, RT_CTRL, task.robot_path, task.tool_path,
                       task.path, workers=2)
        rate = outcome_table(rows)["return_rate"]
        curve.append((it, rate))
        if rate >= TARGET:
            return it * rollouts, curve
    return None, curve


def main() -> int:
    task = load_task(CONFIG or config_file("tasks/wam_badminton.toml"))
    serves = fresh_seeds(EVAL_SEED, SERVES)
    per_iter = int(task.table("train")["rollouts"])
    print(f"{task.path.name} ([reward] kind = {task.raw['reward']['kind']}), {ITERATIONS} iterations × {per_iter} rollouts per run, mean policy every {EVERY} "
          f"iterations on the same {SERVES} serves; training rollouts to ≥ {TARGET:.0%} (– : not within budget)")
    print(f"{'algo':8s} " + " ".join(f"{'seed ' + str(s):>9s}" for s in SEEDS) + f" {'median':>8s} {'wall s':>7s}")
    with tempfile.TemporaryDirectory(prefix="bench_eff_") as tmp:
        for algo in ALGOS:
            t0 = time.monotonic()
            got = []
            for seed in SEEDS:
                out = Path(tmp) / f"{algo}_s{seed}"
                _train(algo, seed, out)
                n, _ = _rollouts_to_target(out, task, serves)
                got.append(n)
            ok = [g for g in got if g is not None]
            med = f"{int(np.median(ok))}" if len(ok) == len(got) else "–"
            cells = " ".join(f"{(str(g) if g is not None else '–'):>9s}" for g in got)
            print(f"{algo:8s} {cells} {med:>8s} {time.monotonic() - t0:7.0f}", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
