"""Where the project's Python programs find their defaults: configs, the simulator
library, the controller.

The default configs are package data, the package `wampaths.config_data` (the directory
config/ of the repository, mapped by pyproject.toml), read with importlib.resources, so
an editable install, a wheel and `make install` find the same files wherever they are.
"""

from __future__ import annotations

import os
import shutil
from importlib.resources import files
from pathlib import Path

__all__ = ["config_dir", "config_file", "source_root", "sim_library", "rt_ctrl_binary"]


def config_dir() -> Path:
    """The directory of the packaged default configs (a real directory: the package is
    installed unzipped)."""
    return Path(str(files("wampaths.config_data")))


def config_file(name: str) -> Path:
    """A default config by its name relative to config/, e.g. 'tasks/wam_badminton.toml'."""
    p = config_dir() / name
    if not p.is_file():
        raise FileNotFoundError(f"default config {name!r} is not in the package wampaths.config_data ({p})")
    return p


def source_root() -> Path | None:
    """The repository checkout this package runs from (editable install), else None."""
    root = Path(__file__).resolve().parents[1]
    return root if (root / "pyproject.toml").is_file() and (root / "sim").is_dir() else None


def _first(candidates: list[tuple[str, Path | None]], what: str, hint: str) -> Path:
    for _, p in candidates:
        if p is not None and p.is_file():
            return p
    tried = "; ".join(f"{how}: {p}" for how, p in candidates if p is not None) or "nothing"
    raise FileNotFoundError(f"{what} not found (tried {tried}); {hint}")


def sim_library() -> Path:
    """libwamsim.so: $WAM_SIM_LIB, else build/libwamsim.so of the checkout, else the
    installed one (`make install` sets $WAM_SIM_LIB in its `learner` launcher)."""
    env = os.environ.get("WAM_SIM_LIB")
    if env:
        return _first([("$WAM_SIM_LIB", Path(env))], "libwamsim.so", "check $WAM_SIM_LIB")
    root = source_root()
    return _first([("checkout", root / "build" / "libwamsim.so" if root else None)],
                  "libwamsim.so", "run `make` in the checkout, or set $WAM_SIM_LIB")


def rt_ctrl_binary() -> str:
    """The controller to start: $WAM_RT_CTRL, else build/rt_ctrl of the checkout, else
    `rt_ctrl` on PATH, else 'build/rt_ctrl' (the worker start-up then names it as missing)."""
    env = os.environ.get("WAM_RT_CTRL")
    if env:
        return env
    root = source_root()
    if root is not None and (root / "build" / "rt_ctrl").is_file():
        return str(root / "build" / "rt_ctrl")
    return shutil.which("rt_ctrl") or "build/rt_ctrl"
