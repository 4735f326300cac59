"""The shuttle on the learner side: the serve machine's launch velocity, the drag flight
from the simulator's own C model (sim/shuttle/flight.h, sim/shuttle/shuttle.c in libwamsim.so, loaded
once, on first use), so the learner's design computations and the simulated rollouts
use one flight model, the crossing of a plane, the racket impact and the landing."""

from __future__ import annotations

import ctypes
from functools import lru_cache

import numpy as np

from wampaths import load_libwamsim

__all__ = ["fly", "serve_velocity", "flight_until", "impact", "landing"]

_dp = np.ctypeslib.ndpointer(dtype=np.float64, flags="C_CONTIGUOUS")


@lru_cache(maxsize=1)
def _lib() -> ctypes.CDLL:
    lib = load_libwamsim()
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


def serve_velocity(serve: dict, d_speed: float = 0.0, d_elev: float = 0.0, d_azim: float = 0.0) -> np.ndarray:
    """Launch velocity of the serve machine (optionally with launch errors added)."""
    s = float(serve["speed"]) + d_speed
    el = float(serve["elevation"]) + d_elev
    az = float(serve["azimuth"]) + d_azim
    return s * np.array([np.cos(el) * np.cos(az), np.cos(el) * np.sin(az), np.sin(el)])


def flight_until(t: np.ndarray, P: np.ndarray, V: np.ndarray, coord: int, value: float) -> tuple[float, np.ndarray, np.ndarray]:
    """First time a single flight crosses P[:, coord] = value (linear interpolation)."""
    s = P[:, coord] - value
    idx = np.flatnonzero(np.sign(s[1:]) != np.sign(s[:-1]))
    if idx.size == 0:
        return float("nan"), np.full(3, np.nan), np.full(3, np.nan)
    k = idx[0]
    a = s[k] / (s[k] - s[k + 1])
    return float(t[k] + a * (t[k + 1] - t[k])), P[k] + a * (P[k + 1] - P[k]), V[k] + a * (V[k + 1] - V[k])


def impact(v_in: np.ndarray, v_racket: np.ndarray, normal: np.ndarray, restitution: float, tangential_keep: float) -> np.ndarray:
    """Shuttle velocity after a racket impact: the relative velocity's normal part is
    reversed and scaled by the restitution, its tangential part scaled by `tangential_keep`."""
    n = normal / np.linalg.norm(normal)
    rel = v_in - v_racket
    rn = rel @ n
    if rn >= 0.0:  # separating already: no impact
        return np.array(v_in, float)
    rt = rel - rn * n
    return v_racket - restitution * rn * n + tangential_keep * rt


def landing(p: np.ndarray, v: np.ndarray, court: dict, shuttle: dict, t_max: float = 3.0) -> dict:
    """Predict the outcome of a shuttle at p with velocity v heading for the opponent's side."""
    t, P, V = fly(p, v, t_max, float(shuttle["aero_length"]), float(shuttle["gravity"]), dt=2e-3)
    _, pn, _ = flight_until(t, P, V, 0, float(court["net_x"]))
    _, pl, _ = flight_until(t, P, V, 2, 0.0)
    clearance = float(pn[2] - court["net_height"]) if np.isfinite(pn[0]) else float("-inf")
    land_in = bool(
        np.isfinite(pl[0])
        and court["net_x"] < pl[0] <= court["net_x"] + court["half_length"]
        and abs(pl[1]) <= court["half_width"]
    )
    return {"net_clearance": clearance, "landing": pl, "returned": bool(clearance > 0 and land_in)}


def fly_numpy(p0: np.ndarray, v0: np.ndarray, duration: float, aero_length: float, gravity: float,
              dt: float = 5e-4) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The same RK4 flight in numpy (the learner's former flight): the reference the C
    flight is pinned to (tests/learner/test_demo_flight.py) and the baseline of
    bench/bench_startup.py. Not used by the learner."""

    def accel(v):
        a = -np.linalg.norm(v, axis=-1, keepdims=True) * v / aero_length
        a[..., 2] -= gravity
        return a

    n = int(np.ceil(duration / dt))
    p, v = np.array(p0, float), np.array(v0, float)
    P = np.empty((n + 1,) + p.shape)
    V = np.empty_like(P)
    P[0], V[0] = p, v
    for k in range(n):
        k1v = accel(v)
        k2v = accel(v + 0.5 * dt * k1v)
        k3v = accel(v + 0.5 * dt * k2v)
        k4v = accel(v + dt * k3v)
        p = p + dt / 6 * (v + 2 * (v + 0.5 * dt * k1v) + 2 * (v + 0.5 * dt * k2v) + (v + dt * k3v))
        v = v + dt / 6 * (k1v + 2 * k2v + 2 * k3v + k4v)
        P[k + 1], V[k + 1] = p, v
    return np.arange(n + 1) * dt, P, V
