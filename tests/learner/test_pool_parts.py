"""The pool's two parts on their own: the supervisor (liveness, dead workers) knows no
jobs, the dispatcher (queue, in-flight, retries) starts no process."""

from __future__ import annotations

import time

import lcm
import numpy as np
import wamlcm
from wamlcm import channels

from learner.wam.pool.dispatch import Dispatcher, Job
from learner.wam.strike.strike import Strike
from learner.wam.pool.supervisor import Supervisor, Worker
from learner.wam.pool.workers import COUNTERS


def _strike() -> Strike:
    return Strike(np.zeros(7), np.full(7, 0.1), np.zeros(7), 0.5, 0.8, np.zeros((7, 5)))


def test_supervisor_declares_a_silent_worker_dead_and_hands_back_its_jobs() -> None:
    counters = {k: 0 for k in COUNTERS}
    events: list[tuple[str, str | None]] = []
    lost: list[str] = []
    sup = Supervisor(counters, lambda kind, detail, sid, wid: events.append((kind, wid)), lambda t: None,
                     heartbeat_timeout=0.5, on_dead=lost.append, in_flight=lambda wid: 0)
    now = time.monotonic()
    sup.workers["a"] = Worker("a", last_status=now)
    sup.workers["b"] = Worker("b", last_status=now - 5.0)  # heartbeat stopped
    sup.check()
    assert lost == ["b"] and counters["dead"] == 1
    assert sup.live_workers() == ["a"] and ("worker_dead", "b") in events
    sup.check()  # a dead worker is not declared dead twice
    assert lost == ["b"] and counters["dead"] == 1


def test_dispatcher_resends_a_lost_workers_job_elsewhere_with_the_next_attempt() -> None:
    lc = lcm.LCM("memq://")
    counters = {k: 0 for k in COUNTERS}
    now = time.monotonic()
    workers = {"a": Worker("a", last_status=now), "b": Worker("b", last_status=now)}
    d = Dispatcher(lc, "sess", workers, counters, lambda *a: None, depth=1)
    sent: list[tuple[str, int]] = []
    for w in workers:
        lc.subscribe(f"{channels.SAMPLE_PREFIX}{w}", lambda ch, data: sent.append(
            (ch.removeprefix(channels.SAMPLE_PREFIX), wamlcm.policy_sample_t.decode(data).attempt)))
    d.begin([Job(7, 0, 0, 1, _strike())], lambda job, msg: None)
    d.dispatch()
    lc.handle_timeout(100)
    assert sent == [("a", 0)] and d.in_flight("a") == 1
    workers["a"].alive = False
    d.worker_lost("a")
    assert d.in_flight("a") == 0 and list(d.pending) == [7]
    d.dispatch()
    lc.handle_timeout(100)
    assert sent == [("a", 0), ("b", 1)] and counters["sent"] == 2 and counters["resent"] == 1
    d.end()


def test_supervisor_notes_malformed_packets_a_worker_reports() -> None:
    """controller_status_t counts what a controller refused before decoding, per
    channel; a rise is an event of the run (the status keeps the totals)."""
    counters = {k: 0 for k in COUNTERS}
    events: list[tuple[str, str, str | None]] = []
    sup = Supervisor(counters, lambda kind, detail, sid, wid: events.append((kind, detail, wid)), lambda t: None)
    sup.workers["a"] = Worker("a", last_status=time.monotonic())

    def status(samples: int, commands: int) -> bytes:
        m = wamlcm.controller_status_t()
        m.utime, m.controller_id, m.backend, m.mode, m.current_sample_id = 1, "a", "sim", 1, -1
        m.malformed_samples, m.malformed_commands = samples, commands
        return m.encode()

    for s, c in ((0, 0), (0, 0), (3, 1), (3, 1), (3, 2)):
        sup.handle_status(channels.STATUS, status(s, c))
    assert counters["controller_malformed"] == 2 and counters["status_malformed"] == 0
    got = [e for e in events if e[0] == "controller_malformed"]
    assert [e[2] for e in got] == ["a", "a"]
    assert "3 on its sample channel, 2 on its command channel" in got[-1][1]


def test_dispatcher_accepts_a_contextual_abort_once_and_resends_a_shutdown_abort() -> None:
    # A contextual sample's FALLBACK_ABORT is that serve's outcome (docs/training.md
    # "Contextual strikes"): final; an abort without a context_status is a shutdown: resent.
    R = wamlcm.rollout_result_t
    lc = lcm.LCM("memq://")
    counters = {k: 0 for k in COUNTERS}
    workers = {"a": Worker("a", last_status=time.monotonic())}
    d = Dispatcher(lc, "sess", workers, counters, lambda *a: None, depth=2)
    sent: list[wamlcm.policy_sample_t] = []
    lc.subscribe(f"{channels.SAMPLE_PREFIX}a", lambda ch, data: sent.append(wamlcm.policy_sample_t.decode(data)))
    accepted: list[tuple[int, int, int]] = []
    d.begin([Job(7, 0, 0, 1, _strike()), Job(8, 0, 1, 2, _strike())],
            lambda job, msg: accepted.append((job.sample_id, msg.status, msg.context_status)))
    d.dispatch()
    while lc.handle_timeout(50) > 0:    # one message per call
        pass
    assert [(s.sample_id, s.attempt) for s in sent] == [(7, 0), (8, 0)]

    def result(sample: wamlcm.policy_sample_t, context_status: int, reason: str) -> bytes:
        m = R()
        m.session, m.controller_id, m.reason = "sess", "a", reason
        m.iteration, m.sample_index, m.sample_id, m.attempt = (sample.iteration, sample.sample_index,
                                                                sample.sample_id, sample.attempt)
        m.token = list(sample.token)
        m.status, m.context_status = R.STATUS_ABORTED, context_status
        return m.encode()

    no_estimate = result(sent[0], R.CONTEXT_ABORTED_NO_ESTIMATE, "no serve estimate by estimate_deadline")
    d.handle_result(channels.RESULT, no_estimate)
    d.handle_result(channels.RESULT, no_estimate)        # the same result again: a duplicate
    assert accepted == [(7, R.STATUS_ABORTED, R.CONTEXT_ABORTED_NO_ESTIMATE)]
    assert counters["accepted"] == 1 and counters["duplicate"] == 1 and 7 not in d.pending
    d.handle_result(channels.RESULT, result(sent[1], R.CONTEXT_NONE, "controller shutting down"))
    assert list(d.pending) == [8] and len(accepted) == 1   # shutdown: not the sample's result
    d.dispatch()
    while lc.handle_timeout(50) > 0:    # one message per call
        pass
    assert [(s.sample_id, s.attempt) for s in sent] == [(7, 0), (8, 0), (8, 1)] and counters["resent"] == 1
    d.handle_result(channels.RESULT, result(sent[2], R.CONTEXT_REJECTED_ADAPTED, "adapted strike failed validation"))
    assert accepted[-1] == (8, R.STATUS_ABORTED, R.CONTEXT_REJECTED_ADAPTED) and d.finished()
    assert counters["accepted"] == 2 and counters["sent"] == 3
    d.end()
