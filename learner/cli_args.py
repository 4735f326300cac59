"""The argument types and config-value checks the `learner` sub-commands share.

argparse types (`type=` of an option; a bad value is a one-line usage error, exit 2):
`seed_arg`, `float_list_arg`, `cpus_arg`, `count_arg`, `seconds_arg`, `risk_alpha_arg`,
`risk_lambda_arg` (the numeric ones made by `number_in`); `add_risk_measure_args` adds the
risk-measure flags. Config checks (a ValueError naming the key): `positive_int`,
`positive_float`, `parse_floats`; `risk_measure_flags` checks --risk-measure with its parameter.
One definition of each, so every command refuses the same input the same way.
"""

from __future__ import annotations

import argparse
import math
from collections.abc import Callable
from typing import Any

import numpy as np

__all__ = ["INT_MAX", "number_in", "seed_arg", "float_list_arg", "cpus_arg", "count_arg", "seconds_arg",
           "RISK_MEASURE_CHOICES", "risk_alpha_arg", "risk_lambda_arg", "add_risk_measure_args", "risk_measure_flags",
           "positive_int", "positive_float", "parse_floats"]

INT_MAX = 1_000_000  # seeds, iterations, rollouts, serves: more is a typo, not an experiment
SECONDS_MAX = 7 * 86400.0  # a week: longer is a typo, not a timeout
# --risk-measure's values and the names learner.risk.measures gives them (config: risk_measure)
RISK_MEASURE_CHOICES = {"entropic": "entropic", "cvar": "cvar", "mean-variance": "mean_variance"}


# ---- argparse types ----------------------------------------------------------------------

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


def number_in(kind: type[int] | type[float], lo: float, hi: float | None, *, not_number: str, out_of_range: str,
              lo_open: bool = False, name: str, doc: str) -> Callable[[str], Any]:
    """An argparse type: `kind(text)` (int or float) in lo..hi (hi None: no upper limit; lo_open:
    lo itself refused; a float also finite). The messages are str.format templates of `text`
    (as typed) and `value` (as parsed): `not_number` when kind() refuses the text, `out_of_range`
    when the value is outside."""
    def arg(text: str) -> Any:
        try:
            value = kind(text)
        except ValueError:
            raise argparse.ArgumentTypeError(not_number.format(text=text, value=None)) from None
        inside = ((kind is not float or math.isfinite(value)) and (value > lo if lo_open else value >= lo)
                  and (hi is None or value <= hi))
        if not inside:
            raise argparse.ArgumentTypeError(out_of_range.format(text=text, value=value))
        return value
    arg.__name__ = arg.__qualname__ = name
    arg.__doc__ = doc
    return arg


seed_arg = number_in(
    int, 0, 2**32 - 1, not_number="{text!r}: not an integer", out_of_range="{value}: must be in 0..2^32-1",
    name="seed_arg", doc="argparse type of a first seed: an integer in 0..2^32-1 (numpy's seed range of the runs).")
cpus_arg = number_in(
    int, 1, 4096, not_number="{text!r}: not an integer",
    out_of_range="{value}: must be in 1..4096 (CPUs of the local Ray instance)",
    name="cpus_arg", doc="argparse type of a CPU count (--num-cpus): an integer in 1..4096.")
count_arg = number_in(
    int, 0, 100, not_number="{text!r}: must be an integer 0..100", out_of_range="{text}: must be in 0..100",
    name="count_arg", doc="argparse type of a small count (--retries): an integer in 0..100.")
seconds_arg = number_in(
    float, 1.0, SECONDS_MAX, not_number="{text!r}: must be a number of seconds",
    out_of_range="{text}: must be in 1..604800 s",
    name="seconds_arg", doc="argparse type of a timeout: a number of seconds in 1..604800 (a week).")
risk_alpha_arg = number_in(
    float, 0.0, 1.0, lo_open=True, not_number="{text!r}: must be a number in (0, 1]",
    out_of_range="{text}: must be in (0, 1] (the worst fraction of returns; 1 = the mean)",
    name="risk_alpha_arg", doc="argparse type of CVaR's tail fraction α (--risk-alpha): a number in (0, 1].")
risk_lambda_arg = number_in(
    float, 0.0, None, not_number="{text!r}: must be a number >= 0",
    out_of_range="{text}: must be a finite number >= 0 (0 = the mean)",
    name="risk_lambda_arg", doc="argparse type of mean–variance's λ (--risk-lambda): a finite number ≥ 0.")


def add_risk_measure_args(parser: argparse.ArgumentParser, measure_help: str, config_defaults: bool) -> None:
    """--risk-measure, --risk-alpha and --risk-lambda (checked together by `risk_measure_flags`);
    config_defaults: the alpha and lambda help names their [train] keys as the defaults."""
    parser.add_argument("--risk-measure", dest="risk_measure", choices=tuple(RISK_MEASURE_CHOICES), help=measure_help)
    parser.add_argument("--risk-alpha", dest="risk_alpha", type=risk_alpha_arg, metavar="ALPHA",
                        help="CVaR's tail fraction α in (0, 1] (--risk-measure cvar"
                             + ("; default [train] risk_alpha)" if config_defaults else ")"))
    parser.add_argument("--risk-lambda", dest="risk_lambda", type=risk_lambda_arg, metavar="LAMBDA",
                        help="mean–variance's λ ≥ 0 (--risk-measure mean-variance"
                             + ("; default [train] risk_lambda)" if config_defaults else ")"))


def risk_measure_flags(measure: str | None, alpha: float | None, lam: float | None,
                       table: dict | None = None) -> tuple[str | None, float | None]:
    """(measure as the config names it, its parameter) from --risk-measure, --risk-alpha and
    --risk-lambda; (None, None) when none is given (the config's). The parameter falls back to
    the config table's risk_alpha / risk_lambda. ValueError naming the flag."""
    if measure is None:
        if alpha is not None:
            raise ValueError(f"--risk-alpha {alpha:g}: only with --risk-measure cvar")
        if lam is not None:
            raise ValueError(f"--risk-lambda {lam:g}: only with --risk-measure mean-variance")
        return None, None
    if measure not in RISK_MEASURE_CHOICES:
        raise ValueError(f"--risk-measure {measure}: choose from {', '.join(RISK_MEASURE_CHOICES)}")
    kind = RISK_MEASURE_CHOICES[measure]
    for flag, v, arg in (("--risk-alpha", alpha, risk_alpha_arg), ("--risk-lambda", lam, risk_lambda_arg)):
        if v is not None:  # a library caller's value, as the flag's type checks it
            try:
                arg(str(v))
            except argparse.ArgumentTypeError as exc:
                raise ValueError(f"{flag} {exc}") from None
    if alpha is not None and kind != "cvar":
        raise ValueError(f"--risk-alpha {alpha:g}: only with --risk-measure cvar (not {measure})")
    if lam is not None and kind != "mean_variance":
        raise ValueError(f"--risk-lambda {lam:g}: only with --risk-measure mean-variance (not {measure})")
    if kind == "entropic":
        return kind, None
    flag, key, given = (("--risk-alpha", "risk_alpha", alpha) if kind == "cvar"
                        else ("--risk-lambda", "risk_lambda", lam))
    value = given if given is not None else (table or {}).get(key)
    if value is None:
        raise ValueError(f"--risk-measure {measure} needs {flag}" + ("" if table is None else f" (or [train] {key})"))
    return kind, float(value)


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
