"""End to end, hostile and unlucky: forged results on the LCM group, Ctrl-C, a full disk,
kill -9 of the learner and its controllers, and what --resume may change. Real LCM (the
test namespace), real rt_ctrl --backend sim workers, the `learner` command as a user runs
it. The reference is an uninterrupted run of the same settings: a run is deterministic
given its seed (samples, serve noise, updates), so every other run must store exactly its
results and policies."""

from __future__ import annotations

import json
import os
import shutil
import signal
import sqlite3
import subprocess
import sys
import time
from pathlib import Path

import pytest

from tests.soak_py.kill_soak import compare, soak

pytestmark = pytest.mark.e2e

ROOT = Path(__file__).resolve().parents[2]
RT_CTRL = Path(os.environ.get("RT_CTRL", ROOT / "build" / "rt_ctrl"))
SETTINGS = {"algo": "cmaes", "iterations": 3, "rollouts": 8, "workers": 2, "eval_initial": 6, "eval_rollouts": 8,
            "seed": 11}
TOTAL = 6 + 3 * 8 + 8


@pytest.fixture(scope="module", autouse=True)
def _needs_controller_and_lcm() -> None:
    if not (RT_CTRL.is_file() and os.access(RT_CTRL, os.X_OK)):
        pytest.fail(f"{RT_CTRL} missing: build it with `make build` (e2e tests need the controller)")
    if os.environ.get("WAM_IN_NETNS") != "1":
        pytest.fail("run inside scripts/netns_run.sh (LCM multicast needs the test namespace)")


def learner(*argv: str, timeout: float = 300) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "learner.cli", *argv], cwd=ROOT, capture_output=True, text=True,
                          timeout=timeout)


def train_argv(out: Path, settings: dict = SETTINGS, *extra: str) -> list[str]:
    argv = ["train", "--rt-ctrl", str(RT_CTRL), "--quiet", "--out", str(out)]
    for k, v in settings.items():
        argv += [f"--{k.replace('_', '-')}", str(v)]
    return argv + list(extra)


def check_store(out: Path) -> dict:
    r = learner("check-store", "--json", str(out))
    info = json.loads(r.stdout)
    info["returncode"] = r.returncode
    return info


