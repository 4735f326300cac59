"""The WAM badminton task on the learner side: configs, arm + racket kinematics, the
serve's drag flight, the demonstration strike, and the θ ↔ policy_sample mapping.

The learner never simulates a rollout (the controller's simulator does); the models
here (numpy kinematics and impact, and the simulator's own C flight, sim/flight.c via
learner/wam/flight.py) exist to design the demonstration the way a person would (aim the
racket face at where the shuttle should arrive, swing through it towards the opponent's
court) and to check samples against the joint limits before they are sent.
"""

from __future__ import annotations

import tomllib
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from scipy.optimize import least_squares

from learner import dmp as dmpmod
from learner.resources import config_file
from learner.wam import flight

__all__ = [
    "TASK_FILES",
    "Robot",
    "Racket",
    "TaskConfig",
    "load_task",
    "Strike",
    "ThetaMap",
    "serve_velocity",
    "fly",
    "flight_until",
    "impact",
    "landing",
    "Demo",
    "design_demo",
]

# --task names -> task config (packaged default config, relative to config/).
TASK_FILES = {"wam-badminton": "tasks/wam_badminton.toml"}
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
        t = tomllib.loads(Path(path).read_text())["tool"]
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
        r = tomllib.loads(Path(robot_path).read_text())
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


@dataclass
class TaskConfig:
    """The task file's tables plus the robot it runs on."""

    path: Path
    raw: dict
    robot: Robot
    dmp: dmpmod.DMPConstants
    robot_path: Path
    tool_path: Path

    @property
    def serve(self) -> dict:
        return self.raw["serve"]

    @property
    def court(self) -> dict:
        return self.raw["court"]

    @property
    def shuttle(self) -> dict:
        return self.raw["shuttle"]

    def table(self, name: str) -> dict:
        return self.raw.get(name, {})

    @property
    def control_dt(self) -> float:
        return 1.0 / float(self.table("train").get("rate_hz", 500.0))


def load_task(path: str | Path, robot_path: str | Path | None = None, tool_path: str | Path | None = None) -> TaskConfig:
    """Read a task file; robot and tool files default to the packaged config/wam7.toml and
    config/racket.toml."""
    path = Path(path)
    raw = tomllib.loads(path.read_text())
    robot_path = Path(robot_path) if robot_path else config_file("wam7.toml")
    tool_path = Path(tool_path) if tool_path else config_file("racket.toml")
    robot = Robot.from_files(robot_path, tool_path)
    return TaskConfig(path, raw, robot, dmpmod.DMPConstants.from_table(raw["dmp"]), robot_path, tool_path)


# ---- shuttle flight -----------------------------------------------------------------


def serve_velocity(serve: dict, d_speed: float = 0.0, d_elev: float = 0.0, d_azim: float = 0.0) -> np.ndarray:
    """Launch velocity of the serve machine (optionally with launch errors added)."""
    s = float(serve["speed"]) + d_speed
    el = float(serve["elevation"]) + d_elev
    az = float(serve["azimuth"]) + d_azim
    return s * np.array([np.cos(el) * np.cos(az), np.cos(el) * np.sin(az), np.sin(el)])


