"""What `learner sweep` knows about each task: its settings, how one trial runs, what it reports.

Two kinds of task, each a table entry elsewhere, so a new task needs no code here:

* WAM tasks: every entry of `learner.wam.strike.task_config.TASK_FILES`. A trial is one
  `python -m learner train --task NAME … --out TRIAL` process; its settings are the flags of
  `learner train` (read from its parser, so a new flag is a new sweep setting) and the
  algorithm parameters `ALGO.KEY` (`--set train.ALGO.KEY=VALUE`). It resumes from its store.
* Seed-paper tasks: every entry of `learner.experiments.seed_tasks.SEED_EXPERIMENTS` (portfolio,
  toy-badminton). A trial is one `python -m learner.sweep.toy_trial TRIAL` process that trains
  one policy (one γ or ε, one seed). These keep no store: a killed trial restarts from
  scratch, which gives the same numbers (every random draw comes from the seed), and the
  restart is recorded in the trial's `trial.json`.
"""

from __future__ import annotations

import argparse
import copy
import json
import re
import sys
from pathlib import Path
from typing import Any

from learner.sweep.task_base import Setting, SettingError, SweepTask

__all__ = ["WamTask", "SeedTask", "sweep_tasks", "seed_metrics", "final_j_gamma"]


def _toml_value(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, str):
        return json.dumps(v)
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    return repr(v)


# ---- WAM tasks: `learner train` --------------------------------------------------------------

_TRAIN_NOT_SETTINGS = {"help", "out", "resume", "quiet", "verbose", "attach", "rt_ctrl", "task", "set", "func"}


def _train_parser() -> argparse.ArgumentParser:
    from learner.wam.train import cli as train

    top = argparse.ArgumentParser(prog="learner")
    sub = top.add_subparsers()
    return train.add_parser(sub)


def _train_settings() -> dict[str, Setting]:
    out = {}
    for a in _train_parser()._actions:
        if a.dest in _TRAIN_NOT_SETTINGS or not a.option_strings:
            continue
        if isinstance(a, argparse._StoreTrueAction):
            kind: type = bool
        elif a.type in (int, float):
            kind = a.type
        else:
            kind = str
        out[a.dest] = Setting(kind, tuple(a.choices) if a.choices else None, a.help or "")
    return out


