"""The mock WAM: seven motor pucks, the safety board and a plant on one simulated bus.

``MockArm.handle(frame, now)`` takes one frame from the real bus and returns
every frame the mock nodes send in answer. Inside, it behaves like a shared
bus: each node's output is also offered to the other nodes (the safety board
overhears the position replies; the pucks obey the board's MODE broadcasts).

Lockstep physics: the plant advances exactly one control period per cycle.
The step is taken when the cycle's torque frames are complete (group 1 and
group 2 both seen), or, when no torque flows, right after the pucks have
answered the next GET P (so such a cycle's replies show the state one period
old; the physics never delays a reply). A cycle starts at each GET P to group 4 (or to a group the
pucks are in). Torques: puck current -> motor N·m (/IPNM) -> joint N·m (j2mp^T).
While no puck is in MODE 2 the arm is braked: it rests where it is (the real
pucks short the motor phases in MODE 0; the arm does not fall).

``RobotConfig`` holds the robot parameters the mock is built from, read from the robot
TOML (config/wam7.toml): only the tables the pucks and the safety board use, [dh], [home]
and [can] (counts per revolution, puck current units per N·m, motor-from-joint matrix).
"""

from __future__ import annotations

import tomllib
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from . import protocol as pr
from . import puck as puck_mod
from . import safety as safety_mod
from .faults import ReplyFaults, execute
from .physics import Plant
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


@dataclass
class BusStats:
    frames_in: int = 0
    frames_out: int = 0
    torque_frames: int = 0
    torque_frames_while_idle: int = 0
    steps: int = 0
    get_p: int = 0


