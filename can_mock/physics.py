"""Plants for the mock arm: the project's ODE simulator through ctypes, or a static one.

``SimPlant`` binds libwamsim.so (sim/world/sim.h): sim_create_from_files,
sim_reset, sim_step, sim_get_state, sim_get_shuttle, sim_time, sim_outcome, sim_destroy. The mock
calls ``step`` once per control cycle, so a hardware-in-loop run advances the
same physics, one period per cycle, that the sim backend would.

``StaticPlant`` holds a pose and ignores torques: for protocol tests that need
no physics (and for a host without libwamsim.so).
"""

from __future__ import annotations

import ctypes
from dataclasses import dataclass
from typing import Protocol, Sequence

import numpy as np

from wampaths import load_libwamsim

DOF = 7


class Plant(Protocol):
    def reset(self, q: Sequence[float], noise_seed: int = 0) -> None: ...
    def step(self, tau: Sequence[float]) -> bool: ...
    def state(self) -> tuple[np.ndarray, np.ndarray]: ...
    def time(self) -> float: ...
    def outcome(self) -> "Outcome | None": ...
    def shuttle(self) -> tuple[int, np.ndarray, np.ndarray]: ...


@dataclass
class Outcome:
    done: bool
    hit: bool
    cleared_net: bool
    landed_in: bool
    returned: bool
    landing_x: float
    landing_y: float
    net_clearance: float
    min_racket_distance: float
    hit_time: float
    reward: float
    impact_speed: float = 0.0


class _COutcome(ctypes.Structure):
    _fields_ = [("done", ctypes.c_int), ("hit", ctypes.c_int), ("cleared_net", ctypes.c_int),
                ("landed_in", ctypes.c_int), ("returned", ctypes.c_int),
                ("landing_x", ctypes.c_double), ("landing_y", ctypes.c_double),
                ("net_clearance", ctypes.c_double), ("min_racket_distance", ctypes.c_double),
                ("hit_time", ctypes.c_double), ("reward", ctypes.c_double),
                ("impact_speed", ctypes.c_double)]


_Vec = ctypes.c_double * DOF
_Vec3 = ctypes.c_double * 3


def check_layout(lib: ctypes.CDLL, cls: type[ctypes.Structure], c_name: str) -> None:
    """Fail loudly if the ctypes copy `cls` of the C struct `c_name` does not match the
    library's own layout (sim/world/abi.h): size and every field's offset."""
    lib.wamsim_sizeof.restype = ctypes.c_size_t
    lib.wamsim_sizeof.argtypes = [ctypes.c_char_p]
    lib.wamsim_offsetof.restype = ctypes.c_long
    lib.wamsim_offsetof.argtypes = [ctypes.c_char_p, ctypes.c_char_p]
    where = f"{lib._name}: {c_name}"
    size = lib.wamsim_sizeof(c_name.encode())
    if size == 0:
        raise RuntimeError(f"{where}: the library does not describe this struct (sim/world/abi.c)")
    if size != ctypes.sizeof(cls):
        raise RuntimeError(f"{where} is {size} bytes, its ctypes copy {cls.__name__} {ctypes.sizeof(cls)}: "
                           "the copy in can_mock/physics.py no longer matches sim/world/sim.h (or rebuild: make build)")
    for name, *_ in cls._fields_:
        off = lib.wamsim_offsetof(c_name.encode(), name.encode())
        if off != getattr(cls, name).offset:
            have = "no such field" if off < 0 else f"offset {off}"
            raise RuntimeError(f"{where}.{name}: {have} in C, offset {getattr(cls, name).offset} in its ctypes copy "
                               f"{cls.__name__}: the copy in can_mock/physics.py no longer matches sim/world/sim.h")




