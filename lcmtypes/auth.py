"""Optional authentication of LCM messages with a lab key (the C side: rt_ctrl/runtime/wire/msg_auth.h).

With a key every message on every channel carries a 44-byte trailer after its LCM bytes:

    LCM encoding | b"WAM\\x01" | utime (int64 µs since the epoch, big-endian) |
    HMAC-SHA256(key, channel | 0x00 | LCM encoding | b"WAM\\x01" | utime)

A receiver with the key verifies and strips the trailer before anything decodes the
packet: no trailer, a wrong MAC (another key, a changed byte, another channel) or a utime
more than MAX_AGE_US from its clock (a replay from another session) and the packet is
dropped and counted in `dropped` by reason. Without a key packets pass unchanged. The
learner, its controllers and the observers must agree: the same key everywhere, or none
(docs/training.md "Trust model"). Installed as wamlcm.auth, beside wamlcm.checks, so the learner
and can_mock share it. `tests/learner/test_msg_auth.py` pins this file to the
C one with a shared test vector.

The key file (`--lab-key FILE`, or the file named by $WAM_LAB_KEY): a regular file, not
readable by group or others (mode 0600), at most FILE_MAX bytes; its content without
trailing white space is the key, at least KEY_MIN bytes (`openssl rand -hex 32 > FILE`).
"""

from __future__ import annotations

import hashlib
import hmac
import os
import stat
import struct
import time
from pathlib import Path
from typing import Callable

__all__ = ["MsgAuth", "LabKeyError", "load_key", "ENV", "TRAILER", "MAX_AGE_US", "KEY_MIN"]

ENV = "WAM_LAB_KEY"
MAGIC = b"WAM\x01"
HEAD_LEN = 12
MAC_LEN = 32
TRAILER = HEAD_LEN + MAC_LEN
MAX_AGE_US = 10_000_000
KEY_MIN = 32
FILE_MAX = 4096
REASONS = ("missing", "stale", "bad_mac")

Handler = Callable[[str, bytes], None]


class LabKeyError(ValueError):
    """A key file that cannot be used; the message is one line naming the file and the rule."""


def load_key(path: str | Path) -> bytes:
    p = str(path)
    try:
        fd = os.open(p, os.O_RDONLY | os.O_NONBLOCK | os.O_CLOEXEC)
    except OSError as exc:
        raise LabKeyError(f"--lab-key {p}: {exc.strerror}") from None
    try:
        st = os.fstat(fd)
        if not stat.S_ISREG(st.st_mode):
            raise LabKeyError(f"--lab-key {p}: not a regular file")
        if st.st_mode & 0o077:
            raise LabKeyError(f"--lab-key {p}: mode {stat.S_IMODE(st.st_mode):04o} lets group or others read it; "
                              f"chmod 600 {p}")
        data = os.read(fd, FILE_MAX + 1)
    except OSError as exc:
        raise LabKeyError(f"--lab-key {p}: {exc.strerror}") from None
    finally:
        os.close(fd)
    if len(data) > FILE_MAX:
        raise LabKeyError(f"--lab-key {p}: larger than {FILE_MAX} bytes")
    key = data.rstrip(b"\n\r \t")
    if len(key) < KEY_MIN:
        raise LabKeyError(f"--lab-key {p}: {len(key)} bytes of key, need at least {KEY_MIN} "
                          f"(e.g. openssl rand -hex 32 > {p})")
    return key


class MsgAuth:
    """Seal messages out and open messages in (module doc); a no-op without a key."""

    def __init__(self, key: bytes | None = None, *, clock: Callable[[], float] = time.time) -> None:
        if key is not None and len(key) < KEY_MIN:
            raise LabKeyError(f"lab key: {len(key)} bytes, need at least {KEY_MIN}")
        self.key = key
        self.clock = clock
        self.dropped = {r: 0 for r in REASONS}

    @classmethod
    def from_file(cls, path: str | Path | None) -> "MsgAuth":
        """The key of `path`, else of the file $WAM_LAB_KEY names, else none."""
        path = path or os.environ.get(ENV) or None
        return cls(load_key(path) if path else None)

    @property
    def enabled(self) -> bool:
        return self.key is not None

    @property
    def dropped_total(self) -> int:
        return sum(self.dropped.values())

    def _mac(self, channel: str, payload: bytes, head: bytes) -> bytes:
        assert self.key is not None
        return hmac.new(self.key, channel.encode() + b"\x00" + payload + head, hashlib.sha256).digest()

    def seal(self, channel: str, data: bytes, utime_us: int | None = None) -> bytes:
        if self.key is None:
            return data
        t = int(self.clock() * 1e6) if utime_us is None else int(utime_us)
        head = MAGIC + struct.pack(">q", t)
        return data + head + self._mac(channel, data, head)

    def check(self, channel: str, data: bytes) -> tuple[bytes | None, str]:
        """(the LCM bytes, "") or (None, the reason: one of REASONS)."""
        if self.key is None:
            return data, ""
        if len(data) < TRAILER or data[-TRAILER:-TRAILER + 4] != MAGIC:
            return None, "missing"
        body, head, mac = data[:-TRAILER], data[-TRAILER:-MAC_LEN], data[-MAC_LEN:]
        if not hmac.compare_digest(self._mac(channel, body, head), mac):
            return None, "bad_mac"
        t = struct.unpack(">q", head[4:])[0]
        if abs(int(self.clock() * 1e6) - t) > MAX_AGE_US:
            return None, "stale"
        return body, ""

    def open(self, channel: str, data: bytes) -> bytes | None:
        """The LCM bytes of a packet, or None (dropped and counted)."""
        body, why = self.check(channel, data)
        if body is None:
            self.dropped[why] += 1
        return body

    def wrap(self, handler: Handler, on_drop: Callable[[str, str, int], None] | None = None) -> Handler:
        """An LCM handler that opens each packet first and passes only authentic LCM bytes
        on; `on_drop(channel, reason, size)` is told of every packet dropped."""
        def opened(channel: str, data: bytes) -> None:
            body, why = self.check(channel, data)
            if body is None:
                self.dropped[why] += 1
                if on_drop is not None:
                    on_drop(channel, why, len(data))
                return
            handler(channel, body)
        return opened if self.key is not None else handler

    def subscribe(self, lc: object, channel: str, handler: Handler,
                  on_drop: Callable[[str, str, int], None] | None = None) -> object:
        return lc.subscribe(channel, self.wrap(handler, on_drop))

    def publish(self, lc: object, channel: str, data: bytes) -> None:
        lc.publish(channel, self.seal(channel, data))
