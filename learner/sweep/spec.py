"""The sweep spec (TOML): which task, which settings, which grid; checked before any trial runs.

    task = "wam-badminton"        # a WAM task, toy-badminton or portfolio
    [base]                        # settings of every trial (a list here is an axis too)
    iterations = 20
    seed = [1, 2, 3]
    [grids.risk]                  # the sweep is the union of the grids, each the product of its lists
    algo = "rsnpg"
    gamma = [-1.0, 0.0, 1.0]
    [grids.reps]
    algo = "reps"
    [grids.reps.reps]             # algorithm parameters (ALGO.KEY): [train.reps] epsilon
    epsilon = [0.3, 0.5]

([[grid]] tables and one [grid] work as well; dotted keys `reps.epsilon = …` too.)

A bad spec is a `SpecError` naming file:line, the key and what is allowed (or the limit).
"""

from __future__ import annotations

import hashlib
import itertools
import json
import re
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from learner.files import FileError, read_toml
from learner.sweep.task_base import SettingError, SweepTask
from learner.sweep.tasks import sweep_tasks

__all__ = ["SpecError", "Trial", "Spec", "load_spec", "MAX_TRIALS"]

MAX_TRIALS = 10_000
_TOP_KEYS = ("task", "base", "grids", "grid")


class SpecError(ValueError):
    """Bad sweep spec: printed as one line, exit 2."""


@dataclass
class Trial:
    """One grid point and seed: its id, settings (flat: `key` or `ALGO.KEY`) and where it came from."""

    id: str
    task: str
    settings: dict[str, Any]
    grid: int              # number of its grid in the spec ([grids.NAME] first, then [[grid]])
    cpus: int = 1

    @property
    def point(self) -> dict[str, Any]:
        """The grid point: the settings without the seed (trials of one point differ only in it)."""
        return {k: v for k, v in self.settings.items() if k != "seed"}

    def record(self) -> dict:
        return {"id": self.id, "task": self.task, "settings": self.settings, "grid": self.grid, "cpus": self.cpus}


@dataclass
class Spec:
    path: Path
    task: SweepTask
    trials: list[Trial]
    axes: list[str]         # the keys whose value differs between trials
    text: str


def _line(text: str, key: str, section: str | None, index: int) -> int | None:
    """Line of `key` in the `index`-th `[section]`/`[[section]]` (top level when section is None)."""
    head = re.compile(r"^\s*\[\[?\s*([A-Za-z0-9_.\"-]+)\s*\]\]?")
    first = key.split(".")[0]
    keyre = re.compile(r"^\s*\"?" + re.escape(key) + r"\"?\s*=|^\s*\"?" + re.escape(first) + r"\"?\s*[.=]")
    cur, seen = None, -1
    for n, line in enumerate(text.splitlines(), 1):
        m = head.match(line)
        if m:
            name = m.group(1).strip('"')
            cur = name
            if name == section:
                seen += 1
            if section is not None and name == f"{section}.{first}" and seen == index:
                return n
            continue
        if (cur == section and (section is None or seen == index)) and keyre.match(line):
            return n
    return None


def _flatten(table: dict, prefix: str = "") -> dict[str, Any]:
    out: dict[str, Any] = {}
    for k, v in table.items():
        if isinstance(v, dict):
            out.update(_flatten(v, f"{prefix}{k}."))
        else:
            out[f"{prefix}{k}"] = v
    return out


def _trial_id(task: str, settings: dict, axes: list[str]) -> str:
    digest = hashlib.sha256(json.dumps({"task": task, "settings": settings}, sort_keys=True).encode()).hexdigest()[:8]
    parts = []
    for k in axes:
        if k in settings:
            v = settings[k]
            parts.append(f"{k}={v:g}" if isinstance(v, float) else f"{k}={v}")
    name = re.sub(r"[^A-Za-z0-9=.,+-]", "_", "_".join(parts))[:80]
    return f"{name}_{digest}" if name else digest