class SimPlant:
    """ODE arm (+ racket, serve and shuttle when a task is given) via libwamsim.so."""

    def __init__(self, robot: str, tool: str | None, task: str | None, dt: float,
                 library: str | None = None) -> None:
        lib = load_libwamsim(library)  # None: $WAM_SIM_LIB, else the checkout's (wampaths)
        lib.sim_create_from_files.restype = ctypes.c_void_p
        lib.sim_create_from_files.argtypes = [ctypes.c_char_p, ctypes.c_char_p, ctypes.c_char_p,
                                              ctypes.c_double, ctypes.c_char_p, ctypes.c_size_t]
        lib.sim_destroy.argtypes = [ctypes.c_void_p]
        lib.sim_reset.argtypes = [ctypes.c_void_p, _Vec, ctypes.c_uint64]
        lib.sim_reset.restype = ctypes.c_int
        lib.sim_step.argtypes = [ctypes.c_void_p, _Vec]
        lib.sim_step.restype = ctypes.c_int
        lib.sim_get_state.argtypes = [ctypes.c_void_p, _Vec, _Vec]
        lib.sim_get_shuttle.argtypes = [ctypes.c_void_p, _Vec3, _Vec3]
        lib.sim_get_shuttle.restype = ctypes.c_int
        lib.sim_time.argtypes = [ctypes.c_void_p]
        lib.sim_time.restype = ctypes.c_double
        lib.sim_outcome.argtypes = [ctypes.c_void_p, ctypes.POINTER(_COutcome)]
        check_layout(lib, _COutcome, "sim_outcome_t")
        self._lib = lib
        err = ctypes.create_string_buffer(512)
        enc = lambda s: s.encode() if s else None  # noqa: E731
        self._w = lib.sim_create_from_files(enc(robot), enc(tool), enc(task), dt, err, len(err))
        if not self._w:
            raise RuntimeError(f"sim_create_from_files: {err.value.decode(errors='replace')}")
        self.dt = dt
        self.has_task = bool(task)

    def close(self) -> None:
        if self._w:
            self._lib.sim_destroy(self._w)
            self._w = None

    def __del__(self) -> None:
        try:
            self.close()
        except Exception:
            pass

    def reset(self, q: Sequence[float], noise_seed: int = 0) -> None:
        if self._lib.sim_reset(self._w, _Vec(*q), ctypes.c_uint64(noise_seed & (2**64 - 1))) != 0:
            raise RuntimeError("sim_reset failed")

    def step(self, tau: Sequence[float]) -> bool:
        return self._lib.sim_step(self._w, _Vec(*[float(t) for t in tau])) == 0

    def state(self) -> tuple[np.ndarray, np.ndarray]:
        q, qd = _Vec(), _Vec()
        self._lib.sim_get_state(self._w, q, qd)
        return np.array(q[:]), np.array(qd[:])

    def time(self) -> float:
        return float(self._lib.sim_time(self._w))

    def shuttle(self) -> tuple[int, np.ndarray, np.ndarray]:
        """(phase, position m, velocity m/s), court frame: phase 0 before launch, 1 in
        flight, 2 landed (sim/world/sim.h sim_get_shuttle)."""
        p, v = _Vec3(), _Vec3()
        phase = self._lib.sim_get_shuttle(self._w, p, v)
        return int(phase), np.array(p[:]), np.array(v[:])

    def outcome(self) -> Outcome | None:
        if not self.has_task:
            return None
        o = _COutcome()
        self._lib.sim_outcome(self._w, ctypes.byref(o))
        return Outcome(done=bool(o.done), hit=bool(o.hit), cleared_net=bool(o.cleared_net),
                       landed_in=bool(o.landed_in), returned=bool(o.returned),
                       landing_x=o.landing_x, landing_y=o.landing_y, net_clearance=o.net_clearance,
                       min_racket_distance=o.min_racket_distance, hit_time=o.hit_time,
                       reward=o.reward, impact_speed=o.impact_speed)


class StaticPlant:
    """Holds its pose whatever torque it gets; time still advances by dt per step."""

    def __init__(self, q: Sequence[float], dt: float = 0.002) -> None:
        self.q = np.array(q, dtype=float)
        self.dt = dt
        self.t = 0.0
        self.last_tau = np.zeros(DOF)

    def reset(self, q: Sequence[float], noise_seed: int = 0) -> None:
        self.q = np.array(q, dtype=float)
        self.t = 0.0

    def step(self, tau: Sequence[float]) -> bool:
        self.last_tau = np.array(tau, dtype=float)
        self.t += self.dt
        return True

    def state(self) -> tuple[np.ndarray, np.ndarray]:
        return self.q.copy(), np.zeros(DOF)

    def time(self) -> float:
        return self.t

    def shuttle(self) -> tuple[int, np.ndarray, np.ndarray]:
        return 0, np.zeros(3), np.zeros(3)

    def outcome(self) -> Outcome | None:
        return None
