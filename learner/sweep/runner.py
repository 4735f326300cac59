"""Running the trials of a sweep: one process per trial, one after another (`--local`) or as
Ray tasks; resumable.

Each trial lives in `DIR/trials/<id>/`: `trial.json` (settings, state, every attempt and how it
began: new, resumed from the store, or restarted from scratch), `trial.log` (the run's output)
and whatever the run writes (the WAM run store `run.sqlite`, `summary.json`, plots). A trial
whose `trial.json` says finished is never run again; any other is resumed from its store
(WAM tasks) or restarted (seed-paper tasks, which keep none) on the next `learner sweep`.

On Ray (`learner.sweep.cluster.head`) each trial is one task asking for as many CPUs as it starts
controllers, placed and watched by the head; with a shared filesystem (the local default) it
writes `DIR/trials/<id>/` in place, without one in a folder on its node that comes back as
tar.gz bytes. Every run is held by `learner.sweep.guard`, so none of its processes outlives it.
"""

from __future__ import annotations

import io
import json
import os
import shutil
import subprocess
import sys
import tarfile
import time
from pathlib import Path
from typing import Callable

from learner.child_process import die_with_parent
from learner.sweep.spec import Trial
from learner.sweep.task_base import lcm_url
from learner.sweep.tasks import sweep_tasks

__all__ = ["run_trial", "trial_state", "is_finished", "run_local", "run_ray", "pack", "unpack", "rewrite_paths"]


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


def run_trial(trial: dict, trial_dir: Path, python: str | None = None, attempt_extra: dict | None = None) -> dict:
    """Run, resume or restart one trial in `trial_dir`; returns its trial.json record.

    `attempt_extra` goes into the attempt's record (on Ray: the attempt's id, the node's id
    and address). The run is held by `learner.sweep.guard`, so no process of it outlives it."""
    task = sweep_tasks()[trial["task"]]
    trial_dir.mkdir(parents=True, exist_ok=True)
    rec = trial_state(trial_dir) or {**trial, "state": "new", "attempts": []}
    if rec.get("state") == "finished" and task.finished(trial_dir):
        return rec
    if task.finished(trial_dir) and rec.get("attempts") and "exit_code" not in rec["attempts"][-1]:
        # The run completed (its summary is written last) but its end was never recorded: its
        # node, its Ray worker or the sweep went first. Taken as it is, not run again.
        rec["state"] = "finished"
        rec["attempts"][-1].update(exit_code=0, taken=True, ended=(trial_dir / "summary.json").stat().st_mtime)
        _write_json(trial_dir / "trial.json", rec)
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
               "host": os.uname().nodename, **(attempt_extra or {})}
    rec.update(state="running", settings=trial["settings"], id=trial["id"], task=trial["task"])
    rec["attempts"].append(attempt)
    _write_json(trial_dir / "trial.json", rec)
    with open(trial_dir / "trial.log", "ab") as log:
        log.write(f"--- {time.strftime('%Y-%m-%d %H:%M:%S')} {mode}: {' '.join(argv)}\n".encode())
        log.flush()
        guard = [python or sys.executable, "-m", "learner.sweep.guard", "--", *argv]
        proc = subprocess.Popen(guard, stdin=subprocess.DEVNULL, stdout=log, stderr=subprocess.STDOUT, env=env,
                                preexec_fn=die_with_parent)
        try:
            rc = proc.wait()
        except BaseException:
            proc.terminate()  # the guard passes it on: the run stores what it has and exits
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


_TEXT_SUFFIXES = (".json", ".md", ".log", ".txt", ".toml", ".csv")


def rewrite_paths(folder: Path, old: str, new: str) -> int:
    """Replace the path `old` (where a trial ran on its node) with `new` (its folder on the
    head) in every text file of `folder`; returns how many files changed. The run store and
    other binary files are left alone."""
    if not old or old == new:
        return 0
    changed = 0
    for f in folder.rglob("*"):
        if not f.is_file() or f.suffix not in _TEXT_SUFFIXES:
            continue
        try:
            text = f.read_text()
        except (OSError, UnicodeDecodeError):
            continue
        if old in text:
            tmp = f.with_name(f.name + ".rw")
            tmp.write_text(text.replace(old, new))
            os.replace(tmp, f)
            changed += 1
    return changed


def unpack(data: bytes, folder: Path) -> None:
    """Replace `folder`'s contents with the tar.gz `data` (written to a sibling, then swapped)."""
    tmp = folder.with_name(folder.name + ".incoming")
    shutil.rmtree(tmp, ignore_errors=True)
    tmp.mkdir(parents=True)
    try:
        with tarfile.open(fileobj=io.BytesIO(data), mode="r:gz") as tar:
            _safe_extract(tar, tmp)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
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
