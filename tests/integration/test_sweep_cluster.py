"""`learner sweep` on a real two-node Ray cluster: two network namespaces joined by a veth pair
stand for two hosts (a Ray head at 10.77.1.1 and a worker node at 10.77.1.2, one CPU each, each
`ray start` inside its own namespace; no other interface, no route off the machine). A toy
sweep runs trials on both nodes; then the worker's raylet is killed (kill -9) and, on a new
worker, its link is taken down (a partition) while it runs a trial: each ends as a failed
attempt recorded on the head within the stated bound, the trial runs again on the head, and
no trial is lost. An unreachable head and a trial no node can hold end at once with one line.
Every process started here is ended by its PID (the processes of each namespace), never by
`ray stop`, which matches processes by name machine-wide. Needs root (unshare, nsenter, ip)."""

from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

import pytest

pytestmark = pytest.mark.e2e

ROOT = Path(__file__).resolve().parents[2]
RAY = Path(sys.executable).parent / "ray"
HEAD, WORKER, PORT = "10.77.1.1", "10.77.1.2", 6390
# Ray started here stays here: no usage statistics, and what would reach out goes to a closed local port
RAY_ENV = {"RAY_USAGE_STATS_ENABLED": "0", "HTTP_PROXY": "http://127.0.0.1:9", "HTTPS_PROXY": "http://127.0.0.1:9",
           "http_proxy": "http://127.0.0.1:9", "https_proxy": "http://127.0.0.1:9",
           "NO_PROXY": "127.0.0.1,localhost,10.77.1.1,10.77.1.2", "no_proxy": "127.0.0.1,localhost,10.77.1.1,10.77.1.2"}


def _env() -> dict[str, str]:
    """This process's environment without Ray's settings of the tests before, plus RAY_ENV."""
    env = {k: v for k, v in os.environ.items() if not k.startswith("RAY_") and k.lower() not in
           ("http_proxy", "https_proxy", "no_proxy")}
    return dict(env, **RAY_ENV)


def _sh(*cmd: str) -> None:
    subprocess.run(cmd, check=True, capture_output=True, timeout=30)


class Host:
    """A network namespace held open by a sleeping process; commands run in it with nsenter."""

    def __init__(self, addr: str) -> None:
        self.addr = addr
        self.holder = subprocess.Popen(["unshare", "--net", "--", "sleep", "3600"])
        time.sleep(0.2)
        self.ns = f"/proc/{self.holder.pid}/ns/net"
        self.ino = os.stat(self.ns).st_ino

    def cmd(self, *argv: str) -> list[str]:
        return ["nsenter", f"--net={self.ns}", "--", *argv]

    def run(self, *argv: str) -> None:
        _sh(*self.cmd(*argv))

    def pids(self) -> list[int]:
        """Every process in this namespace but its holder."""
        out = []
        for p in Path("/proc").iterdir():
            if p.name.isdigit() and int(p.name) != self.holder.pid:
                try:
                    if os.stat(p / "ns" / "net").st_ino == self.ino:
                        out.append(int(p.name))
                except OSError:
                    pass
        return out

    def named(self, name: str) -> list[int]:
        out = []
        for pid in self.pids():
            try:
                cmd = Path(f"/proc/{pid}/cmdline").read_bytes().replace(b"\0", b" ").decode(errors="replace")
            except OSError:
                continue
            if name in cmd:
                out.append(pid)
        return out

    def comm(self, name: str) -> list[int]:
        """The processes of this namespace whose executable is `name` (its /proc/PID/comm)."""
        out = []
        for pid in self.pids():
            try:
                if Path(f"/proc/{pid}/comm").read_text().strip() == name:
                    out.append(pid)
            except OSError:
                pass
        return out

    def kill_all(self) -> None:
        for _ in range(3):
            left = self.pids()
            if not left:
                return
            for pid in left:
                try:
                    os.kill(pid, signal.SIGKILL)
                except ProcessLookupError:
                    pass
            time.sleep(0.3)

    def close(self) -> None:
        self.kill_all()
        self.holder.kill()
        self.holder.wait()


