"""Barrett puck CAN protocol: identifiers, property numbers and payload codecs.

Written from the project's protocol reference (docs/hil.md points to it):
11-bit identifiers ``[G|FROM(5)|TO(5)]``, GET ``[prop]``, SET/property reply
``[0x80|prop, 0, value little-endian (2 or 4 bytes)]``, 22-bit position replies
(DLC 3, byte0 bit 7 set), packed torques (four signed 14-bit values behind a
``0x80|T`` byte, MSB first), and the safety board's 32-bit pendant word (PEN).

Property numbers are those of motor-puck firmware VERS >= 175 and safety-puck
firmware VERS >= 61; the mock pins these firmwares. Every function here is pure.

Examples (the reference's vectors)::

    encode_position(-2)                  -> bytes.fromhex("BFFFFE")
    encode_position(2)                   -> bytes.fromhex("800002")
    encode_torques([100, -100, 8191, -8191]) -> bytes.fromhex("AA0193F9C7FFE001")
    encode_set(MODE, 2)                  -> bytes.fromhex("88000200")
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Iterable, NamedTuple, Sequence

# ---- nodes and groups --------------------------------------------------------
HOST_ID = 0
FIRST_WAM_ID = 1
WAM_DOF = 7
WAM_IDS = tuple(range(FIRST_WAM_ID, FIRST_WAM_ID + WAM_DOF))
SAFETY_ID = 10

GROUP_FLAG = 0x400
FROM_MASK = 0x3E0
TO_MASK = 0x41F
NODE_MASK = 0x1F

GRP_WHOLE_BUS = 0       # all actuators (the safety board's MODE broadcasts go here)
GRP_LOWER_WAM = 1       # packed torques, pucks 1-4
GRP_UPPER_WAM = 2       # packed torques, pucks 5-7
GRP_POSITION = 3        # position replies
GRP_WAM = 4             # whole WAM (GET P goes here)
GRP_HAND = 5
GRP_PROPERTY = 6        # replies to ordinary GETs
GRP_SECONDARY_POSITION = 7

# ---- common properties (all firmwares, also in RESET/Monitor) ----------------
VERS, ROLE, SN, ID, ERROR, STAT, ADDR, VALUE = range(8)
# ---- motor puck, VERS >= 175 -------------------------------------------------
MODE = 8
TEMP, PTEMP, OTEMP = 9, 10, 11
BAUD = 12
VBUS = 21
GRPA, GRPB, GRPC = 26, 27, 28
CMD = 29
SAVE, LOAD, DEF = 30, 31, 32
T = 42           # torque command (TORQ)
MT = 43          # max torque (puck units)
V, MV, MCV, MOV = 44, 45, 46, 47
P = 48           # position (32-bit: 48/49)
DP = 50
E = 52
OT = 54
CT = 56
M = 58
MOFST, IOFST, UPSECS, OD, MDS = 61, 62, 63, 64, 65
MECH = 66        # absolute encoder (32-bit)
CTS = 68         # counts per motor revolution (32-bit)
PIDX = 70        # slot (1..4) in a packed torque frame
MPE, HOLD, TSTOP = 76, 77, 78
KP, KD, KI = 79, 80, 81
ACCEL = 82
IPNM = 86        # puck current units per motor N·m
HALLS = 87
POLES = 90
JP = 96          # joint encoder position (32-bit)
JOFST = 98
ECMAX, ECMIN = 101, 102
# ---- safety puck, VERS >= 61 -------------------------------------------------
S_MODE = 8
S_ZERO = 42
S_PEN = 43
S_SAFE = 44
S_VL1, S_VL2 = 45, 46
S_TL1, S_TL2 = 47, 48
S_VOLTL1, S_VOLTL2, S_VOLTH1, S_VOLTH2 = 49, 50, 51, 52
S_PWR, S_MAXPWR = 53, 54
S_IFAULT = 55
S_VNOM = 56

#: Motor-puck properties that are 32 bits wide (reply/SET DLC 6).
MOTOR_WIDE_PROPS = frozenset({SN, P, DP, E, OT, CT, MECH, CTS, JP, JOFST, UPSECS})
#: Safety-puck properties that are 32 bits wide.
SAFETY_WIDE_PROPS = frozenset({SN, S_PEN})

# ---- enumerations ------------------------------------------------------------
STAT_RESET, STAT_ERR, STAT_READY = 0, 1, 2
MODE_IDLE, MODE_DUTY, MODE_TORQUE, MODE_PID, MODE_VELOCITY, MODE_TRAPEZOIDAL = range(6)
SAFETY_ESTOP, SAFETY_IDLE, SAFETY_ACTIVE = 0, 1, 2
ROLE_TATER, ROLE_GIMBALS, ROLE_SAFETY = 0, 1, 2

MAX_PUCK_TORQUE = 8191
POS_BITS = 22
POS_MIN = -(1 << (POS_BITS - 1))
POS_MAX = (1 << (POS_BITS - 1)) - 1

# ---- SocketCAN error frames (linux/can/error.h) ------------------------------
CAN_ERR_FLAG = 0x20000000
CAN_ERR_TX_TIMEOUT = 0x001
CAN_ERR_LOSTARB = 0x002
CAN_ERR_CRTL = 0x004
CAN_ERR_PROT = 0x008
CAN_ERR_TRX = 0x010
CAN_ERR_ACK = 0x020
CAN_ERR_BUSOFF = 0x040
CAN_ERR_BUSERROR = 0x080
CAN_ERR_RESTARTED = 0x100
CAN_ERR_MASK = 0x1FFFFFFF
ERROR_CLASSES = {
    "tx-timeout": CAN_ERR_TX_TIMEOUT, "lostarb": CAN_ERR_LOSTARB, "crtl": CAN_ERR_CRTL,
    "prot": CAN_ERR_PROT, "trx": CAN_ERR_TRX, "ack": CAN_ERR_ACK,
    "busoff": CAN_ERR_BUSOFF, "buserror": CAN_ERR_BUSERROR, "restarted": CAN_ERR_RESTARTED,
}


class Frame(NamedTuple):
    """One classic CAN frame: 11-bit id (or CAN_ERR_FLAG|class) and 0..8 data bytes."""

    can_id: int
    data: bytes

    @property
    def dlc(self) -> int:
        return len(self.data)

    @property
    def is_error(self) -> bool:
        return bool(self.can_id & CAN_ERR_FLAG)

    def compact(self) -> str:
        """can-utils notation, e.g. ``404#30`` (error frames ``20000040#...``)."""
        width = 8 if self.is_error else 3
        return f"{self.can_id:0{width}X}#{self.data.hex().upper()}"


