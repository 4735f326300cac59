"""The guard of a trial's run (`learner.sweep.guard`): nothing the run started outlives it, a
SIGTERM reaches the run, a run killed with -9 leaves no orphan and a guard killed with -9 leaves
no run; the head's path rewrite of returned files; a run that completed without its end
recorded is taken, not run again; the head's record of a failed attempt names its reason and
never turns a finished trial into a failed one."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

from learner.sweep.runner import rewrite_paths, run_trial

GUARD = [sys.executable, "-m", "learner.sweep.guard", "--"]


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    try:  # a zombie is gone for this purpose
        return Path(f"/proc/{pid}/stat").read_text().split()[2] != "Z"
    except OSError:
        return False


def _wait_gone(pid: int, timeout: float = 10.0) -> bool:
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if not _alive(pid):
            return True
        time.sleep(0.05)
    return False


def test_a_detached_grandchild_dies_with_the_run(tmp_path: Path) -> None:
    pidfile = tmp_path / "pid"
    # the run starts a process in a session of its own (as lcm-logger and the controllers are) and exits
    r = subprocess.run(GUARD + ["sh", "-c", f"setsid sleep 300 & echo $! > {pidfile}; exit 3"], timeout=30)
    assert r.returncode == 3  # the run's exit code
    pid = int(pidfile.read_text())
    assert _wait_gone(pid), "a process of the run outlived it"


def test_sigterm_reaches_the_run_and_a_killed_run_leaves_no_orphan(tmp_path: Path) -> None:
    pidfile, seen = tmp_path / "pid", tmp_path / "seen"
    script = (f"trap 'echo term > {seen}; exit 0' TERM; setsid sleep 300 & echo $! > {pidfile}; "
              "while true; do sleep 0.1; done")
    g = subprocess.Popen(GUARD + ["sh", "-c", script])
    end = time.monotonic() + 20
    while not pidfile.is_file() and time.monotonic() < end:
        time.sleep(0.05)
    time.sleep(0.2)
    g.send_signal(signal.SIGTERM)
    assert g.wait(timeout=30) == 0
    assert seen.read_text().strip() == "term"
    assert _wait_gone(int(pidfile.read_text()))

    pidfile.unlink()
    g = subprocess.Popen(GUARD + ["sh", "-c", f"setsid sleep 300 & echo $! > {pidfile}; exec sleep 300"])
    end = time.monotonic() + 20
    while not pidfile.is_file() and time.monotonic() < end:
        time.sleep(0.05)
    time.sleep(0.2)
    run = [int(p) for p in Path(f"/proc/{g.pid}/task/{g.pid}/children").read_text().split()]
    os.kill(run[0], signal.SIGKILL)  # the run dies at once: its own process is left behind
    assert g.wait(timeout=30) == 128 + signal.SIGKILL
    assert _wait_gone(int(pidfile.read_text()))


def test_a_guard_killed_with_minus_9_leaves_no_run_behind(tmp_path: Path) -> None:
    # Ray ends a cancelled trial's worker and that worker's children (the guard) with SIGKILL:
    # the guard cannot pass anything on, so the run must get its SIGTERM from the kernel.
    pidfile, seen = tmp_path / "pid", tmp_path / "seen"
    script = f"trap 'echo term > {seen}; exit 0' TERM; echo $$ > {pidfile}; while true; do sleep 0.1; done"
    g = subprocess.Popen(GUARD + ["sh", "-c", script])
    end = time.monotonic() + 20
    while not pidfile.is_file() and time.monotonic() < end:
        time.sleep(0.05)
    time.sleep(0.2)
    g.kill()
    g.wait(timeout=30)
    assert _wait_gone(int(pidfile.read_text())), "the run outlived its guard"
    assert seen.read_text().strip() == "term"  # a SIGTERM: the run could store what it had


def test_returned_files_name_the_heads_folder(tmp_path: Path) -> None:
    node = "/tmp/wam-sweep-0123/abc/trial_x"
    d = tmp_path / "trial_x"
    (d / "workers").mkdir(parents=True)
    (d / "summary.json").write_text(json.dumps({"store": f"{node}/run.sqlite"}))
    (d / "trial.log").write_text(f"--- new: python -m learner train --out {node}\n")
    (d / "workers" / "w0.log").write_text(f"{node}/config\n")
    (d / "run.sqlite").write_bytes(node.encode())  # binary: left alone
    assert rewrite_paths(d, node, str(d)) == 3
    assert json.loads((d / "summary.json").read_text())["store"] == f"{d}/run.sqlite"
    assert node not in (d / "trial.log").read_text() + (d / "workers" / "w0.log").read_text()
    assert (d / "run.sqlite").read_bytes() == node.encode()


def test_a_completed_run_whose_end_was_not_recorded_is_taken(tmp_path: Path) -> None:
    d = tmp_path / "t"
    d.mkdir()
    trial = {"id": "t", "task": "toy-badminton", "settings": {"seed": 0}, "grid": 0, "cpus": 1}
    # the node went after the run wrote its summary (written last) and before its end was recorded
    (d / "trial.json").write_text(json.dumps({**trial, "state": "failed", "attempts": [
        {"mode": "new", "started": 1.0, "error": "node died", "recorded_by": "head"}]}))
    (d / "summary.json").write_text("{}")
    rec = run_trial(trial, d)
    assert rec["state"] == "finished" and len(rec["attempts"]) == 1
    assert rec["attempts"][0]["taken"] and rec["attempts"][0]["exit_code"] == 0
    assert not (d / "trial.log").exists()  # nothing ran


def test_the_heads_failure_record_names_its_reason_and_keeps_a_finished_trial(tmp_path: Path) -> None:
    from learner.sweep.cluster.head import _record_failure, _Run
    from learner.sweep.spec import Trial

    t = Trial(id="t", task="toy-badminton", settings={"seed": 0}, grid=0)
    d = tmp_path / "t"
    d.mkdir()
    # the attempt wrote its start in place (shared filesystem): the head completes that entry
    (d / "trial.json").write_text(json.dumps({**t.record(), "state": "running", "attempts": [
        {"mode": "new", "attempt_id": "a1", "started": 1.0}]}))
    run = _Run(t, "n" * 40, "127.0.0.1", "a1")
    rec = _record_failure(d, t, run, "the sweep was interrupted", "interrupted")
    assert rec["state"] == "failed" and len(rec["attempts"]) == 1
    a = rec["attempts"][0]
    assert a["reason"] == "interrupted" and a["recorded_by"] == "head" and a["error"] == "the sweep was interrupted"
    # an attempt whose run completed and recorded so as it was cancelled is left finished
    (d / "trial.json").write_text(json.dumps({**t.record(), "state": "finished", "attempts": [
        {"mode": "new", "attempt_id": "a2", "started": 1.0, "ended": 2.0, "exit_code": 0}]}))
    (d / "summary.json").write_text("{}")
    rec = _record_failure(d, t, _Run(t, "n" * 40, "127.0.0.1", "a2"), "still running after --trial-timeout 5 s",
                          "timeout")
    assert rec["state"] == "finished" and "error" not in rec["attempts"][0]
    assert json.loads((d / "trial.json").read_text())["state"] == "finished"
