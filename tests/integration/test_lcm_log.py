"""Every `learner train` run records its LCM channels with lcm-logger into the run
directory, the log replays with lcm-logplayer, --no-lcm-log turns it off, and the logger
ends with the learner, also after kill -9 (the venv's lcm-logger wrapper, killed, left the
real logger running). Real LCM, rt_ctrl and lcm-logger (scripts/netns_run.sh)."""

from __future__ import annotations

import argparse
import os
import signal
import sqlite3
import subprocess
import sys
import time
from pathlib import Path

import pytest
from wamlcm import channels as CH

sys.path.insert(0, str(Path(__file__).resolve().parent))
from rt_ctrl_util import Listener  # noqa: E402

from learner.wam.train import cli as train_mod
from learner.wam.config.options import TrainOptions
from learner.wam.store.lcm_log import lcm_tool, logger_binary

pytestmark = pytest.mark.e2e

ROOT = Path(__file__).resolve().parents[2]
RT_CTRL = Path(os.environ.get("RT_CTRL", ROOT / "build" / "rt_ctrl"))
SHORT = ["--algo", "cmaes", "--iterations", "1", "--rollouts", "4", "--workers", "1", "--eval-initial", "0",
         "--eval-rollouts", "0", "--seed", "4"]


@pytest.fixture(scope="module", autouse=True)
def _needs_controller_and_lcm() -> None:
    if not (RT_CTRL.is_file() and os.access(RT_CTRL, os.X_OK)):
        pytest.fail(f"{RT_CTRL} missing: build it with `make build`")
    if os.environ.get("WAM_IN_NETNS") != "1":
        pytest.fail("run inside scripts/netns_run.sh (LCM multicast needs the test namespace)")
    assert logger_binary() is not None, "lcm-logger missing (the lcm wheel ships it)"


def _train(out: Path, *extra: str) -> int:
    p = argparse.ArgumentParser()
    train_mod.add_parser(p.add_subparsers())
    return train_mod.train(TrainOptions.from_namespace(p.parse_args(["train", "--rt-ctrl", str(RT_CTRL), "--out", str(out), "--quiet", *SHORT, *extra])))


def _procs_naming(text: str) -> list[int]:
    """Live processes whose command line holds text (zombies excluded)."""
    out = []
    for d in Path("/proc").iterdir():
        if not d.name.isdigit():
            continue
        try:
            if text in (d / "cmdline").read_bytes().replace(b"\0", b" ").decode(errors="replace"):
                state = (d / "stat").read_text().rsplit(")", 1)[1].split()[0]
                if state != "Z":
                    out.append(int(d.name))
        except OSError:
            pass
    return out


def test_train_writes_a_log_that_replays(tmp_path: Path) -> None:
    import lcm
    import wamlcm

    out = tmp_path / "run"
    assert _train(out) == 0
    log = out / "lcm.log.00"
    assert log.is_file() and log.stat().st_size > 0
    assert _procs_naming(str(out)) == [], "no logger (nor controller) outlives the run"
    channels: dict[str, int] = {}
    for ev in lcm.EventLog(str(log), "r"):
        channels[ev.channel] = channels.get(ev.channel, 0) + 1
    con = sqlite3.connect(out / "run.sqlite")
    n_results = con.execute("SELECT COUNT(*) FROM results").fetchone()[0]
    con.close()
    assert channels.get(CH.RESULT, 0) >= n_results == 4
    assert any(c.startswith(CH.SAMPLE_PREFIX) for c in channels) and channels.get(CH.STATUS, 0) > 0
    # replay it: lcm-logplayer publishes the recorded messages again
    url = os.environ["LCM_DEFAULT_URL"]
    lis = Listener(url, {CH.RESULT: wamlcm.rollout_result_t})
    try:
        player = lcm_tool("lcm-logplayer")
        assert player is not None
        r = subprocess.run([str(player), "--speed=8", f"--lcm-url={url}", str(log)], capture_output=True, timeout=60)
        assert r.returncode == 0, r.stderr
        assert lis.wait_for(lambda: len(lis.get(CH.RESULT)) >= n_results, 5)
    finally:
        lis.close()
    # --resume: a second file, the first kept
    assert _train(out, "--resume", "--iterations", "2") == 0
    assert (out / "lcm.log.01").is_file() and log.stat().st_size > 0


def test_no_lcm_log(tmp_path: Path) -> None:
    out = tmp_path / "run"
    assert _train(out, "--no-lcm-log") == 0
    assert not list(out.glob("lcm.log*"))


def test_logger_ends_when_the_learner_is_killed(tmp_path: Path) -> None:
    out = tmp_path / "run"
    cmd = [sys.executable, "-m", "learner", "train", "--rt-ctrl", str(RT_CTRL), "--out", str(out), "--quiet",
           "--algo", "cmaes", "--iterations", "200", "--rollouts", "8", "--workers", "1", "--eval-initial", "0",
           "--eval-rollouts", "0"]
    p = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        end = time.monotonic() + 90
        while time.monotonic() < end and not ((out / "lcm.log.00").exists() and _procs_naming(str(out / "lcm.log"))):
            time.sleep(0.2)
        loggers = _procs_naming(str(out / "lcm.log"))
        assert loggers, "the logger runs during training"
        assert all(Path(f"/proc/{pid}/exe").resolve().name == "lcm-logger" for pid in loggers), "the real binary, no wrapper"
        time.sleep(1.0)
        p.send_signal(signal.SIGKILL)
        p.wait(timeout=10)
        end = time.monotonic() + 10
        while time.monotonic() < end and _procs_naming(str(out)):
            time.sleep(0.1)
        assert _procs_naming(str(out)) == [], "logger and controllers end with the learner"
        assert (out / "lcm.log.00").stat().st_size > 0
    finally:
        if p.poll() is None:
            p.kill()


def test_spy_types_jar(tmp_path: Path) -> None:
    import shutil

    lcm_files = sorted(str(p) for p in (ROOT / "lcmtypes").glob("*.lcm"))
    script = ROOT / "scripts" / "build_spy_jar.sh"
    # without a JDK: skipped, said so, success
    bare = tmp_path / "bin"
    bare.mkdir()
    for tool in ("bash", "dirname", "rm", "mkdir", "find", "mv", "lcm-gen", "env"):
        if shutil.which(tool):
            (bare / tool).symlink_to(shutil.which(tool))
    r = subprocess.run([str(script), str(tmp_path / "none.jar"), "/nonexistent/lcm.jar", *lcm_files], capture_output=True,
                       text=True, env={"PATH": str(bare)}, timeout=60)
    assert r.returncode == 0 and "skipped (no JDK" in r.stdout and not (tmp_path / "none.jar").exists()
    if not (shutil.which("javac") and shutil.which("jar")):
        pytest.skip("no JDK here: the jar is optional")
    import lcm

    lcm_jar = Path(lcm.__file__).resolve().parent.parent / "share" / "java" / "lcm.jar"
    out = tmp_path / "types.jar"
    r = subprocess.run([str(script), str(out), str(lcm_jar), *lcm_files], capture_output=True, text=True, timeout=300)
    assert r.returncode == 0 and out.is_file(), r.stderr
    r = subprocess.run(["javap", "-cp", f"{lcm_jar}:{out}", "wamlcm.rollout_trace_t", "wamlcm.controller_status_t"],
                       capture_output=True, text=True, timeout=60)
    assert r.returncode == 0 and "LCM_FINGERPRINT" in r.stdout and "config_hash" in r.stdout, r.stderr