@pytest.fixture(scope="module")
def reference(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("ref") / "run"
    r = learner(*train_argv(out))
    assert r.returncode == 0, r.stderr
    return out


def test_reference_run_prints_a_headline_and_passes_the_checker(reference: Path) -> None:
    r = learner("check-store", str(reference))
    assert r.returncode == 0 and r.stdout.strip().endswith("OK"), r.stdout
    assert "replayed updates 3/3" in r.stdout
    s = json.loads((reference / "summary.json").read_text())
    assert s["rollouts_total"] == TOTAL and s["sessions"] == 1


def test_forged_results_are_never_stored(reference: Path, tmp_path: Path) -> None:
    """A process answers every sample with an OK result from controller "evil" and with the
    right controller id but a wrong attempt, before the controller can: none is stored,
    the real results are, and the return rates are the real ones."""
    forger = subprocess.Popen([sys.executable, str(ROOT / "tests/integration/forger.py"), "--wrong-attempt"],
                              cwd=ROOT, stdout=subprocess.PIPE, text=True)
    try:
        assert forger.stdout.readline().strip() == "ready"
        out = tmp_path / "run"
        r = learner(*train_argv(out))
        assert r.returncode == 0, r.stderr
    finally:
        forger.terminate()
        forged = int(forger.communicate(timeout=10)[0].strip() or 0)
    assert forged >= 2 * TOTAL
    db = sqlite3.connect(out / "run.sqlite")
    who = {c for (c,) in db.execute("SELECT DISTINCT controller_id FROM results")}
    db.close()
    s = json.loads((out / "summary.json").read_text())
    assert "evil" not in who and who <= set(s["worker_ids"])
    assert s["pool"]["wrong_controller"] >= TOTAL and s["pool"]["wrong_attempt"] >= TOTAL
    assert s["pool"]["accepted"] == TOTAL
    ref = json.loads((reference / "summary.json").read_text())
    assert s["return_rate_per_iteration"] == ref["return_rate_per_iteration"]
    assert s["return_rate_final"] == ref["return_rate_final"] and s["return_rate_final"] < 1.0
    cmp = compare(out, reference)
    assert cmp["results_differ"] == cmp["policies_differ"] == cmp["missing_vs_reference"] == 0


def _forged_run(tmp_path: Path, forger_args: list[str], *train_extra: str) -> tuple[Path, int]:
    forger = subprocess.Popen([sys.executable, str(ROOT / "tests/integration/forger.py"), *forger_args],
                              cwd=ROOT, stdout=subprocess.PIPE, text=True)
    try:
        assert forger.stdout.readline().strip() == "ready"
        out = tmp_path / "run"
        r = learner(*train_argv(out, SETTINGS, *train_extra))
        assert r.returncode == 0, r.stderr
    finally:
        forger.terminate()
        forged = int(forger.communicate(timeout=10)[0].strip() or 0)
    return out, forged


def _stores_only_the_real_results(out: Path, reference: Path) -> dict:
    s = json.loads((out / "summary.json").read_text())
    db = sqlite3.connect(out / "run.sqlite")
    who = {c for (c,) in db.execute("SELECT DISTINCT controller_id FROM results")}
    db.close()
    assert "evil" not in who and who <= set(s["worker_ids"])
    assert s["pool"]["accepted"] == TOTAL
    cmp = compare(out, reference)
    assert cmp["results_differ"] == cmp["policies_differ"] == cmp["missing_vs_reference"] == 0
    assert check_store(out)["returncode"] == 0
    return s


def test_a_forger_who_reads_the_status_and_results_stores_nothing(reference: Path, tmp_path: Path) -> None:
    """The issue's forger: it reads only WAM_STATUS and WAM_RESULT (never a sample) and
    answers every sample a heartbeat shows in flight from that controller with attempts
    0..3, and every result it sees with the next attempt. It knows the session, the ids,
    the controller and the attempt, but not the token of the send (which only the sample
    carries): none is stored, the run is the uninterrupted reference."""
    out, forged = _forged_run(tmp_path, ["--status-only"])
    s = _stores_only_the_real_results(out, reference)
    assert forged >= TOTAL, forged
    # Some forged results named the right controller and attempt: only the token stopped them.
    assert s["pool"]["wrong_token"] >= TOTAL // 4, s["pool"]
    assert s["pool"]["unauthenticated"] == 0, s["pool"]
    _resends_are_the_machines(out, s)


def _resends_are_the_machines(out: Path, s: dict) -> None:
    """A resend answers a result that came too late (timeout) or a controller that fell
    silent (worker_dead), which a busy machine may cause, never a forged packet: those are
    dropped before they can requeue a sample (an accepted ABORTED or busy reply would
    show as an "aborted" or "busy" event)."""
    db = sqlite3.connect(out / "run.sqlite")
    kinds = [k for (k,) in db.execute("SELECT kind FROM events ORDER BY id")]
    db.close()
    assert not {"aborted", "busy"} & set(kinds), kinds
    late, silent = kinds.count("timeout"), kinds.count("worker_dead")
    # a dead worker's samples in flight go back in the queue: at most `depth` (2) each
    assert s["pool"]["resent"] <= late + 2 * silent, (s["pool"], {"timeout": late, "worker_dead": silent})


def test_with_a_lab_key_a_forger_who_reads_everything_stores_nothing(reference: Path, tmp_path: Path) -> None:
    """With a lab key (train --lab-key: the learner and the controllers it starts), a forger
    who reads every sample and echoes its controller, attempt and token, unsealed or with a
    made-up trailer, stores nothing: every forged packet is dropped as unauthenticated (before
    any id is looked at), and the run with the key is exactly the reference."""
    key = tmp_path / "lab.key"
    key.write_text("a3f1" * 16 + "\n")
    key.chmod(0o600)
    out, forged = _forged_run(tmp_path, ["--echo-token", "--wrong-attempt"], "--lab-key", str(key))
    s = _stores_only_the_real_results(out, reference)
    assert forged >= 4 * TOTAL, forged
    assert s["pool"]["unauthenticated"] >= 4 * TOTAL, s["pool"]
    assert s["pool"]["wrong_controller"] == s["pool"]["wrong_attempt"] == s["pool"]["wrong_token"] == 0
    # A world-readable key is refused before anything starts: one line, exit 2.
    key.chmod(0o644)
    r = learner(*train_argv(tmp_path / "run2", SETTINGS, "--lab-key", str(key)))
    assert r.returncode == 2 and "Traceback" not in r.stderr, r.stderr
    assert f"--lab-key {key}: mode 0644 lets group or others read it; chmod 600" in r.stderr


def test_ctrl_c_stops_cleanly_and_resume_finishes_the_same_run(reference: Path, tmp_path: Path) -> None:
    out = tmp_path / "run"
    p = subprocess.Popen([sys.executable, "-m", "learner.cli", *train_argv(out)], cwd=ROOT,
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    def train_results() -> int | None:
        try:
            con = sqlite3.connect(f"file:{out / 'run.sqlite'}?mode=ro", uri=True, timeout=1)
            try:
                return con.execute("SELECT COUNT(*) FROM results WHERE kind = 'train'").fetchone()[0]
            finally:
                con.close()
        except sqlite3.Error:
            return None

    # Interrupt in the middle of training whatever the machine's load: once a few rollouts
    # are stored, the learner is stopped (SIGSTOP) while the store is read, and gets the
    # SIGINT only if training is still under way, so the run cannot end in between.
    deadline = time.monotonic() + 600  # a bound on a hung run, not on a slow one
    interrupted_at = None
    while time.monotonic() < deadline and p.poll() is None:
        time.sleep(0.05)
        n = train_results()
        if n is None or n < 4:
            continue
        p.send_signal(signal.SIGSTOP)
        n = train_results()
        if n is None:  # stopped in the middle of a write: look again
            p.send_signal(signal.SIGCONT)
            continue
        if n < 3 * SETTINGS["rollouts"]:
            p.send_signal(signal.SIGINT)
            interrupted_at = n
        p.send_signal(signal.SIGCONT)
        break
    assert interrupted_at is not None, f"the run got past training before it could be interrupted (exit {p.poll()})"
    _, err = p.communicate(timeout=300)
    assert p.returncode == 130, err
    assert "Traceback" not in err
    assert err.strip().splitlines()[-1] == (f"learner train: interrupted; every completed rollout is stored; "
                                            f"resume with: learner train --out {out} --resume")
    info = check_store(out)
    assert info["returncode"] == 0, info["defect_list"]
    r = learner(*train_argv(out, {}, "--resume"))
    assert r.returncode == 0, r.stderr
    assert check_store(out)["returncode"] == 0
    cmp = compare(out, reference)
    assert cmp["results_differ"] == cmp["policies_differ"] == cmp["missing_vs_reference"] == 0
    assert json.loads((out / "summary.json").read_text())["sessions"] == 2


def test_resume_refuses_changes_and_keeps_the_summary_whole(reference: Path, tmp_path: Path) -> None:
    out = tmp_path / "run"
    shutil.copytree(reference, out)
    before = json.loads((out / "summary.json").read_text())
    for flag, value, old in (("--rollouts", "9", "8"), ("--algo", "reps", "'cmaes'"), ("--gamma", "0.5", "1.0"),
                             ("--eval-rollouts", "20", "8"), ("--seed", "3", "11"), ("--iterations", "2", None)):
        r = learner("train", "--rt-ctrl", str(RT_CTRL), "--quiet", "--out", str(out), "--resume", flag, value)
        assert r.returncode == 2 and "Traceback" not in r.stderr, r.stderr
        assert f"{flag} {value}:" in r.stderr and (old is None or old in r.stderr), r.stderr
    # A changed task file given with --resume is refused; without --config the stored copy is used.
    cfg = tmp_path / "task.toml"
    cfg.write_text((ROOT / "config/tasks/wam_badminton.toml").read_text().replace("speed = 14.5", "speed = 15.5"))
    r = learner("train", "--rt-ctrl", str(RT_CTRL), "--quiet", "--out", str(out), "--resume", "--config", str(cfg))
    assert r.returncode == 2 and f"--config {cfg}: differs from the task config" in r.stderr, r.stderr
    # Resuming the finished run with another worker count: allowed, nothing to run, summary kept.
    r = learner("train", "--rt-ctrl", str(RT_CTRL), "--quiet", "--out", str(out), "--resume", "--workers", "1")
    assert r.returncode == 0, r.stderr
    after = json.loads((out / "summary.json").read_text())
    assert after["demo_evaluation"] == before["demo_evaluation"]
    assert after["final_evaluation"] == before["final_evaluation"]
    assert after["pool"]["accepted"] == before["pool"]["accepted"] == TOTAL  # counters of both sessions
    assert after["sessions"] == 2 and after["workers"] == 1
    con = sqlite3.connect(out / "run.sqlite")
    started = [d for (d,) in con.execute("SELECT detail FROM events WHERE kind = 'worker_started'")]
    con.close()
    assert started and all(f"--task {out / 'config' / 'task.toml'}" in d for d in started[-1:])


@pytest.mark.skipif(os.geteuid() != 0, reason="a small tmpfs needs a mount namespace (root)")
def test_a_full_disk_stops_with_one_line_and_a_consistent_store(reference: Path, tmp_path: Path) -> None:
    d = tmp_path / "small"
    d.mkdir()
    py = sys.executable
    argv = " ".join(train_argv(d / "run"))
    script = f"""
mount -t tmpfs -o size=600k tmpfs {d} || exit 99
{py} -m learner.cli {argv}; echo "rc=$?"
{py} -m learner.cli check-store --json {d}/run > {tmp_path}/check1.json; echo "check=$?"
mount -o remount,size=64m {d}
{py} -m learner.cli {argv} --resume >/dev/null; echo "rc2=$?"
{py} -m learner.cli check-store --json {d}/run > {tmp_path}/check2.json; echo "check2=$?"
cp -r {d}/run {tmp_path}/copied
"""
    r = subprocess.run(["unshare", "-m", "sh", "-c", script], cwd=ROOT, capture_output=True, text=True, timeout=600)
    out = r.stdout
    assert "rc=2" in out, (out, r.stderr)
    lines = [x for x in r.stderr.splitlines() if x.startswith("learner train:")]
    assert lines and "disk full writing" in lines[0] and "resume with" in lines[0], r.stderr
    assert "Traceback" not in r.stderr
    assert "check=0" in out, (tmp_path / "check1.json").read_text()
    assert "rc2=0" in out and "check2=0" in out, (out, r.stderr)
    cmp = compare(tmp_path / "copied", reference)
    assert cmp["results_differ"] == cmp["policies_differ"] == cmp["missing_vs_reference"] == 0


def test_kill_9_soak_short(reference: Path, tmp_path: Path) -> None:
    """kill -9 of the learner at 3 random moments (one after killing a controller), resume
    each time: the store checks clean and holds exactly the uninterrupted run's results.
    `make soak` runs the same with 25 kills (scripts/soak_py.sh)."""
    r = soak(tmp_path / "run", SETTINGS, kills=3, worker_kills=1, seed=2, log=lambda s: None)
    c = r["check"]
    assert r["kills"] == 3 and c["returncode"] == 0, c["defect_list"]
    assert c["missing_results"] == 0 and c["duplicates"] == 0 and c["short_batches"] == 0
    ref = reference
    if r["final_settings"]["iterations"] != SETTINGS["iterations"]:  # extended: compare the common part
        ref = tmp_path / "ref2"
        assert learner(*train_argv(ref, r["final_settings"])).returncode == 0
    cmp = compare(tmp_path / "run", ref)
    assert cmp["results_differ"] == cmp["policies_differ"] == cmp["missing_vs_reference"] == 0