def parse_compact(text: str) -> Frame:
    """Parse can-utils ``id#data`` notation: ``"404#30"`` -> Frame(0x404, b"\\x30").

    Three hex digits mean a standard id, eight an extended/error id. Raises
    ValueError on anything else (RTR ``R`` frames and ``##`` FD frames included).
    """
    ident, sep, payload = text.strip().partition("#")
    if not sep or payload.startswith("#") or payload.upper().startswith("R"):
        raise ValueError(f"not a classic data frame: {text!r}")
    if len(ident) not in (3, 8):
        raise ValueError(f"bad id length in {text!r}")
    payload = payload.replace(".", "")
    if len(payload) % 2 or len(payload) > 16:
        raise ValueError(f"bad payload in {text!r}")
    return Frame(int(ident, 16), bytes.fromhex(payload))


# ---- identifiers ---------------------------------------------------------------
def node_id(src: int, dst: int) -> int:
    """Directed frame src -> node dst: ``(src << 5) | dst``."""
    return ((src & NODE_MASK) << 5) | (dst & NODE_MASK)


def group_id(src: int, group: int) -> int:
    """Group frame src -> group: ``0x400 | (src << 5) | group``."""
    return GROUP_FLAG | ((src & NODE_MASK) << 5) | (group & NODE_MASK)


@dataclass(frozen=True)
class CanIdent:
    is_group: bool
    src: int
    dst: int          # node id, or group number when is_group


def split_id(can_id: int) -> CanIdent:
    """Split an 11-bit id: 0x4A3 -> CanIdent(True, 5, 3); 0x00A -> (False, 0, 10)."""
    return CanIdent(bool(can_id & GROUP_FLAG), (can_id & FROM_MASK) >> 5, can_id & NODE_MASK)


