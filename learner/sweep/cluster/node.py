"""A trial's folder on the node that runs it.

Without a shared filesystem a trial works on its node in `<tmp>/wam-sweep-<key>/<node>/<id>/`
(key: the head's host and sweep folder, `sweep_key`), which outlives the Ray task; a lock
file beside it says a trial runs there. The head collects what its nodes still hold
(`harvest`) and removes a folder once it holds it (`forget`).
"""

from __future__ import annotations

import fcntl
import hashlib
import shutil
import socket
import tempfile
import time
from pathlib import Path

from learner.sweep.runner import _write_json, pack, run_trial, trial_state, unpack
from learner.sweep.tasks import sweep_tasks

__all__ = ["sweep_key", "remote_trial", "harvest", "forget"]


def sweep_key(trials_dir: Path) -> str:
    """Names this sweep's folders on the nodes: the head's host and the sweep folder."""
    return hashlib.sha256(f"{socket.gethostname()}:{trials_dir.resolve()}".encode()).hexdigest()[:12]


def _stash_root(key: str) -> Path:
    return Path(tempfile.gettempdir()) / f"wam-sweep-{key}"


def _locked(d: Path) -> bool:
    """True while a trial runs in `d` (its task holds the lock)."""
    try:
        with open(d.with_name(d.name + ".lock"), "a") as f:
            try:
                fcntl.flock(f, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except BlockingIOError:
                return True
            fcntl.flock(f, fcntl.LOCK_UN)
            return False
    except OSError:
        return False


def _node_here() -> dict:
    import ray

    return {"node_id": ray.get_runtime_context().get_node_id(), "node_address": ray.util.get_node_ip_address()}


def remote_trial(trial: dict, head_dir: str, seed: bytes | None, key: str, extra: dict) -> tuple[dict, bytes | None, dict]:
    """The body of a trial's Ray task: in place (shared filesystem, `seed` None) or in its
    folder on this node, returned as tar.gz bytes."""
    node = _node_here()
    extra = {**extra, **node}
    if seed is None:
        return run_trial(trial, Path(head_dir), attempt_extra=extra), None, node
    task = sweep_tasks()[trial["task"]]
    d = _stash_root(key) / node["node_id"][:12] / trial["id"]
    d.parent.mkdir(parents=True, exist_ok=True)
    with open(d.with_name(d.name + ".lock"), "a") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        incoming = d.with_name(d.name + ".seed")
        if seed:
            unpack(seed, incoming)
        else:  # a new trial: the head has no folder for it yet
            shutil.rmtree(incoming, ignore_errors=True)
            incoming.mkdir()
        head_rec = trial_state(incoming)
        # Keep this node's copy where it got further than the head's (the head's record of the
        # attempts goes into it either way); else start from what the head sent.
        if d.is_dir() and task.progress(d) > task.progress(incoming):
            if head_rec is not None:
                _write_json(d / "trial.json", head_rec)
            head_log = incoming / "trial.log"
            if head_log.is_file():  # the head's account first, then what the run wrote here
                here = (d / "trial.log").read_bytes() if (d / "trial.log").is_file() else b""
                (d / "trial.log").write_bytes(head_log.read_bytes() + (
                    f"--- {time.strftime('%Y-%m-%d %H:%M:%S')} this node's folder {d} got further than the head's "
                    f"copy: kept; the run's output here:\n").encode() + here)
            shutil.rmtree(incoming, ignore_errors=True)
        else:
            shutil.rmtree(d, ignore_errors=True)
            incoming.rename(d)
        extra["node_dir"] = str(d)
        rec = run_trial(trial, d, attempt_extra=extra)
        return rec, pack(d), node


def harvest(key: str) -> list[tuple[str, str, bytes]]:
    """(trial id, folder, tar.gz bytes) of every folder of sweep `key` on this machine that no
    running trial holds."""
    out = []
    root = _stash_root(key)
    for d in sorted(root.glob("*/*")):
        if d.is_dir() and not d.name.endswith((".seed", ".incoming", ".old")) and (d / "trial.json").is_file() \
                and not _locked(d):
            out.append((d.name, str(d), pack(d)))
    return out


def forget(key: str, folders: list[str]) -> int:
    """Remove folders the head now holds (and the sweep's folder on this node once empty)."""
    root = _stash_root(key)
    n = 0
    for f in folders:
        d = Path(f)
        if root not in d.parents or _locked(d):
            continue
        shutil.rmtree(d, ignore_errors=True)
        for suffix in (".seed", ".seed.incoming", ".incoming", ".old"):
            shutil.rmtree(d.with_name(d.name + suffix), ignore_errors=True)
        d.with_name(d.name + ".lock").unlink(missing_ok=True)
        n += 1
    for sub in list(root.glob("*")):
        if sub.is_dir() and not any(sub.iterdir()):
            sub.rmdir()
    if root.is_dir() and not any(root.iterdir()):
        root.rmdir()
    return n
