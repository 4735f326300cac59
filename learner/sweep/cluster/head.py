"""The trials of a sweep as Ray tasks, on an instance of this machine or on a cluster.

The head (this process) places every trial itself: on a live node with the trial's CPUs free
(NodeAffinitySchedulingStrategy, hard), so it always knows where a trial runs, and it watches
each one: a trial whose node Ray reports dead, whose node does not answer for `node_timeout_s`
(a partition), or that runs longer than `trial_timeout_s` becomes a failed attempt, recorded
on the head in `trial.json` (node id, address, error) and `trial.log`, and runs again, up to
`retries` times, on a live node.

Without a shared filesystem a trial works on its node in `<tmp>/wam-sweep-<key>/<node>/<id>/`
(key: the head's host and sweep folder), which outlives the Ray task: what a trial did there
is not lost with the task. The folder goes back to the head as tar.gz bytes when the task
ends, and at the start of every run (and whenever a node joins) the head collects what its
nodes still hold of its trials: a trial whose run completed there is taken, not run again,
and a partial store further along than the head's copy is resumed from. A folder is removed
from its node once the head holds it. Paths in the returned files are rewritten to the head's.
"""

from __future__ import annotations

import os
import shutil
import signal
import threading
import time
import uuid
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable

from learner.sweep.cluster.connect import CONNECT_TIMEOUT_S, probe, ray_init
from learner.sweep.cluster import node as on_node
from learner.sweep.runner import _write_json, is_finished, pack, rewrite_paths, trial_state, unpack
from learner.sweep.spec import Trial
from learner.sweep.tasks import sweep_tasks

__all__ = ["run_ray", "NODE_TIMEOUT_S"]

Progress = Callable[[int, int, Trial, dict, float], None]
NODE_TIMEOUT_S = 30.0  # a node that does not answer this long: its trials are failed attempts
_POLL_S = 1.0

_CANCEL_WAIT_S = 20.0  # a cancelled attempt whose node answers: how long to wait for its end before recording it


def _cancel_and_wait(ray: Any, refs: list[Any], wait_s: float = _CANCEL_WAIT_S) -> None:
    """Cancel `refs` (their workers killed: a trial's guard then ends its run) and wait up to
    `wait_s` for them to end, so nothing they write comes after the head's record of them."""
    for ref in refs:
        try:
            ray.cancel(ref, force=True)
        except Exception:  # noqa: BLE001 - its node is gone
            pass
    if refs and wait_s > 0:
        try:
            ray.wait(refs, num_returns=len(refs), timeout=wait_s)
        except Exception:  # noqa: BLE001
            pass


@dataclass
class _Run:
    trial: Trial
    node_id: str
    node_address: str
    attempt_id: str
    started: float = field(default_factory=time.monotonic)
    wall_started: float = field(default_factory=time.time)


def _nodes(ray: Any) -> dict[str, dict]:
    """The live nodes: id -> address, raylet port, CPUs."""
    out = {}
    for n in ray.nodes():
        if n.get("Alive"):
            out[n["NodeID"]] = {"address": n.get("NodeManagerAddress", "?"), "port": int(n.get("NodeManagerPort") or 0),
                                "cpus": float((n.get("Resources") or {}).get("CPU", 0.0))}
    return out


def _append_log(trial_dir: Path, line: str) -> None:
    trial_dir.mkdir(parents=True, exist_ok=True)
    with open(trial_dir / "trial.log", "a") as f:
        f.write(f"--- {time.strftime('%Y-%m-%d %H:%M:%S')} {line}\n")


def _record_failure(trial_dir: Path, t: Trial, run: _Run, error: str, reason: str) -> dict:
    """A failed attempt as the head saw it, in the head's trial.json and trial.log; `reason`
    says which watch ended it (timeout, node_died, node_silent, interrupted, task_error,
    no_node). A trial whose run completed and recorded so (in place, as the attempt ended) is
    left as it is."""
    task = sweep_tasks()[t.task]
    if is_finished(trial_dir):
        return trial_state(trial_dir) or {}
    rec = trial_state(trial_dir) or {**t.record(), "state": "new", "attempts": []}
    same = [a for a in rec["attempts"] if a.get("attempt_id") == run.attempt_id]  # written in place (shared fs)
    if same:
        same[0].update(ended=time.time(), node_id=run.node_id, node_address=run.node_address, error=error,
                       reason=reason, recorded_by="head")
        mode = same[0].get("mode", "?")
    else:
        mode = "resumed" if task.can_resume(trial_dir) else ("restarted" if rec["attempts"] else "new")
        rec["attempts"].append({"mode": mode, "attempt_id": run.attempt_id, "started": run.wall_started,
                                "ended": time.time(), "node_id": run.node_id, "node_address": run.node_address,
                                "error": error, "reason": reason, "recorded_by": "head"})
    rec["state"] = "failed"
    trial_dir.mkdir(parents=True, exist_ok=True)
    _write_json(trial_dir / "trial.json", rec)
    _append_log(trial_dir, f"attempt {len(rec['attempts'])} ({mode}) on node {run.node_id[:12]} ({run.node_address}) "
                           f"failed: {error}; what the run wrote there is collected when the node answers again")
    return rec


