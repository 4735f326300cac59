"""The options of one `learner train` run, as the CLI's flags give them or a library
caller does (`TrainOptions`); config.settings resolves them into the experiment."""

from __future__ import annotations

import argparse
from dataclasses import asdict, dataclass, field, fields
from pathlib import Path

__all__ = ["TrainOptions"]


@dataclass(kw_only=True)
class TrainOptions:
    """One `learner train` run, as the CLI's flags give it or a library caller does: the
    experiment settings that override the task config's [train] table (None: the
    table's value), the config files (None: the packaged ones), the run directory and
    how the controllers are found. Fields in flag order (the run store keeps them as
    its "args")."""

    task: str = "wam-badminton"
    config: str | Path | None = None
    robot: str | Path | None = None
    tool: str | Path | None = None
    algo: str | None = None
    gamma: float | None = None
    # [train.<algo>] parameters: --epsilon (reps), --kl-bound (rsnpg), --sigma0 (cmaes), and
    # any one as "train.ALGO.KEY=VALUE" (--set)
    epsilon: float | None = None
    kl_bound: float | None = None
    sigma0: float | None = None
    set: list[str] | None = None
    iterations: int | None = None
    rollouts: int | None = None
    workers: int | None = None
    attach: bool = False
    eval_rollouts: int | None = None
    eval_initial: int | None = None
    rt_ctrl: str | Path = field(default_factory=lambda: _rt_ctrl_binary())
    seed: int | None = None
    risk_over: str | None = None
    serves_per_sample: int | None = None
    risk_measure: str | None = None  # "entropic", "cvar", "mean-variance" (the flag's spelling)
    risk_alpha: float | None = None
    risk_lambda: float | None = None
    contextual: bool = False  # a serve-aware strike: θ ~ N(W φ + b, Σ) over the serve estimate (issue 16)
    # its gain: "hit" (θ = b + A W φ over the hit point and time, learner.wam.strike.adaptation)
    # or "full" (W dim θ × 6); context_prior: start W at the flight model's ∂a/∂φ ("hit" only)
    context_space: str | None = None
    context_prior: bool | None = None
    out: str | Path
    resume: bool = False
    quiet: bool = False
    verbose: bool = False
    lcm_url: str | None = None  # the learner's, its workers' and its log's LCM provider
    no_lcm_log: bool = False  # True: no RUN/lcm.log.NN (docs/lcm.md)
    lab_key: str | None = None  # key file authenticating every message (lcmtypes/auth.py); else $WAM_LAB_KEY

    @classmethod
    def from_namespace(cls, ns: argparse.Namespace) -> "TrainOptions":
        """The options of parsed `learner train` flags (every flag is a field)."""
        return cls(**{f.name: getattr(ns, f.name) for f in fields(cls)})

    def as_args(self) -> dict:
        """The options as JSON values, paths as strings."""
        return {k: (str(v) if isinstance(v, Path) else v) for k, v in asdict(self).items()}


def _rt_ctrl_binary() -> str:
    from wampaths import rt_ctrl_binary

    return rt_ctrl_binary()
