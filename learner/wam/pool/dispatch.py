"""Job dispatch of the controller pool: the queue of one batch of rollouts, which worker
holds which job with which attempt, the results and the retries. Which workers exist
and whether they are alive is the supervisor's (learner/wam/pool/supervisor.py).

- a job goes to a free live worker on "WAM_SAMPLE_<id>"; results come on "WAM_RESULT"
  and are matched by sample_id; every send carries a fresh 128-bit token (`secrets`);
  a result counts only if it names a controller and an attempt the job was really sent
  with in this session and echoes that send's token (anyone on the LAN can publish on
  WAM_RESULT, docs/training.md "Trust model"; the token is in no message but the sample
  and its result); the first such result is accepted, everything else is dropped and
  counted by reason;
- a job without a result after `result_timeout` is resent to another worker (attempt+1);
- the jobs of a worker declared dead are resent elsewhere (`worker_lost`);
- STATUS_ABORTED results and "busy: queue full" rejections are resent; OK,
  REJECTED (invalid sample) and FAULT results are final, and so is a contextual abort
  (STATUS_ABORTED with context_status ABORTED_NO_ESTIMATE or REJECTED_ADAPTED: the
  sample's FALLBACK_ABORT, an outcome of that serve; resending it would replace the serves
  the estimate misses by others).
"""

from __future__ import annotations

import hmac
import secrets
import time
from collections import deque
from dataclasses import dataclass, field
from typing import Callable

import lcm
import wamlcm
from wamlcm import channels

from wamlcm.auth import MsgAuth
from learner.wam.strike.strike import Strike
from learner.wam.pool.supervisor import EVENTS_PER_REASON, EventFn, PoolError, Worker
from wamlcm.checks import TOKEN_LEN, BadMessage, decode_result, token_of

__all__ = ["Job", "Dispatcher", "RESULT_CHANNEL", "SAMPLE_PREFIX", "BUSY_PREFIX", "DROP_REASONS"]

RESULT_CHANNEL = channels.RESULT  # one source for every language: lcmtypes/channels.toml
SAMPLE_PREFIX = channels.SAMPLE_PREFIX
BUSY_PREFIX = "busy:"  # rt_ctrl's reason when its queue is full (not the sample's fault)
# Dropped results by reason: malformed (not decodable), invalid (a field out of range:
# NaN, overlong string, unknown status), foreign (another session), unknown (a sample id
# this session never sent), wrong_controller (the sample was never sent to that
# controller), wrong_attempt (sent there, but not with that attempt: a replay), wrong_token
# (the right controller and attempt, but not the token of that send: a forger who did not
# hear the sample), duplicate (same attempt as the accepted result), late (another attempt
# of an already accepted sample).
DROP_REASONS = ("malformed", "invalid", "foreign", "unknown", "wrong_controller", "wrong_attempt", "wrong_token",
                "duplicate", "late")
R = wamlcm.rollout_result_t
# context_status of an abort the sample asked for (FALLBACK_ABORT): final, not a shutdown.
CONTEXT_ABORTS = (R.CONTEXT_ABORTED_NO_ESTIMATE, R.CONTEXT_REJECTED_ADAPTED)


@dataclass
class Job:
    """One rollout to run: a sample id, its DMP and its ids."""

    sample_id: int
    iteration: int
    sample_index: int
    noise_seed: int
    strike: Strike
    kind: str = "train"
    context: object | None = None  # strike.context_map.ContextWire of a contextual sample; None: fixed
    attempt: int = -1  # attempt number of the last send (on the wire); -1: never sent
    tried: set[str] = field(default_factory=set)
    sends: int = 0  # sends in this session (bounded by max_attempts)