class Cluster:
    def __init__(self) -> None:
        self.tmp = Path(tempfile.mkdtemp(prefix="rs", dir="/tmp"))  # short: Ray's socket paths must fit
        self.head, self.worker = Host(HEAD), Host(WORKER)
        self.procs: list[subprocess.Popen] = []
        try:
            self._up()
        except BaseException:
            self.close()  # a cluster that did not come up leaves nothing behind either
            raise

    def _up(self) -> None:
        self.head.run("ip", "link", "add", "veth-h", "type", "veth", "peer", "name", "veth-w", "netns",
                      str(self.worker.holder.pid))
        for h, dev in ((self.head, "veth-h"), (self.worker, "veth-w")):
            h.run("ip", "link", "set", "lo", "up")
            h.run("ip", "addr", "add", f"{h.addr}/24", "dev", dev)
            h.run("ip", "link", "set", dev, "up")
        self.start(self.head, "--head", f"--port={PORT}", "--include-dashboard=false")
        self.wait_nodes(1)  # a worker started before the head is registered gives up
        self.start_worker()

    def start_worker(self) -> None:
        """A worker node joined to the head (started again where its `ray start` gave up)."""
        for _ in range(3):
            self.start(self.worker, f"--address={HEAD}:{PORT}")
            try:
                self.wait_nodes(2, give_up=self.procs[-1])
                return
            except RuntimeError:
                self.worker.kill_all()
        raise AssertionError(f"the worker never joined: {(self.tmp / f'ray-start-{len(self.procs) - 1}.log').read_text()[-2000:]}")

    def start(self, h: Host, *flags: str) -> None:
        n = len(self.procs)
        log = open(self.tmp / f"ray-start-{n}.log", "w")
        self.procs.append(subprocess.Popen(
            h.cmd(str(RAY), "start", "--block", f"--node-ip-address={h.addr}", "--num-cpus=1", "--disable-usage-stats",
                  f"--temp-dir={self.tmp}/t{n}", *flags), stdout=log, stderr=subprocess.STDOUT,
            env=_env()))

    def wait_nodes(self, n: int, timeout: float = 240.0, give_up: subprocess.Popen | None = None) -> None:
        code = ("import ray,sys; ray.init(address=sys.argv[1], log_to_driver=False); "
                "print(sum(1 for x in ray.nodes() if x['Alive']))")
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            if give_up is not None and give_up.poll() is not None:
                raise RuntimeError("its `ray start` ended")
            try:
                r = subprocess.run(self.head.cmd(sys.executable, "-c", code, f"{HEAD}:{PORT}"), capture_output=True,
                                   text=True, timeout=max(10.0, min(90.0, end - time.monotonic())), env=_env())
            except subprocess.TimeoutExpired:  # the head still starting (a loaded machine)
                continue
            if r.returncode == 0 and r.stdout.strip().splitlines()[-1:] == [str(n)]:
                return
            time.sleep(1.0)
        raise AssertionError(f"the cluster never had {n} live nodes: {(self.tmp / 'ray-start-1.log').read_text()[-2000:]}")

    def close(self) -> None:
        self.worker.close()
        self.head.close()
        for p in self.procs:
            try:
                p.wait(timeout=10)
            except subprocess.TimeoutExpired:
                p.kill()
        shutil.rmtree(self.tmp, ignore_errors=True)


@pytest.fixture(scope="module")
def cluster():
    if os.geteuid() != 0 or not all(shutil.which(t) for t in ("unshare", "nsenter", "ip")):
        pytest.fail("needs root and unshare, nsenter, ip (util-linux, iproute2)")
    if not RAY.is_file():
        pytest.fail("Ray missing: it is the sweep extra, pip install '.[sweep]' (`make setup` installs it)")
    c = Cluster()
    try:
        yield c
    finally:
        c.close()


def _spec(tmp: Path, seeds: list[int], iterations: int, rollouts: int) -> Path:
    p = tmp / f"spec{len(seeds)}_{iterations}.toml"
    p.write_text(f'task = "toy-badminton"\n[base]\nseed = {seeds}\niterations = {iterations}\nrollouts = {rollouts}\n'
                 'eval_rollouts = 200\ncurve_samples = 100\n[[grid]]\nalgo = "rsnpg"\ngamma = 1.0\n')
    return p


