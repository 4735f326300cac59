"""`learner play RUN [--iteration N | --final | --sample ID] [--serves K] [--realtime] --out DIR`.

Replays a stored strike (the final mean policy by default; the strike `learner export`
would write) through one `rt_ctrl --backend sim --trace` started with the run's own
configs, against K serves (the first is the one whose outcome the run stored), and
records each rollout's full-rate trace (`rollout_trace_t` on `WAM_TRACE_<id>`: one
sample per control cycle of q, q_des, qd, qd_des, τ, racket pose and velocity, shuttle).
It writes into DIR:

- `trace.npz`: serve 0's arrays under their message names (`t`, `q`, `q_des`, `qd`,
  `qd_des`, `tau_cmd`, `tau_meas`, `racket_pos`, `racket_vel`, `racket_normal`,
  `shuttle_pos`, `mode`, `dt`, `contact_index`), serves k ≥ 1 as `serve<k>_<name>`;
- `play.json`: the strike, the serves and their outcomes;
- `strike_3d.png/.pdf`: arm links at the hit (from the kinematics), racket path,
  shuttle path, net, court and landing point;
- `strike.gif`: the strike and the flight as an animation;
- `tracking.png/.pdf`: desired vs measured joint angles and the commanded torque.

With --view it then serves the strike in the browser until Ctrl-C (learner/wam/view.py).

Run inside scripts/netns_run.sh (LCM multicast on loopback).
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

from learner.wam.strike_file import ExportError, StrikeChoice, strike_document, strike_from_doc
from learner.wam.store import RunStore, store_file

__all__ = ["ARRAYS", "play", "record_traces", "render", "add_parser"]

ARRAYS = ("t", "mode", "q", "qd", "q_des", "qd_des", "tau_cmd", "tau_meas", "racket_pos", "racket_vel",
          "racket_normal", "shuttle_pos")
TRACE_WAIT_S = 2.0  # after the last result: a trace is sent before its result, so this is slack
TRACE_TRIES = 4


def _trace_arrays(msg: Any) -> dict[str, np.ndarray]:
    out = {k: np.asarray(getattr(msg, k), float) for k in ARRAYS}
    out["mode"] = out["mode"].astype(np.int8)
    n = int(msg.n)
    for k in ARRAYS:
        if out[k].shape[0] != n:
            raise ValueError(f"trace of sample {msg.sample_id}: {k} has {out[k].shape[0]} rows, n = {n}")
    out["dt"] = np.float64(msg.dt)
    out["contact_index"] = np.int64(msg.contact_index)
    out["has_scene"] = np.bool_(msg.has_scene)
    out["truncated"] = np.bool_(msg.truncated)
    return out


DEFAULT_URL = "udpm://239.255.76.67:7667?ttl=0"
RECV_BUF = 4 << 20  # bytes: a trace is a few hundred kB in one burst; capped by net.core.rmem_max


def trace_url(url: str | None) -> str:
    """The LCM URL with a receive buffer large enough for traces (unless it names one)."""
    import os

    url = url or os.environ.get("LCM_DEFAULT_URL") or DEFAULT_URL
    if url.startswith("udpm://") and "recv_buf_size" not in url:
        url += ("&" if "?" in url else "?") + f"recv_buf_size={RECV_BUF}"
    return url


def record_traces(run_dir: Path, doc: dict, seeds: list[int], *, rt_ctrl: Path, realtime: bool = False,
                  lcm_url: str | None = None, log_dir: Path | None = None) -> list[tuple[Any, dict[str, np.ndarray]]]:
    """Play the strike of `doc` once per serve seed on a traced sim controller with the
    run's configs; returns (result message, trace arrays) per serve, in order."""
    import wamlcm
    from wamlcm import channels

    from learner.wam.workers import Job, PoolError, WorkerPool, WorkerSpec
    from learner.wam.config_hash import config_hash_files

    cfg = run_dir / "config"
    spec = WorkerSpec(Path(rt_ctrl), cfg / "robot.toml", cfg / "tool.toml", cfg / "task.toml",
                      rate_hz=float(doc["rate_hz"]), realtime=realtime, extra_args=["--trace"], log_dir=log_dir)
    strike = strike_from_doc(doc)
    results: dict[int, Any] = {}
    traces: dict[int, dict[str, np.ndarray]] = {}
    problems: list[str] = []
    pool = WorkerPool(config_hash=config_hash_files(cfg / "robot.toml", cfg / "tool.toml", cfg / "task.toml"),
                      config_desc=str(cfg), lcm_url=trace_url(lcm_url), startup_timeout=30.0, result_timeout=60.0)
    try:
        wid = pool.start(spec, 1, prefix="play-")[0]
        serve_of: dict[int, int] = {}  # sample id -> serve

        def on_trace(_channel: str, data: bytes) -> None:
            try:
                msg = wamlcm.rollout_trace_t.decode(data)
                k = serve_of.get(int(msg.sample_id))
                if msg.session == pool.session and k is not None and k not in traces:
                    traces[k] = _trace_arrays(msg)
            except Exception as exc:  # a handler must not raise out of lc.handle()
                problems.append(f"{type(exc).__name__}: {exc}"[:200])

        pool.lc.subscribe(channels.TRACE_PREFIX + wid, on_trace)
        # A trace is one large datagram burst: one lost fragment loses it. The simulator
        # is deterministic for a noise seed, so a serve without its trace is played again.
        next_id = 0
        for _ in range(TRACE_TRIES):
            todo = [k for k in range(len(seeds)) if k not in traces]
            if not todo:
                break
            jobs = []
            for k in todo:
                serve_of[next_id] = k
                jobs.append(Job(next_id, 0, k, int(seeds[k]), strike, "play"))
                next_id += 1
            pool.run(jobs, lambda job, msg: results.__setitem__(serve_of[job.sample_id], msg))
            end = time.monotonic() + TRACE_WAIT_S
            while any(k not in traces for k in todo) and time.monotonic() < end:
                pool.poll(0.05)
    except PoolError as exc:
        raise RuntimeError(str(exc)) from None
    finally:
        pool.close()
    missing = [i for i in range(len(seeds)) if i not in traces]
    if missing:
        raise RuntimeError(f"no trace received for serve(s) {missing}" + (f" ({problems[0]})" if problems else ""))
    return [(results[i], traces[i]) for i in range(len(seeds))]


