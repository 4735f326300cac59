"""WAM arm and racket kinematics on the learner side: standard-DH forward kinematics,
the string-bed pose and its Jacobian, with the limits and home pose of config/wam7.toml
and the racket of config/racket.toml. Used to design the demonstration and to check
samples against the joint limits before they are sent.

The numpy FK (vectorised, called thousands of times by the design's IK) is a copy of the
simulator's (sim/arm/arm.c arm_fk); `c_frames` runs the C one through libwamsim.so, and
tests/learner/test_kinematics_c.py pins the two together over random configurations."""

from __future__ import annotations

import ctypes
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

import numpy as np

from learner.files import read_toml
from wampaths import load_libwamsim

__all__ = ["DOF", "Robot", "Racket", "c_frames"]

DOF = 7


def _dh(q: np.ndarray, theta: np.ndarray, d: np.ndarray, a: np.ndarray, alpha: np.ndarray) -> np.ndarray:
    """Standard DH link transforms T_i = Rz(q_i + θ_i) Tz(d_i) Tx(a_i) Rx(α_i), (..., 7, 4, 4)."""
    th = q + theta
    ct, st = np.cos(th), np.sin(th)
    ca, sa = np.cos(alpha), np.sin(alpha)
    T = np.zeros(q.shape + (4, 4))
    T[..., 0, 0], T[..., 0, 1], T[..., 0, 2], T[..., 0, 3] = ct, -st * ca, st * sa, a * ct
    T[..., 1, 0], T[..., 1, 1], T[..., 1, 2], T[..., 1, 3] = st, ct * ca, -ct * sa, a * st
    T[..., 2, 1], T[..., 2, 2], T[..., 2, 3] = sa, ca, d
    T[..., 3, 3] = 1.0
    return T



@dataclass
class Racket:
    """The tool's string bed in flange frame 7 and its impact parameters."""

    head_center: np.ndarray
    head_normal: np.ndarray
    head_radius: float
    restitution: float
    tangential_keep: float

    @classmethod
    def from_file(cls, path: Path) -> "Racket":
        t = read_toml(path, "tool config")[0]["tool"]  # bounded, regular files only (learner.files)
        n = np.asarray(t["head_normal"], float)
        return cls(
            np.asarray(t["head_center"], float),
            n / np.linalg.norm(n),
            float(t["head_radius"]),
            float(t["restitution"]),
            float(t["tangential_keep"]),
        )


@dataclass
class Robot:
    """WAM kinematics (standard DH) and limits from config/wam7.toml, with the racket."""

    base: np.ndarray  # 4x4 base pose in the court frame
    dh_alpha: np.ndarray
    dh_a: np.ndarray
    dh_d: np.ndarray
    dh_theta: np.ndarray
    soft_min: np.ndarray
    soft_max: np.ndarray
    vel_max: np.ndarray
    home: np.ndarray
    racket: Racket

    @classmethod
    def from_files(cls, robot_path: Path, tool_path: Path) -> "Robot":
        r = read_toml(robot_path, "robot config")[0]
        yaw = float(r["robot"]["base_yaw"])
        base = np.eye(4)
        base[:3, :3] = [[np.cos(yaw), -np.sin(yaw), 0], [np.sin(yaw), np.cos(yaw), 0], [0, 0, 1]]
        base[:3, 3] = r["robot"]["base_position"]
        dh, lim = r["dh"], r["limits"]
        return cls(
            base,
            np.asarray(dh["alpha"], float),
            np.asarray(dh["a"], float),
            np.asarray(dh["d"], float),
            np.asarray(dh["theta"], float),
            np.asarray(lim["soft_position_min"], float),
            np.asarray(lim["soft_position_max"], float),
            np.asarray(lim["velocity_max"], float),
            np.asarray(r["home"]["q"], float),
            Racket.from_file(tool_path),
        )

    def frames(self, q: np.ndarray) -> np.ndarray:
        """World poses of the base and frames 1..7, shape (..., 8, 4, 4)."""
        q = np.asarray(q, float)
        A = _dh(q, self.dh_theta, self.dh_d, self.dh_a, self.dh_alpha)
        out = np.empty(q.shape[:-1] + (8, 4, 4))
        T = np.broadcast_to(self.base, q.shape[:-1] + (4, 4)).copy()
        out[..., 0, :, :] = T
        for i in range(DOF):
            T = T @ A[..., i, :, :]
            out[..., i + 1, :, :] = T
        return out

    def racket_pose(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """String-bed centre (..., 3) and unit face normal (..., 3) in the court frame."""
        T7 = self.frames(q)[..., 7, :, :]
        R, p = T7[..., :3, :3], T7[..., :3, 3]
        return p + R @ self.racket.head_center, R @ self.racket.head_normal

    def racket_jacobian(self, q: np.ndarray) -> np.ndarray:
        """Geometric Jacobian (6, 7) of the string-bed centre: linear rows, then angular."""
        F = self.frames(np.asarray(q, float))
        c, _ = self.racket_pose(q)
        J = np.zeros((6, DOF))
        for i in range(DOF):
            z, p = F[i, :3, 2], F[i, :3, 3]
            J[:3, i] = np.cross(z, c - p)
            J[3:, i] = z
        return J


_dp = np.ctypeslib.ndpointer(dtype=np.float64, flags="C_CONTIGUOUS")


@lru_cache(maxsize=1)
def _lib() -> ctypes.CDLL:
    lib = load_libwamsim()
    f = lib.wamsim_robot_fk
    f.restype = ctypes.c_int
    f.argtypes = [ctypes.c_char_p, ctypes.c_size_t, _dp, _dp, ctypes.c_char_p, ctypes.c_size_t]
    return lib


def c_frames(robot_path: str | Path, q: np.ndarray) -> np.ndarray:
    """The simulator's FK (sim/arm/kinematics.h wamsim_robot_fk: the C reader of the robot
    file, then arm_fk): world poses of the base and frames 1..7, shape (..., 8, 4, 4)."""
    q = np.asarray(q, float)
    if q.shape[-1:] != (DOF,):
        raise ValueError(f"joint configurations must end in {DOF} angles, got shape {q.shape}")
    flat = np.ascontiguousarray(q.reshape(-1, DOF))
    out = np.empty((flat.shape[0], DOF + 1, 4, 4))
    err = ctypes.create_string_buffer(256)
    if _lib().wamsim_robot_fk(str(robot_path).encode(), flat.shape[0], flat, out, err, len(err)) != 0:
        raise ValueError(err.value.decode(errors="replace"))
    return out.reshape(q.shape[:-1] + (DOF + 1, 4, 4))
