"""Algorithm parameters on the command line: --epsilon, --kl-bound, --sigma0 and any one
as --set train.ALGO.KEY=VALUE, checked against the parameters each algorithm declares
(learner.algos: `params`, `takes_gamma`)."""

from __future__ import annotations

import argparse
import math
import tomllib
from typing import TYPE_CHECKING, Any

from learner.wam.config.usage import UsageError

if TYPE_CHECKING:
    from learner.wam.config.options import TrainOptions

__all__ = ["ALGO_PARAM_FLAGS", "algo_params", "takes_gamma", "parse_set", "algo_overrides", "check_algo_flags"]

# Flags for the parameters a sweep changes most; any other one is `--set train.ALGO.KEY=VALUE`.
ALGO_PARAM_FLAGS: dict[str, str] = {"epsilon": "reps", "kl_bound": "rsnpg", "sigma0": "cmaes"}


def algo_params(algo: str) -> tuple[str, ...]:
    """The [train.<algo>] keys: the parameters the algorithm declares (γ comes from [train] gamma)."""
    from learner import algos

    return algos.ALGORITHMS[algo].params


def takes_gamma(algo: str) -> bool:
    """True if the algorithm's update uses γ (rspg, rsnpg, rsppo); REPS, CMA-ES and VPG do not."""
    from learner import algos

    return algos.ALGORITHMS[algo].takes_gamma


def _set_value(text: str) -> Any:
    """A --set value as TOML reads it (0.3, true, [1, 2], "x"); a bare word is a string."""
    try:
        return tomllib.loads(f"v = {text}")["v"]
    except tomllib.TOMLDecodeError:
        return text


def parse_set(items: list[str] | None) -> dict[tuple[str, str], Any]:
    """--set train.ALGO.KEY=VALUE (or ALGO.KEY=VALUE) items as {(algo, key): value}."""
    from learner import algos

    out: dict[tuple[str, str], Any] = {}
    for item in items or []:
        name, eq, value = item.partition("=")
        parts = name.strip().split(".")
        if parts and parts[0] == "train":
            parts = parts[1:]
        if not eq or len(parts) != 2 or not value.strip():
            raise UsageError(f"--set {item}: expected train.ALGO.KEY=VALUE, e.g. --set train.reps.epsilon=0.3 "
                             "(the other train settings have flags: --gamma, --iterations, ...)")
        algo, key = parts
        if algo not in algos.ALGORITHMS:
            raise UsageError(f"--set {item}: unknown algorithm {algo!r}; allowed: {', '.join(sorted(algos.ALGORITHMS))}")
        allowed = algo_params(algo)
        if key not in allowed:
            raise UsageError(f"--set {item}: {algo} has no parameter {key!r}; allowed: {', '.join(allowed) or '(none)'}")
        out[(algo, key)] = _set_value(value.strip())
    return out


def algo_overrides(args: "TrainOptions | argparse.Namespace", algo: str) -> dict:
    """The [train.<algo>] values the command line sets (--epsilon, --kl-bound, --sigma0, --set)."""
    got = {k: v for (a, k), v in parse_set(getattr(args, "set", None)).items() if a == algo}
    for key in ALGO_PARAM_FLAGS:
        v = getattr(args, key, None)
        if v is not None and key in algo_params(algo):
            got[key] = float(v)
    return got


def check_algo_flags(args: "TrainOptions | argparse.Namespace", algo: str, table: dict | None = None) -> None:
    """A setting the run's algorithm ignores is an error, not a silent no-op: --gamma for an
    algorithm without γ (REPS: γ_equiv = −1/η follows from its KL bound ε; CMA-ES and VPG are
    risk-neutral), --epsilon / --kl-bound / --sigma0 / --set for a parameter it does not have."""
    g = getattr(args, "gamma", None)
    if g is not None and not takes_gamma(algo):
        why = ("its γ_equiv = −1/η follows from the KL bound epsilon (--epsilon)" if algo == "reps"
               else "it is risk-neutral")
        raise UsageError(f"--gamma {g:g}: {algo} ignores γ ({why}); drop --gamma or choose rspg, rsnpg or rsppo "
                         "(J_γ is reported at the task config's [train] gamma)")
    for key in ALGO_PARAM_FLAGS:
        v = getattr(args, key, None)
        if v is not None:
            if key not in algo_params(algo):
                has = [a for a in sorted(_algos()) if key in algo_params(a)]
                raise UsageError(f"--{key.replace('_', '-')} {v:g}: {algo} has no {key} (it is a parameter of "
                                 f"{', '.join(has)}); drop it or choose that --algo")
            if not math.isfinite(v) or v <= 0:
                raise UsageError(f"--{key.replace('_', '-')} {v:g}: must be a finite number > 0")
    for (a, k), _v in parse_set(getattr(args, "set", None)).items():
        if a != algo:
            raise UsageError(f"--set train.{a}.{k}: the run's algorithm is {algo}, which ignores [train.{a}]; "
                             f"set train.{algo}.KEY or choose --algo {a}")
    over = algo_overrides(args, algo)
    if table is not None and over:
        from learner import algos

        try:  # the algorithm's own checks, so a bad value is named by its flag before anything starts
            algos.ALGORITHMS[algo](**{**dict(table.get(algo, {})), **over})
        except (TypeError, ValueError) as exc:
            names = ", ".join(f"train.{algo}.{k}={v!r}" for k, v in over.items())
            raise UsageError(f"{names}: {exc}") from None


def _algos() -> dict:
    from learner import algos

    return algos.ALGORITHMS

