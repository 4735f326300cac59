"""The worker pool's LCM handlers against hostile bytes and forged results (in-process
LCM, memq://): nothing raises out of a handler, every dropped message is counted by
reason, and only a result from the controller and attempt a sample was sent with, echoing
the token of that send, counts; with a lab key, only authenticated ones."""

from __future__ import annotations

import math
import struct
import time

import numpy as np
import pytest
import wamlcm
from wamlcm import channels

from wamlcm import checks as wire
from wamlcm.auth import MsgAuth
from learner.wam.strike.strike import Strike
from learner.wam.pool.workers import Job, WorkerPool

R = wamlcm.rollout_result_t
S = wamlcm.controller_status_t


def result(**kw: object) -> R:
    m = R()
    m.utime, m.session, m.iteration, m.sample_index, m.sample_id, m.attempt = 1, "sess", 0, 0, 0, 0
    m.controller_id, m.status, m.reason = "ctl-0", R.STATUS_OK, ""
    m.hit, m.cleared_net, m.landed_in, m.returned = True, True, True, True
    m.landing_x, m.landing_y, m.net_clearance, m.min_racket_distance, m.reward = 3.0, 0.5, 0.4, 0.0, 1.0
    m.safety_events, m.max_tracking_error, m.sim_time, m.wall_time = 0, 0.01, 2.0, 0.1
    for k, v in kw.items():
        setattr(m, k, v)
    return m


def status(**kw: object) -> S:
    m = S()
    m.utime, m.controller_id, m.backend, m.mode, m.busy, m.current_sample_id = 1, "ctl-0", "sim", S.MODE_HOLD, False, -1
    m.fault_reason, m.cycles, m.overruns, m.rate_hz = "", 10, 0, 500.0
    m.compute_median_us = m.compute_p99_us = m.wake_latency_median_us = m.wake_latency_p99_us = 1.0
    m.wake_latency_max_us, m.rollouts_done, m.samples_rejected = 1.0, 0, 0
    for k, v in kw.items():
        setattr(m, k, v)
    return m


def _huge_string_length(data: bytes) -> bytes:
    # rollout_result_t: fingerprint (8), utime (8), then the session string's length (4).
    return data[:16] + struct.pack(">I", 0xFFFFFFF0) + data[20:]


GOOD = result().encode()
MALFORMED = {
    "truncated 18 bytes": GOOD[:18],
    "truncated by one": GOOD[:-1],
    "empty": b"",
    "wrong fingerprint": b"\x00" * 8 + GOOD[8:],
    "huge string length": _huge_string_length(GOOD),
    "random": bytes(np.random.default_rng(0).integers(0, 256, 300, dtype=np.uint8)),
    # Over a cap of lcmtypes/rollout_result_t.lcm or not a C string: the layout check.
    "overlong session": result(session="s" * (R.SESSION_MAX + 1)).encode(),
    "overlong reason": result(reason="r" * 5000).encode(),
    "NUL in controller id": result(controller_id="ctl\x00-0").encode(),
}
INVALID = {
    "NaN reward": result(reward=math.nan),
    "NaN landing": result(landing_x=math.nan),
    "infinite reward": result(reward=math.inf),
    "empty controller id": result(controller_id=""),
    "status out of range": result(status=9),
    "negative sample id": result(sample_id=-4),
    "negative attempt": result(attempt=-1),
}


@pytest.mark.parametrize("name", sorted(MALFORMED))
def test_malformed_result_bytes_raise_bad_message_only(name: str) -> None:
    with pytest.raises(wire.BadMessage) as exc:
        wire.decode_result(MALFORMED[name])
    assert exc.value.kind == "malformed"


@pytest.mark.parametrize("name", sorted(INVALID))
def test_out_of_range_result_fields_are_invalid(name: str) -> None:
    with pytest.raises(wire.BadMessage) as exc:
        wire.decode_result(INVALID[name].encode())
    assert exc.value.kind == "invalid"


def test_legitimate_infinities_pass() -> None:
    m = wire.decode_result(result(net_clearance=-math.inf, min_racket_distance=math.inf).encode())
    assert m.net_clearance == -math.inf


def test_status_checks() -> None:
    assert wire.decode_status(status().encode()).controller_id == "ctl-0"
    for bad in (status(mode=11), status(rate_hz=math.nan), status(controller_id="x" * 40), status(current_sample_id=-7)):
        with pytest.raises(wire.BadMessage):
            wire.decode_status(bad.encode())
    with pytest.raises(wire.BadMessage):
        wire.decode_status(status().encode()[:18])


@pytest.fixture
def pool():
    p = WorkerPool("sess", lcm_url="memq://", heartbeat_timeout=5.0)
    yield p
    p.close()


