"""A pool of rt_ctrl controllers over LCM: send policy samples, collect rollout results.

The pool either starts K `rt_ctrl --backend sim` processes (unique ids, logs in the run
directory) or attaches to K controllers already running, found by their WAM_STATUS
heartbeat. It runs one batch of jobs at a time from the caller's thread (LCM handling
is single-threaded by design, see docs/training.md):

- a job goes to a free live worker on "WAM_SAMPLE_<id>"; results come on "WAM_RESULT"
  and are matched by sample_id; the first result of a job is accepted, everything else
  (duplicates, late results of resent jobs, other sessions' results) is dropped;
- a job without a result after `result_timeout` is resent to another worker (attempt+1);
- a worker whose process exits or whose heartbeat stops is dead: its in-flight jobs are
  resent elsewhere and, if the pool started it, a replacement is started;
- STATUS_ABORTED results and "queue: controller busy" rejections are resent; OK,
  REJECTED (invalid sample) and FAULT results are final.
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

from learner.wam.task import Strike

__all__ = ["WorkerSpec", "Job", "WorkerPool", "PoolError", "RESULT_CHANNEL", "STATUS_CHANNEL"]

RESULT_CHANNEL = "WAM_RESULT"
STATUS_CHANNEL = "WAM_STATUS"
SAMPLE_PREFIX = "WAM_SAMPLE_"
BUSY_PREFIX = "queue:"  # rt_ctrl's reason when its queue is full (not the sample's fault)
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
    attempt: int = -1  # becomes 0 on the first send
    tried: set[str] = field(default_factory=set)


@dataclass
class _Worker:
    id: str
    proc: subprocess.Popen | None = None
    log_path: Path | None = None
    started: float = field(default_factory=time.monotonic)
    last_status: float | None = None
    status: object | None = None
    inflight: dict[int, float] = field(default_factory=dict)  # sample_id -> send time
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
        self.workers: dict[str, _Worker] = {}
        self.seen: dict[str, tuple[float, object]] = {}  # every controller heard, for attach
        self.spec: WorkerSpec | None = None
        self.respawns = 0
        self.counters = {"sent": 0, "resent": 0, "accepted": 0, "duplicate": 0, "foreign": 0, "late": 0, "dead": 0}
        self._jobs: dict[int, Job] = {}
        self._done: set[int] = set()
        self._pending: deque[int] = deque()
        self._on_result: Callable[[Job, object], None] | None = None
        self._finished_ids: set[int] = set()  # every sample ever accepted by this pool
        self.lc.subscribe(RESULT_CHANNEL, self._handle_result)
        self.lc.subscribe(STATUS_CHANNEL, self._handle_status)

    # ---- events ----
    def _event(self, kind: str, detail: str, sample_id: int | None = None, worker: str | None = None) -> None:
        if self.on_event is not None:
            self.on_event(kind, detail, sample_id, worker)

    # ---- LCM handlers ----
    def _handle_status(self, channel: str, data: bytes) -> None:
        try:
            msg = S.decode(data)
        except ValueError:
            return
        now = time.monotonic()
        self.seen[msg.controller_id] = (now, msg)
        w = self.workers.get(msg.controller_id)
        if w is not None and w.alive:
            w.last_status, w.status = now, msg

    def _handle_result(self, channel: str, data: bytes) -> None:
        try:
            msg = R.decode(data)
        except ValueError:
            self._event("malformed_result", "undecodable message on WAM_RESULT")
            return
        if msg.session != self.session:
            self.counters["foreign"] += 1
            return
        w = self.workers.get(msg.controller_id)
        if w is not None:
            w.inflight.pop(msg.sample_id, None)
        job = self._jobs.get(msg.sample_id)
        if job is None or msg.sample_id in self._done:
            kind = "duplicate" if msg.sample_id in self._finished_ids else "late"
            self.counters[kind] += 1
            self._event(kind, f"dropped result of sample {msg.sample_id} attempt {msg.attempt}", msg.sample_id, msg.controller_id)
            return
        if msg.status == R.STATUS_ABORTED or (msg.status == R.STATUS_REJECTED and msg.reason.startswith(BUSY_PREFIX)):
            # Not about the sample: the controller shut down or was busy; send it again.
            self._event("aborted" if msg.status == R.STATUS_ABORTED else "busy", msg.reason, msg.sample_id, msg.controller_id)
            self._requeue(job, msg.controller_id)
            return
        # Remove any other assignment of this job: it will come back as a duplicate.
        for other in self.workers.values():
            other.inflight.pop(msg.sample_id, None)
        if w is not None:
            w.rollouts += 1
        self._done.add(msg.sample_id)
        self._finished_ids.add(msg.sample_id)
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

    def _wait_ready(self, ids: list[str]) -> None:
        end = time.monotonic() + self.startup_timeout
        while True:
            self.poll(0.05)
            waiting = [i for i in ids if self.workers[i].last_status is None]
            for i in waiting:
                p = self.workers[i].proc
                if p is not None and p.poll() is not None:
                    raise PoolError(f"controller {i} exited with code {p.returncode} before its first heartbeat:\n"
                                    + self._log_tail(self.workers[i]))
            if not waiting:
                return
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
        self._wait_ready(ids)
        return ids

    def attach(self, k: int, wait_s: float | None = None) -> list[str]:
        """Use k controllers already running, found by heartbeat (a sim controller in fault
        mode counts: its next rollout resets the plant; a latched hardware fault does not)."""
        end = time.monotonic() + (self.startup_timeout if wait_s is None else wait_s)
        while True:
            self.poll(0.1)
            now = time.monotonic()
            live = sorted(i for i, (t, m) in self.seen.items()
                          if now - t < self.heartbeat_timeout and (m.mode != S.MODE_FAULT or m.backend == "sim"))
            if len(live) >= k:
                for i in live[:k]:
                    t, m = self.seen[i]
                    self.workers[i] = _Worker(i, None, None, last_status=t, status=m)
                self._event("attached", ",".join(live[:k]))
                return live[:k]
            if now > end:
                raise PoolError(f"found {len(live)} live controllers on {STATUS_CHANNEL} ({live}), need {k}")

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
        job.attempt += 1
        if job.attempt >= self.max_attempts:
            raise PoolError(f"sample {job.sample_id} sent {job.attempt} times without a result")
        msg = job.strike.to_message(
            utime=int(time.time() * 1e6), session=self.session, iteration=job.iteration, sample_index=job.sample_index,
            sample_id=job.sample_id, attempt=job.attempt, noise_seed=job.noise_seed,
        )
        self.lc.publish(SAMPLE_PREFIX + w.id, msg.encode())
        w.inflight[job.sample_id] = time.monotonic()
        job.tried.add(w.id)
        self.counters["sent"] += 1
        if job.attempt > 0:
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
            for sid, t0 in list(w.inflight.items()):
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