# ---- figures ---------------------------------------------------------------------------------


def _court_lines(court: dict) -> list[np.ndarray]:
    L, W, nx, h = court["half_length"], court["half_width"], court["net_x"], court["net_height"]
    outline = np.array([[nx - L, -W, 0], [nx + L, -W, 0], [nx + L, W, 0], [nx - L, W, 0], [nx - L, -W, 0]])
    net = np.array([[nx, -W, 0], [nx, -W, h], [nx, W, h], [nx, W, 0]])
    return [outline, net]


def _hit_index(tr: dict[str, np.ndarray]) -> int:
    if int(tr["contact_index"]) >= 0:
        return int(tr["contact_index"])
    if bool(tr["has_scene"]):  # no contact: the closest approach
        return int(np.argmin(np.linalg.norm(tr["racket_pos"] - tr["shuttle_pos"], axis=1)))
    return int(np.argmax(np.linalg.norm(tr["qd"], axis=1)))


def _links(robot: Any, q: np.ndarray) -> np.ndarray:
    F = robot.frames(q)
    pts = F[:, :3, 3]
    c, _ = robot.racket_pose(q)
    return np.vstack([pts, c[None]])


def render(out: Path, tr: dict[str, np.ndarray], result: Any, robot: Any, court: dict, label: str) -> dict[str, str]:
    """The three figures and the animation of one traced rollout; returns name -> path."""
    from learner import plot_style as ps

    paths: dict[str, str] = {}
    k_hit = _hit_index(tr)
    racket = tr["racket_pos"] if bool(tr["has_scene"]) else np.array([robot.racket_pose(q)[0] for q in tr["q"]])
    shuttle = tr["shuttle_pos"] if bool(tr["has_scene"]) else None
    land = (float(result.landing_x), float(result.landing_y)) if int(result.status) == 0 and result.hit else None
    verdict = "returned" if result.returned else ("hit, not returned" if result.hit else "missed")

    def scene(ax: Any) -> None:
        for i, ln in enumerate(_court_lines(court)):
            ax.plot(ln[:, 0], ln[:, 1], ln[:, 2], color="0.4" if i == 0 else "0.1", lw=1.0 if i == 0 else 1.8,
                    label="court" if i == 0 else "net")
        ax.set_xlabel("x [m]")
        ax.set_ylabel("y [m]")
        ax.set_zlabel("z [m]")

    # 3-D figure
    fig, ax = ps.figure(width=8.0, height=6.0, subplot_kw={"projection": "3d"})
    scene(ax)
    arm = _links(robot, tr["q"][k_hit])
    ax.plot(arm[:, 0], arm[:, 1], arm[:, 2], "o-", color=ps.PALETTE[6], lw=2.5, ms=3, label=f"arm at t = {tr['t'][k_hit]:.3f} s")
    ax.plot(racket[:, 0], racket[:, 1], racket[:, 2], color=ps.PALETTE[0], lw=1.5, label="racket path")
    if shuttle is not None:
        ax.plot(shuttle[:, 0], shuttle[:, 1], shuttle[:, 2], color=ps.PALETTE[1], lw=1.2, label="shuttle path")
    if land is not None:
        ax.scatter([land[0]], [land[1]], [0.0], color=ps.PALETTE[2], marker="x", s=60, label="landing point")
    ax.view_init(elev=22, azim=-60)
    ps.legend_outside(ax, fontsize=8)
    paths["strike_3d"] = ps.save(fig, out / "strike_3d", caption_text=f"{label}: {verdict}; trace of "
                                 f"{len(tr['t'])} samples at dt = {float(tr['dt']) * 1e3:g} ms")["png"]

    # animation
    import matplotlib.animation as animation

    fig, ax = ps.figure(width=6.4, height=4.8, subplot_kw={"projection": "3d"})
    scene(ax)
    allpts = np.vstack([racket, _links(robot, tr["q"][0])] + ([shuttle] if shuttle is not None else []))
    lo, hi = allpts.min(axis=0), allpts.max(axis=0)
    ax.set_xlim(min(lo[0], -3.0), max(hi[0], 3.0))
    ax.set_ylim(min(lo[1], -3.0), max(hi[1], 3.0))
    ax.set_zlim(0.0, max(hi[2], court["net_height"]) + 0.2)
    ax.view_init(elev=18, azim=-65)
    arm_line, = ax.plot([], [], [], "o-", color=ps.PALETTE[6], lw=2.5, ms=3)
    rk_line, = ax.plot([], [], [], color=ps.PALETTE[0], lw=1.2)
    sh_line, = ax.plot([], [], [], color=ps.PALETTE[1], lw=1.0)
    sh_dot, = ax.plot([], [], [], "o", color=ps.PALETTE[1], ms=4)
    title = ax.set_title("")
    n = len(tr["t"])
    frames = np.unique(np.linspace(0, n - 1, min(n, 80)).astype(int))

    def draw(k: int) -> tuple:
        a = _links(robot, tr["q"][k])
        arm_line.set_data_3d(a[:, 0], a[:, 1], a[:, 2])
        rk_line.set_data_3d(racket[: k + 1, 0], racket[: k + 1, 1], racket[: k + 1, 2])
        if shuttle is not None:
            sh_line.set_data_3d(shuttle[: k + 1, 0], shuttle[: k + 1, 1], shuttle[: k + 1, 2])
            sh_dot.set_data_3d(shuttle[k : k + 1, 0], shuttle[k : k + 1, 1], shuttle[k : k + 1, 2])
        title.set_text(f"t = {tr['t'][k]:.3f} s")
        return arm_line, rk_line, sh_line, sh_dot, title

    anim = animation.FuncAnimation(fig, draw, frames=frames, blit=False)
    gif = out / "strike.gif"
    anim.save(gif, writer=animation.PillowWriter(fps=20), dpi=80)
    import matplotlib.pyplot as plt

    plt.close(fig)
    paths["animation"] = str(gif)

    # joint tracking
    fig, axes = ps.figure(7, 2, width=9.0, height=12.0, sharex=True)
    t = tr["t"]
    for j in range(7):
        a, b = axes[j, 0], axes[j, 1]
        a.plot(t, tr["q_des"][:, j], color=ps.PALETTE[0], lw=1.2, label="desired q_des")
        a.plot(t, tr["q"][:, j], color=ps.PALETTE[1], lw=1.0, ls="--", label="measured q")
        a.set_ylabel(f"joint {j + 1} [rad]")
        b.plot(t, tr["tau_cmd"][:, j], color=ps.PALETTE[2], lw=1.0, label="commanded τ")
        b.set_ylabel(f"τ{j + 1} [N·m]")
        for x in (a, b):
            x.axvline(t[k_hit], color="0.5", lw=0.7, ls=":")
    axes[-1, 0].set_xlabel("time since the rollout start [s]")
    axes[-1, 1].set_xlabel("time since the rollout start [s]")
    axes[0, 0].legend(fontsize=7, loc="best")
    axes[0, 1].legend(fontsize=7, loc="best")
    err = np.max(np.abs(tr["q_des"] - tr["q"]))
    paths["tracking"] = ps.save(fig, out / "tracking", caption_text=f"{label}: joint tracking at the full control rate "
                                f"(max |q_des − q| = {err:.4f} rad); dotted: the hit (without one: the closest approach)")["png"]
    return paths