def position_reply_id(puck: int) -> int:
    """0x423 for puck 1 ... 0x4E3 for puck 7."""
    return group_id(puck, GRP_POSITION)


def property_reply_id(node: int) -> int:
    """0x426 for puck 1; 0x546 for the safety board."""
    return group_id(node, GRP_PROPERTY)


# ---- GET / SET / property reply --------------------------------------------------
def encode_get(prop: int) -> bytes:
    """GET request: ``[prop]`` with bit 7 clear (GET P -> b"\\x30")."""
    if not 0 <= prop < 0x80:
        raise ValueError(f"property {prop} out of range")
    return bytes([prop])


def encode_set(prop: int, value: int, wide: bool = False) -> bytes:
    """SET (and property reply) layout ``[0x80|prop, 0, LL, mm(, MM, HH)]``.

    DLC 4 for 16-bit properties, 6 for 32-bit ones (wide=True). The value is
    written two's complement and must fit the width.
    """
    if not 0 <= prop < 0x80:
        raise ValueError(f"property {prop} out of range")
    bits = 32 if wide else 16
    if not -(1 << (bits - 1)) <= value < (1 << bits):
        raise ValueError(f"value {value} does not fit {bits} bits")
    raw = (value & ((1 << bits) - 1)).to_bytes(bits // 8, "little")
    return bytes([0x80 | prop, 0]) + raw


def decode_set(data: bytes) -> tuple[int, int] | None:
    """Parse a SET / property reply: returns (prop, value sign-extended) or None.

    Rejected (None), as libbarrett's parser does: DLC not 4 or 6, bit 7 clear,
    byte 1 not zero. ``decode_set(bytes.fromhex("88000200")) == (8, 2)``.
    """
    if len(data) not in (4, 6) or not data[0] & 0x80 or data[1] != 0:
        return None
    raw = int.from_bytes(data[2:], "little")
    bits = 8 * (len(data) - 2)
    if raw & (1 << (bits - 1)):
        raw -= 1 << bits
    return data[0] & 0x7F, raw


def decode_get(data: bytes) -> int | None:
    """Parse a GET request: returns prop or None (DLC must be 1, bit 7 clear)."""
    if len(data) != 1 or data[0] & 0x80:
        return None
    return data[0]


# ---- 22-bit positions ------------------------------------------------------------
def _pos22(value: int) -> bytes:
    if not POS_MIN <= value <= POS_MAX:
        raise ValueError(f"position {value} outside 22 bits")
    v = value & 0x3FFFFF
    return bytes([0x80 | (v >> 16), (v >> 8) & 0xFF, v & 0xFF])


def _unpos22(b: bytes) -> int:
    v = ((b[0] & 0x3F) << 16) | (b[1] << 8) | b[2]
    return v - (1 << 22) if v & (1 << 21) else v


def encode_position(counts: int, secondary: int | None = None) -> bytes:
    """Position reply payload: 22-bit two's complement, byte0 bit 7 set.

    DLC 3, or DLC 6 with a second (joint-encoder) value. -2 -> BF FF FE,
    +2 -> 80 00 02, 2097151 -> 9F FF FF, -2097152 -> A0 00 00.
    Raises ValueError outside [-2**21, 2**21 - 1].
    """
    out = _pos22(counts)
    if secondary is not None:
        out += _pos22(secondary)
    return out


def decode_position(data: bytes) -> tuple[int, int | None] | None:
    """Parse a position reply (DLC 3 or 6); byte0 bits 7..6 are ignored.

    Returns (counts, secondary or None), or None for any other DLC.
    """
    if len(data) == 3:
        return _unpos22(data), None
    if len(data) == 6:
        return _unpos22(data[:3]), _unpos22(data[3:])
    return None


def clamp_position(counts: int) -> int:
    """Saturate to the 22-bit range (a real encoder count this large is a fault anyway)."""
    return max(POS_MIN, min(POS_MAX, counts))


# ---- packed torques --------------------------------------------------------------
def saturate_torque(value: float) -> int:
    """Puck units as the host sends them: saturate to +-8191, then floor."""
    import math
    return int(math.floor(max(-MAX_PUCK_TORQUE, min(MAX_PUCK_TORQUE, value))))


def encode_torques(values: Sequence[int], prop: int = T) -> bytes:
    """Packed torque payload (DLC 8): ``0x80|prop`` then four signed 14-bit values.

    Big-endian word W = (0x80|prop)<<56 | v0<<42 | v1<<28 | v2<<14 | v3 (each & 0x3FFF).
    Fewer than four values are padded with 0 (the 3-puck wrist frame).
    [100, -100, 8191, -8191] -> AA 01 93 F9 C7 FF E0 01.
    """
    vals = list(values) + [0] * (4 - len(values))
    if len(vals) != 4:
        raise ValueError("at most four torques per frame")
    word = (0x80 | prop) << 56
    for i, v in enumerate(vals):
        if not -MAX_PUCK_TORQUE - 1 <= v <= MAX_PUCK_TORQUE:
            raise ValueError(f"torque {v} outside 14 bits")
        word |= (v & 0x3FFF) << (42 - 14 * i)
    return word.to_bytes(8, "big")


def decode_torques(data: bytes) -> tuple[int, list[int]] | None:
    """Parse a packed torque payload: (prop, [v0, v1, v2, v3]) or None.

    None unless DLC is 8 and byte0 bit 7 is set.
    """
    if len(data) != 8 or not data[0] & 0x80:
        return None
    word = int.from_bytes(data, "big")
    vals = []
    for i in range(4):
        v = (word >> (42 - 14 * i)) & 0x3FFF
        vals.append(v - 0x4000 if v & 0x2000 else v)
    return data[0] & 0x7F, vals


# ---- pendant word (safety PEN) -------------------------------------------------
PEN_BUTTON_ESTOP = 0b00       # E-stop latched
PEN_BUTTON_ACTIVATE = 0b01    # Shift-Activate held
PEN_BUTTON_IDLE = 0b10        # Shift-Idle held
PEN_BUTTON_NONE = 0b11
SEVEN_SEGMENT = {"0": 0x3F, "1": 0x06, "2": 0x5B, "3": 0x4F, "4": 0x66, "5": 0x6D,
                 "6": 0x7D, "7": 0x07, "A": 0x77, "E": 0x79, "H": 0x76, "L": 0x38, " ": 0x00}
PEN_FIELDS = ("velocity", "torque", "voltage", "heartbeat", "other")
PEN_SAFE, PEN_WARN, PEN_FAULT = 1, 2, 4


@dataclass(frozen=True)
class Pendant:
    button: int = PEN_BUTTON_NONE
    activate_light: bool = False
    idle_light: bool = False
    display: str = " "
    velocity: int = PEN_SAFE
    torque: int = PEN_SAFE
    voltage: int = PEN_SAFE
    heartbeat: int = PEN_SAFE
    other: int = PEN_SAFE


def encode_pen(p: Pendant) -> int:
    """PEN word: bits 27..26 button, 25 activate light, 24 idle light, 23..16
    seven-segment byte, then five 3-bit one-hot fields from bit 0 (velocity,
    torque, voltage, heartbeat, other; 1 safe, 2 warning, 4 fault)."""
    w = (p.button & 3) << 26 | int(p.activate_light) << 25 | int(p.idle_light) << 24
    w |= SEVEN_SEGMENT.get(p.display, 0) << 16
    for i, name in enumerate(PEN_FIELDS):
        w |= (getattr(p, name) & 7) << (3 * i)
    return w


def decode_pen(word: int) -> Pendant:
    seg = (word >> 16) & 0xFF
    display = next((k for k, v in SEVEN_SEGMENT.items() if v == seg), "?")
    fields = {name: (word >> (3 * i)) & 7 for i, name in enumerate(PEN_FIELDS)}
    return Pendant(button=(word >> 26) & 3, activate_light=bool(word >> 25 & 1),
                   idle_light=bool(word >> 24 & 1), display=display, **fields)


# ---- error frames ------------------------------------------------------------------
def error_frame(classes: Iterable[str] | int) -> Frame:
    """A SocketCAN error frame, e.g. error_frame(["busoff"]) -> 20000040#0000000000000000."""
    if isinstance(classes, int):
        bits = classes
    else:
        bits = 0
        for c in classes:
            bits |= ERROR_CLASSES[c]
    return Frame(CAN_ERR_FLAG | bits, bytes(8))
