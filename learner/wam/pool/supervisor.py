"""Process supervision of the controller pool: start `rt_ctrl --backend sim` processes
(unique ids, logs in the run directory) or attach to controllers already running, track
each one's WAM_STATUS heartbeat, declare a worker dead when its process exits or its
heartbeat stops, and start a replacement. What runs on the workers is the job
dispatcher's (learner/wam/pool/dispatch.py); learner/wam/pool/workers.py joins the two.
"""

from __future__ import annotations

import os
import subprocess
import time
import uuid
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

import wamlcm
from wamlcm import channels

from learner.child_process import die_with_parent
from wamlcm.checks import BadMessage, decode_status

__all__ = ["WorkerSpec", "Worker", "Supervisor", "PoolError", "STATUS_CHANNEL", "SEEN_MAX", "EVENTS_PER_REASON"]

STATUS_CHANNEL = channels.STATUS  # one source for every language: lcmtypes/channels.toml
SEEN_MAX = 4096  # controllers remembered from heartbeats (attach)
EVENTS_PER_REASON = 100  # events logged per drop reason and session; the counters count all
S = wamlcm.controller_status_t

# event(kind, detail, sample_id, worker_id)
EventFn = Callable[[str, str, "int | None", "str | None"], None]


def _malformed(status: object) -> int:
    """Packets a controller refused before decoding (controller_status_t)."""
    return int(status.malformed_samples) + int(status.malformed_commands)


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
class Worker:
    """One controller: its process (None when attached), its last heartbeat, whether it
    is alive, and how many rollouts it has delivered."""

    id: str
    proc: subprocess.Popen | None = None
    log_path: Path | None = None
    started: float = field(default_factory=time.monotonic)
    last_status: float | None = None
    status: object | None = None
    alive: bool = True
    rollouts: int = 0


