"""The seed experiments by name, for the callers that hold a name (`learner sweep`'s seed
tasks and trials, tests): one entry per `SeedExperiment`."""

from __future__ import annotations

from learner.experiments.portfolio import PORTFOLIO
from learner.experiments.seed_sweep import SeedExperiment
from learner.experiments.toy_badminton import TOY_BADMINTON

__all__ = ["SEED_EXPERIMENTS", "seed_experiment"]

SEED_EXPERIMENTS: dict[str, SeedExperiment] = {e.name: e for e in (PORTFOLIO, TOY_BADMINTON)}


def seed_experiment(name: str) -> SeedExperiment:
    """The seed experiment `name`; ValueError naming the known ones."""
    if name not in SEED_EXPERIMENTS:
        raise ValueError(f"unknown experiment {name!r}; choose from {sorted(SEED_EXPERIMENTS)}")
    return SEED_EXPERIMENTS[name]
