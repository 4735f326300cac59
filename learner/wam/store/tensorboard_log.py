"""TensorBoard event files of a training run (RUN/tensorboard/) and of a sweep (SWEEP/tensorboard/<trial>/).

Written with tensorboardX (the `lab` extra; `make setup` installs it); where it is not
installed the run goes on without them, with one warning line. View with

    tensorboard --logdir runs/latest/tensorboard      # one run
    tensorboard --logdir runs                         # every run under runs/
    tensorboard --logdir runs/sweep/tensorboard       # a sweep, each trial a run

A run's directory is rebuilt from the run store when a session starts (so a resumed run
shows every iteration once) and then gets one set of scalars per finished iteration,
flushed at once so a running TensorBoard shows the curve as it grows. The step is the
iteration, 1-based as in learning_curve.png.
"""

from __future__ import annotations

import json
import shutil
import sys
from pathlib import Path
from typing import Any

import numpy as np

__all__ = ["ITERATION_TAGS", "FINAL_TAGS", "RunLog", "hparam_dict", "write_sweep", "available"]

# Per-iteration statistics of the run store (learner.wam.train.loop) -> tag. "kl" and "ess" exist
# where the updater reports them (REPS, the gradient methods' realised KL; ESS for REPS).
ITERATION_TAGS: dict[str, str] = {
    "return_rate": "train/return_rate",
    "hit_rate": "train/hit_rate",
    "J_gamma": "train/J_gamma",
    "mean_reward": "train/mean_reward",
    "kl": "update/kl",
    "ess": "update/ess",
    "gamma_equiv": "update/gamma_equiv",
}
# The final evaluation (summary.json "final_evaluation") -> tag, written at step = iterations.
FINAL_TAGS: dict[str, str] = {"return_rate": "final/return_rate", "hit_rate": "final/hit_rate",
                              "J_gamma": "final/J_gamma", "mean_reward": "final/mean_reward"}
_HPARAM_METRICS = ("train/return_rate", "train/J_gamma", "final/return_rate", "final/J_gamma")


def available() -> bool:
    try:
        import tensorboardX  # noqa: F401
    except ImportError:
        return False
    return True


def _hparam_value(v: Any) -> int | float | str | bool:
    if isinstance(v, (bool, int, str)):
        return v
    if isinstance(v, (float, np.floating)):
        return float(v)
    return json.dumps(v, sort_keys=True, default=str)  # lists, None, nested values: as text


def hparam_dict(settings: dict) -> dict[str, int | float | str | bool]:
    """The run's settings as TensorBoard hparams: nested tables flattened to "table.key"
    (algo_params.epsilon, …), lists and None as JSON text."""
    out: dict[str, int | float | str | bool] = {}

    def walk(prefix: str, d: dict) -> None:
        for k, v in d.items():
            name = f"{prefix}{k}"
            if isinstance(v, dict):
                walk(f"{name}.", v)
            else:
                out[name] = _hparam_value(v)

    walk("", settings)
    return out


def _write_hparams(writer: Any, hparams: dict, metric_tags: tuple[str, ...]) -> None:
    from tensorboardX.summary import hparams as hp_summary

    exp, ssi, sei = hp_summary(hparams, {t: 0.0 for t in metric_tags})
    fw = writer._get_file_writer()
    for s in (exp, ssi, sei):
        fw.add_summary(s)


def _warn(what: str) -> None:
    print(f"learner {what}: warning: tensorboardX is not installed; no TensorBoard event files written "
          "(pip install '.[lab]'; `make setup` installs it)", file=sys.stderr)


class RunLog:
    """The event files of one `learner train` run in OUT/tensorboard/."""

    def __init__(self, logdir: Path, writer: Any) -> None:
        self.logdir, self._w = logdir, writer

    @classmethod
    def start(cls, out: Path, store: Any, settings: dict) -> "RunLog | None":
        """Rebuild OUT/tensorboard/ from the store (settings as hparams, every stored
        iteration); None, with a warning, where tensorboardX is missing."""
        if not available():
            _warn("train")
            return None
        from tensorboardX import SummaryWriter

        logdir = Path(out) / "tensorboard"
        shutil.rmtree(logdir, ignore_errors=True)
        w = SummaryWriter(logdir=str(logdir), flush_secs=5)
        log = cls(logdir, w)
        _write_hparams(w, hparam_dict(settings), _HPARAM_METRICS)
        n = int(settings["iterations"])
        for st in store.iterations():
            if st["iteration"] < n:
                log._scalars(store, int(st["iteration"]), st)
        w.flush()
        return log

    def _scalars(self, store: Any, it: int, st: dict) -> None:
        step = it + 1
        for key, tag in ITERATION_TAGS.items():
            v = st.get(key)
            if isinstance(v, (int, float)) and not isinstance(v, bool) and np.isfinite(v):
                self._w.add_scalar(tag, float(v), step)
        pol = store.policy(it)  # the policy this iteration sampled from
        if pol is not None:
            _, cov, diag = pol
            std = np.sqrt(np.asarray(cov, float) if diag else np.diag(np.asarray(cov, float)))
            self._w.add_scalar("policy/sigma_mean", float(std.mean()), step)
            self._w.add_scalar("policy/sigma_min", float(std.min()), step)
            self._w.add_scalar("policy/sigma_max", float(std.max()), step)

    def iteration(self, store: Any, it: int, st: dict) -> None:
        """The scalars of iteration `it` (0-based), as just stored; flushed."""
        self._scalars(store, it, st)
        self._w.flush()

    def finish(self, summary: dict) -> None:
        """The final evaluation's scalars (step = iterations), then close."""
        final = summary.get("final_evaluation") or {}
        step = int(summary.get("iterations") or 0)
        for key, tag in FINAL_TAGS.items():
            v = final.get(key)
            if isinstance(v, (int, float)) and np.isfinite(v):
                self._w.add_scalar(tag, float(v), step)
        self.close()

    def close(self) -> None:
        self._w.close()


def _safe_name(trial_id: str) -> str:
    return "".join(c if c.isalnum() or c in "-_.=," else "_" for c in trial_id) or "trial"


def write_sweep(runs: list[dict], out: Path) -> Path | None:
    """SWEEP/tensorboard/<trial id>/ for every finished trial (`learner sweep`): its curves
    per iteration as train/<name>, its final metrics as final/<name> and its settings as
    hparams, so the HPARAMS tab compares the trials. Rewritten whole on each call; returns
    the log directory (None where tensorboardX is missing)."""
    if not available():
        _warn("sweep")
        return None
    from tensorboardX import SummaryWriter

    logdir = Path(out) / "tensorboard"
    shutil.rmtree(logdir, ignore_errors=True)
    for run in runs:
        m = run["metrics"]
        curves: dict[str, list] = m.get("curves") or {}
        final: dict[str, Any] = m.get("final") or {}
        w = SummaryWriter(logdir=str(logdir / _safe_name(run["id"])))
        try:
            n = 0
            for name, vals in curves.items():
                for i, v in enumerate(vals):
                    if isinstance(v, (int, float)) and v is not None and np.isfinite(v):
                        w.add_scalar(f"train/{name}", float(v), i + 1)
                n = max(n, len(vals))
            tags = []
            for name, v in final.items():
                if isinstance(v, (int, float)) and not isinstance(v, bool) and np.isfinite(v):
                    w.add_scalar(f"final/{name}", float(v), n)
                    tags.append(f"final/{name}")
            _write_hparams(w, hparam_dict(run.get("settings") or {}), tuple(tags))
        finally:
            w.close()
    return logdir