class Sweep:
    """`learner sweep --address` in the head's namespace; its lines as they come, with their times."""

    def __init__(self, c: Cluster, spec: Path, out: Path, *extra: str) -> None:
        self.t0 = time.monotonic()
        self.proc = subprocess.Popen(c.head.cmd(sys.executable, "-m", "learner", "sweep", str(spec), "--out", str(out),
                                                "--address", f"{HEAD}:{PORT}", *extra),
                                     cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                                     env=_env())
        self.lines: list[tuple[float, str]] = []
        self.err = ""
        self._t = threading.Thread(target=self._read, daemon=True)
        self._t.start()

    def _read(self) -> None:
        assert self.proc.stdout is not None
        for line in self.proc.stdout:
            self.lines.append((time.monotonic(), line.rstrip("\n")))

    def wait(self, timeout: float) -> int:
        rc = self.proc.wait(timeout=timeout)
        self._t.join(5)
        assert self.proc.stderr is not None
        self.err = self.proc.stderr.read()
        return rc

    def text(self) -> str:
        return "\n".join(line for _, line in self.lines) + "\n" + self.err

    def first(self, needle: str) -> float | None:
        return next((t for t, line in self.lines if needle in line), None)


def _trials(out: Path) -> dict[str, dict]:
    return {d.name: json.loads((d / "trial.json").read_text()) for d in (out / "trials").iterdir()
            if d.is_dir() and (d / "trial.json").is_file()}


def _running_on_worker(c: Cluster, timeout: float) -> float:
    """Waits until a trial's run is up in the worker's namespace; returns when."""
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if c.worker.named("learner.sweep.toy_trial"):
            return time.monotonic()
        time.sleep(0.2)
    raise AssertionError("no trial ever ran on the worker node")


def _no_ray_noise(text: str) -> None:
    for noise in ("network_util.cc", "authentication", "Traceback", "WARNING", "core_worker"):
        assert noise not in text, text


def test_a_toy_sweep_runs_on_both_nodes_and_comes_back_whole(cluster: Cluster, tmp_path: Path) -> None:
    out = tmp_path / "sweep"
    s = Sweep(cluster, _spec(tmp_path, [0, 1], 3, 40), out)
    assert s.wait(480) == 0, s.text()
    got = _trials(out)
    assert len(got) == 2 and all(t["state"] == "finished" for t in got.values())
    assert all(len(t["attempts"]) == 1 for t in got.values()), got
    where = {t["attempts"][-1]["node_address"] for t in got.values()}
    assert where == {HEAD, WORKER}, where  # both nodes ran trials
    for name, t in got.items():
        a = t["attempts"][-1]
        assert len(a["node_id"]) >= 40 and "wam-sweep-" in a["node_dir"]  # provenance: node, address, its folder
        d = out / "trials" / name
        for f in ("summary.json", "trial.log", "summary.md"):
            assert "wam-sweep-" not in (d / f).read_text(), f  # paths rewritten to the head's
        assert str(d) in (d / "trial.log").read_text()
    _no_ray_noise(s.text())
    assert (out / "sweep.log").stat().st_size > 0  # Ray's own output went there
    assert not list(Path(tempfile.gettempdir()).glob(f"wam-sweep-{_key(out)}")), "node folders left behind"
    assert not cluster.worker.named("learner.sweep"), "a trial's process outlived it"


def _key(out: Path) -> str:
    from learner.sweep.cluster.node import sweep_key

    return sweep_key(out / "trials")


def _failed_then_finished(out: Path, where: str) -> dict:
    """Both trials finished (none lost), the one cut off with a failed attempt on `where`
    recorded on the head; it either ran again (restarted) or, where its run had completed on
    its node after all, was taken from there; the other trial ran once."""
    got = _trials(out)
    assert len(got) == 2 and all(t["state"] == "finished" for t in got.values()), got  # nothing lost
    hit = [t for t in got.values() if t["attempts"][0].get("error")]
    assert len(hit) == 1, got
    first, last = hit[0]["attempts"][0], hit[0]["attempts"][-1]
    assert first["node_address"] == where and first["recorded_by"] == "head"
    if len(hit[0]["attempts"]) == 1:  # taken: the run completed on its node
        assert first["taken"] and first["exit_code"] == 0
    else:
        assert "exit_code" not in first and last["mode"] == "restarted" and last["exit_code"] == 0
    other = [t for t in got.values() if t is not hit[0]][0]
    assert len(other["attempts"]) == 1  # a finished trial is never run again
    log = (out / "trials" / hit[0]["id"] / "trial.log").read_text()
    assert f"on node {first['node_id'][:12]} ({where}) failed" in log  # the head's trial.log records it
    return hit[0]