# ---- command ---------------------------------------------------------------------------------


def play(run: Path, choice: StrikeChoice, out: Path, *, serves: int = 1, realtime: bool = False,
         rt_ctrl: Path | None = None, lcm_url: str | None = None) -> dict:
    """Record and render; returns what play.json holds."""
    from learner.resources import rt_ctrl_binary
    from learner.wam.task_config import load_task

    path = store_file(run)
    if path is None:
        raise ExportError(f"{run}: no run store (run.sqlite) there")
    run_dir = path.parent
    with RunStore(path, readonly=True) as store:
        doc = strike_document(store, choice, str(run))
        settings = store.get_meta("settings") or {}
    seeds = [int(doc["noise_seed"])]
    if serves > 1:
        from learner.wam.train import serve_seed

        it = int(doc["source"].get("iteration", 0))
        seeds += [serve_seed(int(settings.get("seed", 0)), "eval_final", it, k) for k in range(1, serves)]
    out.mkdir(parents=True, exist_ok=True)
    got = record_traces(run_dir, doc, seeds, rt_ctrl=Path(rt_ctrl or rt_ctrl_binary()), realtime=realtime,
                        lcm_url=lcm_url, log_dir=out / "workers")
    arrays: dict[str, np.ndarray] = {}
    for k, (_, tr) in enumerate(got):
        for name, v in tr.items():
            arrays[name if k == 0 else f"serve{k}_{name}"] = v
    np.savez_compressed(out / "trace.npz", **arrays)
    cfg = run_dir / "config"
    task = load_task(cfg / "task.toml", cfg / "robot.toml", cfg / "tool.toml")
    label = doc["source"]["description"]
    figures = render(out, got[0][1], got[0][0], task.robot, task.court, label)
    outcomes = []
    for (msg, tr), seed in zip(got, seeds):
        outcomes.append({"noise_seed": seed, "status": int(msg.status), "hit": bool(msg.hit), "returned": bool(msg.returned),
                         "landing_x": float(msg.landing_x), "landing_y": float(msg.landing_y), "reward": float(msg.reward),
                         "samples": int(len(tr["t"])), "dt": float(tr["dt"])})
    summary = {"run": str(run), "strike": doc["source"], "config_hash": doc["config_hash"], "stored_outcome":
               doc.get("outcome"), "serves": outcomes, "files": {"trace": str(out / "trace.npz"), **figures}}
    (out / "play.json").write_text(json.dumps(summary, indent=1, default=str) + "\n")
    return summary


