"""A pool of rt_ctrl controllers over LCM: send policy samples, collect rollout results.

The pool either starts K `rt_ctrl --backend sim` processes (unique ids, logs in the run
directory) or attaches to K controllers already running, found by their WAM_STATUS
heartbeat. It runs one batch of jobs at a time from the caller's thread (LCM handling
is single-threaded by design, see docs/training.md):

- a job goes to a free live worker on "WAM_SAMPLE_<id>"; results come on "WAM_RESULT"
  and are matched by sample_id; a result counts only if it names a controller and an
  attempt the job was really sent with in this session (anyone on the LAN can publish
  on WAM_RESULT, docs/training.md "Trust model"); the first such result is accepted,
  everything else (undecodable or out-of-range messages, other sessions' results,
  results from controllers or attempts the job was never sent with, duplicates) is
  dropped and counted by reason in `counters`;
- a job without a result after `result_timeout` is resent to another worker (attempt+1);
- a worker whose process exits or whose heartbeat stops is dead: its in-flight jobs are
  resent elsewhere and, if the pool started it, a replacement is started;
- STATUS_ABORTED results and "busy: queue full" rejections are resent; OK,
  REJECTED (invalid sample) and FAULT results are final;
- given the run's `config_hash` (learner.wam.config_hash), only controllers whose
  heartbeat carries that hash are used: attach skips the others and says which, a
  started or used controller that reports another hash is an error or dead.
"""

from __future__ import annotations

import os
import select
import subprocess
import time
import uuid
from collections import deque
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

import lcm
import wamlcm
from wamlcm import channels

from learner.wam.strike import Strike
from learner.wam.wire import BadMessage, decode_result, decode_status

__all__ = ["WorkerSpec", "Job", "WorkerPool", "PoolError", "RESULT_CHANNEL", "STATUS_CHANNEL", "COUNTERS", "DROP_REASONS"]

RESULT_CHANNEL = channels.RESULT  # one source for every language: lcmtypes/channels.toml
STATUS_CHANNEL = channels.STATUS
SAMPLE_PREFIX = channels.SAMPLE_PREFIX
BUSY_PREFIX = "busy:"  # rt_ctrl's reason when its queue is full (not the sample's fault)
# Pool counters (summary.json "pool"). Dropped results by reason: malformed (not
# decodable), invalid (a field out of range: NaN, overlong string, unknown status),
# foreign (another session), unknown (a sample id this session never sent),
# wrong_controller (the sample was never sent to that controller), wrong_attempt (sent
# there, but not with that attempt: a replay), duplicate (same attempt as the accepted
# result), late (another attempt of an already accepted sample). Heartbeats:
# status_malformed, status_invalid.
DROP_REASONS = ("malformed", "invalid", "foreign", "unknown", "wrong_controller", "wrong_attempt", "duplicate", "late")
SEEN_MAX = 4096  # controllers remembered from heartbeats (attach)
EVENTS_PER_REASON = 100  # events logged per drop reason and session; the counters count all
COUNTERS = ("sent", "resent", "accepted", *DROP_REASONS, "status_malformed", "status_invalid", "dead")
R = wamlcm.rollout_result_t
S = wamlcm.controller_status_t


def _die_with_parent() -> None:
    """In the child before exec: SIGTERM it when the learner dies (no orphan controllers
    after a crash). Linux prctl(PR_SET_PDEATHSIG)."""
    import ctypes
    import signal

    ctypes.CDLL(None, use_errno=True).prctl(1, int(signal.SIGTERM), 0, 0, 0)


class PoolError(RuntimeError):
    """The pool cannot go on (no workers, a job failed too often)."""


@dataclass
class WorkerSpec:
    """How to start one simulated controller."""

    rt_ctrl: Path
    robot: Path
    tool: Path
    task: Path
    rate_hz: float = 500.0
    realtime: bool = False
    extra_args: list[str] = field(default_factory=list)
    log_dir: Path | None = None

    def command(self, worker_id: str) -> list[str]:
        cmd = [str(self.rt_ctrl), "--backend", "sim", "--id", worker_id, "--robot", str(self.robot),
               "--tool", str(self.tool), "--task", str(self.task), "--rate", f"{self.rate_hz:g}"]
        if self.realtime:
            cmd.append("--realtime")
        return cmd + list(self.extra_args)


@dataclass
class Job:
    """One rollout to run: a sample id, its DMP and its ids."""

    sample_id: int
    iteration: int
    sample_index: int
    noise_seed: int
    strike: Strike
    kind: str = "train"
    attempt: int = -1  # attempt number of the last send (on the wire); -1: never sent
    tried: set[str] = field(default_factory=set)
    sends: int = 0  # sends in this session (bounded by max_attempts)


