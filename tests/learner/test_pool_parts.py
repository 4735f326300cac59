"""The pool's two parts on their own: the supervisor (liveness, dead workers) knows no
jobs, the dispatcher (queue, in-flight, retries) starts no process."""

from __future__ import annotations

import time

import lcm
import numpy as np
import wamlcm
from wamlcm import channels

from learner.wam.dispatch import Dispatcher, Job
from learner.wam.strike import Strike
from learner.wam.supervisor import Supervisor, Worker
from learner.wam.workers import COUNTERS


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
