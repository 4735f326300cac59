"""The one ctypes loader of libwamsim.so (the C simulator: flight, FK, the ODE arm).

Every Python user (learner.wam.strike.flight, learner.wam.strike.kinematics, can_mock.physics) loads the
library here and declares the argument types of the functions it calls on the handle.
"""

from __future__ import annotations

import ctypes
from functools import lru_cache
from pathlib import Path

from wampaths.locate import sim_library

__all__ = ["load_libwamsim"]


@lru_cache(maxsize=4)
def _load(path: str) -> ctypes.CDLL:
    return ctypes.CDLL(path)


def load_libwamsim(path: str | Path | None = None) -> ctypes.CDLL:
    """libwamsim.so at `path`, else where `sim_library()` finds it; loaded once per path."""
    return _load(str(path) if path is not None else str(sim_library()))
