"""The bounds check of a raw LCM packet against its type's layout, before the lcm-gen
decoder sees a byte (installed as wamlcm.wire; the layouts are wamlcm.wire_layout,
generated from lcmtypes/*.lcm by lcmtypes/gen_wire.py, with the caps the .lcm files
declare as consts). The same walk as rt_ctrl/runtime/wire/lcm_wire.c, with the same reasons:

the fingerprint; then field by field, every field within the bytes left; a string's
length field in 1..the bytes left, its last byte NUL and no other, at most <FIELD>_MAX
characters; a variable array's count (an earlier integer field) in 0..<DIM>_MAX; and
the total size, which must match the fields exactly.

`decode(cls, data)` is the one way a receiver turns bytes into a message: the check,
then `cls.decode`. Anything wrong raises `WireError` with the reason.
"""

from __future__ import annotations

import struct
from typing import Any

from .wire_layout import LAYOUTS

__all__ = ["WireError", "check", "decode"]

_SIZE = {"I8": 1, "U8": 1, "I16": 2, "I32": 4, "I64": 8, "F32": 4, "F64": 8}
_INT = {"I8": ">b", "U8": ">B", "I16": ">h", "I32": ">i", "I64": ">q"}


class WireError(ValueError):
    """A packet that is not a well-formed message of its type; str() is the reason."""


def check(cls: type, data: bytes) -> None:
    """Raise WireError unless `data` is a well-formed `cls` (an lcm-gen class)."""
    name = cls.__name__
    layout = LAYOUTS[name]
    n = len(data)
    if n < 8:
        raise WireError(f"truncated: {n} bytes, the fingerprint needs 8")
    fp, want = data[:8], cls._get_packed_fingerprint()
    if fp != want:
        raise WireError(f"fingerprint 0x{fp.hex()} is not {name}'s 0x{want.hex()}")
    pos = 8
    ival: list[int] = []
    first: str | None = None  # a bad string does not stop the walk; its reason stands
    for fname, kind, fixed, var_index, var_max, str_max in layout:
        ival.append(0)
        if kind == "STR":
            if n - pos < 4:
                raise WireError(first or f"truncated: {n} bytes, {fname} needs {pos + 4}")
            (sl,) = struct.unpack_from(">i", data, pos)
            left = n - pos - 4
            if not 1 <= sl <= left:
                raise WireError(first or f"{fname}: length field {sl} outside 1..{left} (bytes left)")
            s = data[pos + 4:pos + 4 + sl]
            chars = sl - 1
            if first is None:
                if s[-1] != 0:
                    first = f"{fname}: not NUL-terminated (byte {chars + 1} of {sl} is 0x{s[-1]:02x})"
                elif 0 in s[:-1]:
                    first = f"{fname}: embedded NUL at byte {s.index(0) + 1} of {chars} characters"
                elif chars > str_max:
                    first = f"{fname}: length {chars} exceeds {str_max}"
            pos += 4 + sl
            continue
        count = fixed
        if var_index >= 0:
            d = ival[var_index]
            if not 0 <= d <= var_max:
                raise WireError(first or f"{layout[var_index][0]}: {d} outside 0..{var_max}")
            count *= d
        size = count * _SIZE[kind]
        if size > n - pos:
            raise WireError(first or f"truncated: {n} bytes, {fname} needs {pos + size}")
        if count == 1 and var_index < 0 and kind in _INT:
            ival[-1] = struct.unpack_from(_INT[kind], data, pos)[0]
        pos += size
    if first is not None:
        raise WireError(first)
    if pos != n:
        raise WireError(f"size: {n} bytes, expected {pos}")


def decode(cls: type, data: bytes) -> Any:
    """The message in `data`, checked (WireError) before `cls.decode` reads it."""
    if not isinstance(data, (bytes, bytearray, memoryview)):
        raise WireError(f"not bytes: {type(data).__name__}")
    data = bytes(data)
    check(cls, data)
    try:
        return cls.decode(data)
    except Exception as exc:  # the check passed: the decoder must not fail, but never let it out
        raise WireError(f"decoder: {type(exc).__name__}: {exc}"[:200]) from None