def load_spec(path: str | Path) -> Spec:
    """Read and check the spec; every trial's settings checked the way its run will check them."""
    p = Path(path)
    try:  # a regular file of at most 1 MiB, never a FIFO or a device (learner.files)
        raw, text = read_toml(p)
    except FileError as exc:
        raise SpecError(str(exc)) from None

    def where(key: str | None, section: str | None = None, index: int = 0, label: str | None = None) -> str:
        line = _line(text, key, section, index) if key else None
        sec = label or (f"[{section}]" if section else "")
        return f"{p}:{line}: " if line else f"{p}: " + (f"{sec} " if sec else "")

    for k in raw:
        if k not in _TOP_KEYS:
            raise SpecError(f"{where(k)}{k}: unknown key; allowed: task, [base], [grids.NAME], [[grid]], [grid]")
    tasks = sweep_tasks()
    if "task" not in raw:
        raise SpecError(f"{p}: task missing; choose from {', '.join(sorted(tasks))}")
    if not isinstance(raw["task"], str) or raw["task"] not in tasks:
        raise SpecError(f"{where('task')}task = {raw['task']!r}: unknown task; choose from {', '.join(sorted(tasks))}")
    task = tasks[raw["task"]]
    base = raw.get("base", {})
    if not isinstance(base, dict):
        raise SpecError(f"{where('base')}base must be a table ([base])")
    # The grids: named tables [grids.NAME], or an array [[grid]], or one [grid]. Each: (section, index, label, table).
    grids: list[tuple[str, int, str, dict]] = []
    named = raw.get("grids", {})
    if not isinstance(named, dict) or not all(isinstance(g, dict) for g in named.values()):
        raise SpecError(f"{where('grids')}grids must hold tables [grids.NAME]")
    grids += [(f"grids.{name}", 0, f"[grids.{name}]", g) for name, g in named.items()]
    arr = raw.get("grid", [])
    if isinstance(arr, dict):
        grids.append(("grid", 0, "[grid]", arr))
    elif isinstance(arr, list) and all(isinstance(g, dict) for g in arr):
        grids += [("grid", i, f"[[grid]] #{i + 1}", g) for i, g in enumerate(arr)]
    else:
        raise SpecError(f"{where('grid')}grid must be a table [grid] or tables [[grid]]")
    if not grids:
        grids = [("base", 0, "[base]", {})]

    def values(section: str, index: int, label: str, key: str, v: Any) -> list[Any]:
        at = where(key, section, index, label)
        vs = v if isinstance(v, list) else [v]
        if not vs:
            raise SpecError(f"{at}{key} = []: an axis needs at least one value")
        out = []
        for x in vs:
            if isinstance(x, (list, dict)) or not isinstance(x, (bool, int, float, str)):
                what = "a list inside an axis" if isinstance(x, list) else "a table" if isinstance(x, dict) else \
                    f"a TOML {type(x).__name__}"
                raise SpecError(f"{at}{key} = {x!r}: {what} is not a setting value (a number, a string, true or false)")
            if isinstance(x, str) and len(x) > 4096:
                raise SpecError(f"{at}{key}: a string of {len(x)} characters; at most 4096")
            try:
                out.append(task.check_value(key, x, p.parent))
            except SettingError as exc:
                raise SpecError(f"{at}{key} = {x!r}: {exc}") from None
        if len({json.dumps(x) for x in out}) != len(out):
            raise SpecError(f"{at}{key}: a value repeats (trials would be run twice)")
        return out

    base_axes = {k: values("base", 0, "[base]", k, v) for k, v in _flatten(base).items()}
    trials: list[Trial] = []
    # (grid number, settings, key -> (section, index, label) it came from)
    points: list[tuple[int, dict, dict[str, tuple[str, int, str]]]] = []
    for gi, (section, index, label, grid) in enumerate(grids):
        axes = dict(base_axes)
        origin = {k: ("base", 0, "[base]") for k in base_axes}
        for k, v in _flatten(grid).items():
            axes[k] = values(section, index, label, k, v)
            origin[k] = (section, index, label)
        n = 1
        for vs in axes.values():
            n *= len(vs)
        if len(points) + n > MAX_TRIALS:
            raise SpecError(f"{p}: {label} brings the sweep to {len(points) + n} trials; at most {MAX_TRIALS}")
        keys = sorted(axes)
        for combo in itertools.product(*(axes[k] for k in keys)):
            points.append((gi, dict(zip(keys, combo)), origin))
    seen: dict[str, int] = {}
    for gi, s, _ in points:
        key = json.dumps(s, sort_keys=True)
        if key in seen:
            raise SpecError(f"{p}: {grids[gi][2]} and {grids[seen[key]][2]} both hold the trial {s}; each trial once")
        seen[key] = gi
    keys_all = sorted({k for _, s, _ in points for k in s})
    varying = [k for k in keys_all if len({json.dumps(s.get(k)) for _, s, _ in points}) > 1]
    for gi, s, origin in points:
        try:
            task.check_trial(s)
            cpus = task.cpus(s)
        except SettingError as exc:
            k = exc.key
            if k is None:  # a file the trial names (config, robot, tool) that cannot be used: its line
                k = next((c for c in ("config", "robot", "tool") if c in s and str(s[c]) in str(exc)), None)
            loc = where(k, *origin[k]) if k in origin else f"{p}: {grids[gi][2]}: "
            raise SpecError(f"{loc}{k + ': ' if k else ''}{exc} (trial {s})") from None
        tid = _trial_id(task.name, s, varying)
        trials.append(Trial(tid, task.name, s, gi, cpus))
    return Spec(p, task, trials, varying, text)
