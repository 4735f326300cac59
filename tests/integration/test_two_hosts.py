"""Controllers on another host of the LAN: two network namespaces joined by a veth pair
stand for two hosts (a controller in one, the learner in the other; no other interface,
no route off the machine). With `--lcm-url ...?ttl=1` a short attached training runs
across the link and every result comes from the remote controller; with ttl=0 (the
default of the tests) the learner's samples never cross it. Needs root (unshare, ip, nsenter)."""

from __future__ import annotations

import os
import re
import shutil
import sqlite3
import subprocess
import sys
import time
from pathlib import Path

import pytest

pytestmark = pytest.mark.e2e

ROOT = Path(__file__).resolve().parents[2]
RT_CTRL = Path(os.environ.get("RT_CTRL", ROOT / "build" / "rt_ctrl"))
GROUP = "udpm://239.255.76.67:7667"


def _sh(*cmd: str) -> None:
    subprocess.run(cmd, check=True, capture_output=True, timeout=30)


class Host:
    """A network namespace held open by a sleeping process; commands run in it with nsenter."""

    def __init__(self, name: str, addr: str) -> None:
        self.name, self.addr = name, addr
        self.holder = subprocess.Popen(["unshare", "--net", "--", "sleep", "3600"])
        time.sleep(0.2)
        self.ns = f"/proc/{self.holder.pid}/ns/net"

    def cmd(self, *argv: str) -> list[str]:
        return ["nsenter", f"--net={self.ns}", "--", *argv]

    def run(self, *argv: str) -> None:
        _sh(*self.cmd(*argv))

    def close(self) -> None:
        self.holder.kill()
        self.holder.wait()


@pytest.fixture()
def hosts():
    if os.geteuid() != 0 or not all(shutil.which(t) for t in ("unshare", "nsenter", "ip")):
        pytest.fail("needs root and unshare, nsenter, ip (util-linux, iproute2)")
    a, b = Host("ctl", "10.77.0.1"), Host("lrn", "10.77.0.2")
    try:
        _sh("ip", "link", "add", "veth-ctl", "type", "veth", "peer", "name", "veth-lrn")
        _sh("ip", "link", "set", "veth-ctl", "netns", str(a.holder.pid))
        _sh("ip", "link", "set", "veth-lrn", "netns", str(b.holder.pid))
        for h, dev in ((a, "veth-ctl"), (b, "veth-lrn")):
            h.run("ip", "link", "set", "lo", "up")
            h.run("ip", "addr", "add", f"{h.addr}/24", "dev", dev)
            h.run("ip", "link", "set", dev, "up")
            h.run("ip", "route", "add", "224.0.0.0/4", "dev", dev)  # multicast over the link only
        yield a, b
    finally:
        a.close()
        b.close()


def _configs(tmp: Path) -> Path:
    """One set of configs for both hosts (the same hash); the learner's waits kept short."""
    cfg = tmp / "cfg"
    cfg.mkdir()
    from wampaths import config_file

    shutil.copy(config_file("wam7.toml"), cfg / "robot.toml")
    shutil.copy(config_file("racket.toml"), cfg / "tool.toml")
    task = config_file("tasks/wam_badminton.toml").read_text()
    for key, value in (("startup_timeout_s", "6.0"), ("result_timeout_s", "3.0"), ("max_attempts", "2")):
        task = re.sub(rf"(?m)^{key}\s*=.*$", f"{key} = {value}", task)
    (cfg / "task.toml").write_text(task)
    return cfg


def _train(b: Host, cfg: Path, out: Path, url: str) -> subprocess.CompletedProcess:
    env = {k: v for k, v in os.environ.items() if k != "LCM_DEFAULT_URL"}
    return subprocess.run(b.cmd(sys.executable, "-m", "learner", "train", "--attach", "--workers", "1", "--lcm-url", url,
                                "--config", str(cfg / "task.toml"), "--robot", str(cfg / "robot.toml"), "--tool",
                                str(cfg / "tool.toml"), "--algo", "cmaes", "--iterations", "1", "--rollouts", "4",
                                "--eval-initial", "0", "--eval-rollouts", "0", "--out", str(out), "--quiet"),
                          capture_output=True, text=True, timeout=240, env=env)


def test_attached_training_across_a_veth_link(hosts, tmp_path: Path) -> None:
    a, b = hosts
    cfg = _configs(tmp_path)
    ctl = subprocess.Popen(a.cmd(str(RT_CTRL), "--id", "remote0", "--lcm-url", f"{GROUP}?ttl=1", "--robot",
                                 str(cfg / "robot.toml"), "--tool", str(cfg / "tool.toml"), "--task", str(cfg / "task.toml")),
                           stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    try:
        # ttl=0 on the learner: it hears the controller's heartbeats (sent with ttl=1; the
        # TTL limits sending only), but its own samples never leave its host
        r0 = _train(b, cfg, tmp_path / "ttl0", f"{GROUP}?ttl=0")
        assert r0.returncode == 2 and "sent 2 times without a result" in r0.stderr, r0.stderr
        # ttl=1: one hop, across the link; training runs on the remote controller
        out = tmp_path / "ttl1"
        r1 = _train(b, cfg, out, f"{GROUP}?ttl=1")
        assert r1.returncode == 0, r1.stderr
        con = sqlite3.connect(out / "run.sqlite")
        who = {row[0] for row in con.execute("SELECT controller_id FROM results")}
        n = con.execute("SELECT COUNT(*) FROM results WHERE status = 0").fetchone()[0]
        con.close()
        assert who == {"remote0"} and n == 4
        assert (out / "lcm.log.00").stat().st_size > 0, "the learner's log recorded the remote traffic"
    finally:
        ctl.terminate()
        ctl.wait(timeout=10)
