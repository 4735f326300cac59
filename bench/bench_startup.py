"""Start-up of `learner train` before the first rollout: importing the learner, reading
the task, and designing the demonstration (design_demo, whose shuttle flights run in
the simulator's C model, sim/shuttle/flight.c), next to the same design with the former
pure-numpy RK4 flight. Run: python bench/bench_startup.py [--repeats N]. Prints median
wall and CPU seconds; no assertions.
"""

from __future__ import annotations

import argparse
import statistics
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from learner.blas import pin_blas_threads  # noqa: E402
from wampaths import config_file  # noqa: E402
from learner.wam.strike import flight  # noqa: E402
from learner.wam.strike.flight import fly_numpy as numpy_fly  # noqa: E402  (the former flight)
from learner.wam.strike.demo import design_demo  # noqa: E402
from learner.wam.strike.task_config import load_task  # noqa: E402


def timed(fn, repeats: int) -> tuple[float, float]:
    walls, cpus = [], []
    for _ in range(repeats):
        w0, c0 = time.perf_counter(), time.process_time()
        fn()
        walls.append(time.perf_counter() - w0)
        cpus.append(time.process_time() - c0)
    return statistics.median(walls), statistics.median(cpus)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=5, help="timed repetitions per figure")
    args = parser.parse_args()
    pin_blas_threads()
    path = config_file("tasks/wam_badminton.toml")

    cmd = [sys.executable, "-c", "import learner.wam.train.cli"]
    imp = statistics.median(_wall(cmd) for _ in range(args.repeats))
    load_w, load_c = timed(lambda: load_task(path), args.repeats)
    tc = load_task(path)
    c_w, c_c = timed(lambda: design_demo(tc), args.repeats)
    c_fly = flight.fly
    flight.fly = numpy_fly
    try:
        np_w, np_c = timed(lambda: design_demo(tc), max(1, args.repeats // 2))
    finally:
        flight.fly = c_fly
    print(f"learner train start-up, median of {args.repeats}")
    print(f"{'step':<52} {'wall s':>8} {'CPU s':>8}")
    print(f"{'import learner.wam.train.cli (fresh interpreter)':<52} {imp:>8.3f} {'':>8}")
    print(f"{'load_task (task, robot, tool TOML)':<52} {load_w:>8.4f} {load_c:>8.4f}")
    print(f"{'design_demo, C flight (libwamsim.so)':<52} {c_w:>8.3f} {c_c:>8.3f}")
    print(f"{'design_demo, former numpy flight':<52} {np_w:>8.3f} {np_c:>8.3f}")
    print(f"design_demo speed-up: {np_c / c_c:.1f}x CPU")


def _wall(cmd: list[str]) -> float:
    t0 = time.perf_counter()
    subprocess.run(cmd, check=True, cwd=ROOT)
    return time.perf_counter() - t0


if __name__ == "__main__":
    main()
