"""Checked decoding of the LCM messages the learner receives (WAM_RESULT, WAM_STATUS).

The generated LCM decoders trust the bytes: a truncated packet raises struct.error, a
huge string length reads the rest of the buffer, a NaN goes through. Anything on the
multicast group reaches the learner, so every message is decoded here and every field
checked before the pool looks at it; a message that fails raises `BadMessage` with a
short reason ("malformed: ..." or "invalid: field ...") and is dropped and counted.
"""

from __future__ import annotations

import math
import struct

import wamlcm

__all__ = ["BadMessage", "decode_result", "decode_status", "check_result", "check_status",
           "SESSION_MAX", "CONTROLLER_ID_MAX", "REASON_MAX", "ID_MAX", "TOKEN_LEN", "token_field", "token_of"]

R = wamlcm.rollout_result_t
S = wamlcm.controller_status_t

# Limits: rt_ctrl's own buffers (job.h session[64] with its NUL, --id 1-32 characters,
# lcm_bridge.h reason[512]); backends are "sim" or "can".
SESSION_MAX = 63
CONTROLLER_ID_MAX = 32
REASON_MAX = 511
BACKEND_MAX = 16
CONFIG_HASH_LEN = 16  # common/config_hash.h: 16 hex digits ("" from a controller that has none)
ID_MAX = 2**53  # sample ids, seeds and counters the learner creates stay far below this
TOKEN_LEN = 16  # policy_sample_t.token / rollout_result_t.token: int8_t[16] on the wire


def token_field(token: bytes) -> list[int]:
    """The 16 token bytes as the message's int8_t[16] field."""
    if len(token) != TOKEN_LEN:
        raise ValueError(f"token: {len(token)} bytes, not {TOKEN_LEN}")
    return list(struct.unpack(f"{TOKEN_LEN}b", token))


def token_of(msg: object) -> bytes:
    """The 16 token bytes of a policy_sample_t or rollout_result_t."""
    return struct.pack(f"{TOKEN_LEN}b", *msg.token)
STATUS_CODES = (R.STATUS_OK, R.STATUS_REJECTED, R.STATUS_FAULT, R.STATUS_ABORTED)
MODES = (S.MODE_IDLE, S.MODE_HOLD, S.MODE_PREPARE, S.MODE_PLAYBACK, S.MODE_FAULT)
# Outcome fields that are legitimately infinite (sim/outcome.c: no net crossing, the
# shuttle never came near the racket); no field may be NaN.
_MAY_BE_INF = frozenset({"net_clearance", "min_racket_distance"})
_RESULT_FLOATS = ("landing_x", "landing_y", "net_clearance", "min_racket_distance", "reward",
                  "max_tracking_error", "sim_time", "wall_time", "impact_speed")
_STATUS_FLOATS = ("rate_hz", "compute_median_us", "compute_p99_us", "wake_latency_median_us",
                  "wake_latency_p99_us", "wake_latency_max_us")


class BadMessage(ValueError):
    """A message that cannot be used; `reason` says why (logged and counted)."""

    def __init__(self, kind: str, reason: str) -> None:
        super().__init__(f"{kind}: {reason}")
        self.kind = kind  # "malformed" (not decodable) or "invalid" (a field out of range)
        self.reason = reason


def _decode(cls: type, data: bytes) -> object:
    try:
        return cls.decode(data)
    except Exception as exc:  # struct.error, ValueError (fingerprint), anything else of the decoder
        raise BadMessage("malformed", f"{type(exc).__name__}: {exc}"[:200]) from None


def _string(msg: object, name: str, limit: int, min_len: int = 0) -> None:
    v = getattr(msg, name)
    if not isinstance(v, str) or not min_len <= len(v) <= limit:
        raise BadMessage("invalid", f"{name} length {len(v) if isinstance(v, str) else '?'} outside [{min_len}, {limit}]")
    if "\x00" in v or "\ufffd" in v:
        raise BadMessage("invalid", f"{name} holds a NUL or non-UTF-8 byte")


def _int(msg: object, name: str, lo: int, hi: int) -> None:
    v = getattr(msg, name)
    if not lo <= v <= hi:
        raise BadMessage("invalid", f"{name} = {v} outside [{lo}, {hi}]")


def check_result(m: object) -> object:
    _string(m, "session", SESSION_MAX)
    _string(m, "controller_id", CONTROLLER_ID_MAX, 1)
    _string(m, "reason", REASON_MAX)
    if m.status not in STATUS_CODES:
        raise BadMessage("invalid", f"status = {m.status} not one of {STATUS_CODES}")
    _int(m, "iteration", 0, 2**31 - 1)
    _int(m, "sample_index", 0, 2**31 - 1)
    _int(m, "sample_id", 0, ID_MAX)
    _int(m, "attempt", 0, 2**31 - 1)
    _int(m, "safety_events", 0, 2**31 - 1)
    for name in _RESULT_FLOATS:
        v = getattr(m, name)
        if math.isnan(v) or (math.isinf(v) and name not in _MAY_BE_INF):
            raise BadMessage("invalid", f"{name} = {v} is not finite")
    if m.status == R.STATUS_OK and not (m.max_tracking_error >= 0 and m.sim_time >= 0 and m.wall_time >= 0):
        raise BadMessage("invalid", "negative time or tracking error in an OK result")
    return m


def check_status(m: object) -> object:
    _string(m, "controller_id", CONTROLLER_ID_MAX, 1)
    _string(m, "backend", BACKEND_MAX)
    _string(m, "fault_reason", REASON_MAX)
    _string(m, "config_hash", CONFIG_HASH_LEN)
    if m.mode not in MODES:
        raise BadMessage("invalid", f"mode = {m.mode} not one of {MODES}")
    _int(m, "current_sample_id", -1, ID_MAX)
    for name in ("cycles", "overruns", "rollouts_done", "samples_rejected", "command_seq", "commands_refused",
                 "auth_dropped"):
        _int(m, name, 0, 2**63 - 1)
    for name in _STATUS_FLOATS:
        if not math.isfinite(getattr(m, name)):
            raise BadMessage("invalid", f"{name} = {getattr(m, name)} is not finite")
    return m


def decode_result(data: bytes) -> object:
    """A checked rollout_result_t, or BadMessage."""
    return check_result(_decode(R, data))


def decode_status(data: bytes) -> object:
    """A checked controller_status_t, or BadMessage."""
    return check_status(_decode(S, data))
