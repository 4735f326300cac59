"""A sweep on a local Ray instance whose toy trial runs long (held by the test-only
WAM_TOY_TRIAL_HOLD_S, so it runs long without loading the machine): past --trial-timeout it
is a failed attempt recorded with the reason `timeout`; SIGTERM to `learner sweep`, while its
trial runs or while Ray starts, ends it with one line and an "interrupted" record; no process
of the trial is left, and the same command resumes the sweep. Runs inside
scripts/netns_run.sh (`make test`): Ray stays on loopback."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

pytestmark = pytest.mark.e2e

ROOT = Path(__file__).resolve().parents[2]
HOLD = "WAM_TOY_TRIAL_HOLD_S"
SPEC = """task = "toy-badminton"
[base]
seed = [0]
iterations = 4
rollouts = 50
eval_rollouts = 500
curve_samples = 200
[[grid]]
algo = "rsnpg"
gamma = 2.0
"""
INTERRUPTED = "learner sweep: interrupted; finished trials are kept, the others resume with the same command"


@pytest.fixture()
def spec(tmp_path: Path) -> Path:
    try:
        import ray  # noqa: F401
    except ImportError:
        pytest.fail("Ray missing: it is the sweep extra, pip install '.[sweep]' (`make setup` installs it)")
    if os.environ.get("WAM_IN_NETNS") != "1":
        pytest.fail("run inside scripts/netns_run.sh (Ray needs the test namespace)")
    p = tmp_path / "spec.toml"
    p.write_text(SPEC)
    return p


def _argv(spec: Path, out: Path, *extra: str) -> list[str]:
    return [sys.executable, "-m", "learner", "sweep", str(spec), "--out", str(out), "--num-cpus", "1", *extra]


def _env(hold: float) -> dict[str, str]:
    return dict(os.environ, **{HOLD: f"{hold:g}"})


def _record(out: Path) -> dict:
    (f,) = list((out / "trials").glob("*/trial.json"))
    return json.loads(f.read_text())


def _trial_processes(out: Path) -> list[int]:
    """The processes whose command line names this sweep's folder (a trial's guard and run)."""
    found = []
    for p in Path("/proc").iterdir():
        if p.name.isdigit() and int(p.name) != os.getpid():
            try:
                cmd = (p / "cmdline").read_bytes()
                state = (p / "stat").read_text().rsplit(")", 1)[1].split()[0]
            except OSError:
                continue
            if str(out).encode() in cmd and b"learner.sweep" in cmd and state != "Z":
                found.append(int(p.name))
    return found


def _none_left(out: Path, timeout: float = 30.0) -> None:
    end = time.monotonic() + timeout
    while _trial_processes(out) and time.monotonic() < end:
        time.sleep(0.2)
    assert not _trial_processes(out), "a process of the trial outlived it"


def _resumes(spec: Path, out: Path, before: dict) -> None:
    """The same command, without the hold, finishes the trial: one more attempt, a restart."""
    r = subprocess.run(_argv(spec, out), cwd=ROOT, capture_output=True, text=True, timeout=600, env=_env(0))
    assert r.returncode == 0, r.stdout + r.stderr
    rec = _record(out)
    assert rec["state"] == "finished"
    assert rec["attempts"][:-1] == before["attempts"]  # the failed attempt's record is kept
    assert rec["attempts"][-1]["mode"] == "restarted" and rec["attempts"][-1]["exit_code"] == 0


def test_a_trial_past_its_timeout_is_a_failed_attempt_and_the_sweep_resumes(spec: Path, tmp_path: Path) -> None:
    out = tmp_path / "sweep"
    t0 = time.monotonic()
    r = subprocess.run(_argv(spec, out, "--trial-timeout", "5", "--retries", "0"), cwd=ROOT, capture_output=True,
                       text=True, timeout=300, env=_env(600))
    wall = time.monotonic() - t0
    assert r.returncode == 1, r.stdout + r.stderr
    assert "1 trials failed (see their trial.log)" in r.stderr, r.stderr
    rec = _record(out)
    assert rec["state"] == "failed" and len(rec["attempts"]) == 1, rec
    a = rec["attempts"][0]
    assert a["reason"] == "timeout" and a["recorded_by"] == "head", a
    assert a["error"] == "still running after --trial-timeout 5 s", a
    # Ended by the head, not by the run: where Ray's cancel reached the guard before the
    # worker's wait ended, the worker notes the exit status the kill gave (never 0).
    assert a.get("exit_code") is None or a["exit_code"] != 0, a
    # the bound: the timeout, a poll and the cancelled attempt's end (docs/sweeps.md)
    took = a["ended"] - a["started"]
    print(f"trial timeout: attempt ended {took:.1f} s after it began (--trial-timeout 5), sweep {wall:.1f} s")
    assert took < 5 + 30, a
    assert "failed after" in r.stdout and "still running after --trial-timeout 5 s" in r.stdout, r.stdout
    log = (out / "trials" / rec["id"] / "trial.log").read_text()
    assert "failed: still running after --trial-timeout 5 s" in log  # the head's account in trial.log
    _none_left(out)
    _resumes(spec, out, rec)


def _start_held(spec: Path, out: Path) -> subprocess.Popen:
    return subprocess.Popen(_argv(spec, out), cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            env=_env(600))


def _interrupted(proc: subprocess.Popen, t_sig: float, what: str) -> None:
    _, err = proc.communicate(timeout=90)
    took = time.monotonic() - t_sig
    print(f"SIGTERM {what}: the sweep ended {took:.1f} s later")
    assert proc.returncode == 130 and took < 90, err
    assert err.strip().splitlines() == [INTERRUPTED], err


def test_sigterm_during_a_long_trial_records_it_interrupted_and_leaves_nothing(spec: Path, tmp_path: Path) -> None:
    out = tmp_path / "sweep"
    proc = _start_held(spec, out)
    end = time.monotonic() + 240
    while time.monotonic() < end:  # the trial's run is up: its record written, its process holding
        recs = list((out / "trials").glob("*/trial.json")) if (out / "trials").is_dir() else []
        if recs and _record(out)["state"] == "running" and any(
                b"toy_trial" in Path(f"/proc/{p}/cmdline").read_bytes() for p in _trial_processes(out)):
            break
        assert proc.poll() is None, proc.communicate()
        time.sleep(0.1)
    else:
        proc.kill()
        raise AssertionError("the trial never started")
    t_sig = time.monotonic()
    proc.send_signal(signal.SIGTERM)
    _interrupted(proc, t_sig, "during a trial")
    rec = _record(out)
    assert rec["state"] == "failed" and len(rec["attempts"]) == 1, rec
    a = rec["attempts"][0]
    assert a["error"] == "the sweep was interrupted" and a["reason"] == "interrupted", a
    assert a["mode"] == "new" and "attempt_id" in a
    _none_left(out)
    _resumes(spec, out, rec)


# ray.init takes seconds: the delays reach its stages (processes starting, the C++ core
# connecting, where a SIGTERM once crashed the process or left it hung) on a fast or slow machine.
@pytest.mark.parametrize("delay_s", [0.0, 1.0, 2.0, 3.0])
def test_sigterm_while_ray_starts_ends_the_sweep_with_one_line(spec: Path, tmp_path: Path, delay_s: float) -> None:
    out = tmp_path / "sweep"
    proc = _start_held(spec, out)
    assert proc.stdout is not None
    first = proc.stdout.readline()  # printed just before Ray starts
    assert "1 to run" in first, first
    time.sleep(delay_s)
    t_sig = time.monotonic()
    proc.send_signal(signal.SIGTERM)
    _interrupted(proc, t_sig, f"{delay_s:g} s into Ray's start")
    _none_left(out)