def run(args: argparse.Namespace) -> int:
    if args.serves < 1 or args.serves > 100:
        print(f"learner play: --serves {args.serves}: must be in 1..100", file=sys.stderr)
        return 2
    if getattr(args, "view", False):
        from learner.wam.view import check_available

        why = check_available() or (None if 0 <= args.view_port <= 65535 else f"--view-port {args.view_port}: must be in 0..65535")
        if why:
            print(f"learner play: {why}", file=sys.stderr)
            return 2
    choice = StrikeChoice(final=args.final or (args.iteration is None and args.sample is None),
                          iteration=args.iteration, sample=args.sample)
    try:
        s = play(Path(args.run), choice, Path(args.out), serves=args.serves, realtime=args.realtime,
                 rt_ctrl=Path(args.rt_ctrl) if args.rt_ctrl else None, lcm_url=args.lcm_url)
    except ExportError as exc:
        print(f"learner play: {args.run}: {exc}", file=sys.stderr)
        return 2
    except RuntimeError as exc:
        print(f"learner play: {exc}", file=sys.stderr)
        return 1
    rate = sum(o["returned"] for o in s["serves"])
    print(f"{s['strike']['description']}: {rate} of {len(s['serves'])} serves returned; "
          f"{s['serves'][0]['samples']} trace samples at dt = {s['serves'][0]['dt'] * 1e3:g} ms")
    for name, p in s["files"].items():
        print(f"{name:12s} {p}")
    if getattr(args, "view", False):  # the browser view of the trace just recorded (learner/wam/view.py)
        from learner.wam.view import serve

        sys.stdout.flush()
        return serve(Path(args.out), store_file(Path(args.run)).parent, host=args.view_host, port=args.view_port,
                     label=s["strike"]["description"])
    return 0


