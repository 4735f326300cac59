"""`learner play RUN --view`: the strike served as an interactive 3-D view (viser, the arm
from the URDF through yourdfpy), loaded in a real headless browser (Debian's chromium with
chromium-driver, through selenium): the page loads, connects to the server, draws the scene
(a WebGL canvas that is not blank) and shows the time slider over the trace. Real LCM and
rt_ctrl record the trace first (scripts/netns_run.sh)."""

from __future__ import annotations

import argparse
import os
import queue
import shutil
import signal
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

from learner.wam.train import cli as train_mod
from learner.wam.config.options import TrainOptions

pytestmark = pytest.mark.e2e

ROOT = Path(__file__).resolve().parents[2]
RT_CTRL = ROOT / "build" / "rt_ctrl"


@pytest.fixture(scope="module", autouse=True)
def _needs_controller_lcm_and_browser() -> None:
    if not (RT_CTRL.is_file() and os.access(RT_CTRL, os.X_OK)):
        pytest.fail(f"{RT_CTRL} missing: build it with `make build`")
    if os.environ.get("WAM_IN_NETNS") != "1":
        pytest.fail("run inside scripts/netns_run.sh (LCM multicast needs the test namespace)")
    for exe in ("chromium", "chromedriver"):
        if shutil.which(exe) is None:
            pytest.fail(f"{exe} missing: Debian's chromium and chromium-driver (scripts/setup_system.sh installs them)")


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("view") / "run"
    p = argparse.ArgumentParser()
    train_mod.add_parser(p.add_subparsers())
    args = p.parse_args(["train", "--rt-ctrl", str(RT_CTRL), "--out", str(out), "--quiet", "--algo", "cmaes",
                         "--iterations", "1", "--rollouts", "4", "--workers", "1", "--eval-initial", "0",
                         "--eval-rollouts", "1", "--seed", "2", "--no-lcm-log"])
    assert train_mod.train(TrainOptions.from_namespace(args)) == 0
    return out


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _lines(proc: subprocess.Popen) -> "queue.Queue[str]":
    q: queue.Queue[str] = queue.Queue()

    def pump() -> None:
        for line in proc.stdout:  # type: ignore[union-attr]
            q.put(line.rstrip("\n"))

    threading.Thread(target=pump, daemon=True).start()
    return q


def _wait_for(q: "queue.Queue[str]", prefix: str, timeout: float, seen: list[str]) -> str:
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        try:
            line = q.get(timeout=0.5)
        except queue.Empty:
            continue
        seen.append(line)
        if line.startswith(prefix):
            return line
    raise AssertionError(f"no line starting {prefix!r} within {timeout} s; got: {seen}")


def _browser():  # type: ignore[no-untyped-def]
    from selenium import webdriver
    from selenium.webdriver.chrome.service import Service

    opts = webdriver.ChromeOptions()
    opts.binary_location = shutil.which("chromium")
    opts.page_load_strategy = "none"  # the test waits for what it needs itself (the machine may be loaded)
    for a in ("--headless=new", "--no-sandbox", "--disable-dev-shm-usage", "--window-size=1200,800",
              "--use-angle=swiftshader", "--enable-unsafe-swiftshader", "--ignore-gpu-blocklist"):
        opts.add_argument(a)
    return webdriver.Chrome(service=Service(shutil.which("chromedriver")), options=opts)


def test_the_view_loads_in_a_headless_browser_and_shows_the_scene(run_dir: Path, tmp_path: Path) -> None:
    from PIL import Image
    import io

    port = _free_port()
    out = tmp_path / "play"
    proc = subprocess.Popen([sys.executable, "-m", "learner", "play", str(run_dir), "--rt-ctrl", str(RT_CTRL),
                             "--out", str(out), "--view", "--view-port", str(port)],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=ROOT)
    seen: list[str] = []
    try:
        q = _lines(proc)
        line = _wait_for(q, "view ", 300, seen)
        url = f"http://127.0.0.1:{port}"
        assert url in line and "control cycles" in line
        assert (out / "wam.urdf").is_file() and (out / "trace.npz").is_file()
        driver = _browser()
        try:
            driver.get(url)
            _wait_for(q, "view         1 browser connected", 120, seen)  # the page ran and opened its socket
            end = time.monotonic() + 120
            body = ""
            while time.monotonic() < end:
                body = driver.find_element("tag name", "body").text
                canvases = driver.find_elements("tag name", "canvas")
                if "cycle" in body and "time [s]" in body and canvases:
                    break
                time.sleep(0.5)
            assert "cycle" in body and "time [s]" in body, body[:500]
            assert canvases, "no WebGL canvas"
            assert "wam-risk: learner play --view" in body  # the panel label our server set
            time.sleep(3)  # let the scene (arm meshes, court, paths) arrive and render
            png = canvases[0].screenshot_as_png
            img = Image.open(io.BytesIO(png)).convert("RGB").resize((120, 80))
            colours = len(img.getcolors(maxcolors=1 << 16) or [])
            assert colours > 50, f"the canvas looks blank ({colours} colours)"
        finally:
            driver.quit()
    finally:
        proc.send_signal(signal.SIGINT)
        try:
            proc.wait(timeout=300)  # a bound on a hang: a busy machine once took over 30 s
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()
    assert proc.returncode == 0, (seen, proc.stderr.read() if proc.stderr else "")


def test_view_flags_are_checked_before_anything_runs(run_dir: Path, tmp_path: Path) -> None:
    r = subprocess.run([sys.executable, "-m", "learner", "play", str(run_dir), "--out", str(tmp_path / "p"), "--view",
                        "--view-port", "70000"], capture_output=True, text=True, timeout=60, cwd=ROOT)
    assert r.returncode == 2 and r.stderr.strip() == "learner play: --view-port 70000: must be in 0..65535"
    assert not (tmp_path / "p").exists()


def test_the_slider_scrubs_the_arm_and_the_shuttle_through_the_trace(tmp_path: Path) -> None:
    import numpy as np

    from learner.robot_urdf import write_urdf
    from learner.wam.play.view import View

    n = 50
    t = np.arange(n) * 0.002
    trace = {"t": t, "dt": np.float64(0.002), "contact_index": np.int64(10), "has_scene": np.bool_(True),
             "q": np.outer(t, np.arange(1, 8)), "shuttle_pos": np.column_stack([t, -t, 1 + t]),
             "racket_pos": np.column_stack([-t, t, 1 - t])}
    urdf = write_urdf(ROOT / "config" / "wam7.toml", ROOT / "config" / "racket.toml", tmp_path / "wam.urdf")
    court = {"half_length": 6.7, "half_width": 3.05, "net_x": 0.0, "net_height": 1.55}
    view = View(trace, urdf, court, port=_free_port())
    try:
        assert view.index == 10 and int(view.slider.value) == 10  # starts at the contact
        view.slider.value = 37  # as the browser's slider does: the scene follows
        end = time.monotonic() + 10
        while view.index != 37 and time.monotonic() < end:
            time.sleep(0.05)
        assert view.index == 37
        assert np.allclose(view.shuttle.position, trace["shuttle_pos"][37])
        assert view.time_text.value == f"{t[37]:.3f}"
        view.playing.value = True  # play advances the cycle by itself (its thread: waited for, not timed)
        end = time.monotonic() + 30
        while view.index == 37 and time.monotonic() < end:
            time.sleep(0.05)
        assert view.index != 37
    finally:
        view.close()