def _take(trials_dir: Path, wanted: dict[str, Trial], tid: str, folder: str, data: bytes) -> bool:
    """A trial folder a node still held: kept where it got further than the head's copy.
    True when the head now holds all the node had (the node may remove it)."""
    t = wanted.get(tid)
    head = trials_dir / tid
    if t is None:  # not to run now: the node's copy can go once the head's is finished
        return is_finished(head)
    if is_finished(head):
        return True
    task = sweep_tasks()[t.task]
    tmp = trials_dir / f".{tid}.harvest"
    unpack(data, tmp)
    try:
        if task.progress(tmp) <= task.progress(head):
            return True
        head_rec = trial_state(head) or trial_state(tmp) or {**t.record(), "state": "new", "attempts": []}
        node_rec = trial_state(tmp) or {}
        node_attempts = {a.get("attempt_id"): a for a in node_rec.get("attempts", []) if a.get("attempt_id")}
        for a in head_rec["attempts"]:  # what the node knows of an attempt the head saw fail
            if a.get("attempt_id") in node_attempts:
                a.update({k: v for k, v in node_attempts.pop(a["attempt_id"]).items() if k != "error"})
        head_rec["attempts"].extend(node_attempts.values())
        log = (head / "trial.log").read_bytes() if (head / "trial.log").is_file() else b""
        rewrite_paths(tmp, folder, str(head))
        (tmp / "trial.log").write_bytes(log + b"".join([
            f"--- {time.strftime('%Y-%m-%d %H:%M:%S')} collected from {folder} on its node: the run's output there:\n".encode(),
            (tmp / "trial.log").read_bytes() if (tmp / "trial.log").is_file() else b""]))
        if task.finished(tmp) and head_rec["attempts"] and "exit_code" not in head_rec["attempts"][-1]:
            head_rec["attempts"][-1].update(exit_code=0, taken=True)
        head_rec["state"] = "finished" if task.finished(tmp) and (not head_rec["attempts"] or
                                                                 head_rec["attempts"][-1].get("exit_code") == 0) \
            else "failed"
        _write_json(tmp / "trial.json", head_rec)
        data = pack(tmp)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    unpack(data, head)
    return True


