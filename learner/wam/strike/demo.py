"""The demonstration strike, designed the way a person would: aim the racket face at
where the shuttle should arrive and swing through it towards the opponent's court.

The learner never simulates a rollout (the controller's simulator does); the models used
here (numpy kinematics, the impact model, and the simulator's own C flight through
learner/wam/strike/flight.py) serve only this design.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.optimize import least_squares

from learner import dmp as dmpmod
from learner.wam.strike import flight
from learner.wam.strike.kinematics import DOF, Racket, Robot
from learner.wam.strike.strike import Strike
from learner.wam.strike.task_config import TaskConfig

__all__ = ["Demo", "design_demo"]


@dataclass
class Demo:
    """The demonstration strike and how it was designed (for the run store and docs)."""

    strike: Strike
    hit_point: np.ndarray  # where the racket centre is at t_hit (court frame)
    face_normal: np.ndarray  # desired face normal at the hit
    racket_velocity: np.ndarray  # desired string-bed velocity at the hit
    nominal_arrival: np.ndarray  # the nominal serve's point at the hit plane
    nominal_arrival_time: float
    predicted: dict  # numpy-model outcome of the demo's hit on the nominal serve
    trajectory: dmpmod.DMPTrajectory  # demonstrated joint trajectory on [0, t_hit]

    def summary(self) -> dict:
        return {
            "q_start": self.strike.q_start.tolist(),
            "q_hit": self.strike.q_hit.tolist(),
            "qd_hit": self.strike.qd_hit.tolist(),
            "t_hit": self.strike.t_hit,
            "t_end": self.strike.t_end,
            "hit_point": self.hit_point.tolist(),
            "face_normal": self.face_normal.tolist(),
            "racket_velocity": self.racket_velocity.tolist(),
            "nominal_arrival": self.nominal_arrival.tolist(),
            "nominal_arrival_time": self.nominal_arrival_time,
            "predicted": {k: (v.tolist() if isinstance(v, np.ndarray) else v) for k, v in self.predicted.items()},
        }


def _nominal_flight(task: TaskConfig) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    serve, sh = task.serve, task.shuttle
    return flight.fly(
        np.asarray(serve["position"], float),
        flight.serve_velocity(serve),
        float(task.raw["rollout"]["max_time"]),
        float(sh["aero_length"]),
        float(sh["gravity"]),
    )


def _aim_racket(v_in: np.ndarray, v_out: np.ndarray, racket: Racket) -> tuple[np.ndarray, np.ndarray]:
    """Face normal n and racket velocity s·n (moving along its normal) that turn v_in into v_out."""

    def resid(x: np.ndarray) -> np.ndarray:
        el, az, s = x
        n = np.array([np.cos(el) * np.cos(az), np.cos(el) * np.sin(az), np.sin(el)])
        return flight.impact(v_in, s * n, n, racket.restitution, racket.tangential_keep) - v_out

    d = v_out - v_in
    d = d / np.linalg.norm(d)
    x0 = [np.arcsin(d[2]), np.arctan2(d[1], d[0]), 3.0]
    sol = least_squares(resid, x0)
    el, az, s = sol.x
    n = np.array([np.cos(el) * np.cos(az), np.cos(el) * np.sin(az), np.sin(el)])
    return n, s * n


def _launch_for_landing(p: np.ndarray, x_des: float, elevation: float, task: TaskConfig) -> np.ndarray:
    """Outgoing shuttle velocity from p, at `elevation`, toward +x that lands at x_des."""
    court, sh = task.court, task.shuttle

    def land_x(speed: float) -> float:
        v = speed * np.array([np.cos(elevation), 0.0, np.sin(elevation)])
        return float(flight.landing(p, v, court, sh)["landing"][0])

    lo, hi = 3.0, 40.0
    for _ in range(24):  # bisection: range grows monotonically with speed
        mid = 0.5 * (lo + hi)
        if land_x(mid) < x_des:
            lo = mid
        else:
            hi = mid
    s = 0.5 * (lo + hi)
    return s * np.array([np.cos(elevation), 0.0, np.sin(elevation)])


def _ik(robot: Robot, p: np.ndarray, n: np.ndarray, q0: np.ndarray, q_pref: np.ndarray, w_pref: float) -> np.ndarray:
    """Joint pose placing the string-bed centre at p with face normal n, near q_pref."""

    def resid(q: np.ndarray, w: float) -> np.ndarray:
        c, nn = robot.racket_pose(q)
        return np.concatenate([(c - p) * 10.0, (nn - n) * 3.0, w * (q - q_pref)])

    lo, hi = robot.soft_min + 0.2, robot.soft_max - 0.2
    sol = least_squares(resid, np.clip(q0, lo, hi), bounds=(lo, hi), args=(w_pref,))
    # The posture term only picks the redundant directions: polish the pose without it.
    return least_squares(resid, sol.x, bounds=(lo, hi), args=(1e-4,)).x


def _joint_velocity(
    robot: Robot, q: np.ndarray, v: np.ndarray, t_hit: float, follow_through: float, speed_frac: float, margin: float
) -> np.ndarray:
    """Joint velocities giving string-bed velocity v with least Σ(q̇_j / q̇max_j)², each
    within speed_frac of its limit, and with room for the swing in the soft limits: a
    strike from rest at q_hit reaching q̇ at t_hit swings back by 0.197·q̇·t_hit first
    (the quintic's minimum, docs/training.md), and its follow-through ends at q + q̇ τ_f."""
    from scipy.optimize import lsq_linear

    J = robot.racket_jacobian(q)[:3]
    A = np.vstack([J * 100.0, np.diag(1.0 / robot.vel_max)])
    b = np.concatenate([v * 100.0, np.zeros(DOF)])
    below = np.maximum(q - (robot.soft_min + margin), 0.0)
    above = np.maximum(robot.soft_max - margin - q, 0.0)
    back = 0.197 * t_hit
    hi = np.minimum.reduce([speed_frac * robot.vel_max, below / back, above / follow_through])
    lo = -np.minimum.reduce([speed_frac * robot.vel_max, above / back, below / follow_through])
    return lsq_linear(A, b, bounds=(lo, hi + 1e-12)).x


def design_demo(task: TaskConfig) -> Demo:
    """Hand-designed strike from the [demo] table, fitted to strike-DMP weights.

    The design follows what a person would do: predict where the serve crosses the
    hitting plane x = hit_x (drag flight, nominal serve), choose an outgoing lob that
    lands near x_des, aim the face normal and racket speed for it (impact model), find
    a comfortable arm pose there (IK), and swing from a ready pose through it with a
    backswing. The person's guess is deliberately imperfect: aim_offset (m) and
    time_offset (s) are added to the predicted arrival, as a rough human estimate.
    """
    d = task.table("demo")
    robot = task.robot
    t, P, V = _nominal_flight(task)
    launch = float(task.serve.get("launch_time", 0.0))
    t_arr, p_arr, v_arr = flight.flight_until(t, P, V, 0, float(d["hit_x"]))
    if not np.isfinite(t_arr):
        raise ValueError(f"the nominal serve never reaches the hitting plane x = {d['hit_x']}")
    hit_point = p_arr + np.asarray(d.get("aim_offset", [0.0, 0.0, 0.0]), float)
    t_hit = launch + t_arr + float(d.get("time_offset", 0.0))

    v_out = _launch_for_landing(p_arr, float(d["x_land"]), float(d["out_elevation"]), task)
    n, v_r = _aim_racket(v_arr, v_out, robot.racket)

    q_pref = np.asarray(d["q_pref"], float)
    q_hit = _ik(robot, hit_point, n, q_pref, q_pref, float(d.get("ik_posture_weight", 0.05)))
    margin = float(d.get("limit_margin", 0.15))
    qd_hit = _joint_velocity(robot, q_hit, v_r, t_hit, task.dmp.follow_through, float(d.get("speed_fraction", 0.5)), margin)

    # Ready pose: `windup` (a fraction of q̇·t_hit) back along the swing; 0 starts at the
    # hitting pose, and the quintic then swings back before it comes through.
    q_start = np.clip(q_hit - qd_hit * t_hit * float(d["windup"]), robot.soft_min + margin, robot.soft_max - margin)

    # The demonstrated movement: the quintic from ready pose to the hit plus a smooth
    # bump over the first part (a person lifts and draws the arm first), so the fitted
    # weights are those of a real demonstration, not zero.
    c = task.dmp
    dt = task.control_dt
    tt = np.arange(int(round(t_hit / dt)) + 1) * dt
    tt[-1] = t_hit
    y, yd, ydd = dmpmod.quintic_goal(tt, q_start, q_hit, qd_hit, t_hit)
    tb = float(d["bump_time"]) * t_hit
    amp = np.asarray(d["bump"], float)
    u = np.clip(tt / tb, 0.0, 1.0)[:, None]
    on = (tt < tb)[:, None]
    y = y + amp * np.sin(np.pi * u) ** 2
    yd = yd + on * amp * (np.pi / tb) * np.sin(2 * np.pi * u)
    ydd = ydd + on * amp * 2 * (np.pi / tb) ** 2 * np.cos(2 * np.pi * u)
    weights = dmpmod.fit_strike(tt, y, yd, ydd, c)
    strike = Strike(q_start, q_hit, qd_hit, t_hit, t_hit + float(d["follow_time"]), weights)

    # What the design models predict for this demo on the nominal serve (design check).
    c_hit, n_hit = robot.racket_pose(q_hit)
    v_hit = robot.racket_jacobian(q_hit)[:3] @ qd_hit
    k = int(np.searchsorted(t, t_hit - launch))
    k = min(k, t.size - 1)
    miss = float(np.linalg.norm(P[k] - c_hit))
    out = flight.impact(V[k], v_hit, n_hit, robot.racket.restitution, robot.racket.tangential_keep)
    pred = flight.landing(c_hit, out, task.court, task.shuttle)
    pred["distance_to_shuttle_at_t_hit"] = miss
    return Demo(strike, c_hit, n, v_r, p_arr, launch + t_arr, pred, dmpmod.DMPTrajectory(tt, y, yd, ydd))
