"""What every task of `learner sweep` has: its settings and their checks, the trial's LCM
provider, and the interface (`SweepTask`) that learner.sweep.tasks implements per task kind."""

from __future__ import annotations

import hashlib
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

__all__ = ["SettingError", "Setting", "SweepTask", "lcm_url"]


class SettingError(ValueError):
    """A trial setting that cannot work; `key` names the spec key (None: the trial as a whole)."""

    def __init__(self, key: str | None, message: str) -> None:
        super().__init__(message)
        self.key = key


def lcm_url(trial_id: str) -> str:
    """The trial's own LCM provider: a multicast group and port from its id (ttl=0, never off
    the machine), so concurrent trials' controllers and learners never hear each other."""
    h = int(hashlib.sha256(trial_id.encode()).hexdigest(), 16)
    a, b, port = 1 + h % 254, 1 + (h >> 8) % 254, 20000 + (h >> 16) % 20000
    return f"udpm://239.255.{a}.{b}:{port}?ttl=0"


def _algo_params(algo: str) -> tuple[str, ...]:
    from learner.wam.config.algo_flags import algo_params as params

    return params(algo)


@dataclass
class Setting:
    """One allowed setting: its type (int, float, str, bool) and choices."""

    kind: type
    choices: tuple | None = None
    help: str = ""

    def check(self, key: str, value: Any) -> Any:
        k = self.kind
        if k is bool:
            if not isinstance(value, bool):
                raise SettingError(key, f"{value!r}: must be true or false")
        elif k is int:
            if isinstance(value, bool) or not isinstance(value, int):
                raise SettingError(key, f"{value!r}: must be an integer")
        elif k is float:
            if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
                raise SettingError(key, f"{value!r}: must be a finite number")
            value = float(value)
        elif not isinstance(value, str):
            raise SettingError(key, f"{value!r}: must be a string")
        if self.choices is not None and value not in self.choices:
            raise SettingError(key, f"{value!r}: choose from {', '.join(map(str, self.choices))}")
        return value


@dataclass
class SweepTask:
    """A task `learner sweep` can run; subclasses say how."""

    name: str
    kind: str
    settings: dict[str, Setting] = field(default_factory=dict)

    def allowed(self) -> list[str]:
        return sorted(self.settings) + ["ALGO.KEY (an algorithm parameter)"]

    def check_value(self, key: str, value: Any, base_dir: Path) -> Any:
        """One setting's value, type-checked (paths made absolute against the spec's folder)."""
        from learner import algos

        if "." in key:
            algo, _, param = key.partition(".")
            if algo not in algos.ALGORITHMS:
                raise SettingError(key, f"unknown algorithm table {algo!r}; allowed: {', '.join(sorted(algos.ALGORITHMS))}")
            if param not in _algo_params(algo):
                raise SettingError(key, f"{algo} has no parameter {param!r}; allowed: "
                                        f"{', '.join(_algo_params(algo)) or '(none)'}")
            return value
        if key not in self.settings:
            raise SettingError(key, f"not a setting of task {self.name}; allowed: {', '.join(self.allowed())}")
        v = self.settings[key].check(key, value)
        if key in ("config", "robot", "tool"):
            v = str((base_dir / v).resolve())
        return v

    def check_trial(self, s: dict) -> None:
        raise NotImplementedError

    def cpus(self, s: dict) -> int:
        return 1

    def command(self, s: dict, trial_dir: Path, resume: bool, python: str) -> list[str]:
        raise NotImplementedError

    def can_resume(self, trial_dir: Path) -> bool:
        return False

    def finished(self, trial_dir: Path) -> bool:
        return (trial_dir / "summary.json").is_file()

    def progress(self, trial_dir: Path) -> int:
        """How far the trial's folder got (which of two copies to keep): 0 nothing, more is further."""
        return 1 if self.finished(trial_dir) else 0

    def metrics(self, trial_dir: Path, s: dict) -> dict:
        """{"curves": {name: [per iteration]}, "rollouts_per_iteration": N, "final": {name: value}}."""
        raise NotImplementedError