class Dispatcher:
    """One batch of jobs at a time over the supervisor's `workers` (read only here)."""

    def __init__(
        self,
        lc: lcm.LCM,
        session: str,
        workers: dict[str, Worker],
        counters: dict[str, int],
        event: EventFn,
        *,
        result_timeout: float = 30.0,
        max_attempts: int = 5,
        depth: int = 1,
        auth: MsgAuth | None = None,
    ) -> None:
        self.lc = lc
        self.auth = auth or MsgAuth()
        self.session = session
        self.workers = workers
        self.counters = counters
        self._event = event
        self.result_timeout = result_timeout
        self.max_attempts = max_attempts
        self.depth = depth
        self.jobs: dict[int, Job] = {}
        self.done: set[int] = set()
        self.pending: deque[int] = deque()
        self.on_result: Callable[[Job, object], None] | None = None
        self.finished_ids: set[int] = set()  # every sample ever accepted by this pool
        # worker id -> sample_id -> (attempt, send time)
        self.inflight: dict[str, dict[int, tuple[int, float]]] = {}
        # Every (controller, token) each sample was sent with in this session, by attempt:
        # only a result naming one of these and echoing its token is the sample's (forged
        # or stray results are not).
        self.sends: dict[int, dict[int, tuple[str, bytes]]] = {}
        self.accepted_attempt: dict[int, int] = {}

    def in_flight(self, worker_id: str) -> int:
        return len(self.inflight.get(worker_id, ()))

    def _drop(self, reason: str, detail: str, sample_id: int | None = None, worker: str | None = None) -> None:
        self.counters[reason] += 1
        if self.counters[reason] <= EVENTS_PER_REASON:  # a flood is counted, not logged line by line
            self._event(f"dropped_{reason}", detail, sample_id, worker)

    # ---- results ----
    def handle_result(self, channel: str, data: bytes) -> None:
        # Never raises: an exception here would leave lc.handle() and stop the learner.
        try:
            msg = decode_result(data)
        except BadMessage as exc:
            self._drop(exc.kind, f"{len(data)} bytes on {channel}: {exc.reason}")
            return
        sid, cid, attempt = msg.sample_id, msg.controller_id, msg.attempt
        if msg.session != self.session:
            self.counters["foreign"] += 1  # another learner's traffic: normal, not an event
            return
        sends = self.sends.get(sid)
        if sends is None:
            self._drop("unknown", f"result for sample {sid} this session never sent", sid, cid)
            return
        sent_to = {c for c, _ in sends.values()}
        if cid not in sent_to:
            self._drop("wrong_controller", f"sample {sid} was never sent to {cid!r} (sent to {sorted(sent_to)})",
                       sid, cid)
            return
        send = sends.get(attempt)
        if send is None or send[0] != cid:
            self._drop("wrong_attempt", f"sample {sid} was not sent to {cid!r} with attempt {attempt} "
                       f"(its attempts there: {sorted(a for a, (c, _) in sends.items() if c == cid)})", sid, cid)
            return
        if not hmac.compare_digest(token_of(msg), send[1]):
            self._drop("wrong_token", f"result of sample {sid} attempt {attempt} from {cid!r} does not echo "
                       "the token of that send", sid, cid)
            return
        w = self.workers.get(cid)
        held = self.inflight.get(cid)
        job = self.jobs.get(sid)
        if job is None or sid in self.done:
            if held is not None and job is None:
                held.pop(sid, None)
            kind = "duplicate" if self.accepted_attempt.get(sid) == attempt else "late"
            self._drop(kind, f"dropped result of sample {sid} attempt {attempt}", sid, cid)
            return
        if held is not None and held.get(sid, (None,))[0] == attempt:
            del held[sid]
        shutdown = msg.status == R.STATUS_ABORTED and msg.context_status not in CONTEXT_ABORTS
        if shutdown or (msg.status == R.STATUS_REJECTED and msg.reason.startswith(BUSY_PREFIX)):
            # Not about the sample: the controller shut down or was busy; send it again
            # (unless a newer attempt is already out).
            self._event("aborted" if msg.status == R.STATUS_ABORTED else "busy", msg.reason, sid, cid)
            if attempt == job.attempt:
                self._requeue(job, cid)
            return
        # Remove any other assignment of this job: it will come back as a late result.
        for other in self.inflight.values():
            other.pop(sid, None)
        if w is not None:
            w.rollouts += 1
        self.done.add(sid)
        self.finished_ids.add(sid)
        self.accepted_attempt[sid] = attempt
        self.counters["accepted"] += 1
        if self.on_result is not None:
            self.on_result(job, msg)

    # ---- the queue ----
    def _free(self, w: Worker) -> bool:
        if not w.alive or w.last_status is None or self.in_flight(w.id) >= self.depth:
            return False
        st = w.status
        if st is not None and st.busy and not self.in_flight(w.id):
            # Busy with something that is not ours in flight: a finished sample (the
            # heartbeat lags the result) is fine, anything else belongs to someone else.
            return st.current_sample_id in self.finished_ids or st.current_sample_id < 0
        return True

    def _requeue(self, job: Job, worker_id: str | None) -> None:
        if worker_id:
            job.tried.add(worker_id)
        if job.sample_id not in self.pending:
            self.pending.append(job.sample_id)

    def worker_lost(self, worker_id: str) -> None:
        """A worker was declared dead: its jobs without a result go back in the queue."""
        for sid in list(self.inflight.get(worker_id, ())):
            job = self.jobs.get(sid)
            if job is not None and sid not in self.done:
                self._requeue(job, worker_id)
        self.inflight.pop(worker_id, None)

    def _send(self, job: Job, w: Worker) -> None:
        if job.sends >= self.max_attempts:
            raise PoolError(f"sample {job.sample_id} sent {job.sends} times without a result")
        job.attempt += 1
        job.sends += 1
        token = secrets.token_bytes(TOKEN_LEN)
        msg = job.strike.to_message(
            utime=int(time.time() * 1e6), session=self.session, iteration=job.iteration, sample_index=job.sample_index,
            sample_id=job.sample_id, attempt=job.attempt, noise_seed=job.noise_seed, token=token,
        )
        if job.context is not None:
            job.context.apply(msg)
        self.sends.setdefault(job.sample_id, {})[job.attempt] = (w.id, token)
        self.auth.publish(self.lc, SAMPLE_PREFIX + w.id, msg.encode())
        self.inflight.setdefault(w.id, {})[job.sample_id] = (job.attempt, time.monotonic())
        job.tried.add(w.id)
        self.counters["sent"] += 1
        if job.sends > 1:
            self.counters["resent"] += 1
            self._event("resend", f"attempt {job.attempt}", job.sample_id, w.id)
        self._event("sent", f"attempt {job.attempt}", job.sample_id, w.id)

    def dispatch(self) -> None:
        """Send queued jobs to free workers (a worker not tried yet first, then the least loaded)."""
        if not self.pending:
            return
        free = [w for w in self.workers.values() if self._free(w)]
        while self.pending and free:
            sid = self.pending[0]
            job = self.jobs[sid]
            if sid in self.done:
                self.pending.popleft()
                continue
            fresh = [w for w in free if w.id not in job.tried]
            w = (fresh or free)[0]
            # Prefer the least loaded worker.
            self.pending.popleft()
            self._send(job, w)
            free = [x for x in self.workers.values() if self._free(x)]
            free.sort(key=lambda x: self.in_flight(x.id))

    def check_timeouts(self) -> None:
        now = time.monotonic()
        for wid, held in self.inflight.items():
            for sid, (_, t0) in list(held.items()):
                if now - t0 > self.result_timeout:
                    del held[sid]
                    job = self.jobs.get(sid)
                    if job is not None and sid not in self.done:
                        self._event("timeout", f"no result after {now - t0:.1f} s", sid, wid)
                        self._requeue(job, wid)

    # ---- one batch ----
    def begin(self, jobs: list[Job], on_result: Callable[[Job, object], None]) -> None:
        self.jobs = {j.sample_id: j for j in jobs}
        self.done = set()
        self.pending = deque(j.sample_id for j in jobs)
        self.on_result = on_result

    def finished(self) -> bool:
        return len(self.done) >= len(self.jobs)

    def end(self) -> None:
        self.on_result = None
        self.jobs = {}
        self.pending.clear()
