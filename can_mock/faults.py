"""Fault injection for the mock arm, and the line command language that drives it.

Faults act on what the pucks send (position and property replies) or add frames
to the bus. All are counted in control cycles (GET P requests), never in wall
time, so a test can say "at cycle k" and count frames in a capture.

Commands (one per line; on the control socket, on stdin, or with --fault):

    drop PUCK [N]          drop the next N replies of PUCK (default: all, until clear)
    delay PUCK N           hold each reply of PUCK back N cycles (it arrives with a later cycle)
    corrupt PUCK [N] [dlc|flip]
                           corrupt N replies (default 1): dlc = truncate to DLC 2,
                           flip = invert byte 1 (a jump of ~65000 counts)
    stuck PUCK             freeze PUCK's encoder at its current count
    jump PUCK COUNTS       add COUNTS to PUCK's encoder from now on (implausible jump)
    errframe [CLASS ...]   send one SocketCAN error frame (default busoff; classes:
                           busoff buserror crtl prot trx ack lostarb tx-timeout restarted)
    estop | idle | activate   pendant: E-stop, Shift-Idle, Shift-Activate
    safety KIND [REASON]   force a safety fault, KIND = torque|velocity|heartbeat|other
    at CYCLE COMMAND       run COMMAND when cycle CYCLE starts (+N: N cycles from now)
    clear [PUCK]           remove reply faults (of PUCK, or all)
    status                 one JSON line: cycle, modes, faults, frame counts
    quit                   stop the mock

PUCK is 1..7. Replies to commands: "ok ..." or "error ...".
"""

from __future__ import annotations

import json
import shlex
from collections import deque
from dataclasses import dataclass, field
from typing import Protocol

from . import protocol as pr


@dataclass
class ReplyFaults:
    drop: dict[int, int | None] = field(default_factory=dict)      # puck -> remaining (None: all)
    delay: dict[int, int] = field(default_factory=dict)            # puck -> cycles
    held: dict[int, deque] = field(default_factory=dict)           # puck -> (release cycle, frame)
    corrupt: dict[int, tuple[int, str]] = field(default_factory=dict)
    stuck: dict[int, bytes | None] = field(default_factory=dict)   # puck -> frozen payload
    bias: dict[int, int] = field(default_factory=dict)             # puck -> counts added
    scheduled: list[tuple[int, str]] = field(default_factory=list)
    injected: list[tuple[int, str]] = field(default_factory=list)  # (cycle, command) log

    def clear(self, puck: int | None = None) -> None:
        for d in (self.drop, self.delay, self.held, self.corrupt, self.stuck, self.bias):
            if puck is None:
                d.clear()
            else:
                d.pop(puck, None)

    def filter(self, puck: int, frame: pr.Frame, cycle: int) -> list[pr.Frame]:
        """Pass one reply of `puck` through the active faults."""
        is_pos = pr.split_id(frame.can_id).dst == pr.GRP_POSITION
        if is_pos and puck in self.bias:
            dec = pr.decode_position(frame.data)
            if dec is not None:
                frame = pr.Frame(frame.can_id, pr.encode_position(pr.clamp_position(dec[0] + self.bias[puck])))
        if is_pos and puck in self.stuck:
            if self.stuck[puck] is None:
                self.stuck[puck] = frame.data
            frame = pr.Frame(frame.can_id, self.stuck[puck])
        if puck in self.drop:
            left = self.drop[puck]
            if left is not None:
                if left <= 1:
                    del self.drop[puck]
                else:
                    self.drop[puck] = left - 1
            return []
        if puck in self.corrupt:
            left, how = self.corrupt[puck]
            if left <= 1:
                del self.corrupt[puck]
            else:
                self.corrupt[puck] = (left - 1, how)
            if how == "dlc":
                frame = pr.Frame(frame.can_id, frame.data[:2])
            else:
                d = bytearray(frame.data)
                if len(d) > 1:
                    d[1] ^= 0xFF
                frame = pr.Frame(frame.can_id, bytes(d))
        if puck in self.delay:
            self.held.setdefault(puck, deque()).append((cycle + self.delay[puck], frame))
            return []
        return [frame]

    def release(self, cycle: int) -> list[pr.Frame]:
        """Held replies due at `cycle` (sent after that cycle's other replies)."""
        out = []
        for q in self.held.values():
            while q and q[0][0] <= cycle:
                out.append(q.popleft()[1])
        return out

    def due(self, cycle: int) -> list[str]:
        now = [c for k, c in self.scheduled if k <= cycle]
        self.scheduled = [(k, c) for k, c in self.scheduled if k > cycle]
        return now


def _puck(tok: str) -> int:
    n = int(tok)
    if n not in pr.WAM_IDS:
        raise ValueError(f"puck {n} not in 1..7")
    return n


class FaultTarget(Protocol):
    """What a command needs of the arm (can_mock.arm.MockArm), named here so this module
    stays below the arm that uses it."""

    faults: ReplyFaults
    cycle: int
    quit: bool

    def status(self) -> dict: ...
    def pendant(self, button: str) -> list[pr.Frame]: ...
    def safety_fault(self, kind: str, reason: str) -> list[pr.Frame]: ...


def execute(arm: FaultTarget, line: str) -> tuple[str, list[pr.Frame]]:
    """Run one command on the arm. Returns (reply text, frames to put on the bus)."""
    words = shlex.split(line.strip())
    if not words:
        return "ok", []
    cmd, args = words[0].lower(), words[1:]
    f = arm.faults
    try:
        if cmd == "at":
            when = args[0]
            cycle = arm.cycle + int(when[1:]) if when.startswith("+") else int(when)
            rest = " ".join(shlex.quote(a) for a in args[1:])
            if not rest:
                raise ValueError("at CYCLE COMMAND")
            f.scheduled.append((cycle, rest))
            return f"ok scheduled at cycle {cycle}", []
        if cmd == "status":
            return "ok " + json.dumps(arm.status()), []
        if cmd == "quit":
            arm.quit = True
            return "ok bye", []
        frames: list[pr.Frame] = []
        if cmd == "drop":
            f.drop[_puck(args[0])] = int(args[1]) if len(args) > 1 else None
        elif cmd == "delay":
            f.delay[_puck(args[0])] = max(1, int(args[1]))
        elif cmd == "corrupt":
            n = int(args[1]) if len(args) > 1 and args[1].isdigit() else 1
            how = args[-1] if args[-1] in ("dlc", "flip") else "dlc"
            f.corrupt[_puck(args[0])] = (n, how)
        elif cmd == "stuck":
            f.stuck[_puck(args[0])] = None
        elif cmd == "jump":
            p = _puck(args[0])
            f.bias[p] = f.bias.get(p, 0) + int(args[1])
        elif cmd == "clear":
            f.clear(_puck(args[0]) if args else None)
        elif cmd == "errframe":
            frames.append(pr.error_frame(args or ["busoff"]))
        elif cmd in ("estop", "idle", "activate"):
            frames += arm.pendant(cmd)
        elif cmd == "safety":
            kind = args[0] if args else "other"
            if kind not in pr.PEN_FIELDS:
                raise ValueError(f"safety kind {kind!r} not in {pr.PEN_FIELDS}")
            frames += arm.safety_fault(kind, " ".join(args[1:]) or f"{kind} fault (injected)")
        else:
            return f"error unknown command {cmd!r}", []
    except (IndexError, ValueError, KeyError) as exc:
        return f"error {cmd}: {exc}", []
    f.injected.append((arm.cycle, line.strip()))
    return f"ok {cmd} at cycle {arm.cycle}", frames
