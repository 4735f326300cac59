"""Policy-search updaters behind one interface (see `base.PolicyUpdater`).

`make("rspg", gamma=1.0)` builds an updater by name; `ALGORITHMS` lists them.
"""

from __future__ import annotations

from learner.algos.base import PolicyUpdater
from learner.algos.cmaes import CMAES
from learner.algos.reps import REPS, DualSolveError
from learner.algos.rsnpg import RSNPG
from learner.algos.rsppo import RSPPO
from learner.algos.rspg import RSPG
from learner.algos.vpg import VPG

__all__ = ["ALGORITHMS", "make", "PolicyUpdater", "RSPG", "RSNPG", "RSPPO", "REPS", "VPG",
           "CMAES", "DualSolveError"]

ALGORITHMS: dict[str, type[PolicyUpdater]] = {
    cls.name: cls for cls in (RSPG, RSNPG, RSPPO, REPS, VPG, CMAES)
}


def make(name: str, **params: object) -> PolicyUpdater:
    """Build the updater called `name` with keyword `params` (its constructor's)."""
    try:
        cls = ALGORITHMS[name]
    except KeyError:
        raise ValueError(f"unknown algorithm {name!r}; choose from {sorted(ALGORITHMS)}") from None
    try:
        return cls(**params)
    except TypeError as exc:
        raise ValueError(f"bad parameters for {name}: {exc}") from exc