@dataclass
class MockArm:
    robot: RobotConfig
    plant: Plant
    period: float = 0.002
    awake: bool = True
    zeroed: bool = True
    safety_mode: int = pr.SAFETY_IDLE
    heartbeat_timeout: float | None = 0.5   # s; None: the heartbeat counts cycles only (lockstep)
    heartbeat_cycles: int = 10
    pucks: list[puck_mod.PuckState] = field(init=False)
    board: safety_mod.SafetyState = field(init=False)
    faults: ReplyFaults = field(default_factory=ReplyFaults)
    stats: BusStats = field(default_factory=BusStats)
    cycle: int = 0                 # GET P requests seen
    quit: bool = False
    on_cycle: list = field(default_factory=list)   # callables(arm) run at each cycle start

    def __post_init__(self) -> None:
        self.pucks = [puck_mod.PuckState.wam(n, cts=self.robot.cts[n - 1],
                                             ipnm=int(round(self.robot.ipnm[n - 1])), awake=self.awake)
                      for n in pr.WAM_IDS]
        self.board = safety_mod.SafetyState(kin=self.robot.kinematics(), period=self.period,
                                            mode=self.safety_mode, zero=1 if self.zeroed else 0,
                                            heartbeat_timeout=self.heartbeat_timeout,
                                            heartbeat_cycles=self.heartbeat_cycles)
        self._stepped = True      # nothing to step before the first cycle
        self._braked = False
        self._deferred: list[tuple[pr.Frame, int]] = []
        self._step_pending = False
        self._torque_groups: set[int] = set()
        self._sync_encoders()
        if not self.zeroed:       # power-on counts: 0 wherever the arm is
            for p in self.pucks:
                p.count_offset = -p.raw_counts()

    # -- plant coupling ------------------------------------------------------------
    def _sync_encoders(self) -> None:
        q, _ = self.plant.state()
        for p, m in zip(self.pucks, self.robot.motor_angles(q)):
            p.motor_angle = float(m)

    def applied_torques(self) -> np.ndarray:
        return self.robot.joint_torques([p.applied_current() for p in self.pucks])

    def _step(self) -> None:
        if any(p.mode == pr.MODE_TORQUE for p in self.pucks):
            self._braked = False
            self.plant.step(self.applied_torques())
        elif not self._braked:
            # MODE 0 ties the motor phases (resistive braking): the mock holds the
            # arm where it is, at rest, until a puck takes torque again.
            q, _ = self.plant.state()
            self.plant.reset(q, 0)
            self._braked = True
        self.stats.steps += 1
        self._stepped = True
        self._sync_encoders()

    def reset_plant(self, q, noise_seed: int = 0) -> None:
        """Reset the plant at q (at rest) without moving the encoders' zero."""
        self.plant.reset(q, noise_seed)
        self._sync_encoders()

    # -- bus -------------------------------------------------------------------------
    def _nodes_take(self, frame: pr.Frame, origin: int | None, now: float | None,
                    pucks: bool = True, board: bool = True) -> list[tuple[pr.Frame, int]]:
        out: list[tuple[pr.Frame, int]] = []
        if pucks:
            for p in self.pucks:
                if p.node == origin:
                    continue
                for r in puck_mod.handle(p, frame):
                    out += [(g, p.node) for g in self.faults.filter(p.node, r, self.cycle)]
        if board and origin != pr.SAFETY_ID:
            out += [(g, pr.SAFETY_ID) for g in safety_mod.handle(self.board, frame, now)]
        return out

    def _propagate(self, first: list[tuple[pr.Frame, int]], now: float | None) -> list[pr.Frame]:
        """Offer each mock-sent frame to the other mock nodes (a shared bus)."""
        sent: list[pr.Frame] = []
        queue = list(first)
        while queue:
            frame, origin = queue.pop(0)
            sent.append(frame)
            queue += self._nodes_take(frame, origin, now)
        return sent

    def _is_cycle_start(self, ident: pr.CanIdent, data: bytes) -> bool:
        return (ident.is_group and ident.dst == pr.GRP_WAM and pr.decode_get(data) == pr.P)

    def handle(self, frame: pr.Frame, now: float | None = None) -> list[pr.Frame]:
        """One frame from the host; returns the pucks' answers at once.

        What the other nodes make of the frame and of those answers (the safety
        board's checks and replies, pucks obeying its broadcasts) is left for
        settle(), which the caller runs after sending: the position replies do
        not wait for the board's velocity computation. Order on the bus is the
        same as if everything happened here.
        """
        self.stats.frames_in += 1
        if frame.is_error:
            return []
        ident = pr.split_id(frame.can_id)
        out: list[pr.Frame] = []
        start = self._is_cycle_start(ident, frame.data)
        if start:
            if not self._stepped:
                # No torque came last cycle: step now, but after the replies have
                # gone out (settle), so the physics never delays them.
                self._step_pending = True
            self.cycle += 1
            self.stats.get_p += 1
            self._stepped = False
            self._torque_groups = set()
            for fn in self.on_cycle:
                fn(self)
            for cmd in self.faults.due(self.cycle):
                _, frames = execute(self, cmd)
                out += frames
        direct = self._nodes_take(frame, None, now, board=False)
        if start:
            direct += [(f, pr.split_id(f.can_id).src) for f in self.faults.release(self.cycle)]
        self._deferred.append((frame, -1))          # the board's view of the host frame
        self._deferred += direct
        out += [f for f, _ in direct]
        if ident.is_group and ident.dst in (pr.GRP_LOWER_WAM, pr.GRP_UPPER_WAM) and len(frame.data) == 8:
            self.stats.torque_frames += 1
            if self.board.mode != pr.SAFETY_ACTIVE:
                self.stats.torque_frames_while_idle += 1
            self._torque_groups.add(ident.dst)
            both = {pr.GRP_LOWER_WAM, pr.GRP_UPPER_WAM} <= self._torque_groups
            if both and not self._stepped and self.cycle > 0:
                self._step()
        self.stats.frames_out += len(out)
        return out

    def settle(self, now: float | None = None) -> list[pr.Frame]:
        """Let every node see what was sent since handle(); returns their further frames."""
        out: list[pr.Frame] = []
        if self._step_pending:
            self._step_pending = False
            self._step()
        while self._deferred:
            frame, origin = self._deferred.pop(0)
            if origin == -1:        # host frame: only the board has not seen it yet
                new = self._nodes_take(frame, None, now, pucks=False)
            else:
                new = self._nodes_take(frame, origin, now)
            out += [f for f, _ in new]
            self._deferred += new
        self.stats.frames_out += len(out)
        return out

    def tick(self, now: float) -> list[pr.Frame]:
        """Time-driven work (the safety heartbeat); call every few ms."""
        out = self._propagate([(f, pr.SAFETY_ID) for f in safety_mod.tick(self.board, now)], now)
        self.stats.frames_out += len(out)
        return out

    # -- pendant and forced faults ---------------------------------------------------
    def pendant(self, button: str) -> list[pr.Frame]:
        fn = {"estop": safety_mod.press_estop, "idle": safety_mod.press_idle,
              "activate": safety_mod.press_activate}[button]
        return self._propagate([(f, pr.SAFETY_ID) for f in fn(self.board)], None)

    def safety_fault(self, kind: str, reason: str) -> list[pr.Frame]:
        return self._propagate([(f, pr.SAFETY_ID) for f in safety_mod.fault(self.board, kind, reason)], None)

    def status(self) -> dict:
        q, qd = self.plant.state()
        return {
            "cycle": self.cycle,
            "safety_mode": self.board.mode,
            "safety_fault": self.board.fault_reason,
            "safety_faults": list(self.board.faults),
            "zero": self.board.zero,
            "puck_stat": [p.stat for p in self.pucks],
            "puck_mode": [p.mode for p in self.pucks],
            "puck_current": [p.applied_current() for p in self.pucks],
            "counts": [p.counts() for p in self.pucks],
            "q": [float(v) for v in q],
            "qd": [float(v) for v in qd],
            "plant_time": self.plant.time(),
            "injected": [list(x) for x in self.faults.injected],
            "stats": vars(self.stats).copy(),
        }
