"""Robot parameters the mock needs, read from the robot TOML (config/wam7.toml).

Only the tables the pucks and the safety board use: [dh], [home] and [can]
(counts per revolution, puck current units per N·m, motor-from-joint matrix).
"""

from __future__ import annotations

import tomllib
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .safety import Kinematics


@dataclass(frozen=True)
class RobotConfig:
    path: str
    cts: tuple[int, ...]
    ipnm: tuple[float, ...]
    j2mp: np.ndarray            # motor angle = j2mp @ joint angle
    m2jp: np.ndarray            # inverse
    home: tuple[float, ...]
    dh_alpha: tuple[float, ...]
    dh_a: tuple[float, ...]
    dh_d: tuple[float, ...]
    dh_theta: tuple[float, ...]

    @classmethod
    def load(cls, path: str | Path) -> "RobotConfig":
        with open(path, "rb") as f:
            doc = tomllib.load(f)
        can, dh = doc["can"], doc["dh"]
        j2mp = np.array(can["j2mp"], dtype=float)
        if j2mp.shape != (7, 7) or len(can["cts"]) != 7 or len(can["ipnm"]) != 7:
            raise ValueError(f"{path}: [can] needs cts[7], ipnm[7], j2mp[7][7]")
        return cls(path=str(path), cts=tuple(int(c) for c in can["cts"]),
                   ipnm=tuple(float(v) for v in can["ipnm"]), j2mp=j2mp, m2jp=np.linalg.inv(j2mp),
                   home=tuple(float(v) for v in doc["home"]["q"]),
                   dh_alpha=tuple(dh["alpha"]), dh_a=tuple(dh["a"]), dh_d=tuple(dh["d"]),
                   dh_theta=tuple(dh.get("theta", [0.0] * 7)))

    def kinematics(self) -> Kinematics:
        return Kinematics(m2jp=self.m2jp.tolist(), cts=list(self.cts), dh_alpha=list(self.dh_alpha),
                          dh_a=list(self.dh_a), dh_d=list(self.dh_d), dh_theta=list(self.dh_theta))

    def motor_angles(self, q) -> np.ndarray:
        return self.j2mp @ np.asarray(q, dtype=float)

    def joint_torques(self, currents) -> np.ndarray:
        """Puck currents (units) -> joint torques (N·m): tau = j2mp^T (current / IPNM)."""
        tau_motor = np.asarray(currents, dtype=float) / np.asarray(self.ipnm)
        return self.j2mp.T @ tau_motor

    def currents(self, tau) -> np.ndarray:
        """Joint torques (N·m) -> puck currents (units, unsaturated): IPNM * m2jp^T tau."""
        return np.asarray(self.ipnm) * (self.m2jp.T @ np.asarray(tau, dtype=float))

    def joints_from_counts(self, counts) -> np.ndarray:
        motor = 2.0 * np.pi * np.asarray(counts, dtype=float) / np.asarray(self.cts)
        return self.m2jp @ motor