def add_parser(subparsers: argparse._SubParsersAction) -> argparse.ArgumentParser:
    p = subparsers.add_parser("play", help="replay a stored strike on the simulator, record and plot its trace",
                              description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("run", metavar="RUN", help="run directory (or its run.sqlite)")
    p.add_argument("--out", required=True, help="directory for trace.npz, play.json and the figures")
    g = p.add_mutually_exclusive_group()
    g.add_argument("--final", action="store_true", help="the final mean policy (default)")
    g.add_argument("--iteration", type=int, metavar="N", help="the mean of the policy iteration N sampled from")
    g.add_argument("--sample", type=int, metavar="ID", help="one stored sample, as sent")
    p.add_argument("--serves", type=int, default=1, metavar="K", help="serves to play it against (default 1)")
    p.add_argument("--realtime", action="store_true", help="run the simulator at the wall-clock rate")
    p.add_argument("--rt-ctrl", dest="rt_ctrl", help="controller binary (default: as learner train)")
    p.add_argument("--lcm-url", dest="lcm_url", help="LCM provider (default: $LCM_DEFAULT_URL or LCM's default)")
    p.add_argument("--view", action="store_true",
                   help="then serve the strike as an interactive 3-D view in the browser (viser), until Ctrl-C")
    p.add_argument("--view-host", dest="view_host", default="127.0.0.1", help="address of --view (default 127.0.0.1)")
    p.add_argument("--view-port", dest="view_port", type=int, default=8080, help="port of --view (default 8080)")
    p.set_defaults(func=run)
    return p
