"""The mock's I/O loop on any python-can bus (socketcan on vcan, or virtual in tests).

One thread owns the arm: it receives a frame, lets ``MockArm.handle`` answer it,
sends the answers, runs the heartbeat tick, and executes queued commands from
the control channel (a UNIX stream socket and/or stdin, one command per line,
one reply line per command; the language is in faults.py).
"""

from __future__ import annotations

import os
import queue
import socket
import struct
import sys
import threading
import time
from typing import Callable

import can

from . import protocol as pr
from .arm import MockArm
from .faults import execute

Command = tuple[str, "queue.Queue[str] | None"]


def to_frame(msg: can.Message) -> pr.Frame:
    cid = msg.arbitration_id | (pr.CAN_ERR_FLAG if msg.is_error_frame else 0)
    return pr.Frame(cid, bytes(msg.data))


def to_message(frame: pr.Frame) -> can.Message:
    if frame.is_error:
        return can.Message(arbitration_id=frame.can_id & pr.CAN_ERR_MASK, data=frame.data,
                           is_extended_id=False, is_error_frame=True)
    return can.Message(arbitration_id=frame.can_id, data=frame.data, is_extended_id=False)


class Runner:
    """Serve `arm` on `bus` until stop() or a ``quit`` command."""

    def __init__(self, bus: can.BusABC, arm: MockArm, tick_interval: float = 0.005,
                 log: Callable[[str], None] | None = None) -> None:
        self.bus = bus
        self.arm = arm
        self.tick_interval = tick_interval
        self.commands: "queue.Queue[Command]" = queue.Queue()
        self._stop = threading.Event()
        self._threads: list[threading.Thread] = []
        self.log = log or (lambda s: None)
        self.send_errors = 0
        # python-can's SocketcanBus exposes its raw socket; writing frames to it
        # directly saves a Message object per frame (the emulated VM is slow).
        sock = getattr(bus, "socket", None)
        self._raw = sock if isinstance(sock, socket.socket) and sock.family == getattr(socket, "AF_CAN", -1) else None
        #: per GET P: seconds from its receipt to the last frame the mock sent for it
        self.reply_latency: list[float] = []

    # -- control channel ---------------------------------------------------------
    def command(self, line: str, timeout: float = 10.0) -> str:
        """Run one command in the loop thread and wait for its reply (thread-safe)."""
        reply: "queue.Queue[str]" = queue.Queue(maxsize=1)
        self.commands.put((line, reply))
        return reply.get(timeout=timeout)

    def serve_unix(self, path: str) -> None:
        if os.path.exists(path):
            os.unlink(path)
        srv = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
        srv.bind(path)
        srv.listen(4)
        srv.settimeout(0.2)

        def accept_loop() -> None:
            while not self._stop.is_set():
                try:
                    conn, _ = srv.accept()
                except socket.timeout:
                    continue
                except OSError:
                    break
                threading.Thread(target=self._client, args=(conn,), daemon=True).start()
            srv.close()

        t = threading.Thread(target=accept_loop, name="can_mock-control", daemon=True)
        t.start()
        self._threads.append(t)

    def _client(self, conn: socket.socket) -> None:
        with conn, conn.makefile("rw", buffering=1) as f:
            for line in f:
                if not line.strip():
                    continue
                try:
                    f.write(self.command(line) + "\n")
                except queue.Empty:
                    f.write("error timeout\n")
                f.flush()

    def serve_stdin(self) -> None:
        def loop() -> None:
            for line in sys.stdin:
                if line.strip():
                    print(self.command(line), flush=True)
            self._stop.set()

        t = threading.Thread(target=loop, name="can_mock-stdin", daemon=True)
        t.start()
        self._threads.append(t)

    # -- main loop -----------------------------------------------------------------
    def _send(self, frames: list[pr.Frame]) -> None:
        for f in frames:
            if self._raw is not None:       # socketcan: one write per frame, no Message objects
                try:
                    self._raw.send(struct.pack("=IB3x8s", f.can_id, len(f.data), f.data))
                    continue
                except OSError as exc:
                    self.send_errors += 1
                    self.log(f"send {f.compact()} failed: {exc}")
                    continue
            try:
                self.bus.send(to_message(f), timeout=0.05)
            except can.CanError as exc:
                self.send_errors += 1
                self.log(f"send {f.compact()} failed: {exc}")

    def _run_commands(self) -> None:
        while True:
            try:
                line, reply = self.commands.get_nowait()
            except queue.Empty:
                return
            text, frames = execute(self.arm, line)
            self._send(frames)
            self._send(self.arm.settle())
            self.log(f"command {line.strip()!r}: {text}")
            if reply is not None:
                reply.put(text)

    def stop(self) -> None:
        self._stop.set()

    def run(self) -> None:
        next_tick = 0.0
        while not self._stop.is_set() and not self.arm.quit:
            msg = self.bus.recv(timeout=self.tick_interval)
            now = time.monotonic()
            if msg is not None:
                frame = to_frame(msg)
                self._send(self.arm.handle(frame, now))
                if frame.can_id == 0x404 and frame.data == b"\x30":
                    self.reply_latency.append(time.monotonic() - now)
                self._send(self.arm.settle(now))
            if now >= next_tick:
                self._send(self.arm.tick(now))
                self._send(self.arm.settle(now))
                next_tick = now + self.tick_interval
            if not self.commands.empty():
                self._run_commands()
        self._run_commands()