def test_handlers_never_raise_and_count_by_reason(pool: WorkerPool) -> None:
    events: list[str] = []
    pool.on_event = lambda kind, detail, sid, wid: events.append(kind)
    for data in MALFORMED.values():
        pool.dispatcher.handle_result(channels.RESULT, data)
        pool.supervisor.handle_status(channels.STATUS, data)
    for m in INVALID.values():
        pool.dispatcher.handle_result(channels.RESULT, m.encode())
    pool.supervisor.handle_status(channels.STATUS, status(mode=42).encode())
    # Over the real LCM path too: lc.handle() must not see an exception.
    pool.lc.publish(channels.RESULT, GOOD[:18])
    pool.lc.publish(channels.STATUS, GOOD[:18])
    pool.poll(0.5)
    assert pool.counters["malformed"] == len(MALFORMED) + 1
    assert pool.counters["invalid"] == len(INVALID)
    assert pool.counters["status_malformed"] == len(MALFORMED) + 1
    assert pool.counters["status_invalid"] == 1
    assert pool.counters["accepted"] == 0 and not pool.seen
    assert events.count("dropped_malformed") == len(MALFORMED) + 1


def _strike() -> Strike:
    return Strike(np.zeros(7), np.full(7, 0.1), np.zeros(7), 0.5, 0.8, np.zeros((7, 5)))


def test_only_results_from_the_controller_attempt_and_token_sent_count(pool: WorkerPool) -> None:
    """A fake controller answers on memq; before it, a forger answers every sample with an
    OK result from "evil", another with the right controller but a wrong attempt, one with
    the right controller and attempt but not the sample's token (what a forger who reads
    only WAM_STATUS and WAM_RESULT can send), and a replay of an accepted result comes
    after: only the real results are accepted."""
    sent: list[object] = []
    pool.lc.subscribe(channels.SAMPLE_PREFIX + "ctl-0", lambda ch, data: sent.append(wamlcm.policy_sample_t.decode(data)))
    pool.lc.publish(channels.STATUS, status().encode())
    assert pool.attach(1, wait_s=2.0) == ["ctl-0"]
    real_reward = {i: -0.5 - i for i in range(6)}
    answered: set[int] = set()
    accepted: dict[int, object] = {}

    def controller_tick() -> None:
        pool.lc.publish(channels.STATUS, status().encode())
        for s in sent:
            if s.sample_id in answered:
                continue
            answered.add(s.sample_id)
            ids = dict(session=s.session, iteration=s.iteration, sample_index=s.sample_index, sample_id=s.sample_id,
                       token=s.token)
            pool.lc.publish(channels.RESULT, result(controller_id="evil", attempt=s.attempt, reward=1.0, **ids).encode())
            pool.lc.publish(channels.RESULT, result(attempt=s.attempt + 7, reward=1.0, **ids).encode())
            guessed = dict(ids, token=[0] * 16)
            pool.lc.publish(channels.RESULT, result(attempt=s.attempt, reward=1.0, **guessed).encode())
            pool.lc.publish(channels.RESULT, result(attempt=s.attempt, reward=real_reward[s.sample_id], returned=False,
                                                 **ids).encode())
            pool.lc.publish(channels.RESULT, result(attempt=s.attempt, reward=1.0, **ids).encode())  # replayed copy

    jobs = [Job(i, 0, i, 100 + i, _strike()) for i in range(6)]
    t0 = time.monotonic()
    pool.run(jobs, lambda j, m: accepted.__setitem__(j.sample_id, m), controller_tick)
    assert time.monotonic() - t0 < 10
    pool.poll(0.2)
    assert sorted(accepted) == list(range(6))
    assert all(m.controller_id == "ctl-0" and m.reward == real_reward[i] for i, m in accepted.items())
    assert pool.counters["accepted"] == 6
    assert pool.counters["wrong_controller"] == 6
    assert pool.counters["wrong_attempt"] == 6
    assert pool.counters["wrong_token"] == 6
    assert pool.counters["duplicate"] == 6
    # a result for a sample this session never sent, and another session's
    pool.dispatcher.handle_result(channels.RESULT, result(sample_id=999).encode())
    pool.dispatcher.handle_result(channels.RESULT, result(session="other").encode())
    assert pool.counters["unknown"] == 1 and pool.counters["foreign"] == 1


def test_attempt_numbers_continue_from_the_store(pool: WorkerPool) -> None:
    """A resumed sample is sent with the next attempt number, never one already used."""
    sent: list[object] = []
    pool.lc.subscribe(channels.SAMPLE_PREFIX + "ctl-0", lambda ch, data: sent.append(wamlcm.policy_sample_t.decode(data)))
    pool.lc.publish(channels.STATUS, status().encode())
    pool.attach(1, wait_s=2.0)
    got: list[object] = []

    def tick() -> None:
        pool.lc.publish(channels.STATUS, status().encode())
        for s in sent:
            if s.attempt == 3 and not got:
                pool.lc.publish(channels.RESULT, result(session=s.session, sample_id=s.sample_id, attempt=s.attempt,
                                                        token=s.token).encode())

    pool.run([Job(5, 0, 0, 1, _strike(), attempt=2)], lambda j, m: got.append(m), tick)
    assert [s.attempt for s in sent] == [3] and got[0].attempt == 3


