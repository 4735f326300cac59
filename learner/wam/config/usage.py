"""Bad input and the bounds `learner train`'s settings are checked against.

A bad value is a `UsageError` whose message names the flag or the file and key and what
is allowed; the CLI prints it on one line and exits 2.
"""

from __future__ import annotations

import os

__all__ = ["UsageError", "MIN_ROLLOUTS", "MIN_ROLLOUTS_DEFAULT", "MAX_ROLLOUTS", "MAX_ITERATIONS", "MAX_EVAL",
           "MAX_ATTACH", "max_workers"]


class UsageError(Exception):
    """Bad input: printed as one line, exit code 2."""


MIN_ROLLOUTS = {"cmaes": 4}  # CMA-ES's smallest population; the others need 2 (a spread)
MIN_ROLLOUTS_DEFAULT = 2
MAX_ROLLOUTS = 100_000
MAX_ITERATIONS = 100_000
MAX_EVAL = 100_000
MAX_ATTACH = 256


def max_workers() -> int:
    """Controllers `learner train` will start: 4 per core (a sim controller idles between
    rollouts, but more than this only makes them wait for the CPU)."""
    return 4 * (os.cpu_count() or 1)