def run_ray(trials: list[Trial], trials_dir: Path, progress: Progress, *, address: str | None = None,
            num_cpus: int | None = None, shared_fs: bool | None = None, retries: int = 1,
            trial_timeout_s: float | None = None, node_timeout_s: float = NODE_TIMEOUT_S,
            connect_timeout_s: float = CONNECT_TIMEOUT_S, say: Callable[[str], None] = print) -> list[dict]:
    """Every trial as a Ray task; results (and, without a shared filesystem, the trial folders)
    come back to `trials_dir` as each ends. Returns each trial's last record."""
    env_before = dict(os.environ)  # ray_init's settings are for this sweep's Ray only
    try:
        ray = ray_init(address, num_cpus, connect_timeout_s)  # an interrupt while it starts: KeyboardInterrupt
    except BaseException:
        os.environ.clear()
        os.environ.update(env_before)
        raise
    from ray.util.scheduling_strategies import NodeAffinitySchedulingStrategy

    # SIGTERM and Ctrl-C only set a flag that the loop below reads where its bookkeeping is whole
    # (never between a task's submission and its entry in `running`, nor inside `finish`); it
    # then stops: each running trial is cancelled, its end awaited, and only then recorded as
    # interrupted, so a late write of its own cannot replace that record.
    stop = threading.Event()
    old_handlers: dict[int, Any] = {}
    if threading.current_thread() is threading.main_thread():
        for sig in (signal.SIGTERM, signal.SIGINT):
            old_handlers[sig] = signal.signal(sig, lambda signum, frame: stop.set())

    def check_stop() -> None:
        if stop.is_set():
            raise KeyboardInterrupt

    running: dict[Any, _Run] = {}
    try:
        nodes = _nodes(ray)
        biggest = max((n["cpus"] for n in nodes.values()), default=0.0)
        for t in trials:
            if t.cpus > biggest:
                sizes = ", ".join(f"{n['address']}: {n['cpus']:g}" for n in nodes.values())
                raise RuntimeError(f"trial {t.id} asks for {t.cpus} CPUs (one per controller), more than any node "
                                   f"of the Ray cluster has ({sizes}): lower workers in the spec")
        shared = (address is None) if shared_fs is None else shared_fs
        key = on_node.sweep_key(trials_dir)
        wanted = {t.id: t for t in trials}
        me = ray.get_runtime_context().get_node_id()
        fn = ray.remote(max_retries=0)(on_node.remote_trial)
        collect = ray.remote(max_retries=0, num_cpus=0)(on_node.harvest)
        forget = ray.remote(max_retries=0, num_cpus=0)(on_node.forget)
        pin = lambda nid: NodeAffinitySchedulingStrategy(nid, soft=False)  # noqa: E731
        forgets: list[Any] = []

        def harvest(node_ids: list[str]) -> None:
            refs = {collect.options(scheduling_strategy=pin(n)).remote(key): n for n in node_ids}
            try:
                ready, _ = ray.wait(list(refs), num_returns=len(refs), timeout=30)
            except Exception:  # noqa: BLE001 - a node that went meanwhile: collected later
                return
            for ref in ready:
                try:
                    got = ray.get(ref, timeout=30)
                except Exception:  # noqa: BLE001
                    continue
                done = [folder for tid, folder, data in got if _take(trials_dir, wanted, tid, folder, data)]
                if done:
                    forgets.append(forget.options(scheduling_strategy=pin(refs[ref])).remote(key, done))

        if not shared:
            harvest(list(nodes))
        queue = [t for t in trials if not is_finished(trials_dir / t.id)]
        taken = [t for t in trials if t not in queue]
        out: list[dict] = []
        n_total, n_done = len(trials), 0
        for t in taken:  # completed on a node before: taken, not run again
            n_done += 1
            rec = trial_state(trials_dir / t.id) or {}
            out.append(rec)
            progress(n_done, n_total, t, rec, 0.0)
        tries = {t.id: 0 for t in trials}
        used: dict[str, float] = {}
        silent_since: dict[str, float] = {}
        # Nodes whose task Ray lost with the node (NodeDiedError) or could not place there: Ray's
        # node table may list them alive for seconds more, and a dead node's id never returns.
        gone: set[str] = set()
        last_nodes = time.monotonic()

        def free(nid: str) -> float:
            return nodes[nid]["cpus"] - used.get(nid, 0.0)

        def finish(ref: Any, rec: dict | None, error: str | None, reason: str = "task_error") -> None:
            nonlocal n_done
            run = running.pop(ref)
            t = run.trial
            used[run.node_id] = used.get(run.node_id, 0.0) - t.cpus
            if error is not None:
                if reason == "timeout":  # its node answers: wait for its end, then record it
                    _cancel_and_wait(ray, [ref])
                else:
                    _cancel_and_wait(ray, [ref], wait_s=0.0)
                rec = _record_failure(trials_dir / t.id, t, run, error, reason)
                if rec.get("state") != "finished":  # else its run completed as it was cancelled: kept
                    tries[t.id] += 1
                    if tries[t.id] <= retries:
                        say(f"[{n_done}/{n_total}] {t.id}: attempt {len(rec['attempts'])} failed on "
                            f"{run.node_address}: {error}; again ({tries[t.id]} of {retries} retries)")
                        queue.append(t)
                        return
            assert rec is not None
            n_done += 1
            out.append(rec)
            last = rec["attempts"][-1] if rec.get("attempts") else {}
            took = last["ended"] - last["started"] if "ended" in last and "started" in last else \
                time.monotonic() - run.started
            progress(n_done, n_total, t, rec, took)

        while queue or running:
            check_stop()
            now = time.monotonic()
            if now - last_nodes >= 2.0 or not nodes:
                fresh = {k: v for k, v in _nodes(ray).items() if k not in gone}
                joined = [n for n in fresh if n not in nodes]
                nodes, last_nodes = fresh, now
                if joined and not shared:
                    harvest(joined)
                    for t in [t for t in queue if is_finished(trials_dir / t.id)]:
                        queue.remove(t)
                        n_done += 1
                        rec = trial_state(trials_dir / t.id) or {}
                        out.append(rec)
                        progress(n_done, n_total, t, rec, 0.0)
            # place what fits: the node with the most CPUs free, never one that does not answer
            for t in list(queue):
                fit = [n for n in nodes if n not in silent_since and free(n) >= t.cpus]
                if not fit:
                    continue
                nid = max(fit, key=free)
                d = trials_dir / t.id
                seed = None if shared else (pack(d) if d.is_dir() else b"")
                run = _Run(t, nid, nodes[nid]["address"], uuid.uuid4().hex[:12])
                ref = fn.options(num_cpus=t.cpus, scheduling_strategy=pin(nid)).remote(
                    t.record(), str(d), seed, key, {"attempt_id": run.attempt_id})
                running[ref] = run
                used[nid] = used.get(nid, 0.0) + t.cpus
                queue.remove(t)
            if queue and not running and not any(free(n) >= t.cpus for n in nodes for t in queue):
                for t in list(queue):  # the nodes that could hold it are gone
                    queue.remove(t)
                    run = _Run(t, "-", "-", uuid.uuid4().hex[:12])
                    rec = _record_failure(trials_dir / t.id, t, run, f"no live node has {t.cpus} CPUs free", "no_node")
                    n_done += 1
                    out.append(rec)
                    progress(n_done, n_total, t, rec, 0.0)
                break
            if not running:
                time.sleep(_POLL_S)
                continue
            ready, _ = ray.wait(list(running), num_returns=1, timeout=_POLL_S)
            check_stop()
            for ref in ready:
                run = running[ref]
                try:
                    rec, data, node = ray.get(ref, timeout=60)
                except Exception as exc:  # noqa: BLE001 - its worker or node died, or it was cancelled
                    first = (str(exc).strip().splitlines() or [type(exc).__name__])[0]
                    kind = type(exc).__name__
                    if kind in ("NodeDiedError", "TaskUnschedulableError"):
                        gone.add(run.node_id)
                        nodes.pop(run.node_id, None)
                    if kind == "TaskUnschedulableError":  # never ran (its node went first): no attempt
                        running.pop(ref)
                        used[run.node_id] = used.get(run.node_id, 0.0) - run.trial.cpus
                        _append_log(trials_dir / run.trial.id, f"not placed on node {run.node_id[:12]} "
                                                               f"({run.node_address}): the node went; placed again")
                        queue.insert(0, run.trial)
                        continue
                    finish(ref, None, f"Ray task: {kind}: {first[:300]}")
                    continue
                d = trials_dir / run.trial.id
                if data is not None:
                    unpack(data, d)
                    node_dir = rec["attempts"][-1].get("node_dir", "") if rec.get("attempts") else ""
                    rewrite_paths(d, node_dir, str(d))
                    rec = trial_state(d) or rec
                    if node_dir:
                        rec["attempts"][-1]["node_dir"] = node_dir  # where it ran, kept as provenance
                        _write_json(d / "trial.json", rec)
                        forgets.append(forget.options(scheduling_strategy=pin(run.node_id)).remote(key, [node_dir]))
                finish(ref, rec, None)
            # the trials still running: their node dead, silent (partitioned) or the trial too long
            now = time.monotonic()
            for ref, run in list(running.items()):
                if run.node_id not in nodes:
                    finish(ref, None, f"node {run.node_id[:12]} ({run.node_address}) died (Ray reports it dead)",
                           "node_died")
                elif run.node_id != me:
                    n = nodes[run.node_id]
                    if probe(n["address"], n["port"], timeout=1.0) is None:
                        silent_since.pop(run.node_id, None)
                    elif now - silent_since.setdefault(run.node_id, now) >= node_timeout_s:
                        finish(ref, None, f"node {run.node_id[:12]} ({run.node_address}) did not answer for "
                                          f"{node_timeout_s:g} s (partitioned or down)", "node_silent")
                if ref in running and trial_timeout_s is not None and now - run.started > trial_timeout_s:
                    finish(ref, None, f"still running after --trial-timeout {trial_timeout_s:g} s", "timeout")
            for nid in list(silent_since):  # a node that answers again takes trials again
                if nid in nodes and not any(r.node_id == nid for r in running.values()):
                    if probe(nodes[nid]["address"], nodes[nid]["port"], timeout=1.0) is None:
                        silent_since.pop(nid)
        if not shared:  # what the nodes still hold (e.g. a partitioned trial's own end): the head has it
            harvest(list(nodes))
        if forgets:
            try:
                ray.wait(forgets, num_returns=len(forgets), timeout=10)
            except Exception:  # noqa: BLE001
                pass
        return out
    except BaseException:
        # interrupted: every running trial is cancelled (its run stores what it has), its end
        # awaited, then recorded; one whose run completed meanwhile is kept as finished
        _cancel_and_wait(ray, list(running))
        for ref, run in list(running.items()):
            _record_failure(trials_dir / run.trial.id, run.trial, run, "the sweep was interrupted", "interrupted")
        raise
    finally:
        for sig, h in old_handlers.items():
            signal.signal(sig, h)
        ray.shutdown()
        os.environ.clear()
        os.environ.update(env_before)
