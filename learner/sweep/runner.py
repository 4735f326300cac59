"""Running the trials of a sweep: one process per trial, one after another (`--local`) or as
Ray tasks; resumable.

Each trial lives in `DIR/trials/<id>/`: `trial.json` (settings, state, every attempt and how it
began: new, resumed from the store, or restarted from scratch), `trial.log` (the run's output)
and whatever the run writes (the WAM run store `run.sqlite`, `summary.json`, plots). A trial
whose `trial.json` says finished is never run again; any other is resumed from its store
(WAM tasks) or restarted (seed-paper tasks, which keep none) on the next `learner sweep`.

On Ray each trial is one task asking for as many CPUs as it starts controllers, so Ray runs
as many at once as the cores allow. With a shared filesystem (the local default) the task
writes `DIR/trials/<id>/` in place; without one (`--address` of a remote cluster) it works in a
temporary folder on its node, seeded with the trial's folder as sent by the head, and returns
the folder as a tar.gz in bytes, which the head unpacks into `DIR/trials/<id>/`.
"""

from __future__ import annotations

import ctypes
import io
import json
import os
import shutil
import signal
import subprocess
import sys
import tarfile
import tempfile
import time
from pathlib import Path
from typing import Callable

from learner.sweep.spec import Trial
from learner.sweep.tasks import lcm_url, sweep_tasks

__all__ = ["run_trial", "trial_state", "run_local", "run_ray", "pack", "unpack"]


def _write_json(path: Path, value: object) -> None:
    tmp = path.with_suffix(".tmp")
    tmp.write_text(json.dumps(value, indent=1) + "\n")
    os.replace(tmp, path)


def trial_state(trial_dir: Path) -> dict | None:
    from learner.files import read_json

    try:  # bounded, regular files only (learner.files)
        rec = read_json(trial_dir / "trial.json", "trial record")
    except ValueError:
        return None
    return rec if isinstance(rec, dict) else None


def is_finished(trial_dir: Path) -> bool:
    rec = trial_state(trial_dir)
    if rec is None or rec.get("state") != "finished":
        return False
    return sweep_tasks()[rec["task"]].finished(trial_dir)


def _die_with_parent() -> None:
    """In the child: SIGTERM when the process that started it dies (prctl PR_SET_PDEATHSIG),
    so killing a sweep or a Ray worker stops its trial's run (which stores what it has)."""
    try:
        ctypes.CDLL(None, use_errno=True).prctl(1, signal.SIGTERM)
    except (OSError, AttributeError):
        pass


def run_trial(trial: dict, trial_dir: Path, python: str | None = None) -> dict:
    """Run, resume or restart one trial in `trial_dir`; returns its trial.json record."""
    task = sweep_tasks()[trial["task"]]
    trial_dir.mkdir(parents=True, exist_ok=True)
    rec = trial_state(trial_dir) or {**trial, "state": "new", "attempts": []}
    if rec.get("state") == "finished" and task.finished(trial_dir):
        return rec
    resume = task.can_resume(trial_dir)
    if resume:
        mode = "resumed"
    elif rec["attempts"]:
        mode = "restarted"  # no store to resume from (or it held nothing yet): from scratch, same seed
    else:
        mode = "new"
    env = dict(os.environ)
    if env.get("LCM_DEFAULT_URL", "udpm://").startswith("udpm://"):
        env["LCM_DEFAULT_URL"] = lcm_url(trial["id"])
    argv = task.command(trial["settings"], trial_dir, resume, python or sys.executable)
    attempt = {"mode": mode, "started": time.time(), "argv": argv, "lcm_url": env.get("LCM_DEFAULT_URL"),
               "host": os.uname().nodename}
    rec.update(state="running", settings=trial["settings"], id=trial["id"], task=trial["task"])
    rec["attempts"].append(attempt)
    _write_json(trial_dir / "trial.json", rec)
    with open(trial_dir / "trial.log", "ab") as log:
        log.write(f"--- {time.strftime('%Y-%m-%d %H:%M:%S')} {mode}: {' '.join(argv)}\n".encode())
        log.flush()
        proc = subprocess.Popen(argv, stdin=subprocess.DEVNULL, stdout=log, stderr=subprocess.STDOUT, env=env,
                                preexec_fn=_die_with_parent)
        try:
            rc = proc.wait()
        except BaseException:
            proc.terminate()  # the run stores what it has and exits (SIGTERM is its Ctrl-C)
            try:
                proc.wait(timeout=60)
            except subprocess.TimeoutExpired:
                proc.kill()
            raise
    attempt.update(ended=time.time(), exit_code=rc)
    ok = rc == 0 and task.finished(trial_dir)
    rec["state"] = "finished" if ok else "failed"
    if not ok:
        tail = (trial_dir / "trial.log").read_text(errors="replace").strip().splitlines()[-1:] or [""]
        attempt["error"] = tail[0]
    _write_json(trial_dir / "trial.json", rec)
    return rec


