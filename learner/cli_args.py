"""The argument types and config-value checks the `learner` sub-commands share.

argparse types (`type=` of an option; a bad value is a one-line usage error, exit 2):
`seed_arg`, `float_list_arg`, `cpus_arg`, `count_arg`, `seconds_arg`. Config checks
(a ValueError naming the key): `positive_int`, `positive_float`, `parse_floats`.
One definition of each, so every command refuses the same input the same way.
"""

from __future__ import annotations

import argparse

import numpy as np

__all__ = ["INT_MAX", "seed_arg", "float_list_arg", "cpus_arg", "count_arg", "seconds_arg",
           "positive_int", "positive_float", "parse_floats"]

INT_MAX = 1_000_000  # seeds, iterations, rollouts, serves: more is a typo, not an experiment
SECONDS_MAX = 7 * 86400.0  # a week: longer is a typo, not a timeout


# ---- argparse types ----------------------------------------------------------------------

def seed_arg(text: str) -> int:
    """argparse type of a first seed: an integer in 0..2^32-1 (numpy's seed range of the runs)."""
    try:
        n = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r}: not an integer") from None
    if not 0 <= n <= 2**32 - 1:
        raise argparse.ArgumentTypeError(f"{n}: must be in 0..2^32-1")
    return n


def float_list_arg(text: str) -> list[float]:
    """argparse type of a comma-separated list of numbers (--gammas -3,0,3): every item a
    finite number, none empty ("1,,2") and none twice ("1,1": a run made twice)."""
    items = [t.strip() for t in text.split(",")]
    if len(text) > 10_000 or len(items) > 1000:
        raise argparse.ArgumentTypeError(f"{len(items)} items; at most 1000")
    if not text.strip() or any(not t for t in items):
        raise argparse.ArgumentTypeError(f"expected a comma-separated list of numbers, got {text!r} (an empty item)")
    try:
        out = [float(t) for t in items]
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a comma-separated list of numbers, got {text!r}") from None
    if not all(np.isfinite(out)):
        raise argparse.ArgumentTypeError(f"{text!r}: every value must be a finite number")
    if len(set(out)) != len(out):
        raise argparse.ArgumentTypeError(f"{text!r}: a value repeats (its runs would be made twice)")
    return out


def cpus_arg(text: str) -> int:
    """argparse type of a CPU count (--num-cpus): an integer in 1..4096."""
    try:
        n = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r}: not an integer") from None
    if not 1 <= n <= 4096:
        raise argparse.ArgumentTypeError(f"{n}: must be in 1..4096 (CPUs of the local Ray instance)")
    return n


def count_arg(text: str) -> int:
    """argparse type of a small count (--retries): an integer in 0..100."""
    try:
        v = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r}: must be an integer 0..100") from None
    if not 0 <= v <= 100:
        raise argparse.ArgumentTypeError(f"{text}: must be in 0..100")
    return v


def seconds_arg(text: str) -> float:
    """argparse type of a timeout: a number of seconds in 1..604800 (a week)."""
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r}: must be a number of seconds") from None
    if not 1.0 <= v <= SECONDS_MAX:
        raise argparse.ArgumentTypeError(f"{text}: must be in 1..604800 s")
    return v


# ---- config values -------------------------------------------------------------------------

def positive_int(value: object, name: str) -> int:
    """An integer in 1..INT_MAX (an integral float from a config too)."""
    if (isinstance(value, bool) or not isinstance(value, int | float)
            or (isinstance(value, float) and not np.isfinite(value)) or int(value) != value or not 1 <= value <= INT_MAX):
        raise ValueError(f"{name} must be a positive integer (at most {INT_MAX}), got {value!r}")
    return int(value)


def positive_float(value: object, name: str) -> float:
    """A finite number > 0."""
    if isinstance(value, bool) or not isinstance(value, int | float) or not np.isfinite(value) or value <= 0:
        raise ValueError(f"{name} must be a finite number > 0, got {value!r}")
    return float(value)


def parse_floats(value: object, name: str, n: int | None = None) -> tuple[float, ...]:
    """A config list of finite numbers (exactly n of them when n is given), as floats."""
    if not isinstance(value, list | tuple) or not value or (n is not None and len(value) != n):
        what = "a non-empty list of numbers" if n is None else f"a list of {n} numbers"
        raise ValueError(f"{name} must be {what}, got {value!r}")
    out = []
    for v in value:
        if isinstance(v, bool) or not isinstance(v, int | float) or not np.isfinite(v):
            raise ValueError(f"{name} must hold finite numbers, got {v!r}")
        out.append(float(v))
    return tuple(out)
