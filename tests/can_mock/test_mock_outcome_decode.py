"""can_mock's outcome stand-in against hostile LCM bytes: every message it reads is
decoded checked; truncated, wrong-fingerprint and out-of-range messages are dropped and
counted, never raised out of the LCM handler (in-process LCM, memq://)."""

from __future__ import annotations

import math
import struct
from pathlib import Path

import pytest

from can_mock.arm import MockArm
from can_mock.outcome import OutcomeStandIn
from can_mock.physics import StaticPlant
from can_mock.arm import RobotConfig
from tests.fuzz_py.targets import _sample, _state, _status
from wamlcm import channels

ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture
def stand_in() -> OutcomeStandIn:
    arm = MockArm(robot=RobotConfig.load(str(ROOT / "config/wam7.toml")), plant=StaticPlant((0.0,) * 7, 0.002),
                  period=0.002, awake=False)
    return OutcomeStandIn(arm, "ctl-0", str(ROOT / "config/tasks/wam_badminton.toml"), lcm_url="memq://")


def _n_weights(data: bytes, n: int) -> bytes:
    off = 8 + 8 + 4 + 5 + 4 + 4 + 8 + 4 + 16 + 8 + 3 * 56 + 8 + 8 + 4  # policy_sample_t up to n_weights
    return data[:off] + struct.pack(">i", n) + data[off + 4:]


def test_hostile_messages_are_dropped_and_counted(stand_in: OutcomeStandIn) -> None:
    good = _sample().encode()
    for data in (good[:18], b"\x00" * 8 + good[8:], _n_weights(good, -5), _n_weights(good, 2**30),
                 _sample(t_hit=math.nan).encode(), _sample(session="s" * 100).encode(), _sample(sample_id=-1).encode()):
        stand_in._on_sample(channels.SAMPLE_PREFIX + "ctl-0", data)
    for data in (_status().encode()[:18], _status(mode=9).encode(), _status(current_sample_id=-9).encode()):
        stand_in._on_status(channels.STATUS, data)
    for data in (_state().encode()[:30], _state(q=[math.nan] * 7).encode()):
        stand_in._on_state(channels.STATE_PREFIX + "ctl-0", data)
    assert stand_in.dropped == {"sample": 7, "status": 3, "state": 2}
    assert not stand_in.samples and stand_in.pending is None
    # Through LCM itself: the handler thread's handle() must survive them too.
    stand_in.lc.publish(channels.SAMPLE_PREFIX + "ctl-0", good[:18])
    stand_in.lc.publish(channels.SAMPLE_PREFIX + "ctl-0", good)
    stand_in.lc.handle_timeout(200)
    stand_in.lc.handle_timeout(200)
    assert stand_in.dropped["sample"] == 8 and list(stand_in.samples) == [3]


def test_a_valid_status_still_starts_the_serve(stand_in: OutcomeStandIn) -> None:
    stand_in._on_sample(channels.SAMPLE_PREFIX + "ctl-0", _sample().encode())
    stand_in._on_status(channels.STATUS, _status(mode=3, current_sample_id=3).encode())
    assert stand_in.pending is not None and stand_in.pending.sample_id == 3
    assert stand_in.dropped == {"sample": 0, "status": 0, "state": 0}
