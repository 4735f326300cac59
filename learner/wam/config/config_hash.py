"""The config hash: one number for "the same robot, tool and task configs".

Defined once, here and in common/config_hash.h (tests/learner/test_config_hash.py pins
both to the same values): FNV-1a 64 bit over, for each part in the order robot, tool,
task, the part's name, a NUL byte, the file's length as 8 bytes little-endian and the
file's bytes exactly as stored; a bare flange (tool "none") is a tool part of length 0.
Written as 16 lower-case hex digits. rt_ctrl sends it in `controller_status_t.config_hash`;
a run stores it (meta `config_hash`) and writes it into an exported strike. It catches a
controller and a learner given different files by mistake, not a forger.
"""

from __future__ import annotations

from pathlib import Path

__all__ = ["PARTS", "config_hash", "config_hash_files", "config_hash_texts"]

PARTS = ("robot", "tool", "task")
_OFFSET = 0xCBF29CE484222325
_PRIME = 0x100000001B3
_MASK = (1 << 64) - 1


def _fnv1a(h: int, data: bytes) -> int:
    for b in data:
        h = ((h ^ b) * _PRIME) & _MASK
    return h


def config_hash(parts: dict[str, bytes | None]) -> str:
    """The hash of the robot, tool and task bytes (tool None or b"": bare flange)."""
    h = _OFFSET
    for name in PARTS:
        data = parts.get(name) or b""
        h = _fnv1a(h, name.encode() + b"\0" + len(data).to_bytes(8, "little"))
        h = _fnv1a(h, data)
    return f"{h:016x}"


def config_hash_texts(texts: dict[str, str]) -> str:
    """The hash of config texts as the run store keeps them (read as UTF-8, unchanged)."""
    return config_hash({k: texts[k].encode("utf-8") for k in PARTS})


def config_hash_files(robot: Path, tool: Path | str | None, task: Path) -> str:
    """The hash of three files; tool None or "none" is the bare flange."""
    from learner.files import read_bytes  # bounded, regular files only

    bare = tool is None or str(tool) == "none"
    return config_hash({"robot": read_bytes(robot, "robot config"),
                        "tool": None if bare else read_bytes(tool, "tool config"), "task": read_bytes(task, "task config")})
