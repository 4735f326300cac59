"""One Barrett WAM motor puck as a pure function: frame in -> frames out, plus state.

``handle(puck, frame)`` looks only at the frame and the PuckState, updates the
state, and returns the frames the puck would put on the bus. It does no I/O and
reads no clock, so the same code runs on vcan and on python-can's virtual bus.

Emulated (motor firmware VERS 175, property numbers of protocol.py):
- addressing: frames to the puck's own id and to its groups GRPA/GRPB/GRPC
  (defaults 0, 1|2, 4 as OWD sets them); the sender is not checked, so the
  safety board's group-0 MODE broadcasts reach the pucks as on the real bus;
- STAT: a puck can start in RESET (Monitor firmware): it then answers only GET
  STAT and GET VERS, and SET STAT=2 wakes it (READY) at once;
- GET P (on a group or directed): one position reply to group 3, DLC 3,
  22-bit counts with byte0 bit 7 set; any other GET: a property reply to
  group 6 in SET layout (DLC 6 for 32-bit properties, else 4); unknown
  properties read as 0;
- SET: MODE, STAT, P (define position: the count offset moves so that P reads
  the value), T, MT, PIDX, GRPA-C, CTS, IPNM and any other property is stored;
- packed torques (DLC 8, byte0 0x80|T) to a group the puck is in: the value in
  slot PIDX is the new current command, saturated to +-MT, applied only in
  MODE 2 (TORQUE); in any other mode the puck applies no current. The last
  command is held until the next one (as a real puck does).

Not emulated: the current loop and motor electrics (the applied current is the
command, exactly), MODE 3-5 (PID/velocity/trapezoid: treated as no current),
EEPROM SAVE/LOAD/DEF, firmware timing (replies are immediate), the wake-up
transceiver hazard, joint encoders (no DLC-6 replies), hall/commutation, errors.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from . import protocol as pr


@dataclass
class PuckState:
    node: int                         # 1..7
    cts: int = 4096                   # counts per motor revolution
    ipnm: int = 2700                  # puck current units per motor N·m
    stat: int = pr.STAT_READY
    mode: int = pr.MODE_IDLE
    grpa: int = pr.GRP_WHOLE_BUS
    grpb: int = pr.GRP_LOWER_WAM
    grpc: int = pr.GRP_WAM
    pidx: int = 1
    mt: int = pr.MAX_PUCK_TORQUE      # max torque (puck units)
    vers: int = 175
    role: int = pr.ROLE_TATER
    poles: int = 12
    motor_angle: float = 0.0          # rad, set by the plant before each reply
    count_offset: int = 0             # counts reported = raw counts + offset
    command: int = 0                  # last torque command (puck units)
    props: dict[int, int] = field(default_factory=dict)  # everything else, by id

    @classmethod
    def wam(cls, node: int, cts: int = 4096, ipnm: int = 2700, awake: bool = True) -> "PuckState":
        """Puck `node` of a 7-DOF WAM with the field defaults for its groups and PIDX."""
        lower = node <= 4
        return cls(node=node, cts=cts, ipnm=ipnm,
                   stat=pr.STAT_READY if awake else pr.STAT_RESET,
                   grpb=pr.GRP_LOWER_WAM if lower else pr.GRP_UPPER_WAM,
                   pidx=node if lower else node - 4,
                   poles=6 if node == 7 else 12)

    # -- derived -------------------------------------------------------------
    def raw_counts(self) -> int:
        return round(self.motor_angle * self.cts / (2.0 * math.pi))

    def counts(self) -> int:
        return pr.clamp_position(self.raw_counts() + self.count_offset)

    def applied_current(self) -> int:
        """Current the motor gets now (puck units): the command in MODE 2, else 0."""
        return self.command if self.mode == pr.MODE_TORQUE else 0

    def groups(self) -> tuple[int, int, int]:
        return (self.grpa, self.grpb, self.grpc)


def _listens(puck: PuckState, ident: pr.CanIdent) -> bool:
    if ident.is_group:
        return ident.dst in puck.groups()
    return ident.dst == puck.node


def get_property(puck: PuckState, prop: int) -> int:
    fixed = {
        pr.VERS: puck.vers, pr.ROLE: puck.role, pr.ID: puck.node, pr.STAT: puck.stat,
        pr.MODE: puck.mode, pr.GRPA: puck.grpa, pr.GRPB: puck.grpb, pr.GRPC: puck.grpc,
        pr.T: puck.command, pr.MT: puck.mt, pr.P: puck.counts(), pr.CTS: puck.cts,
        pr.PIDX: puck.pidx, pr.IPNM: puck.ipnm, pr.POLES: puck.poles,
    }
    if prop in fixed:
        return fixed[prop]
    return puck.props.get(prop, 0)


def _reply(puck: PuckState, prop: int) -> pr.Frame:
    value = get_property(puck, prop)
    wide = prop in pr.MOTOR_WIDE_PROPS
    bits = 32 if wide else 16
    value = max(-(1 << (bits - 1)), min((1 << (bits - 1)) - 1, value))
    return pr.Frame(pr.property_reply_id(puck.node), pr.encode_set(prop, value, wide))


def position_reply(puck: PuckState) -> pr.Frame:
    return pr.Frame(pr.position_reply_id(puck.node), pr.encode_position(puck.counts()))


def _set(puck: PuckState, prop: int, value: int) -> None:
    if prop == pr.STAT:
        puck.stat = value
    elif prop == pr.MODE:
        puck.mode = value
        if value != pr.MODE_TORQUE:
            puck.command = 0
    elif prop == pr.P:
        puck.count_offset = value - puck.raw_counts()
    elif prop == pr.T:
        puck.command = max(-puck.mt, min(puck.mt, value))
    elif prop == pr.MT:
        puck.mt = max(0, min(pr.MAX_PUCK_TORQUE, value))
    elif prop == pr.PIDX:
        puck.pidx = value
    elif prop == pr.GRPA:
        puck.grpa = value
    elif prop == pr.GRPB:
        puck.grpb = value
    elif prop == pr.GRPC:
        puck.grpc = value
    elif prop == pr.CTS:
        puck.cts = value
    elif prop == pr.IPNM:
        puck.ipnm = value
    elif prop not in (pr.VERS, pr.ROLE, pr.ID):
        puck.props[prop] = value


def handle(puck: PuckState, frame: pr.Frame) -> list[pr.Frame]:
    """Feed one bus frame to the puck; return its replies (possibly none)."""
    if frame.is_error:
        return []
    ident = pr.split_id(frame.can_id)
    if ident.src == puck.node or not _listens(puck, ident):
        return []
    data = frame.data

    if puck.stat == pr.STAT_RESET:        # Monitor firmware
        prop = pr.decode_get(data)
        if prop in (pr.STAT, pr.VERS):
            return [_reply(puck, prop)]
        parsed = pr.decode_set(data)
        if parsed and parsed[0] == pr.STAT and parsed[1] == pr.STAT_READY:
            puck.stat = pr.STAT_READY
        return []

    prop = pr.decode_get(data)
    if prop is not None:
        if prop == pr.P:
            return [position_reply(puck)]
        return [_reply(puck, prop)]

    if len(data) == 8:
        packed = pr.decode_torques(data)
        if packed and packed[0] == pr.T and ident.is_group and 1 <= puck.pidx <= 4:
            if puck.mode == pr.MODE_TORQUE:
                v = packed[1][puck.pidx - 1]
                puck.command = max(-puck.mt, min(puck.mt, v))
        return []

    parsed = pr.decode_set(data)
    if parsed is not None:
        _set(puck, *parsed)
    return []
