"""BLAS threads of the learner: pinned, one by default.

The learner's linear algebra is small (θ of dimension ~70, batches of tens to a few
hundred), where OpenBLAS's thread pool costs more than it gives, most of all on a
machine whose cores are busy with the controllers: bench/bench_blas.py measures both.
$WAM_BLAS_THREADS sets another count.
"""

from __future__ import annotations

import os

__all__ = ["blas_threads", "pin_blas_threads"]

ENV = "WAM_BLAS_THREADS"
# Read by OpenBLAS / OpenMP / MKL when a process loads them: set for child processes.
_THREAD_VARS = ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS")


def blas_threads() -> int:
    """The thread count to use: $WAM_BLAS_THREADS (a positive integer), else 1."""
    raw = os.environ.get(ENV, "1")
    try:
        n = int(raw)
    except ValueError:
        n = 0
    if n < 1:
        raise ValueError(f"${ENV} = {raw!r}: must be a positive integer (BLAS threads)")
    return n


def pin_blas_threads(n: int | None = None) -> int:
    """Limit BLAS to n threads (default blas_threads()) in this process, also when numpy
    is already loaded (threadpoolctl), and in the processes it starts (environment)."""
    n = blas_threads() if n is None else int(n)
    if n < 1:
        raise ValueError(f"BLAS threads must be >= 1, got {n}")
    for var in _THREAD_VARS:
        os.environ[var] = str(n)
    from threadpoolctl import threadpool_limits

    threadpool_limits(limits=n, user_api="blas")
    return n