@dataclass
class _Worker:
    id: str
    proc: subprocess.Popen | None = None
    log_path: Path | None = None
    started: float = field(default_factory=time.monotonic)
    last_status: float | None = None
    status: object | None = None
    inflight: dict[int, tuple[int, float]] = field(default_factory=dict)  # sample_id -> (attempt, send time)
    alive: bool = True
    rollouts: int = 0


class WorkerPool:
    """Controllers reachable over LCM, driven one batch at a time (see module doc)."""

    def __init__(
        self,
        session: str | None = None,
        *,
        lcm_url: str | None = None,
        heartbeat_timeout: float = 2.0,
        startup_timeout: float = 30.0,
        result_timeout: float = 30.0,
        max_attempts: int = 5,
        depth: int = 1,
        respawn: bool = True,
        max_respawns: int = 4,
        on_event: Callable[[str, str, int | None, str | None], None] | None = None,
        config_hash: str | None = None,
        config_desc: str = "",
    ) -> None:
        self.session = session or uuid.uuid4().hex[:12]
        self.lc = lcm.LCM(lcm_url) if lcm_url else lcm.LCM()
        self.heartbeat_timeout = heartbeat_timeout
        self.startup_timeout = startup_timeout
        self.result_timeout = result_timeout
        self.max_attempts = max_attempts
        self.depth = depth
        self.respawn = respawn
        self.max_respawns = max_respawns
        self.on_event = on_event
        self.config_hash = config_hash
        self.config_desc = config_desc  # the run's config files, for messages
        self.workers: dict[str, _Worker] = {}
        self.seen: dict[str, tuple[float, object]] = {}  # every controller heard, for attach
        self._seen_pruned = 0.0
        self.spec: WorkerSpec | None = None
        self.respawns = 0
        self.counters = {name: 0 for name in COUNTERS}
        self._jobs: dict[int, Job] = {}
        self._done: set[int] = set()
        self._pending: deque[int] = deque()
        self._on_result: Callable[[Job, object], None] | None = None
        self._finished_ids: set[int] = set()  # every sample ever accepted by this pool
        # Every (controller, attempt) each sample was sent with in this session: only a
        # result naming one of these is the sample's (forged or stray results are not).
        self._sends: dict[int, dict[int, str]] = {}
        self._accepted_attempt: dict[int, int] = {}
        self.lc.subscribe(RESULT_CHANNEL, self._handle_result)
        self.lc.subscribe(STATUS_CHANNEL, self._handle_status)

    # ---- events ----
    def _event(self, kind: str, detail: str, sample_id: int | None = None, worker: str | None = None) -> None:
        if self.on_event is not None:
            self.on_event(kind, detail, sample_id, worker)

    # ---- LCM handlers ----
    def _drop(self, reason: str, detail: str, sample_id: int | None = None, worker: str | None = None) -> None:
        self.counters[reason] += 1
        if self.counters[reason] <= EVENTS_PER_REASON:  # a flood is counted, not logged line by line
            self._event(f"dropped_{reason}", detail, sample_id, worker)

    def _handle_status(self, channel: str, data: bytes) -> None:
        # Never raises: an exception here would leave lc.handle() and stop the learner.
        try:
            msg = decode_status(data)
        except BadMessage as exc:
            self.counters[f"status_{exc.kind}"] += 1
            if self.counters[f"status_{exc.kind}"] <= EVENTS_PER_REASON:
                self._event(f"status_{exc.kind}", f"{len(data)} bytes on {channel}: {exc.reason}")
            return
        now = time.monotonic()
        if msg.controller_id not in self.seen and len(self.seen) >= SEEN_MAX:
            # A flood of made-up ids must not grow this without bound: forget the silent
            # ones (at most twice per heartbeat timeout, so a flood costs O(1) per message).
            if now - self._seen_pruned > 0.5 * self.heartbeat_timeout:
                self._seen_pruned = now
                self.seen = {k: v for k, v in self.seen.items() if now - v[0] < self.heartbeat_timeout}
            if len(self.seen) >= SEEN_MAX:
                return
        self.seen[msg.controller_id] = (now, msg)
        w = self.workers.get(msg.controller_id)
        if w is not None and w.alive:
            w.last_status, w.status = now, msg

    def _handle_result(self, channel: str, data: bytes) -> None:
        try:
            msg = decode_result(data)
        except BadMessage as exc:
            self._drop(exc.kind, f"{len(data)} bytes on {channel}: {exc.reason}")
            return
        sid, cid, attempt = msg.sample_id, msg.controller_id, msg.attempt
        if msg.session != self.session:
            self.counters["foreign"] += 1  # another learner's traffic: normal, not an event
            return
        sends = self._sends.get(sid)
        if sends is None:
            self._drop("unknown", f"result for sample {sid} this session never sent", sid, cid)
            return
        if cid not in sends.values():
            self._drop("wrong_controller", f"sample {sid} was never sent to {cid!r} (sent to {sorted(set(sends.values()))})",
                       sid, cid)
            return
        if sends.get(attempt) != cid:
            self._drop("wrong_attempt", f"sample {sid} was not sent to {cid!r} with attempt {attempt} "
                       f"(its attempts there: {sorted(a for a, c in sends.items() if c == cid)})", sid, cid)
            return
        w = self.workers.get(cid)
        job = self._jobs.get(sid)
        if job is None or sid in self._done:
            if w is not None and job is None:
                w.inflight.pop(sid, None)
            kind = "duplicate" if self._accepted_attempt.get(sid) == attempt else "late"
            self._drop(kind, f"dropped result of sample {sid} attempt {attempt}", sid, cid)
            return
        if w is not None and w.inflight.get(sid, (None,))[0] == attempt:
            del w.inflight[sid]
        if msg.status == R.STATUS_ABORTED or (msg.status == R.STATUS_REJECTED and msg.reason.startswith(BUSY_PREFIX)):
            # Not about the sample: the controller shut down or was busy; send it again
            # (unless a newer attempt is already out).
            self._event("aborted" if msg.status == R.STATUS_ABORTED else "busy", msg.reason, sid, cid)
            if attempt == job.attempt:
                self._requeue(job, cid)
            return
        # Remove any other assignment of this job: it will come back as a late result.
        for other in self.workers.values():
            other.inflight.pop(sid, None)
        if w is not None:
            w.rollouts += 1
        self._done.add(sid)
        self._finished_ids.add(sid)
        self._accepted_attempt[sid] = attempt
        self.counters["accepted"] += 1
        if self._on_result is not None:
            self._on_result(job, msg)

    def poll(self, timeout_s: float) -> None:
        """Wait up to timeout_s for LCM traffic, then handle everything queued and return."""
        fd = self.lc.fileno()
        if not select.select([fd], [], [], max(0.0, timeout_s))[0]:
            return
        self.lc.handle()
        while select.select([fd], [], [], 0.0)[0]:
            self.lc.handle()

    # ---- workers ----
    def _hash_ok(self, msg: object) -> bool:
        return self.config_hash is None or getattr(msg, "config_hash", "") == self.config_hash

    def _hash_mismatch(self, cid: str, msg: object) -> str:
        theirs = getattr(msg, "config_hash", "") or "(none)"
        files = f" ({self.config_desc})" if self.config_desc else ""
        return (f"controller {cid} runs configs with hash {theirs}, this run's robot/tool/task configs{files} hash "
                f"{self.config_hash}: start it with the run's files (rt_ctrl --robot --tool --task; "
                "rt_ctrl --config-hash prints its hash)")

    def _spawn(self, worker_id: str) -> _Worker:
        assert self.spec is not None
        log = None
        log_path = None
        if self.spec.log_dir is not None:
            self.spec.log_dir.mkdir(parents=True, exist_ok=True)
            log_path = self.spec.log_dir / f"{worker_id}.log"
            log = open(log_path, "ab")
        proc = subprocess.Popen(self.spec.command(worker_id), stdin=subprocess.DEVNULL, stdout=log or subprocess.DEVNULL,
                                stderr=subprocess.STDOUT, start_new_session=True, preexec_fn=_die_with_parent)
        if log is not None:
            log.close()
        w = _Worker(worker_id, proc, log_path)
        self.workers[worker_id] = w
        self._event("worker_started", " ".join(self.spec.command(worker_id)), None, worker_id)
        return w

    def _log_tail(self, w: _Worker, n: int = 2000) -> str:
        if w.log_path is None or not w.log_path.exists():
            return ""
        return w.log_path.read_bytes()[-n:].decode(errors="replace")

    def _wait_ready(self, ids: list[str]) -> list[str]:
        end = time.monotonic() + self.startup_timeout
        ids = list(ids)
        while True:
            self.poll(0.05)
            waiting = [i for i in ids if self.workers[i].last_status is None]
            for i in ids:
                st = self.workers[i].status
                if st is not None and not self._hash_ok(st):
                    raise PoolError(self._hash_mismatch(i, st))
            for i in waiting:
                p = self.workers[i].proc
                if p is not None and p.poll() is not None:
                    if p.returncode < 0 and self.respawn and self.respawns < self.max_respawns:
                        # Killed from outside during start-up (not a config error): replace it.
                        self.workers[i].alive = False
                        self.counters["dead"] += 1
                        self._event("worker_dead", f"killed by signal {-p.returncode} before its first heartbeat", None, i)
                        self.respawns += 1
                        nid = f"{i.rsplit('-r', 1)[0]}-r{self.respawns}"
                        self._spawn(nid)
                        ids[ids.index(i)] = nid
                        continue
                    raise PoolError(f"controller {i} exited with code {p.returncode} before its first heartbeat:\n"
                                    + self._log_tail(self.workers[i]))
            if not waiting:
                return ids
            if time.monotonic() > end:
                raise PoolError(f"no heartbeat on {STATUS_CHANNEL} from {waiting} within {self.startup_timeout:g} s "
                                "(is LCM multicast routed? run inside scripts/netns_run.sh)")

    def start(self, spec: WorkerSpec, k: int, prefix: str | None = None) -> list[str]:
        """Start k simulated controllers and wait for their first heartbeat."""
        if not Path(spec.rt_ctrl).is_file() or not os.access(spec.rt_ctrl, os.X_OK):
            raise PoolError(f"controller binary {spec.rt_ctrl} not found or not executable (run `make build`)")
        self.spec = spec
        prefix = prefix or f"sim-{uuid.uuid4().hex[:6]}-"  # unique even with several learners
        ids = [f"{prefix}{i}" for i in range(k)]
        for i in ids:
            self._spawn(i)
        return self._wait_ready(ids)

    def attach(self, k: int, wait_s: float | None = None) -> list[str]:
        """Use k controllers already running, found by heartbeat (a sim controller in fault
        mode counts: its next rollout resets the plant; a latched hardware fault does not)."""
        end = time.monotonic() + (self.startup_timeout if wait_s is None else wait_s)
        while True:
            self.poll(0.1)
            now = time.monotonic()
            heard = sorted(i for i, (t, m) in self.seen.items()
                           if now - t < self.heartbeat_timeout and (m.mode != S.MODE_FAULT or m.capabilities & S.CAP_RESET))
            live = [i for i in heard if self._hash_ok(self.seen[i][1])]
            refused = [i for i in heard if i not in live]
            if len(live) >= k:
                for i in live[:k]:
                    t, m = self.seen[i]
                    self.workers[i] = _Worker(i, None, None, last_status=t, status=m)
                self._event("attached", ",".join(live[:k]))
                return live[:k]
            if now > end:
                why = "".join(f"; refused {self._hash_mismatch(i, self.seen[i][1])}" for i in refused[:3])
                raise PoolError(f"found {len(live)} live controllers on {STATUS_CHANNEL} ({live}), need {k}{why}")

    def live_workers(self) -> list[str]:
        return [w.id for w in self.workers.values() if w.alive]

    def _mark_dead(self, w: _Worker, why: str) -> None:
        w.alive = False
        self.counters["dead"] += 1
        self._event("worker_dead", why, None, w.id)
        if w.proc is not None and w.proc.poll() is None:
            w.proc.kill()
            w.proc.wait(timeout=5)
        for sid in list(w.inflight):
            job = self._jobs.get(sid)
            if job is not None and sid not in self._done:
                self._requeue(job, w.id)
        w.inflight.clear()
        if self.respawn and w.proc is not None and self.spec is not None and self.respawns < self.max_respawns:
            self.respawns += 1
            nid = f"{w.id.rsplit('-r', 1)[0]}-r{self.respawns}"
            self._spawn(nid)

    def _check_workers(self) -> None:
        now = time.monotonic()
        for w in list(self.workers.values()):
            if not w.alive:
                continue
            if w.proc is not None and w.proc.poll() is not None:
                self._mark_dead(w, f"process exited with code {w.proc.returncode}")
            elif w.last_status is not None and now - w.last_status > self.heartbeat_timeout:
                self._mark_dead(w, f"no heartbeat for {now - w.last_status:.1f} s")
            elif w.last_status is None and now - w.started > self.startup_timeout:
                self._mark_dead(w, "no heartbeat after start")
            elif w.status is not None and not self._hash_ok(w.status):
                self._mark_dead(w, self._hash_mismatch(w.id, w.status))
            elif w.status is not None and w.status.mode == S.MODE_FAULT and not w.inflight:
                self._event("worker_fault", w.status.fault_reason, None, w.id)

    def _free(self, w: _Worker) -> bool:
        if not w.alive or w.last_status is None or len(w.inflight) >= self.depth:
            return False
        st = w.status
        if st is not None and st.busy and not w.inflight:
            # Busy with something that is not ours in flight: a finished sample (the
            # heartbeat lags the result) is fine, anything else belongs to someone else.
            return st.current_sample_id in self._finished_ids or st.current_sample_id < 0
        return True

    # ---- jobs ----
    def _requeue(self, job: Job, worker_id: str | None) -> None:
        if worker_id:
            job.tried.add(worker_id)
        if job.sample_id not in self._pending:
            self._pending.append(job.sample_id)

    def _send(self, job: Job, w: _Worker) -> None:
        if job.sends >= self.max_attempts:
            raise PoolError(f"sample {job.sample_id} sent {job.sends} times without a result")
        job.attempt += 1
        job.sends += 1
        msg = job.strike.to_message(
            utime=int(time.time() * 1e6), session=self.session, iteration=job.iteration, sample_index=job.sample_index,
            sample_id=job.sample_id, attempt=job.attempt, noise_seed=job.noise_seed,
        )
        self._sends.setdefault(job.sample_id, {})[job.attempt] = w.id
        self.lc.publish(SAMPLE_PREFIX + w.id, msg.encode())
        w.inflight[job.sample_id] = (job.attempt, time.monotonic())
        job.tried.add(w.id)
        self.counters["sent"] += 1
        if job.sends > 1:
            self.counters["resent"] += 1
            self._event("resend", f"attempt {job.attempt}", job.sample_id, w.id)
        self._event("sent", f"attempt {job.attempt}", job.sample_id, w.id)

    def _dispatch(self) -> None:
        if not self._pending:
            return
        free = [w for w in self.workers.values() if self._free(w)]
        while self._pending and free:
            sid = self._pending[0]
            job = self._jobs[sid]
            if sid in self._done:
                self._pending.popleft()
                continue
            fresh = [w for w in free if w.id not in job.tried]
            w = (fresh or free)[0]
            # Prefer the least loaded worker.
            self._pending.popleft()
            self._send(job, w)
            free = [x for x in self.workers.values() if self._free(x)]
            free.sort(key=lambda x: len(x.inflight))

    def _check_timeouts(self) -> None:
        now = time.monotonic()
        for w in self.workers.values():
            for sid, (_, t0) in list(w.inflight.items()):
                if now - t0 > self.result_timeout:
                    del w.inflight[sid]
                    job = self._jobs.get(sid)
                    if job is not None and sid not in self._done:
                        self._event("timeout", f"no result after {now - t0:.1f} s", sid, w.id)
                        self._requeue(job, w.id)

    def run(self, jobs: list[Job], on_result: Callable[[Job, object], None], tick: Callable[[], None] | None = None) -> None:
        """Run every job to a final result; on_result(job, rollout_result_t) is called once per job."""
        self._jobs = {j.sample_id: j for j in jobs}
        self._done = set()
        self._pending = deque(j.sample_id for j in jobs)
        self._on_result = on_result
        no_worker_since: float | None = None
        try:
            # Heartbeats queued while the caller was busy (policy update) are read first,
            # so a worker is never judged on a stale view.
            self.poll(0.0)
            while len(self._done) < len(self._jobs):
                self._check_workers()
                self._check_timeouts()
                self._dispatch()
                if not self.live_workers():
                    no_worker_since = no_worker_since or time.monotonic()
                    if time.monotonic() - no_worker_since > self.startup_timeout:
                        raise PoolError("no live controller left")
                else:
                    no_worker_since = None
                self.poll(0.01)
                if tick is not None:
                    tick()
        finally:
            self._on_result = None
            self._jobs = {}
            self._pending.clear()

    def close(self) -> None:
        """Stop the controllers this pool started (SIGTERM, then SIGKILL)."""
        for w in self.workers.values():
            if w.proc is not None and w.proc.poll() is None:
                w.proc.terminate()
        deadline = time.monotonic() + 5.0
        for w in self.workers.values():
            if w.proc is not None:
                try:
                    w.proc.wait(timeout=max(0.1, deadline - time.monotonic()))
                except subprocess.TimeoutExpired:
                    w.proc.kill()
                    w.proc.wait()

    def __enter__(self) -> "WorkerPool":
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
