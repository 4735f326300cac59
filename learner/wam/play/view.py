"""`learner play RUN --out DIR --view`: the played strike as an interactive 3-D view in the browser.

After `learner play` has recorded the trace (DIR/trace.npz), a viser server shows the arm
(the URDF generated from the run's own robot and tool configs, learner/robot_urdf.py, read by
yourdfpy), the racket on it, the shuttle, the racket's and the shuttle's paths, the net and
the court, with a time slider over every control cycle of the trace (and play / speed
controls). It serves on 127.0.0.1 (--view-host to change it) until Ctrl-C.
viser and yourdfpy are in the `lab` extra of pyproject.toml; `make setup` installs it.
"""

from __future__ import annotations

import sys
import threading
import time
from pathlib import Path

import numpy as np

__all__ = ["View", "serve"]


def _court_segments(court: dict) -> tuple[np.ndarray, np.ndarray]:
    """(court outline and centre line, net) as line segments (N, 2, 3)."""
    L, W, nx, h = court["half_length"], court["half_width"], court["net_x"], court["net_height"]
    corners = np.array([[nx - L, -W, 0], [nx + L, -W, 0], [nx + L, W, 0], [nx - L, W, 0]], float)
    outline = np.stack([corners, np.roll(corners, -1, axis=0)], axis=1)
    centre = np.array([[[nx - L, 0, 0], [nx + L, 0, 0]]], float)
    post = np.array([[[nx, -W, 0], [nx, -W, h]], [[nx, W, 0], [nx, W, h]], [[nx, -W, h], [nx, W, h]],
                     [[nx, -W, h * 0.75], [nx, W, h * 0.75]]], float)
    return np.concatenate([outline, centre]), post


def _path_segments(p: np.ndarray, stride: int) -> np.ndarray:
    pts = p[::stride]
    return np.stack([pts[:-1], pts[1:]], axis=1) if len(pts) > 1 else np.zeros((0, 2, 3))


class View:
    """A viser scene of one traced rollout; `set_index(k)` shows control cycle k."""

    def __init__(self, trace: dict[str, np.ndarray], urdf: Path, court: dict, *, host: str = "127.0.0.1",
                 port: int = 8080, label: str = "") -> None:
        import viser
        import yourdfpy
        from viser.extras import ViserUrdf

        self.trace = trace
        self.n = len(trace["t"])
        self.server = viser.ViserServer(host=host, port=port, label="wam-risk: learner play --view", verbose=False)
        s = self.server.scene
        s.set_up_direction("+z")
        model = yourdfpy.URDF.load(str(urdf), build_scene_graph=True, load_meshes=True)
        self.arm = ViserUrdf(self.server, model, root_node_name="/wam")
        outline, net = _court_segments(court)
        s.add_line_segments("/court", outline, colors=(40, 120, 40), thickness=0.02)
        s.add_line_segments("/net", net, colors=(30, 30, 30), thickness=0.015)
        stride = max(1, self.n // 400)
        if bool(trace.get("has_scene", True)):
            s.add_line_segments("/shuttle_path", _path_segments(trace["shuttle_pos"], stride), colors=(220, 60, 30),
                                thickness=0.006)
        s.add_line_segments("/racket_path", _path_segments(trace["racket_pos"], stride), colors=(40, 70, 200),
                            thickness=0.006)
        self.shuttle = s.add_icosphere("/shuttle", radius=0.035, color=(240, 120, 20),
                                       position=tuple(trace["shuttle_pos"][0]))
        g = self.server.gui
        if label:
            g.add_markdown(f"**{label}**")
        dt = float(trace["dt"])
        k_hit = int(trace["contact_index"]) if int(trace.get("contact_index", -1)) >= 0 else 0
        self.slider = g.add_slider("cycle", min=0, max=self.n - 1, step=1, initial_value=k_hit,
                                   hint=f"control cycle of the trace ({dt * 1e3:g} ms each)")
        self.time_text = g.add_text("time [s]", initial_value="", disabled=True)
        self.playing = g.add_checkbox("play", initial_value=False)
        self.speed = g.add_slider("speed", min=0.05, max=2.0, step=0.05, initial_value=0.25)
        self.slider.on_update(lambda _ev: self.set_index(int(self.slider.value)))
        self._stop = threading.Event()
        self._player = threading.Thread(target=self._play, name="view-player", daemon=True)
        self._player.start()
        self.set_index(k_hit)

    @property
    def url(self) -> str:
        return f"http://{self.server.get_host()}:{self.server.get_port()}"

    def set_index(self, k: int) -> None:
        k = int(np.clip(k, 0, self.n - 1))
        self.arm.update_cfg(np.asarray(self.trace["q"][k], float))
        self.shuttle.position = tuple(float(v) for v in self.trace["shuttle_pos"][k])
        self.time_text.value = f"{float(self.trace['t'][k]):.3f}"
        self.index = k

    def _play(self) -> None:
        dt = float(self.trace["dt"])
        while not self._stop.wait(1 / 30):
            if self.playing.value:
                step = max(1, int(round(self.speed.value / 30 / dt)))
                self.slider.value = (int(self.slider.value) + step) % self.n  # on_update shows it

    def clients(self) -> int:
        return len(self.server.get_clients())

    def close(self) -> None:
        self._stop.set()
        self.server.stop()


def serve(play_dir: Path, run_dir: Path, *, host: str = "127.0.0.1", port: int = 8080, label: str = "",
          duration: float | None = None) -> int:
    """Serve the view of play_dir/trace.npz (serve 0) until Ctrl-C (or `duration` s); exit code."""
    from learner.robot_urdf import write_urdf
    from learner.wam.strike.task_config import load_task

    cfg = run_dir / "config"
    task = load_task(cfg / "task.toml", cfg / "robot.toml", cfg / "tool.toml")
    urdf = write_urdf(cfg / "robot.toml", cfg / "tool.toml", play_dir / "wam.urdf")
    with np.load(play_dir / "trace.npz") as z:
        trace = {k: z[k] for k in z.files if not k.startswith("serve")}
    try:
        view = View(trace, urdf, task.court, host=host, port=port, label=label)
    except OSError as exc:
        print(f"learner play: --view: cannot serve on {host}:{port}: {exc.strerror or exc}", file=sys.stderr)
        return 2
    print(f"view         {view.url}  (the strike in 3-D, {view.n} control cycles; Ctrl-C ends it)", flush=True)
    seen = 0
    t_end = None if duration is None else time.monotonic() + duration
    try:
        while t_end is None or time.monotonic() < t_end:
            time.sleep(0.2)
            c = view.clients()
            if c > seen:
                print(f"view         {c} browser{'s' if c > 1 else ''} connected", flush=True)
            seen = c
    except KeyboardInterrupt:
        pass
    finally:
        view.close()
    return 0


def check_available() -> str | None:
    """None, or why --view cannot run here (one line)."""
    try:
        import viser  # noqa: F401
        import yourdfpy  # noqa: F401
    except ImportError as exc:
        return f"--view needs viser and yourdfpy (the lab extra: pip install '.[lab]'; `make setup` installs it): {exc}"
    return None