class Supervisor:
    """The controller processes and their liveness. `poll(timeout_s)` handles the pool's
    LCM traffic (heartbeats reach `handle_status`); `on_dead(worker_id)` is told of every
    worker declared dead (before its replacement starts), `in_flight(worker_id)` says how
    many jobs a worker holds (a faulted worker with none is reported)."""

    def __init__(
        self,
        counters: dict[str, int],
        event: EventFn,
        poll: Callable[[float], None],
        *,
        heartbeat_timeout: float = 2.0,
        startup_timeout: float = 30.0,
        respawn: bool = True,
        max_respawns: int = 4,
        on_dead: Callable[[str], None] | None = None,
        in_flight: Callable[[str], int] | None = None,
        config_hash: str | None = None,
        config_desc: str = "",
    ) -> None:
        self.counters = counters
        self._event = event
        self._poll = poll
        self.heartbeat_timeout = heartbeat_timeout
        self.startup_timeout = startup_timeout
        self.respawn = respawn
        self.max_respawns = max_respawns
        self.on_dead = on_dead
        self.in_flight = in_flight
        self.config_hash = config_hash  # None: any controller; else only those reporting it
        self.config_desc = config_desc  # the run's config files, for messages
        self.workers: dict[str, Worker] = {}
        self.seen: dict[str, tuple[float, object]] = {}  # every controller heard, for attach
        self._seen_pruned = 0.0
        self.spec: WorkerSpec | None = None
        self.respawns = 0

    # ---- heartbeats ----
    def handle_status(self, channel: str, data: bytes) -> None:
        # Never raises: an exception here would leave lc.handle() and stop the learner.
        try:
            msg = decode_status(data)
        except BadMessage as exc:
            self.counters[f"status_{exc.kind}"] += 1
            if self.counters[f"status_{exc.kind}"] <= EVENTS_PER_REASON:
                self._event(f"status_{exc.kind}", f"{len(data)} bytes on {channel}: {exc.reason}", None, None)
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
        prev = self.seen.get(msg.controller_id)
        self.seen[msg.controller_id] = (now, msg)
        w = self.workers.get(msg.controller_id)
        if w is not None and w.alive:
            if prev is not None and _malformed(msg) > _malformed(prev[1]):
                # Someone on the group sends this controller what it cannot use: an event
                # in the run (a flood: the counters in the status count all).
                self.counters["controller_malformed"] += 1
                if self.counters["controller_malformed"] <= EVENTS_PER_REASON:
                    self._event("controller_malformed", f"controller {msg.controller_id} refused malformed packets: "
                                f"{msg.malformed_samples} on its sample channel, {msg.malformed_commands} on its "
                                "command channel so far", None, msg.controller_id)
            w.last_status, w.status = now, msg

    # ---- config hash (learner.wam.config.config_hash) ----
    def hash_ok(self, msg: object) -> bool:
        return self.config_hash is None or getattr(msg, "config_hash", "") == self.config_hash

    def hash_mismatch(self, cid: str, msg: object) -> str:
        theirs = getattr(msg, "config_hash", "") or "(none)"
        files = f" ({self.config_desc})" if self.config_desc else ""
        return (f"controller {cid} runs configs with hash {theirs}, this run's robot/tool/task configs{files} hash "
                f"{self.config_hash}: start it with the run's files (rt_ctrl --robot --tool --task; "
                "rt_ctrl --config-hash prints its hash)")

    # ---- processes ----
    def _spawn(self, worker_id: str) -> Worker:
        assert self.spec is not None
        log = None
        log_path = None
        if self.spec.log_dir is not None:
            self.spec.log_dir.mkdir(parents=True, exist_ok=True)
            log_path = self.spec.log_dir / f"{worker_id}.log"
            log = open(log_path, "ab")
        proc = subprocess.Popen(self.spec.command(worker_id), stdin=subprocess.DEVNULL, stdout=log or subprocess.DEVNULL,
                                stderr=subprocess.STDOUT, start_new_session=True, preexec_fn=die_with_parent)
        if log is not None:
            log.close()
        w = Worker(worker_id, proc, log_path)
        self.workers[worker_id] = w
        self._event("worker_started", " ".join(self.spec.command(worker_id)), None, worker_id)
        return w

    def _log_tail(self, w: Worker, n: int = 2000) -> str:
        if w.log_path is None or not w.log_path.is_file():
            return ""
        with open(w.log_path, "rb") as f:  # the last n bytes only: a log can be large
            f.seek(max(0, f.seek(0, 2) - n))
            return f.read(n).decode(errors="replace")

    def _wait_ready(self, ids: list[str]) -> list[str]:
        end = time.monotonic() + self.startup_timeout
        ids = list(ids)
        while True:
            self._poll(0.05)
            waiting = [i for i in ids if self.workers[i].last_status is None]
            for i in ids:
                st = self.workers[i].status
                if st is not None and not self.hash_ok(st):
                    raise PoolError(self.hash_mismatch(i, st))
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
            self._poll(0.1)
            now = time.monotonic()
            heard = sorted(i for i, (t, m) in self.seen.items()
                           if now - t < self.heartbeat_timeout and (m.mode != S.MODE_FAULT or m.capabilities & S.CAP_RESET))
            live = [i for i in heard if self.hash_ok(self.seen[i][1])]
            refused = [i for i in heard if i not in live]
            if len(live) >= k:
                for i in live[:k]:
                    t, m = self.seen[i]
                    self.workers[i] = Worker(i, None, None, last_status=t, status=m)
                self._event("attached", ",".join(live[:k]), None, None)
                return live[:k]
            if now > end:
                why = "".join(f"; refused {self.hash_mismatch(i, self.seen[i][1])}" for i in refused[:3])
                raise PoolError(f"found {len(live)} live controllers on {STATUS_CHANNEL} ({live}), need {k}{why}")

    def live_workers(self) -> list[str]:
        return [w.id for w in self.workers.values() if w.alive]

    def mark_dead(self, w: Worker, why: str) -> None:
        """Stop the worker, hand its jobs back (on_dead) and start a replacement if it was ours."""
        w.alive = False
        self.counters["dead"] += 1
        self._event("worker_dead", why, None, w.id)
        if w.proc is not None and w.proc.poll() is None:
            w.proc.kill()
            w.proc.wait(timeout=5)
        if self.on_dead is not None:
            self.on_dead(w.id)
        if self.respawn and w.proc is not None and self.spec is not None and self.respawns < self.max_respawns:
            self.respawns += 1
            nid = f"{w.id.rsplit('-r', 1)[0]}-r{self.respawns}"
            self._spawn(nid)

    def check(self) -> None:
        """Declare dead every worker whose process exited or whose heartbeat stopped."""
        now = time.monotonic()
        for w in list(self.workers.values()):
            if not w.alive:
                continue
            if w.proc is not None and w.proc.poll() is not None:
                self.mark_dead(w, f"process exited with code {w.proc.returncode}")
            elif w.last_status is not None and now - w.last_status > self.heartbeat_timeout:
                self.mark_dead(w, f"no heartbeat for {now - w.last_status:.1f} s")
            elif w.last_status is None and now - w.started > self.startup_timeout:
                self.mark_dead(w, "no heartbeat after start")
            elif w.status is not None and not self.hash_ok(w.status):
                self.mark_dead(w, self.hash_mismatch(w.id, w.status))
            elif (w.status is not None and w.status.mode == S.MODE_FAULT
                  and not (self.in_flight(w.id) if self.in_flight is not None else 0)):
                self._event("worker_fault", w.status.fault_reason, None, w.id)

    def close(self) -> None:
        """Stop the controllers this supervisor started (SIGTERM, then SIGKILL)."""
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