class WamTask(SweepTask):
    """A task of `learner train` (config entry: learner.wam.strike.task_config.TASK_FILES)."""

    def __init__(self, name: str) -> None:
        super().__init__(name, "wam", _train_settings())
        self._flags = {a.dest: a for a in _train_parser()._actions if a.option_strings}

    def _argv(self, s: dict) -> list[str]:
        argv = ["--task", self.name]
        for k, v in sorted(s.items()):
            if "." in k:
                argv.append(f"--set=train.{k}={_toml_value(v)}")
            elif isinstance(v, bool):
                if v:
                    argv.append(self._flags[k].option_strings[0])
            else:
                argv.append(f"{self._flags[k].option_strings[0]}={v}")
        return argv

    def _table(self, s: dict) -> dict:
        from wampaths import config_file
        from learner.wam.config.task_file import check_task_file

        path = Path(s["config"]) if "config" in s else config_file(wam_task_files()[self.name])
        raw, _ = check_task_file(path)
        return raw["train"]

    def check_trial(self, s: dict) -> None:
        """The checks `learner train` makes before it starts anything, in this process."""
        from learner.wam.config.algo_flags import check_algo_flags
        from learner.wam.config.settings import TrainSettings, check_flags, check_settings
        from learner.wam.config.usage import UsageError

        import tempfile

        # A trial folder that is not there yet, in a folder that is (learner.files.check_out_dir).
        argv = self._argv(s) + ["--out", str(Path(tempfile.gettempdir()) / "learner-sweep-check")]
        try:
            args = _train_parser().parse_args(argv)
            check_flags(args)
            table = self._table(s)
            self._check_robot_tool(s)
            algo = args.algo or table["algo"]
            for k in s:
                if "." in k and k.split(".")[0] != algo:
                    raise SettingError(k, f"the trial's algorithm is {algo}, which ignores [train.{k.split('.')[0]}]; "
                                          f"put {k} in a grid of its own with algo = \"{k.split('.')[0]}\"")
            check_algo_flags(args, algo, table)
            check_settings(TrainSettings.resolve(args, table), "rollouts =")
        except UsageError as exc:
            m = re.match(r"--([a-z0-9-]+)|(?:--set[= ])?train\.(\w+\.\w+)", str(exc))
            key = None if m is None else (m.group(1).replace("-", "_") if m.group(1) else m.group(2))
            raise SettingError(key if key in s else None, f"learner train would refuse it: {exc}") from None

    def _check_robot_tool(self, s: dict) -> None:
        """The robot and tool files, read as `learner train` reads them (a robot file that is
        not one, /etc/passwd say, is refused here, not in the trial)."""
        from learner.files import FileError, read_toml
        from wampaths import config_file
        from learner.wam.strike.kinematics import Robot

        files = {"robot": s.get("robot") or config_file("wam7.toml"), "tool": s.get("tool") or config_file("racket.toml")}
        for key, path in files.items():
            try:
                read_toml(path, f"{key} config")
            except FileError as exc:
                raise SettingError(key if key in s else None, str(exc)) from None
        try:
            Robot.from_files(Path(files["robot"]), Path(files["tool"]))
        except (KeyError, ValueError, TypeError, IndexError, AttributeError) as exc:
            key = "robot" if "robot" in s else "tool" if "tool" in s else None
            raise SettingError(key, f"robot {files['robot']} / tool {files['tool']}: missing or bad entry {exc}") from None

    def cpus(self, s: dict) -> int:
        """Ray CPUs of one trial: one per controller it starts (the learner rides along: it is
        busy 2–3 ms per rollout, a small part of a simulated rollout)."""
        return int(s["workers"]) if "workers" in s else int(self._table(s)["workers"])

    def command(self, s: dict, trial_dir: Path, resume: bool, python: str) -> list[str]:
        return [python, "-m", "learner", "train", *self._argv(s), "--out", str(trial_dir), "--quiet",
                *(["--resume"] if resume else [])]

    def can_resume(self, trial_dir: Path) -> bool:
        from learner.wam.train.prepare import has_run as _has_run

        db = trial_dir / "run.sqlite"
        return db.is_file() and _has_run(db)

    def progress(self, trial_dir: Path) -> int:
        """Iterations in the store, and one more once the run finished."""
        import sqlite3

        n = 0
        db = trial_dir / "run.sqlite"
        if db.is_file():
            try:
                con = sqlite3.connect(f"file:{db}?mode=ro", uri=True, timeout=2.0)
                try:
                    n = int(con.execute("SELECT COUNT(*) FROM iterations").fetchone()[0])
                finally:
                    con.close()
            except sqlite3.Error:
                n = 0
        return n + (1 if self.finished(trial_dir) else 0)

    def metrics(self, trial_dir: Path, s: dict) -> dict:
        from learner.files import read_json

        summary = read_json(trial_dir / "summary.json", "summary")
        curves = {"return_rate": summary.get("return_rate_per_iteration", []),
                  "J_gamma": summary.get("J_gamma_per_iteration", [])}
        n = int(summary.get("rollouts_per_iteration") or 0)
        final: dict[str, float | None] = {"return_rate": summary.get("return_rate_final")}
        final["J_gamma"], j_from = final_j_gamma(summary)
        from learner.wam.store.store import RESULT_FIELDS

        hits = _final_hits(trial_dir / "run.sqlite", int(summary.get("iterations") or 0))
        for name in ("landing_x", "impact_speed"):
            if name in RESULT_FIELDS:  # what the task's results hold (None: no hit to measure)
                vals = [h[name] for h in hits if h.get(name) is not None]
                final[name] = float(sum(vals) / len(vals)) if vals else None
        rr = curves["return_rate"]
        first = next((i for i, r in enumerate(rr) if r is not None and r >= 0.95), None)
        # Never reached: censored at the budget (at least this many), not missing and not measured.
        final["rollouts_to_95"] = float(((first + 1) if first is not None else len(rr)) * n) if rr else None
        final["rollouts_to_95_censored"] = first is None and bool(rr)
        return {"curves": curves, "rollouts_per_iteration": n, "final": final, "gamma": summary.get("gamma"),
                "x_des": _x_des(trial_dir), "J_gamma_from": j_from}


