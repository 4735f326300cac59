"""The shuttle's drag flight from the simulator's own C model (sim/flight.h, sim/shuttle.c
in libwamsim.so), so the learner's design computations and the simulated rollouts use
one flight model. Loaded once, on first use."""

from __future__ import annotations

import ctypes
from functools import lru_cache

import numpy as np

from learner.resources import sim_library

__all__ = ["fly"]

_dp = np.ctypeslib.ndpointer(dtype=np.float64, flags="C_CONTIGUOUS")


@lru_cache(maxsize=1)
def _lib() -> ctypes.CDLL:
    lib = ctypes.CDLL(str(sim_library()))
    f = lib.shuttle_fly
    f.restype = ctypes.c_int
    f.argtypes = [ctypes.c_double, ctypes.c_double, ctypes.c_size_t, _dp, _dp, ctypes.c_double,
                  ctypes.c_size_t, _dp, _dp]
    return lib


def fly(p0: np.ndarray, v0: np.ndarray, duration: float, aero_length: float, gravity: float,
        dt: float = 5e-4) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """RK4 drag flight of one or a batch (..., 3) of shuttles for ceil(duration/dt) steps;
    returns t (T,), p, v (T, ..., 3)."""
    p0, v0 = np.asarray(p0, float), np.asarray(v0, float)
    shape = np.broadcast_shapes(p0.shape, v0.shape)
    p = np.ascontiguousarray(np.broadcast_to(p0, shape))
    v = np.ascontiguousarray(np.broadcast_to(v0, shape))
    if p.shape[-1:] != (3,):
        raise ValueError(f"shuttle positions and velocities must end in 3 coordinates, got {p.shape}")
    n = int(np.ceil(duration / dt))
    P = np.empty((n + 1,) + p.shape)
    V = np.empty_like(P)
    if _lib().shuttle_fly(float(gravity), float(aero_length), p.size // 3, p, v, float(dt), n, P, V) != 0:
        raise ValueError(f"shuttle_fly rejected the flight (gravity {gravity}, aero_length {aero_length}, "
                         f"dt {dt}, or a non-finite start state)")
    return np.arange(n + 1) * dt, P, V