def test_a_killed_worker_node_is_a_recorded_failed_attempt(cluster: Cluster, tmp_path: Path) -> None:
    out = tmp_path / "sweep"
    s = Sweep(cluster, _spec(tmp_path, [10, 11], 40, 200), out)
    _running_on_worker(cluster, 120)
    raylets = cluster.worker.comm("raylet")
    assert raylets
    t_kill = time.monotonic()
    for pid in raylets:
        os.kill(pid, signal.SIGKILL)
    assert s.wait(480) == 0, s.text()
    seen = s.first(f"failed on {WORKER}")
    assert seen is not None and seen - t_kill < 90, s.text()  # the stated bound: seconds; the goal: 90 s
    print(f"killed worker: failed attempt recorded {seen - t_kill:.1f} s after the kill")
    _failed_then_finished(out, WORKER)
    shutil.rmtree(Path(tempfile.gettempdir()) / f"wam-sweep-{_key(out)}", ignore_errors=True)
    end = time.monotonic() + 30
    while cluster.worker.named("learner.sweep") and time.monotonic() < end:
        time.sleep(0.5)
    assert not cluster.worker.named("learner.sweep"), "the trial's processes outlived its node"
    _no_ray_noise(s.text())


def test_a_partitioned_worker_is_a_failed_attempt_within_the_node_timeout(cluster: Cluster, tmp_path: Path) -> None:
    cluster.worker.kill_all()  # what is left of the killed node
    cluster.start_worker()
    out = tmp_path / "sweep"
    s = Sweep(cluster, _spec(tmp_path, [20, 21], 40, 200), out, "--node-timeout", "10")
    _running_on_worker(cluster, 120)
    t_cut = time.monotonic()
    cluster.worker.run("ip", "link", "set", "veth-w", "down")
    try:
        end = time.monotonic() + 60
        while s.first(f"failed on {WORKER}") is None and time.monotonic() < end and s.proc.poll() is None:
            time.sleep(0.5)
    finally:
        cluster.worker.run("ip", "link", "set", "veth-w", "up")
    seen = s.first(f"failed on {WORKER}")
    assert seen is not None and seen - t_cut < 10 + 10, s.text()  # --node-timeout plus a few polls
    print(f"partitioned worker: failed attempt recorded {seen - t_cut:.1f} s after the link went down")
    assert s.wait(480) == 0, s.text()
    hit = _failed_then_finished(out, WORKER)
    assert "did not answer for 10 s" in hit["attempts"][0]["error"]
    shutil.rmtree(Path(tempfile.gettempdir()) / f"wam-sweep-{_key(out)}", ignore_errors=True)
    _no_ray_noise(s.text())


def test_an_unreachable_head_and_an_impossible_trial_end_with_one_line(cluster: Cluster, tmp_path: Path) -> None:
    spec = _spec(tmp_path, [0], 2, 20)
    t0 = time.monotonic()
    r = subprocess.run(cluster.head.cmd(sys.executable, "-m", "learner", "sweep", str(spec), "--out",
                                        str(tmp_path / "a"), "--address", "10.77.1.9:6390", "--connect-timeout", "5"),
                       cwd=ROOT, capture_output=True, text=True, timeout=120, env=_env())
    took = time.monotonic() - t0
    print(f"unreachable head: one line after {took:.1f} s (--connect-timeout 5)")
    assert r.returncode == 2 and took < 90, r.stderr
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and "no Ray head answers at 10.77.1.9:6390 within 5 s" in lines[0], r.stderr
    wam = tmp_path / "wam.toml"
    wam.write_text('task = "wam-badminton"\n[base]\nseed = 1\niterations = 1\nrollouts = 4\nworkers = 2\n'
                   '[[grid]]\nalgo = "rsnpg"\ngamma = 0.5\n')
    t0 = time.monotonic()
    r = subprocess.run(cluster.head.cmd(sys.executable, "-m", "learner", "sweep", str(wam), "--out", str(tmp_path / "b"),
                                        "--address", f"{HEAD}:{PORT}"),
                       cwd=ROOT, capture_output=True, text=True, timeout=120, env=_env())
    took = time.monotonic() - t0
    print(f"impossible request: one line after {took:.1f} s")
    assert r.returncode == 2 and took < 90, r.stderr
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and "asks for 2 CPUs" in lines[0] and "more than any node" in lines[0], r.stderr
    assert not (tmp_path / "b" / "trials").is_dir() or not any((tmp_path / "b" / "trials").iterdir())
