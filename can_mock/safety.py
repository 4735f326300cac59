"""The WAM safety board (node 10) as a pure function: frame in -> frames out, plus state.

The board snoops every frame on the bus. ``handle(board, frame)`` returns the
frames it sends; ``tick(board, now)`` runs its heartbeat check against a clock
the caller supplies; the ``press_*`` functions are the pendant buttons. No I/O.

Emulated (safety firmware VERS 61, property numbers of protocol.py):
- MODE 0 E-stop, 1 Idle, 2 Active. Only the pendant goes E-stop -> Idle ->
  Active; the host may only lower the mode (SET MODE 1 or 0). Activation needs
  ZERO = 1 (the arm has been zeroed).
- Every change into or out of Active is announced as a SET MODE to group 0
  from node 10 (id 0x540, ``88 00 MM 00``): MM = 2 (TORQUE) on activation,
  0 (IDLE) when leaving Active (fault, E-stop, host request). E-stop <-> Idle
  sends nothing (the pucks are idle in both). The pucks obey it; that is how the board idles the arm.
- Torque limits: every 14-bit value in a packed torque frame against TL1
  (warning) and TL2 (fault -> Idle).
- Velocity limits: from the position replies it overhears the board computes,
  once per control cycle (at each GET P), the speed of the elbow and of the
  point 350 mm beyond it along the forearm, using the nominal cycle period, and
  compares it with VL1/VL2 (Q4.12 m/s; VL2 = 0 disables). A fault idles the
  arm; still above VL2 for 0.5 s of cycles after that escalates to E-stop.
  IFAULT = n skips the next n velocity checks (set before a position jump).
- Heartbeat: while Active, no position reply for ``heartbeat_timeout`` seconds
  of the caller's clock, or ``heartbeat_cycles`` GET P requests in a row that
  got fewer than seven replies, is a heartbeat fault (-> Idle). With
  ``heartbeat_timeout = None`` (a host in [can] lockstep, whose cycles take as
  long as the host needs) only the count of cycles applies.
- GETs of MODE, ZERO, PEN, SAFE, VL1/VL2, TL1/TL2, IFAULT, VBUS... answered to
  group 6 (id 0x546); PEN (32-bit, DLC 6) carries the pendant word.

Not emulated: voltage and power monitoring (always safe), the periodic 0x540
broadcast of the real board (its content is undocumented), EEPROM defaults
(DEF/LOAD just restore the power-up limits), wrist motion in the velocity check.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Sequence

from . import protocol as pr

TL1_DEFAULT = 4731
TL2_DEFAULT = 5204
VL1_DEFAULT = 2048    # 0.5 m/s
VL2_DEFAULT = 4096    # 1.0 m/s
FOREARM_POINT = 0.35  # m beyond the elbow


@dataclass
class Kinematics:
    """What the board needs to turn motor counts into elbow speed (joints 1-4)."""

    m2jp: list[list[float]]                 # joint angle = m2jp * motor angle (7x7)
    cts: list[int]
    dh_alpha: list[float]
    dh_a: list[float]
    dh_d: list[float]
    dh_theta: list[float]

    def joints(self, counts: Sequence[int]) -> list[float]:
        motor = [2.0 * math.pi * c / n for c, n in zip(counts, self.cts)]
        return [sum(r[j] * motor[j] for j in range(len(motor))) for r in self.m2jp]

    def points(self, q: Sequence[float]) -> list[tuple[float, float, float]]:
        """Elbow (origin of DH frame 3) and the point 350 mm along z4 from frame 4."""
        t = [[1.0, 0, 0, 0], [0, 1.0, 0, 0], [0, 0, 1.0, 0], [0, 0, 0, 1.0]]
        out = []
        for i in range(4):
            th = q[i] + self.dh_theta[i]
            ct, st = math.cos(th), math.sin(th)
            ca, sa = math.cos(self.dh_alpha[i]), math.sin(self.dh_alpha[i])
            a, d = self.dh_a[i], self.dh_d[i]
            link = [[ct, -st * ca, st * sa, a * ct], [st, ct * ca, -ct * sa, a * st],
                    [0.0, sa, ca, d], [0.0, 0.0, 0.0, 1.0]]
            t = [[sum(t[r][k] * link[k][c] for k in range(4)) for c in range(4)] for r in range(4)]
            if i == 2:
                out.append((t[0][3], t[1][3], t[2][3]))
        out.append(tuple(t[r][3] + FOREARM_POINT * t[r][2] for r in range(3)))
        return out


@dataclass
class SafetyState:
    kin: Kinematics | None = None          # None: no velocity check
    period: float = 0.002                  # s, nominal control period
    mode: int = pr.SAFETY_IDLE
    zero: int = 1
    tl1: int = TL1_DEFAULT
    tl2: int = TL2_DEFAULT
    vl1: int = VL1_DEFAULT
    vl2: int = VL2_DEFAULT
    ifault: int = 0
    heartbeat_timeout: float | None = 0.5  # s of the caller's clock; None: cycles only (lockstep)
    heartbeat_cycles: int = 10             # GET P cycles in a row short of replies
    vers: int = 61
    # pendant word fields: 1 safe, 2 warning, 4 fault
    status: dict[str, int] = field(default_factory=lambda: {k: pr.PEN_SAFE for k in pr.PEN_FIELDS})
    button: int = pr.PEN_BUTTON_NONE
    fault_reason: str = ""
    faults: list[str] = field(default_factory=list)   # history, newest last
    # bookkeeping
    positions: dict[int, int] = field(default_factory=dict)  # this cycle's replies
    last_points: list[tuple[float, float, float]] | None = None
    last_position_time: float | None = None
    short_cycles: int = 0
    seen_get_p: bool = False
    overspeed_cycles: int = 0              # cycles above VL2 since a velocity fault
    props: dict[int, int] = field(default_factory=dict)

    def pendant(self) -> pr.Pendant:
        display = {pr.SAFETY_ESTOP: "E", pr.SAFETY_IDLE: "1", pr.SAFETY_ACTIVE: "2"}[self.mode]
        return pr.Pendant(button=self.button, activate_light=self.mode == pr.SAFETY_ACTIVE,
                          idle_light=self.mode == pr.SAFETY_IDLE, display=display, **self.status)


def _broadcast(puck_mode: int) -> pr.Frame:
    return pr.Frame(pr.group_id(pr.SAFETY_ID, pr.GRP_WHOLE_BUS), pr.encode_set(pr.MODE, puck_mode))


def _set_mode(board: SafetyState, mode: int) -> list[pr.Frame]:
    if mode == board.mode:
        return []
    was_active = board.mode == pr.SAFETY_ACTIVE
    board.mode = mode
    if was_active == (mode == pr.SAFETY_ACTIVE):
        return []                       # the pucks' mode does not change (E-stop <-> Idle)
    return [_broadcast(pr.MODE_TORQUE if mode == pr.SAFETY_ACTIVE else pr.MODE_IDLE)]


def fault(board: SafetyState, kind: str, reason: str) -> list[pr.Frame]:
    """Record a fault of `kind` (a PEN field) and idle the arm."""
    board.status[kind] = pr.PEN_FAULT
    board.fault_reason = reason
    board.faults.append(reason)
    target = pr.SAFETY_IDLE if board.mode != pr.SAFETY_ESTOP else pr.SAFETY_ESTOP
    return _set_mode(board, target)


# ---- pendant ------------------------------------------------------------------
def press_estop(board: SafetyState) -> list[pr.Frame]:
    board.button = pr.PEN_BUTTON_ESTOP
    board.fault_reason = "E-stop pressed"
    board.faults.append(board.fault_reason)
    board.status["other"] = pr.PEN_FAULT
    return _set_mode(board, pr.SAFETY_ESTOP)


def press_idle(board: SafetyState) -> list[pr.Frame]:
    """Shift-Idle: E-stop released / Active -> Idle."""
    board.button = pr.PEN_BUTTON_NONE
    return _set_mode(board, pr.SAFETY_IDLE)


def press_activate(board: SafetyState) -> list[pr.Frame]:
    """Shift-Activate: Idle -> Active (clears fault flags); refused unless zeroed."""
    if board.mode != pr.SAFETY_IDLE or board.zero != 1:
        return []
    board.button = pr.PEN_BUTTON_NONE
    board.status = {k: pr.PEN_SAFE for k in pr.PEN_FIELDS}
    board.fault_reason = ""
    board.short_cycles = 0
    board.overspeed_cycles = 0
    board.last_points = None
    board.last_position_time = None
    return _set_mode(board, pr.SAFETY_ACTIVE)


# ---- properties ------------------------------------------------------------------
def get_property(board: SafetyState, prop: int) -> int:
    fixed = {pr.VERS: board.vers, pr.ROLE: pr.ROLE_SAFETY, pr.ID: pr.SAFETY_ID,
             pr.STAT: pr.STAT_READY, pr.S_MODE: board.mode, pr.S_ZERO: board.zero,
             pr.S_PEN: pr.encode_pen(board.pendant()),
             pr.S_SAFE: int(board.mode == pr.SAFETY_ACTIVE),
             pr.S_VL1: board.vl1, pr.S_VL2: board.vl2, pr.S_TL1: board.tl1, pr.S_TL2: board.tl2,
             pr.S_IFAULT: board.ifault, pr.VBUS: 48}
    return fixed.get(prop, board.props.get(prop, 0))


def _set(board: SafetyState, prop: int, value: int) -> list[pr.Frame]:
    if prop == pr.S_MODE:
        if value < board.mode and value in (pr.SAFETY_ESTOP, pr.SAFETY_IDLE):
            return _set_mode(board, value)
        return []                       # host may not raise the mode
    if prop == pr.S_ZERO:
        board.zero = value
    elif prop == pr.S_TL1:
        board.tl1 = value
    elif prop == pr.S_TL2:
        board.tl2 = value
    elif prop == pr.S_VL1:
        board.vl1 = value
    elif prop == pr.S_VL2:
        board.vl2 = value
    elif prop == pr.S_IFAULT:
        board.ifault = value
    elif prop in (pr.DEF, pr.LOAD):
        board.tl1, board.tl2, board.vl1, board.vl2 = TL1_DEFAULT, TL2_DEFAULT, VL1_DEFAULT, VL2_DEFAULT
    else:
        board.props[prop] = value
    return []


# ---- per-frame checks --------------------------------------------------------------
def _check_torques(board: SafetyState, values: Sequence[int], group: int) -> list[pr.Frame]:
    worst = max(abs(v) for v in values)
    if worst > board.tl2 and board.mode == pr.SAFETY_ACTIVE:
        slot = max(range(4), key=lambda i: abs(values[i]))
        puck = slot + 1 if group == pr.GRP_LOWER_WAM else slot + 5
        return fault(board, "torque", f"torque fault: puck {puck} command {values[slot]} > TL2 {board.tl2}")
    if worst > board.tl1:
        board.status["torque"] = max(board.status["torque"], pr.PEN_WARN)
    return []


def _end_of_cycle(board: SafetyState) -> list[pr.Frame]:
    """Called at a GET P: judge the replies of the cycle that just ended."""
    out: list[pr.Frame] = []
    complete = all(n in board.positions for n in pr.WAM_IDS)
    if board.seen_get_p and board.mode == pr.SAFETY_ACTIVE:
        board.short_cycles = 0 if complete else board.short_cycles + 1
        if board.short_cycles >= board.heartbeat_cycles:
            missing = [n for n in pr.WAM_IDS if n not in board.positions]
            out += fault(board, "heartbeat",
                         f"heartbeat fault: {board.short_cycles} cycles without replies from pucks {missing}")
    if complete and board.kin is not None:
        q = board.kin.joints([board.positions[n] for n in pr.WAM_IDS])
        pts = board.kin.points(q)
        if board.last_points is not None:
            v = max(math.dist(a, b) for a, b in zip(pts, board.last_points)) / board.period
            out += _check_velocity(board, v)
        board.last_points = pts
    board.positions = {}
    board.seen_get_p = True
    return out


def _check_velocity(board: SafetyState, v: float) -> list[pr.Frame]:
    if board.ifault > 0:
        board.ifault -= 1
        return []
    if board.vl2 <= 0:
        return []
    limit2 = board.vl2 / 4096.0
    if board.status["velocity"] == pr.PEN_FAULT and board.mode == pr.SAFETY_IDLE:
        board.overspeed_cycles = board.overspeed_cycles + 1 if v > limit2 else 0
        if board.overspeed_cycles * board.period >= 0.5:
            return _set_mode(board, pr.SAFETY_ESTOP)
        return []
    if v > limit2 and board.mode == pr.SAFETY_ACTIVE:
        board.overspeed_cycles = 0
        return fault(board, "velocity", f"velocity fault: {v:.3f} m/s > VL2 {limit2:.3f} m/s")
    if v > board.vl1 / 4096.0:
        board.status["velocity"] = max(board.status["velocity"], pr.PEN_WARN)
    return []


def handle(board: SafetyState, frame: pr.Frame, now: float | None = None) -> list[pr.Frame]:
    """Feed one bus frame (from anyone) to the board; return what it sends."""
    if frame.is_error:
        return []
    ident = pr.split_id(frame.can_id)
    data = frame.data
    if ident.src == pr.SAFETY_ID:
        return []
    # position replies it overhears
    if ident.is_group and ident.dst == pr.GRP_POSITION and ident.src in pr.WAM_IDS:
        pos = pr.decode_position(data)
        if pos is not None:
            board.positions[ident.src] = pos[0]
            if now is not None:
                board.last_position_time = now
        return []
    out: list[pr.Frame] = []
    if ident.is_group and ident.dst == pr.GRP_WAM and pr.decode_get(data) == pr.P:
        out += _end_of_cycle(board)
    if ident.is_group and ident.dst in (pr.GRP_LOWER_WAM, pr.GRP_UPPER_WAM) and len(data) == 8:
        packed = pr.decode_torques(data)
        if packed and packed[0] == pr.T:
            out += _check_torques(board, packed[1], ident.dst)
        return out
    if not ident.is_group and ident.dst == pr.SAFETY_ID:
        prop = pr.decode_get(data)
        if prop is not None:
            wide = prop in pr.SAFETY_WIDE_PROPS
            bits = 32 if wide else 16
            value = max(-(1 << (bits - 1)), min((1 << bits) - 1, get_property(board, prop)))
            out.append(pr.Frame(pr.property_reply_id(pr.SAFETY_ID), pr.encode_set(prop, value, wide)))
            return out
        parsed = pr.decode_set(data)
        if parsed is not None:
            out += _set(board, *parsed)
    return out


def tick(board: SafetyState, now: float) -> list[pr.Frame]:
    """Heartbeat check against the caller's clock (s); call it every few ms."""
    if board.mode != pr.SAFETY_ACTIVE or board.heartbeat_timeout is None:
        return []
    if board.last_position_time is None:
        board.last_position_time = now
        return []
    if now - board.last_position_time > board.heartbeat_timeout:
        return fault(board, "heartbeat",
                     f"heartbeat fault: no position replies for {now - board.last_position_time:.2f} s")
    return []
