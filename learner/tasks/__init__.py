"""The seed paper's two simulated tasks (Nass, Belousov, Peters, IROS 2019, section III).

Each task maps a batch of policy samples θ (n, dim) and a numpy Generator to n returns R
(reward, higher is better), vectorised. Tasks are built from a TOML table so that every
number lives in `config/experiments/*.toml`; bad values raise ValueError naming the key.
`TASKS` maps the experiment names to the task classes.
"""

from __future__ import annotations

from learner.tasks.portfolio import PortfolioTask
from learner.tasks.toy_badminton import ToyBadmintonTask

__all__ = ["TASKS", "PortfolioTask", "ToyBadmintonTask"]

TASKS = {
    "portfolio": PortfolioTask,
    "toy-badminton": ToyBadmintonTask,
}