def _x_des(trial_dir: Path) -> float | None:
    """The reward's target landing x of a run (its config copy), for the figures."""
    from learner.files import FileError, read_toml

    try:
        v = read_toml(trial_dir / "config" / "task.toml")[0].get("reward", {}).get("x_des")
    except (OSError, FileError):
        return None
    return float(v) if isinstance(v, (int, float)) and not isinstance(v, bool) else None


def final_j_gamma(summary: dict) -> tuple[float | None, str]:
    """J_γ of a `learner train` summary and where it is from: the final evaluation's
    (`final_evaluation.J_gamma_batch`, the J_γ of the final mean policy's rollouts) or, for a
    run without a complete final evaluation, the last training batch's ("last_batch")."""
    fe = summary.get("final_evaluation") or {}
    if fe.get("J_gamma_batch") is not None:
        return float(fe["J_gamma_batch"]), "final_evaluation"
    per = summary.get("J_gamma_per_iteration") or []
    return (None if not per or per[-1] is None else float(per[-1])), "last_batch"


def _final_hits(db: Path, iteration: int) -> list[dict]:
    """The final evaluation's returned-or-hit OK results (landing point, impact speed where stored)."""
    if not db.is_file():
        return []
    from learner.wam.store.store import RunStore
    from learner.wam.store.summary import OK

    store = RunStore(db, readonly=True)
    try:
        return [r for r in store.results("eval_final", iteration) if r["status"] == OK and r.get("hit")]
    finally:
        store.close()


# ---- the seed paper's tasks: one policy per trial --------------------------------------------

_SEED_SETTINGS = {
    "algo": None,  # filled with the algorithm names
    "gamma": Setting(float, help="risk sensitivity γ (rspg, rsnpg, rsppo; every algorithm at risk_over = system)"),
    "epsilon": Setting(float, help="REPS KL bound ε (reps at risk_over = joint)"),
    "seed": Setting(int),
    "iterations": Setting(int),
    "rollouts": Setting(int),
    "eval_rollouts": Setting(int),
    "curve_samples": Setting(int),
    "risk_over": None,
    "serves_per_sample": Setting(int),
    "config": Setting(str, help="experiment TOML (default: config/experiments/<task>.toml)"),
}


