"""The lab-key trailer of lcmtypes/auth.py: the test vector shared with the C side
(tests/c/test_msg_auth.c), what is refused, and the key file rules."""

from __future__ import annotations

import os
from pathlib import Path

import pytest
from wamlcm import channels

from wamlcm.auth import MAX_AGE_US, TRAILER, LabKeyError, MsgAuth, load_key

KEY = b"0123456789abcdef0123456789abcdef"
T0 = 1700000000000000
# rt_ctrl/runtime/wire/msg_auth.c makes the same trailer (tests/c/test_msg_auth.c VECTOR).
VECTOR = "57414d0100060a24181e4000dc92878bb04a0fde687e281d201f287c0e3248f8f66fb925ceab6bbcb6e17988"


def at(t_us: int) -> MsgAuth:
    return MsgAuth(KEY, clock=lambda: t_us / 1e6)


def test_the_trailer_is_the_c_one() -> None:
    sealed = at(T0).seal(channels.RESULT, bytes(range(10)), utime_us=T0)
    assert len(sealed) == 10 + TRAILER and sealed[10:].hex() == VECTOR


def test_open_accepts_only_an_authentic_fresh_packet_on_its_channel() -> None:
    a = at(T0)
    sealed = a.seal(channels.RESULT, b"payload")
    assert a.open(channels.RESULT, sealed) == b"payload"
    assert a.open(channels.STATUS, sealed) is None                       # another channel
    assert MsgAuth(KEY + b"x", clock=a.clock).open(channels.RESULT, sealed) is None  # another key
    assert a.open(channels.RESULT, b"payload") is None                    # no trailer
    for i in range(len(sealed)):
        bad = bytearray(sealed)
        bad[i] ^= 1
        assert a.open(channels.RESULT, bytes(bad)) is None, i
    assert at(T0 + MAX_AGE_US + 1_000_000).open(channels.RESULT, sealed) is None  # a replay, later
    assert at(T0 - MAX_AGE_US - 1_000_000).open(channels.RESULT, sealed) is None  # from the future
    assert a.dropped["bad_mac"] >= 3 and a.dropped["missing"] >= 1
    none = MsgAuth()
    assert none.seal(channels.RESULT, b"x") == b"x" and none.open(channels.RESULT, b"x") == b"x"


def test_key_files(tmp_path: Path) -> None:
    f = tmp_path / "lab.key"
    f.write_bytes(KEY + b"\n")
    f.chmod(0o600)
    assert load_key(f) == KEY
    f.chmod(0o640)
    with pytest.raises(LabKeyError, match=r"mode 0640 lets group or others read it; chmod 600"):
        load_key(f)
    f.write_bytes(b"short\n")
    f.chmod(0o600)
    with pytest.raises(LabKeyError, match=r"5 bytes of key, need at least 32"):
        load_key(f)
    with pytest.raises(LabKeyError, match="not a regular file"):
        load_key(tmp_path)
    with pytest.raises(LabKeyError, match="No such file"):
        load_key(tmp_path / "none")


def test_from_file_falls_back_to_the_environment(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    f = tmp_path / "lab.key"
    f.write_bytes(KEY)
    os.chmod(f, 0o600)
    monkeypatch.delenv("WAM_LAB_KEY", raising=False)
    assert not MsgAuth.from_file(None).enabled
    monkeypatch.setenv("WAM_LAB_KEY", str(f))
    assert MsgAuth.from_file(None).key == KEY
