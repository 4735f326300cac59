"""Write the seed corpora of the C fuzz targets (tests/fuzz/corpus/<target>/) from
valid messages. Run from the repository root with the project's venv (it needs the
generated LCM Python types): .venv/bin/python tests/fuzz/make_corpus.py"""

from __future__ import annotations

import shutil
import struct
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
OUT = ROOT / "tests" / "fuzz" / "corpus"
sys.path.insert(0, str(ROOT / "tests" / "integration"))


def sample_seeds() -> dict[str, bytes]:
    from rt_ctrl_util import strike_sample

    seeds = {}
    for i, (nb, sess, t_hit, t_end) in enumerate([(5, "run-1", 0.5, 0.8), (5, "", 0.4, 0.4),
                                                  (5, "x" * 63, 0.6, 1.0), (1, "s", 0.5, 0.6),
                                                  (10, "long-basis", 0.5, 0.9)]):
        m = strike_sample(100 + i, session=sess, n_basis=nb, t_hit=t_hit, t_end=t_end, token=bytes(range(16)))
        m.utime = 1_700_000_000_000_000
        m.weights = [0.05 * ((k % 5) - 2) for k in range(m.n_weights)]
        seeds[f"valid_{i}"] = m.encode()
    good = bytearray(seeds["valid_0"])
    neg = bytearray(good)
    neg[16:20] = struct.pack(">i", -1)
    seeds["session_len_negative"] = bytes(neg)
    s = 20 + len("run-1") + 1
    big = bytearray(good)
    big[s + 232:s + 236] = struct.pack(">i", 1 << 28)
    seeds["n_weights_2_28"] = bytes(big)
    unterminated = bytearray(good)
    unterminated[20 + len("run-1")] = ord("X")
    seeds["session_unterminated"] = bytes(unterminated)
    seeds["truncated"] = bytes(good[:60])
    return seeds


def rec(flags: int, can_id: int, data: bytes) -> bytes:
    d = data.ljust(8, b"\0")
    return bytes([flags]) + struct.pack("<H", can_id) + bytes([len(data)]) + d


def pos(counts: int) -> bytes:
    u = counts & 0x3FFFFF
    return bytes([0x80 | (u >> 16), (u >> 8) & 0xFF, u & 0xFF])


def can_seeds() -> dict[str, bytes]:
    replies = b"".join(rec(0, 0x400 | p << 5 | 3, pos(1000 * p)) for p in range(1, 8))
    active = rec(0, 0x546, bytes([0x88, 0, 2, 0]))           # safety MODE = ACTIVE
    idle = rec(0, 0x546, bytes([0x88, 0, 1, 0]))
    cycle_end = rec(2, 0x7FF, b"")
    seeds = {
        "cycles_ok": (replies[:-12] + rec(2, 0x4E3, pos(7000))) * 6,
        "activate_then_torque": idle + cycle_end + active + cycle_end + rec(6, 0x4E3, pos(5)) * 20,
        "late_replies": rec(0x52, 0x423, pos(1)) + rec(6, 0x443, pos(2)) * 8,
        "error_frames": rec(1, 0x040, b"\0\0\0\0\0\0\0\0") + rec(3, 0x004, bytes([0, 0x04])) * 3,
        "torque_and_pendant": rec(2, 0x401, bytes.fromhex("AA0193F9C7FFE001"))
                              + rec(2, 0x546, bytes([0xAB, 0, 0x49, 0x12, 0x38, 0x0D])),
        "broadcast_540": rec(6, 0x540, bytes([0x88, 0, 0, 0])) * 4,
        "marker_stat": rec(6, 0x466, bytes([0x85, 0, 2, 0])) * 4,
    }
    return seeds


def toml_seeds() -> dict[str, bytes]:
    seeds = {p.name: p.read_bytes() for p in [ROOT / "config" / "wam7.toml",
                                              ROOT / "config" / "racket.toml",
                                              ROOT / "config" / "tasks" / "wam_badminton.toml"]}
    seeds["small"] = b'[a]\nx = 1\ny = [1.5, -2e3, +3_000]\ns = "q\\n"\nt = \'lit\'\nb = true\n'
    seeds["matrix"] = b"[m]\nv = [\n [1, 2], # c\n [3, 4],\n]\n"
    seeds["can"] = b'[can]\nmissed_reply_cycles = 3\nzero_policy = "home"\nerror_faults = ["busoff"]\n'
    return seeds