class SeedTask(SweepTask):
    """A task of `learner experiment` (entry: learner.experiments.seed_tasks.SEED_EXPERIMENTS)."""

    def __init__(self, name: str) -> None:
        from learner import algos
        from learner.objective import RISK_OVER

        st = dict(_SEED_SETTINGS)
        st["algo"] = Setting(str, tuple(sorted(algos.ALGORITHMS)))
        st["risk_over"] = Setting(str, tuple(RISK_OVER))
        super().__init__(name, "seed", st)  # type: ignore[arg-type]

    def config(self, s: dict) -> dict:
        """The experiment config with the trial's settings in [train] and [algos.<algo>]."""
        from learner.experiments.seed_sweep import load_config
        from learner.experiments.seed_tasks import seed_experiment

        cfg = copy.deepcopy(load_config(seed_experiment(self.name), s.get("config")))
        train = cfg.setdefault("train", {})
        for k in ("iterations", "rollouts", "eval_rollouts", "curve_samples", "risk_over", "serves_per_sample"):
            if k in s:
                train[k] = s[k]
        if "algo" in s:
            train["algo"] = s["algo"]
        for k, v in s.items():
            if "." in k:
                a, _, p = k.partition(".")
                cfg.setdefault("algos", {}).setdefault(a, {})[p] = v
        return cfg

    def settings_of(self, s: dict):  # type: ignore[no-untyped-def]
        """(config, learner.experiments.seed_sweep.Settings) of the trial; SettingError when it cannot work."""
        from learner.experiments.seed_sweep import RISK_ALGOS, settings_from_config
        from learner.tasks import TASKS

        try:
            cfg = self.config(s)
            algo = cfg["train"].get("algo", "rsnpg")
            system = cfg["train"].get("risk_over", "joint") != "joint"  # system or local: every algorithm takes γ
            for k in s:
                if "." in k and k.split(".")[0] != algo:
                    raise SettingError(k, f"the trial's algorithm is {algo}, which ignores [algos.{k.split('.')[0]}]; "
                                          f"put {k} in a grid of its own with algo = \"{k.split('.')[0]}\"")
            if "gamma" in s and not system and algo not in RISK_ALGOS:
                why = ("its γ_equiv = −1/η follows from its KL bound: sweep epsilon" if algo == "reps"
                       else "it is risk-neutral")
                raise SettingError("gamma", f"{algo} ignores γ at risk_over = joint ({why}); "
                                            "drop gamma or use risk_over = \"system\"")
            if "epsilon" in s and (algo != "reps" or system):
                raise SettingError("epsilon", f"only reps at risk_over = joint sweeps its KL bound ε (this trial: {algo}, "
                                              f"risk_over = {cfg['train'].get('risk_over', 'joint')}; set reps.epsilon instead)")
            if algo == "reps" and not system and "epsilon" not in s:
                eps = cfg.get("algos", {}).get("reps", {}).get("epsilon")
                if eps is None:
                    raise SettingError("epsilon", "reps at risk_over = joint needs epsilon (its KL bound)")
                s = dict(s, epsilon=eps)
            value = s.get("epsilon") if algo == "reps" and not system else s.get("gamma", 0.0)
            task = TASKS[self.name].from_config(cfg)
            settings = settings_from_config(cfg, task.dim, algo=algo, values=[float(value)], seeds=1,
                                            first_seed=int(s.get("seed", 0)))
            from learner.objective import make_updater

            # the algorithm's own parameter checks
            make_updater(settings.algo, settings.objective(settings.values[0]), settings.updater_params(settings.values[0]))
        except SettingError:
            raise
        except (ValueError, TypeError, KeyError) as exc:
            raise SettingError(None, f"learner experiment {self.name} would refuse it: {exc}") from None
        return cfg, settings

    def check_trial(self, s: dict) -> None:
        if "seed" in s and not 0 <= s["seed"] < 2**32:
            raise SettingError("seed", f"{s['seed']}: must be in 0..2^32-1")
        self.settings_of(s)

    def command(self, s: dict, trial_dir: Path, resume: bool, python: str) -> list[str]:
        return [python, "-m", "learner.sweep.toy_trial", str(trial_dir)]

    def metrics(self, trial_dir: Path, s: dict) -> dict:
        from learner.files import read_json

        return seed_metrics(read_json(trial_dir / "summary.json", "summary"))


def seed_metrics(summary: dict) -> dict:
    """The metrics of a `learner experiment` summary of one (value, seed) row."""
    row = summary["rows"][0]
    n = int(summary["settings"]["rollouts"])
    final: dict[str, float | None] = {"J_gamma": row.get("J_gamma")}
    for name in ("mean_landing_x", "mean_speed", "mean_return", "std_return", "mean_abs_error"):
        if name in row:
            final[name.replace("mean_landing_x", "landing_x")] = row[name]
    final["rollouts_to_converge"] = float(row["iterations_to_converge"] * n)
    # Censored: converged only within the closing stretch that defines the final value (the
    # last 10 % of the iterations, learner.experiments.seed_sweep.iterations_to_converge): not measured.
    its = len(row["learning_curve"])
    final["rollouts_to_converge_censored"] = bool(its and row["iterations_to_converge"] >= its - max(1, its // 10))
    return {"curves": {"J_gamma": row["learning_curve"]}, "rollouts_per_iteration": n, "final": final,
            "gamma": row.get("gamma"), "x_des": row.get("x_des"), "J_gamma_from": "final_evaluation"}


def wam_task_files() -> dict[str, str]:
    """The WAM tasks of `learner train --task` (name -> config file)."""
    from learner.wam.strike.task_config import TASK_FILES

    return dict(TASK_FILES)


def sweep_tasks() -> dict[str, SweepTask]:
    """Every task by name: the WAM tasks of TASK_FILES and the seed tasks of SEED_EXPERIMENTS."""
    from learner.experiments.seed_tasks import SEED_EXPERIMENTS

    out: dict[str, SweepTask] = {n: WamTask(n) for n in wam_task_files()}
    out.update({n: SeedTask(n) for n in SEED_EXPERIMENTS})
    return out


if __name__ == "__main__":  # pragma: no cover - a listing for the docs
    for name, t in sweep_tasks().items():
        print(name, t.kind, ", ".join(t.allowed()), file=sys.stdout)