def pack(folder: Path) -> bytes:
    """A folder as tar.gz bytes (what a remote trial sends back)."""
    buf = io.BytesIO()
    with tarfile.open(fileobj=buf, mode="w:gz") as tar:
        if folder.is_dir():
            tar.add(folder, arcname=".")
    return buf.getvalue()


def _safe_extract(tar: tarfile.TarFile, dest: Path) -> None:
    """Extract only plain files and folders inside `dest`: the bytes come from another host.

    Python's own "data" filter does this where it exists (3.11.4+); Debian 12 ships 3.11.2,
    so the same checks are made here first, and the filter is used on top when present."""
    members = []
    for m in tar.getmembers():
        path = Path(m.name)
        if path.is_absolute() or ".." in path.parts:
            raise ValueError(f"trial archive: member {m.name!r} points outside the trial folder")
        if not (m.isfile() or m.isdir()):
            raise ValueError(f"trial archive: member {m.name!r} is not a plain file or folder")
        m.mode = (m.mode & 0o755) | (0o700 if m.isdir() else 0o600)
        members.append(m)
    if hasattr(tarfile, "data_filter"):
        tar.extractall(dest, members=members, filter="data")
    else:
        tar.extractall(dest, members=members)


def unpack(data: bytes, folder: Path) -> None:
    """Replace `folder`'s contents with the tar.gz `data` (written to a sibling, then swapped)."""
    tmp = folder.with_name(folder.name + ".incoming")
    shutil.rmtree(tmp, ignore_errors=True)
    tmp.mkdir(parents=True)
    with tarfile.open(fileobj=io.BytesIO(data), mode="r:gz") as tar:
        _safe_extract(tar, tmp)
    old = folder.with_name(folder.name + ".old")
    shutil.rmtree(old, ignore_errors=True)
    if folder.exists():
        folder.rename(old)
    tmp.rename(folder)
    shutil.rmtree(old, ignore_errors=True)


Progress = Callable[[int, int, Trial, dict, float], None]


def run_local(trials: list[Trial], trials_dir: Path, progress: Progress) -> list[dict]:
    """Every trial in this process's children, one after another."""
    out = []
    for i, t in enumerate(trials, 1):
        t0 = time.monotonic()
        rec = run_trial(t.record(), trials_dir / t.id)
        out.append(rec)
        progress(i, len(trials), t, rec, time.monotonic() - t0)
    return out


def _remote_trial(trial: dict, trial_dir: str, seed_bytes: bytes | None) -> tuple[dict, bytes | None]:
    """The body of a Ray task: in place (shared filesystem) or in a scratch folder, returned as bytes."""
    if seed_bytes is None:
        return run_trial(trial, Path(trial_dir)), None
    with tempfile.TemporaryDirectory(prefix="wam-sweep-") as tmp:
        d = Path(tmp) / trial["id"]
        if seed_bytes:
            unpack(seed_bytes, d)
        rec = run_trial(trial, d)
        return rec, pack(d)