def strike_seeds() -> dict[str, bytes]:
    import json

    dmp = {"n_basis": 5, "q_start": [0.0, 0.6, 0.0, 1.6, 0.0, 0.2, 0.0], "q_hit": [0.5, 0.9, 0.2, 1.0, 0.3, -0.2, 0.5],
           "qd_hit": [1.2, 0.8, 0.4, -1.5, 1.0, -0.8, 1.0], "t_hit": 0.5, "t_end": 0.8,
           "weights": [[0.05 * ((k % 5) - 2) for k in range(5)] for _ in range(7)]}
    doc = {"format": "wam-risk-strike", "version": 1, "config_hash": "f35d3f1e2a90bdb2", "rate_hz": 500.0,
           "noise_seed": 4611686018427387904, "dmp": dmp, "theta": [0.0] * 43,
           "configs": {"robot": "config/robot.toml"}, "source": {"run": "runs/r\u00e9", "description": "sample 3"},
           "units": {"q_hit": "rad"}, "outcome": {"returned": 1, "landing_x": 3.25, "reward": None}}
    seeds = {"valid": json.dumps(doc, indent=1).encode(), "valid_compact": json.dumps(doc).encode(),
             "valid_ascii": json.dumps({**doc, "source": {"description": "r\u00e9 \ud83d\ude00"}}).encode()}
    seeds["bad_rows"] = json.dumps({**doc, "dmp": {**dmp, "weights": dmp["weights"][:6]}}).encode()
    seeds["nested"] = b"[" * 20 + b"]" * 20
    seeds["control_chars"] = json.dumps({**doc, "source": {"description": "a\u001b[2J\u009b"}}).encode()
    seeds["bad_utf8"] = json.dumps({**doc, "source": {"description": "XX"}}).encode().replace(b'"XX"', b'"\xff\xc0\xaf"')
    seeds["duplicate"] = json.dumps(doc).encode().replace(b'"version": 1,', b'"version": 1, "version": 1,')
    return seeds


def command_seeds() -> dict[str, bytes]:
    import wamlcm

    def cmd(cid: str, command: int) -> bytes:
        m = wamlcm.controller_command_t()
        m.utime, m.controller_id, m.command = 1_700_000_000_000_000, cid, command
        return m.encode()
    return {"reactivate": cmd("cp9", 1), "other_controller": cmd("sim0", 1), "unknown": cmd("cp9", 9),
            "id_32": cmd("x" * 32, 1)}


def estimate_seeds() -> dict[str, bytes]:
    sys.path.insert(0, str(ROOT))
    from tests.fuzz_py.targets import _estimate

    return {"valid_0": _estimate().encode(), "valid_1": _estimate(sample_id=0, t_obs=0.0, source="").encode(),
            "negative_t_obs": _estimate(t_obs=-0.5).encode(), "nan_velocity": _estimate(velocity=[float("nan"), 0.0, 1.0]).encode(),
            "source_31": _estimate(source="s" * 31).encode()}


def wire_seeds(typ: str):
    """Valid messages of one type (the Python targets' seeds), for fuzz_wire_<type>."""
    def seeds() -> dict[str, bytes]:
        if typ == "controller_command_t":
            return command_seeds()
        sys.path.insert(0, str(ROOT))
        from tests.fuzz_py.targets import _type_seeds

        return {f"valid_{i}": b for i, b in enumerate(_type_seeds(typ))}
    return seeds


def main() -> None:
    import wamlcm.wire_layout

    targets = [("rt_ctrl__policy_sample_t", sample_seeds), ("rt_ctrl__controller_command_t", command_seeds),
               ("rt_ctrl__serve_estimate_t", estimate_seeds),
               ("can", can_seeds), ("toml", toml_seeds), ("strike", strike_seeds)]
    targets += [(f"wire_{t}", wire_seeds(t)) for t in wamlcm.wire_layout.LAYOUTS]
    for name, fn in targets:
        d = OUT / name
        if d.exists():
            shutil.rmtree(d)
        d.mkdir(parents=True)
        for k, v in fn().items():
            (d / k).write_bytes(v)
        print(f"{d.relative_to(ROOT)}: {len(list(d.iterdir()))} seeds")


if __name__ == "__main__":
    main()
