"""Decode a `candump -L` capture of a WAM bus into control cycles (the rig's own decoder).

The capture is read by python-can's `can.CanutilsLogReader` (the `candump -L` format);
the protocol decoding on top of it is written from the protocol reference independently
of can_mock.protocol, so a capture is checked by a second reading of the bit layouts:

    (1700000000.000000) vcan0 404#30          GET P to group 4 (starts a cycle)
    (...) vcan0 423#800002                    puck 1 position, 22-bit, byte0 & 0x3F
    (...) vcan0 401#AA0193F9C7FFE001          packed torques, 4 x 14-bit MSB first
    (...) vcan0 20000040#0000000000000000     error frame (CAN_ERR_FLAG | class)

Error frames: python-can's reader marks a frame as an error frame only when its class has
the bus-error bit (0x80), and then drops the class; every other error class comes back as
a 29-bit frame with the flag stripped and the class as its id. The WAM bus carries 11-bit
ids only, so here a 29-bit frame is an error frame and its id the class (Rec.can_id =
CAN_ERR_FLAG | class, as candump printed it; a bus error reads as CAN_ERR_FLAG | 0x80).
"""

from __future__ import annotations

import io
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path

import can

ERR_FLAG = 0x20000000
ERR_BUSERROR = 0x00000080


@dataclass(frozen=True)
class Rec:
    t: float
    can_id: int
    data: bytes

    @property
    def is_error(self) -> bool:
        return bool(self.can_id & ERR_FLAG)

    @property
    def group(self) -> bool:
        return bool(self.can_id & 0x400)

    @property
    def src(self) -> int:
        return (self.can_id >> 5) & 0x1F

    @property
    def dst(self) -> int:
        return self.can_id & 0x1F


def rec(msg: can.Message) -> Rec:
    """The record of one frame python-can read (see the module doc for error frames)."""
    if msg.is_error_frame:
        cid = ERR_FLAG | (msg.arbitration_id or ERR_BUSERROR)
    elif msg.is_extended_id:
        cid = ERR_FLAG | msg.arbitration_id
    else:
        cid = msg.arbitration_id
    return Rec(float(msg.timestamp), cid, bytes(msg.data or b""))


class _Lines:
    """The capture's lines, shared by the readers of messages() (one per stretch between
    lines python-can cannot read)."""

    def __init__(self, text: str) -> None:
        self._it = iter(io.StringIO(text))
        self.bad = 0

    def __iter__(self) -> Iterator[str]:
        return self._it

    def close(self) -> None:  # the reader closes its file at the end
        pass


def messages(text: str) -> tuple[list[can.Message], int]:
    """(every frame of a `candump -L` text as python-can reads it, in file order; the
    number of lines it cannot read, skipped: a capture's marker lines, a cut last line)."""
    lines = _Lines(text)
    out: list[can.Message] = []
    while True:
        try:
            out.extend(can.CanutilsLogReader(lines))  # type: ignore[arg-type]
            return out, lines.bad
        except (ValueError, IndexError):
            lines.bad += 1  # that line is consumed; the next reader goes on after it


def parse(text: str) -> list[Rec]:
    """Records in timestamp order. candump can print lines out of order (seen under
    load); the sort is stable, so frames with equal timestamps keep their order."""
    out = [rec(m) for m in messages(text)[0]]
    out.sort(key=lambda r: r.t)
    return out


def read(path: str | Path) -> list[Rec]:
    """parse() of a capture file."""
    return parse(Path(path).read_text(errors="replace"))


def write(path: str | Path, recs: list[Rec], channel: str = "vcan0") -> None:
    """Write records as a `candump -L` capture with python-can's CanutilsLogWriter
    (error frames with the class as candump prints them)."""
    w = can.CanutilsLogWriter(str(path), channel=channel)
    try:
        for r in recs:
            if r.is_error:
                cls = r.can_id & ~ERR_FLAG
                # the writer prints every error frame as a bus error; other classes as the
                # 29-bit id python-can's reader gives them back as (module doc)
                msg = (can.Message(timestamp=r.t, is_error_frame=True, data=r.data, channel=channel)
                       if cls & ERR_BUSERROR else
                       can.Message(timestamp=r.t, arbitration_id=cls, is_extended_id=True, data=r.data,
                                   channel=channel))
            else:
                msg = can.Message(timestamp=r.t, arbitration_id=r.can_id, is_extended_id=False, data=r.data,
                                  channel=channel)
            w.on_message_received(msg)
    finally:
        w.stop()


def position(data: bytes) -> int:
    """22-bit two's complement from byte0 bits 5..0, byte1, byte2."""
    v = ((data[0] & 0x3F) << 16) | (data[1] << 8) | data[2]
    return v - (1 << 22) if v & (1 << 21) else v