# Ray on this machine must not reach out: no usage statistics, and the "usage disabled" notice
# and cloud-metadata probes its head process still makes go to a closed local port instead
# (HTTP(S)_PROXY; NO_PROXY keeps Ray's own gRPC on 127.0.0.1 direct).
_RAY_ENV = {
    "RAY_USAGE_STATS_ENABLED": "0", "RAY_BACKEND_LOG_LEVEL": "error",
    "RAY_USAGE_STATS_REPORT_URL": "http://127.0.0.1:9/",
}
_RAY_LOCAL_ENV = {  # for the instance this process starts only (a cluster's address must stay reachable)
    "HTTP_PROXY": "http://127.0.0.1:9", "HTTPS_PROXY": "http://127.0.0.1:9",
    "http_proxy": "http://127.0.0.1:9", "https_proxy": "http://127.0.0.1:9",
    "NO_PROXY": "127.0.0.1,localhost,::1", "no_proxy": "127.0.0.1,localhost,::1",
}


def ray_init(address: str | None, num_cpus: int | None) -> object:
    """ray.init on this machine (127.0.0.1 only, no dashboard, no usage statistics) or
    connected to an existing cluster at `address` (ray://HOST:PORT or auto)."""
    os.environ.update(_RAY_ENV)
    try:
        import ray
    except ImportError:
        raise RuntimeError("Ray is not installed: pip install '.[sweep]' (or run the grid with --local)") from None
    if address:
        ray.init(address=address, log_to_driver=False)
    else:
        # A single-node instance: Ray's own "cluster off" switch makes it take 127.0.0.1 as this
        # node's address instead of asking the route to a public resolver which address it is.
        os.environ["RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER"] = "0"
        os.environ.update(_RAY_LOCAL_ENV)
        ray.init(num_cpus=num_cpus or os.cpu_count() or 1, include_dashboard=False, _node_ip_address="127.0.0.1",
                 log_to_driver=False, configure_logging=False)
    return ray


def run_ray(trials: list[Trial], trials_dir: Path, progress: Progress, *, address: str | None = None,
            num_cpus: int | None = None, shared_fs: bool | None = None) -> list[dict]:
    """Every trial as a Ray task; results (and, without a shared filesystem, the trial folders)
    come back to `trials_dir` as each finishes."""
    ray = ray_init(address, num_cpus)
    try:
        total = float(ray.cluster_resources().get("CPU", 0))
        for t in trials:
            if t.cpus > total:
                raise RuntimeError(f"trial {t.id} asks for {t.cpus} CPUs (one per controller); the Ray cluster has "
                                   f"{total:g}: lower workers in the spec")
        shared = (address is None) if shared_fs is None else shared_fs
        fn = ray.remote(max_retries=0)(_remote_trial)
        pending = {}
        t0 = time.monotonic()
        for t in trials:
            d = trials_dir / t.id
            seed = None if shared else (pack(d) if d.is_dir() else b"")
            ref = fn.options(num_cpus=t.cpus).remote(t.record(), str(d), seed)
            pending[ref] = t
        out, done = [], 0
        while pending:
            ready, _ = ray.wait(list(pending), num_returns=1)
            t = pending.pop(ready[0])
            try:
                rec, data = ray.get(ready[0])
            except Exception as exc:  # the task itself failed (its worker or node died): the trial reruns next time
                rec, data = {**t.record(), "state": "failed", "attempts": [{"mode": "?", "error": f"Ray task: {exc}"}]}, None
            if data is not None:
                unpack(data, trials_dir / t.id)
            done += 1
            out.append(rec)
            last = rec["attempts"][-1] if rec.get("attempts") else {}
            took = last.get("ended", 0.0) - last.get("started", 0.0) if "ended" in last else time.monotonic() - t0
            progress(done, len(trials), t, rec, took)
        return out
    finally:
        ray.shutdown()
