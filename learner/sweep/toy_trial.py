"""One trial of a seed-paper task (portfolio, toy-badminton): `python -m learner.sweep.toy_trial TRIAL_DIR`.

Reads TRIAL_DIR/trial.json (written by `learner sweep`), trains one policy at its γ or ε and
seed, and writes what `learner experiment` writes for a sweep of one point: summary.json,
summary.md and the plots. Exit 2 with one line on stderr for settings that cannot work.

Tests only: WAM_TOY_TRIAL_HOLD_S=S makes the trial wait S seconds before it trains, so a
trial runs long without loading the machine (the sweep's --trial-timeout and SIGTERM tests).
"""

from __future__ import annotations

import os
import sys
import time
from pathlib import Path

HOLD_ENV = "WAM_TOY_TRIAL_HOLD_S"


def main(argv: list[str] | None = None) -> int:
    from learner.blas import pin_blas_threads
    from learner.experiments.seed_report import write_outputs
    from learner.experiments.seed_sweep import run_experiment
    from learner.experiments.seed_tasks import seed_experiment
    from learner.files import read_json
    from learner.sweep.task_base import SettingError
    from learner.sweep.tasks import SeedTask

    pin_blas_threads()
    args = sys.argv[1:] if argv is None else argv
    if len(args) != 1:
        print("usage: python -m learner.sweep.toy_trial TRIAL_DIR", file=sys.stderr)
        return 2
    trial_dir = Path(args[0])
    try:
        rec = read_json(trial_dir / "trial.json", "trial record")  # bounded, regular files only
        task = SeedTask(rec["task"])
        experiment = seed_experiment(rec["task"])
        cfg, settings = task.settings_of(rec["settings"])
    except (OSError, ValueError, KeyError, SettingError) as exc:
        print(f"toy_trial {trial_dir}: {exc}", file=sys.stderr)
        return 2
    try:
        hold = float(os.environ.get(HOLD_ENV) or 0.0)
    except ValueError:
        print(f"toy_trial {trial_dir}: {HOLD_ENV}={os.environ[HOLD_ENV]!r}: not a number of seconds", file=sys.stderr)
        return 2
    if hold > 0:
        time.sleep(hold)
    summary, plot_data = run_experiment(experiment, settings, cfg)
    summary["trial"] = {"id": rec["id"], "settings": rec["settings"]}
    write_outputs(summary, plot_data, trial_dir, experiment)
    return 0


if __name__ == "__main__":
    sys.exit(main())
