"""Learner benchmark figures: REPS dual solve (NLopt vs scipy L-BFGS-B) and one update per algorithm.

Run: python bench/bench_learner.py [--repeats N]. Prints plain tables (median wall time);
makes no assertions about speed.
"""

from __future__ import annotations

import argparse
import statistics
import time
from collections.abc import Callable

import numpy as np
from scipy.optimize import minimize

from learner.algos import make
from learner.blas import pin_blas_threads
from learner.algos.reps import ETA_BOUNDS, dual, solve_dual
from learner.policy import GaussianPolicy

EPSILON = 0.5
DIM = 70
N_UPDATE = 100


def median_ms(fn: Callable[[], object], repeats: int) -> float:
    fn()  # warm-up (imports, caches)
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return 1e3 * statistics.median(times)


def scipy_dual(returns: np.ndarray, epsilon: float) -> float:
    """The same dual, gradient, start point and bounds, solved with scipy's L-BFGS-B."""
    spread = float(np.std(returns))
    unit = returns / spread
    x0 = 1.0 / np.sqrt(2.0 * epsilon)
    res = minimize(lambda x: dual(float(x[0]), unit, epsilon), [x0], jac=True, method="L-BFGS-B",
                   bounds=[(ETA_BOUNDS[0] / spread, ETA_BOUNDS[1] / spread)],
                   options={"ftol": 1e-15, "gtol": 1e-10})
    return float(res.x[0]) * spread


def bench_dual(repeats: int) -> None:
    print(f"REPS dual solve, epsilon = {EPSILON}, returns ~ N(0, 1) - Exp(1), median of {repeats}")
    print(f"{'N':>6} {'NLopt LD_LBFGS ms':>18} {'NLopt LD_MMA ms':>16} {'scipy L-BFGS-B ms':>18} "
          f"{'scipy/NLopt':>12} {'|eta diff|/eta':>15}")
    for n in (100, 1000):
        rng = np.random.default_rng(n)
        r = rng.normal(0.0, 1.0, n) - rng.exponential(1.0, n)
        t_lbfgs = median_ms(lambda: solve_dual(r, EPSILON, "LD_LBFGS"), repeats)
        t_mma = median_ms(lambda: solve_dual(r, EPSILON, "LD_MMA"), repeats)
        t_scipy = median_ms(lambda: scipy_dual(r, EPSILON), repeats)
        eta, _ = solve_dual(r, EPSILON)
        diff = abs(scipy_dual(r, EPSILON) - eta) / eta
        print(f"{n:>6} {t_lbfgs:>18.3f} {t_mma:>16.3f} {t_scipy:>18.3f} {t_scipy / t_lbfgs:>12.2f} {diff:>15.2e}")


UPDATERS = [
    ("rspg", {"gamma": 1.0}),
    ("rsnpg", {"gamma": 1.0}),
    ("rsppo", {"gamma": 1.0}),
    ("reps", {}),
    ("reps", {"kl_regularised": True}),
    ("vpg", {}),
    ("cmaes", {}),
]


def bench_updates(repeats: int) -> None:
    print(f"\nOne update, dim theta = {DIM}, N = {N_UPDATE}, median of {repeats} (ms)")
    print(f"{'algorithm':<18} {'diagonal':>10} {'full cov':>10}")
    rng = np.random.default_rng(0)
    target = rng.normal(0.0, 1.0, DIM)
    policies = {"diagonal": GaussianPolicy(np.zeros(DIM), std=np.ones(DIM)),
                "full cov": GaussianPolicy(np.zeros(DIM), np.eye(DIM))}
    for name, params in UPDATERS:
        label = name + ("-wMAP" if params.get("kl_regularised") else "")
        cells = []
        for policy in policies.values():
            thetas = policy.sample(N_UPDATE, rng)
            returns = -np.sum((thetas - target) ** 2, axis=1)
            if name == "reps" and not params and not policy.diagonal:
                cells.append("n/a")  # ML fit of a 70-D full covariance from ~40 effective samples is singular
                continue
            # cmaes is stateful: a fresh updater per call times the first (initialising) update
            ms = median_ms(lambda p=policy, t=thetas, r=returns: make(name, **params).update(p, t, r),
                           repeats)
            cells.append(f"{ms:.2f}")
        print(f"{label:<18} {cells[0]:>10} {cells[1]:>10}")
    print("n/a: plain weighted ML cannot fit a full 70-D covariance from N = 100; use reps-wMAP.")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=21, help="timed repetitions per figure")
    args = parser.parse_args()
    pin_blas_threads()  # as `learner` runs (bench_blas.py measures the default too)
    bench_dual(args.repeats)
    bench_updates(args.repeats)


if __name__ == "__main__":
    main()