def torques(data: bytes) -> tuple[int, list[int]]:
    """(property, four signed 14-bit values) of a packed torque payload."""
    w = int.from_bytes(data, "big")
    vals = []
    for shift in (42, 28, 14, 0):
        v = (w >> shift) & 0x3FFF
        vals.append(v - 0x4000 if v & 0x2000 else v)
    return data[0] & 0x7F, vals


def is_get_p(r: Rec) -> bool:
    return not r.is_error and r.can_id == 0x404 and r.data == b"\x30"


def is_position_reply(r: Rec) -> bool:
    return not r.is_error and r.group and r.dst == 3 and 1 <= r.src <= 7


def is_torque(r: Rec) -> bool:
    return not r.is_error and r.can_id in (0x401, 0x402)


@dataclass
class Cycle:
    index: int                      # 1-based count of GET P in the capture
    frames: list[Rec] = field(default_factory=list)

    def replies(self) -> list[Rec]:
        return [r for r in self.frames if is_position_reply(r)]

    def torque_frames(self) -> list[Rec]:
        return [r for r in self.frames if is_torque(r)]

    def others(self) -> list[Rec]:
        return [r for r in self.frames[1:] if not (is_position_reply(r) or is_torque(r))]


def cycles(recs: list[Rec]) -> tuple[list[Rec], list[Cycle]]:
    """Split at each GET P: (frames before the first cycle, cycles)."""
    pre: list[Rec] = []
    out: list[Cycle] = []
    for r in recs:
        if is_get_p(r):
            out.append(Cycle(len(out) + 1, [r]))
        elif out:
            out[-1].frames.append(r)
        else:
            pre.append(r)
    return pre, out


def check_cycle(c: Cycle) -> list[str]:
    """Layout problems of one steady-state cycle with torque (empty list = fine).

    Expected: GET P (0x404, DLC 1, 0x30); exactly one reply from each puck 1..7 on
    0x423..0x4E3 with DLC 3 and byte0 bit 7 set; exactly two torque frames, 0x401
    then 0x402, DLC 8, byte0 0xAA, the wrist frame's 4th slot 0, all |v| <= 8191.
    Other frames (safety-board polls 0x00A / replies 0x546) are allowed.
    """
    errs = []
    g = c.frames[0]
    if g.can_id != 0x404 or len(g.data) != 1 or g.data[0] != 0x30:
        errs.append(f"cycle {c.index}: bad GET P {g}")
    reps = c.replies()
    ids = sorted(r.can_id for r in reps)
    if ids != [0x423, 0x443, 0x463, 0x483, 0x4A3, 0x4C3, 0x4E3]:
        errs.append(f"cycle {c.index}: reply ids {[hex(i) for i in ids]}")
    for r in reps:
        if len(r.data) != 3 or not r.data[0] & 0x80:
            errs.append(f"cycle {c.index}: reply {r.can_id:03X}#{r.data.hex()} not DLC 3 with bit 7")
    tq = c.torque_frames()
    if [r.can_id for r in tq] != [0x401, 0x402]:
        errs.append(f"cycle {c.index}: torque frames {[hex(r.can_id) for r in tq]}")
    for r in tq:
        if len(r.data) != 8 or r.data[0] != 0xAA:
            errs.append(f"cycle {c.index}: torque {r.can_id:03X}#{r.data.hex()} not DLC 8 / 0xAA")
            continue
        _, vals = torques(r.data)
        if any(abs(v) > 8191 for v in vals):
            errs.append(f"cycle {c.index}: torque value out of range {vals}")
        if r.can_id == 0x402 and vals[3] != 0:
            errs.append(f"cycle {c.index}: wrist frame 4th slot {vals[3]} != 0")
    for r in c.others():
        if r.is_error:
            continue
        if r.can_id not in (0x00A, 0x546, 0x540, 0x404):
            errs.append(f"cycle {c.index}: unexpected frame {r.can_id:03X}#{r.data.hex()}")
    return errs


def sync_problem(c: Cycle) -> str:
    """'' if the cycle has rt_ctrl's lockstep sync in place ([can] lockstep, docs/can.md):
    exactly one GET STAT to the safety board (0x00A, 05) after the GET P and one STAT
    reply from it (0x546, 85 ...) after every position reply of the cycle; else what is wrong."""
    gets = [i for i, r in enumerate(c.frames) if r.can_id == 0x00A and r.data == b"\x05"]
    reps = [i for i, r in enumerate(c.frames) if r.can_id == 0x546 and r.data[:1] == b"\x85"]
    if len(gets) != 1 or len(reps) != 1:
        return f"cycle {c.index}: {len(gets)} sync GET(s), {len(reps)} sync reply(ies)"
    last_reply = max((i for i, r in enumerate(c.frames) if is_position_reply(r)), default=-1)
    if reps[0] < last_reply or reps[0] < gets[0]:
        return f"cycle {c.index}: sync reply before a position reply or before its GET"
    return ""