def test_a_busy_rejection_is_resent_not_counted(pool: WorkerPool) -> None:
    """rt_ctrl answers "busy: queue full, …" when its queue is full: that says nothing
    about the sample, so the pool sends it again (a new attempt) instead of storing it."""
    sent: list[object] = []
    pool.lc.subscribe(channels.SAMPLE_PREFIX + "ctl-0", lambda ch, data: sent.append(wamlcm.policy_sample_t.decode(data)))
    pool.lc.publish(channels.STATUS, status().encode())
    assert pool.attach(1, wait_s=2.0) == ["ctl-0"]
    answered: set[tuple[int, int]] = set()
    accepted: dict[int, object] = {}

    def controller_tick() -> None:
        pool.lc.publish(channels.STATUS, status().encode())
        for s in sent:
            if (s.sample_id, s.attempt) in answered:
                continue
            answered.add((s.sample_id, s.attempt))
            ids = dict(session=s.session, iteration=s.iteration, sample_index=s.sample_index,
                       sample_id=s.sample_id, attempt=s.attempt, token=s.token)
            if s.attempt == 0:
                busy = "busy: queue full, 3 samples in flight (limit 3)"
                pool.lc.publish(channels.RESULT, result(status=R.STATUS_REJECTED, reason=busy, **ids).encode())
            else:
                pool.lc.publish(channels.RESULT, result(reward=-0.25, **ids).encode())

    jobs = [Job(i, 0, i, 100 + i, _strike()) for i in range(3)]
    pool.run(jobs, lambda j, m: accepted.__setitem__(j.sample_id, m), controller_tick)
    assert sorted(accepted) == [0, 1, 2]
    assert all(m.status == R.STATUS_OK and m.attempt == 1 for m in accepted.values())


def test_every_send_gets_its_own_unguessable_token(pool: WorkerPool) -> None:
    """128 random bits per (sample, attempt): a resend does not reuse the first send's token,
    and a result echoing an earlier attempt's token for the new attempt is refused."""
    sent: list[object] = []
    pool.lc.subscribe(channels.SAMPLE_PREFIX + "ctl-0", lambda ch, data: sent.append(wamlcm.policy_sample_t.decode(data)))
    pool.lc.publish(channels.STATUS, status().encode())
    pool.attach(1, wait_s=2.0)
    pool.dispatcher.result_timeout = 0.2
    got: list[object] = []

    def tick() -> None:
        pool.lc.publish(channels.STATUS, status().encode())
        if len(sent) >= 2 and not got:
            first, second = sent[0], sent[1]
            ids = dict(session=second.session, sample_id=second.sample_id, attempt=second.attempt)
            pool.lc.publish(channels.RESULT, result(token=first.token, **ids).encode())   # the old token
            pool.lc.publish(channels.RESULT, result(token=second.token, reward=-0.5, **ids).encode())

    pool.run([Job(7, 0, 0, 1, _strike())], lambda j, m: got.append(m), tick)
    assert [s.attempt for s in sent[:2]] == [0, 1]
    tokens = {wire.token_of(s) for s in sent}
    assert len(tokens) == len(sent) and bytes(16) not in tokens
    assert got[0].attempt == 1 and got[0].reward == -0.5
    assert pool.counters["wrong_token"] == 1


def test_with_a_lab_key_only_authenticated_messages_count() -> None:
    """A pool with a lab key seals its samples and hears only sealed results and heartbeats:
    a result that echoes everything (ids, attempt, token) but is unsealed, or sealed with
    another key, is dropped as unauthenticated; the sealed one is accepted."""
    key, other = b"k" * 32, MsgAuth(b"x" * 32)
    pool = WorkerPool("sess", lcm_url="memq://", heartbeat_timeout=5.0, auth=MsgAuth(key))
    ctl = MsgAuth(key)
    try:
        sent: list[object] = []

        def on_sample(ch: str, data: bytes) -> None:
            body = ctl.open(ch, data)
            assert body is not None, "samples go out sealed"
            sent.append(wamlcm.policy_sample_t.decode(body))

        pool.lc.subscribe(channels.SAMPLE_PREFIX + "ctl-0", on_sample)
        pool.lc.publish(channels.STATUS, status().encode())  # unsealed heartbeat: not seen
        pool.poll(0.2)
        assert not pool.seen and pool.counters["unauthenticated"] == 1
        ctl.publish(pool.lc, channels.STATUS, status().encode())
        assert pool.attach(1, wait_s=2.0) == ["ctl-0"]
        got: list[object] = []

        def tick() -> None:
            ctl.publish(pool.lc, channels.STATUS, status().encode())
            for s in sent[:1]:
                ids = dict(session=s.session, sample_id=s.sample_id, attempt=s.attempt, token=s.token)
                pool.lc.publish(channels.RESULT, result(reward=1.0, **ids).encode())
                other.publish(pool.lc, channels.RESULT, result(reward=1.0, **ids).encode())
                if not got:
                    ctl.publish(pool.lc, channels.RESULT, result(reward=-0.75, **ids).encode())

        pool.run([Job(3, 0, 0, 1, _strike())], lambda j, m: got.append(m), tick)
        assert len(got) == 1 and got[0].reward == -0.75
        assert pool.counters["unauthenticated"] >= 3 and pool.auth.dropped["bad_mac"] >= 1
        assert pool.auth.dropped["missing"] >= 2
    finally:
        pool.close()