def fly(
    p0: np.ndarray,
    v0: np.ndarray,
    duration: float,
    aero_length: float,
    gravity: float,
    dt: float = 5e-4,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """RK4 drag flight dv/dt = g − |v| v / ℒ (Cohen et al. 2015) of one or a batch (..., 3)
    of shuttles; returns t (T,), p, v (T, ..., 3). The simulator's C model (sim/shuttle.c,
    through libwamsim.so), so the design and the rollouts share one flight."""
    return flight.fly(p0, v0, duration, aero_length, gravity, dt)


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


# ---- θ ↔ strike -------------------------------------------------------------------------


@dataclass
class Strike:
    """One strike DMP as the policy_sample message carries it (docs/dmp.md)."""

    q_start: np.ndarray
    q_hit: np.ndarray
    qd_hit: np.ndarray
    t_hit: float
    t_end: float
    weights: np.ndarray  # (7, n_basis), rad

    def to_message(self, **ids) -> "object":
        """A wamlcm.policy_sample_t; ids: session, iteration, sample_index, sample_id,
        attempt, noise_seed, utime."""
        import wamlcm

        m = wamlcm.policy_sample_t()
        m.utime = int(ids.get("utime", 0))
        m.session = str(ids.get("session", ""))
        m.iteration = int(ids.get("iteration", 0))
        m.sample_index = int(ids.get("sample_index", 0))
        m.sample_id = int(ids.get("sample_id", 0))
        m.attempt = int(ids.get("attempt", 0))
        m.noise_seed = int(ids.get("noise_seed", 0))
        m.q_start = [float(v) for v in self.q_start]
        m.q_hit = [float(v) for v in self.q_hit]
        m.qd_hit = [float(v) for v in self.qd_hit]
        m.t_hit = float(self.t_hit)
        m.t_end = float(self.t_end)
        m.n_basis = int(self.weights.shape[1])
        m.n_weights = int(self.weights.size)
        m.weights = [float(v) for v in self.weights.reshape(-1)]
        return m

    @classmethod
    def from_message(cls, m) -> "Strike":
        w = np.asarray(m.weights, float).reshape(DOF, int(m.n_basis))
        return cls(np.asarray(m.q_start, float), np.asarray(m.q_hit, float), np.asarray(m.qd_hit, float), float(m.t_hit), float(m.t_end), w)

    def trajectory(self, dt: float, c: dmpmod.DMPConstants) -> dmpmod.DMPTrajectory:
        return dmpmod.rollout_strike(self.q_start, self.q_hit, self.qd_hit, self.t_hit, self.t_end, self.weights, dt, c)


@dataclass
class ThetaMap:
    """θ = [w (7 × n_basis, joint-major, rad), Δq_hit (7, rad), Δt_hit (1, s)].

    q_hit = q_hit,demo + Δq_hit, t_hit = t_hit,demo + Δt_hit, t_end = t_hit + the demo's
    follow-through time; q_start and ġ = qd_hit come from the demonstration.
    """

    demo: Strike
    n_basis: int
    follow_time: float = field(init=False)

    def __post_init__(self) -> None:
        self.follow_time = self.demo.t_end - self.demo.t_hit

    @property
    def dim(self) -> int:
        return DOF * self.n_basis + DOF + 1

    @property
    def slices(self) -> dict[str, slice]:
        nw = DOF * self.n_basis
        return {"weights": slice(0, nw), "dq_hit": slice(nw, nw + DOF), "dt_hit": slice(nw + DOF, nw + DOF + 1)}

    def theta0(self) -> np.ndarray:
        """θ of the demonstration itself (its weights, no offsets)."""
        return np.concatenate([self.demo.weights.reshape(-1), np.zeros(DOF + 1)])

    def std(self, std_weights: float, std_q_hit: float | list[float], std_t_hit: float) -> np.ndarray:
        """Per-coordinate exploration standard deviation of θ."""
        s = self.slices
        out = np.empty(self.dim)
        out[s["weights"]] = std_weights
        out[s["dq_hit"]] = np.broadcast_to(np.asarray(std_q_hit, float), (DOF,))
        out[s["dt_hit"]] = std_t_hit
        return out

    def strike(self, theta: np.ndarray) -> Strike:
        theta = np.asarray(theta, float)
        if theta.shape != (self.dim,):
            raise ValueError(f"θ must have shape ({self.dim},), got {theta.shape}")
        s = self.slices
        t_hit = self.demo.t_hit + float(theta[s["dt_hit"]][0])
        return Strike(
            self.demo.q_start.copy(),
            self.demo.q_hit + theta[s["dq_hit"]],
            self.demo.qd_hit.copy(),
            t_hit,
            t_hit + self.follow_time,
            theta[s["weights"]].reshape(DOF, self.n_basis).copy(),
        )

    def theta(self, strike: Strike) -> np.ndarray:
        """Inverse of `strike` (for samples that share the demo's q_start, ġ, follow-through)."""
        return np.concatenate(
            [strike.weights.reshape(-1), strike.q_hit - self.demo.q_hit, [strike.t_hit - self.demo.t_hit]]
        )


# ---- demonstration ---------------------------------------------------------------------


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
    return fly(
        np.asarray(serve["position"], float),
        serve_velocity(serve),
        float(task.raw["rollout"]["max_time"]),
        float(sh["aero_length"]),
        float(sh["gravity"]),
    )


def _aim_racket(v_in: np.ndarray, v_out: np.ndarray, racket: Racket) -> tuple[np.ndarray, np.ndarray]:
    """Face normal n and racket velocity s·n (moving along its normal) that turn v_in into v_out."""

    def resid(x: np.ndarray) -> np.ndarray:
        el, az, s = x
        n = np.array([np.cos(el) * np.cos(az), np.cos(el) * np.sin(az), np.sin(el)])
        return impact(v_in, s * n, n, racket.restitution, racket.tangential_keep) - v_out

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
        return float(landing(p, v, court, sh)["landing"][0])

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
    t_arr, p_arr, v_arr = flight_until(t, P, V, 0, float(d["hit_x"]))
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
    out = impact(V[k], v_hit, n_hit, robot.racket.restitution, robot.racket.tangential_keep)
    pred = landing(c_hit, out, task.court, task.shuttle)
    pred["distance_to_shuttle_at_t_hit"] = miss
    return Demo(strike, c_hit, n, v_r, p_arr, launch + t_arr, pred, dmpmod.DMPTrajectory(tt, y, yd, ydd))
