"""The figures of a finished `learner train` run: learning_curve and landing_points."""

from __future__ import annotations

import sys
from pathlib import Path

from learner.wam.store.store import RunStore
from learner.wam.strike.task_config import TaskConfig

__all__ = ["draw_plots"]


def draw_plots(out: Path, store: RunStore, task: TaskConfig, summary: dict) -> dict[str, str]:
    """learning_curve and landing_points (learner.wam.play.run_figures); none, with a warning,
    where matplotlib is not installed (e.g. a lean image on the robot's PC): the run is kept."""
    try:
        import matplotlib  # noqa: F401
    except ImportError:
        print("learner train: warning: matplotlib is not installed; no plots written "
              "(the store and summary.json are)", file=sys.stderr)
        return {}
    from learner.wam.play.run_figures import plot_run

    return plot_run(out, store, task.court, summary, task.table("reward").get("x_des"))

