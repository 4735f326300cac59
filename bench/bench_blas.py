"""BLAS threads: scipy's 1-D REPS dual and full-covariance updates with OpenBLAS's
default thread count vs pinned to one thread (learner/blas.py, what `learner` does).

Measured on idle cores and beside busy processes (the controllers of `learner train`
share the cores with the learner). Each setting runs in a fresh process (a thread pool, once started, stays), the default
one with the thread-count variables removed from its environment. Run:
python bench/bench_blas.py [--repeats N]. Prints median wall times; no assertions.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
THREAD_VARS = ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS", "WAM_BLAS_THREADS")


def measure(repeats: int) -> dict:
    """In this process, as its BLAS threads are: median ms of each figure."""
    import numpy as np
    from threadpoolctl import threadpool_info

    sys.path.insert(0, str(HERE))
    from bench_learner import median_ms, scipy_dual

    from learner.algos import make
    from learner.policy import GaussianPolicy

    out: dict = {"threads": sorted({i["num_threads"] for i in threadpool_info() if i["user_api"] == "blas"})}
    for n in (100, 1000):
        rng = np.random.default_rng(n)
        r = rng.normal(0.0, 1.0, n) - rng.exponential(1.0, n)
        out[f"scipy L-BFGS-B REPS dual, N = {n}"] = median_ms(lambda: scipy_dual(r, 0.5), repeats)
    dim, n = 70, 100
    rng = np.random.default_rng(0)
    policy = GaussianPolicy(np.zeros(dim), np.eye(dim))
    thetas = policy.sample(n, rng)
    returns = -np.sum((thetas - rng.normal(0.0, 1.0, dim)) ** 2, axis=1)
    for name, params in (("rsnpg", {"gamma": 1.0}), ("reps", {"kl_regularised": True})):
        label = f"{name}{'-wMAP' if params.get('kl_regularised') else ''} update, full cov, dim 70, N = 100"
        out[label] = median_ms(lambda: make(name, **params).update(policy, thetas, returns), repeats)
    return out


def run_child(pinned: bool, repeats: int) -> dict:
    env = {k: v for k, v in os.environ.items() if k not in THREAD_VARS}  # OPENBLAS_CORETYPE etc. kept
    code = ("import json, sys; sys.path.insert(0, sys.argv[1]); "
            + ("from learner.blas import pin_blas_threads; pin_blas_threads(1); " if pinned else "")
            + "import bench_blas; print(json.dumps(bench_blas.measure(int(sys.argv[2]))))")
    proc = subprocess.run([sys.executable, "-c", code, str(HERE), str(repeats)], env=env,
                          capture_output=True, text=True, check=True)
    return json.loads(proc.stdout.strip().splitlines()[-1])


def spinners(k: int) -> list[subprocess.Popen]:
    """k busy processes, standing in for the controllers that share the cores in training."""
    return [subprocess.Popen([sys.executable, "-c", "while True: pass"]) for _ in range(k)]


def table(repeats: int, busy: int) -> None:
    procs = spinners(busy)
    try:
        default = run_child(False, repeats)
        pinned = run_child(True, repeats)
    finally:
        for p in procs:
            p.kill()
            p.wait()
    print(f"\nBLAS threads: default {default.pop('threads')} (OpenBLAS's choice on {os.cpu_count()} cores), "
          f"pinned {pinned.pop('threads')}; {busy} busy processes beside; median of {repeats}, ms")
    print(f"{'figure':<58} {'default':>9} {'pinned':>9} {'default/pinned':>15}")
    for key, ms in default.items():
        print(f"{key:<58} {ms:>9.3f} {pinned[key]:>9.3f} {ms / pinned[key]:>15.1f}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=21, help="timed repetitions per figure")
    parser.add_argument("--busy", type=int, default=2,
                        help="also measure with this many busy processes (as 2 controllers in training)")
    args = parser.parse_args()
    table(args.repeats, 0)
    if args.busy > 0:
        table(args.repeats, args.busy)


if __name__ == "__main__":
    main()
