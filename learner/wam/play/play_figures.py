"""The figures of `learner play`: strike_3d, strike.gif and tracking, from traces and outcomes.

Everything here works on stored data (the arrays of trace.npz, the outcomes of play.json),
so `render_dir` draws the figures again without a controller:

- `strike_3d.png`: serve 0 in full (the arm at the hit, the racket path, the shuttle's
  incoming flight dashed and its outgoing flight solid, arrows along both), the other
  serves' shuttle paths thin, every serve's landing point numbered, and for a serve the
  racket missed, the face's rim at the closest approach, the segment from the face to the
  shuttle and why it missed (learner.wam.play.miss); one line per serve beside it;
- `strike.gif`: serve 0 as an animation with a legend, the outcome, the playback speed
  relative to real time, and axes that hold the whole serve;
- `tracking.png`: desired and measured joint angles; commanded and measured torque with
  the ±τ_max saturation lines and the spans where the command sat at the limit.
"""

from __future__ import annotations

import json
import tomllib
from pathlib import Path
from typing import Any, Sequence

import numpy as np

__all__ = ["serve_text", "saturations", "render", "render_dir", "load_traces"]

GIF_FPS = 20
GIF_FRAMES = 80
SAT_TOL = 1e-6  # N·m: a command within this of τ_max counts as saturated


def serve_text(k: int, o: dict) -> str:
    """`serve k: <outcome>` with the numbers (learner.wam.play.show.outcome_text); for a
    miss, why (its `miss`, learner.wam.play.miss)."""
    from learner.wam.play.show import outcome_text

    m = o.get("miss")
    if m and m.get("text"):
        d = o.get("min_racket_distance")
        return f"serve {k}: missed, {m['text']}" + (f"; closest approach {100 * d:.1f} cm" if d is not None else "")

    row = {"status": o.get("status", 0), "reason": o.get("reason", ""), "hit": o.get("hit"),
           "returned": o.get("returned"), "cleared_net": o.get("cleared_net", True),
           "landing_x": o.get("landing_x"), "landing_y": o.get("landing_y"),
           "net_clearance": o.get("net_clearance"), "min_racket_distance": o.get("min_racket_distance")}
    return f"serve {k}: {outcome_text(row, o.get('court'))}"


def saturations(tr: dict[str, np.ndarray], tau_max: np.ndarray) -> list[dict]:
    """Spans where the commanded torque sat at ±τ_max: joint (1-based), sign, start, duration."""
    t, tau = tr["t"], tr["tau_cmd"]
    out = []
    for j in range(tau.shape[1]):
        for sign in (1, -1):
            on = sign * tau[:, j] >= tau_max[j] - SAT_TOL
            if not on.any():
                continue
            edges = np.flatnonzero(np.diff(np.r_[0, on.astype(int), 0]))
            for a, b in zip(edges[::2], edges[1::2]):
                dt = float(tr["dt"])
                out.append({"joint": j + 1, "limit": float(sign * tau_max[j]), "t_start": float(t[a]),
                            "duration": float((b - a) * dt)})
    return sorted(out, key=lambda s: s["t_start"])


def _court_lines(court: dict, lo: np.ndarray, hi: np.ndarray) -> tuple[np.ndarray | None, np.ndarray | None]:
    """Court outline and net, clipped to the box [lo, hi] (3-D axes do not clip lines)."""
    L, W, nx, h = court["half_length"], court["half_width"], court["net_x"], court["net_height"]
    x0, x1 = max(nx - L, lo[0]), min(nx + L, hi[0])
    y0, y1 = max(-W, lo[1]), min(W, hi[1])
    outline = None
    if x0 < x1 and y0 < y1:
        outline = np.array([[x0, y0, 0], [x1, y0, 0], [x1, y1, 0], [x0, y1, 0], [x0, y0, 0]])
    net = None
    if lo[0] <= nx <= hi[0] and y0 < y1:
        net = np.array([[nx, y0, 0], [nx, y0, h], [nx, y1, h], [nx, y1, 0], [nx, y0, 0]])
    return outline, net


def _contact(tr: dict[str, np.ndarray]) -> int:
    """The index of the hit; without one, of the closest approach of shuttle and racket."""
    if int(tr["contact_index"]) >= 0:
        return int(tr["contact_index"])
    if bool(tr["has_scene"]):
        return int(np.argmin(np.linalg.norm(tr["racket_pos"] - tr["shuttle_pos"], axis=1)))
    return int(np.argmax(np.linalg.norm(tr["qd"], axis=1)))


def _links(robot: Any, q: np.ndarray) -> np.ndarray:
    pts = robot.frames(q)[:, :3, 3]
    c, _ = robot.racket_pose(q)
    return np.vstack([pts, c[None]])


def _flight(tr: dict[str, np.ndarray]) -> np.ndarray | None:
    """Shuttle positions while in flight (rows after it lies on the floor are dropped)."""
    if not bool(tr["has_scene"]):
        return None
    s = tr["shuttle_pos"]
    down = np.flatnonzero(s[:, 2] <= 1e-3)
    return s[: down[0] + 1] if down.size else s


def _arrows(ax: Any, path: np.ndarray, color: Any, n: int = 3) -> None:
    """Arrowheads along a 3-D path, pointing the way it goes."""
    if len(path) < 4:
        return
    span = np.linalg.norm(path[-1] - path[0]) or 1.0
    for f in np.linspace(0.2, 0.8, n):
        i = int(f * (len(path) - 2))
        d = path[i + 1] - path[i]
        nd = np.linalg.norm(d)
        if nd <= 0:
            continue
        d = d / nd * 0.08 * span
        ax.quiver(*path[i], *d, color=color, arrow_length_ratio=0.6, lw=1.2)


def _limits(points: np.ndarray, court: dict, margin: float = 0.3, min_span: float = 2.5) -> tuple[np.ndarray, np.ndarray]:
    """The box around the points, no side shorter than min_span (m), on the floor."""
    lo, hi = points.min(axis=0) - margin, points.max(axis=0) + margin
    lo[2], hi[2] = 0.0, max(hi[2], court["net_height"] + 0.2)
    short = np.maximum(min_span - (hi - lo), 0.0) / 2
    lo[:2], hi[:2] = lo[:2] - short[:2], hi[:2] + short[:2]
    return lo, hi


def _scene(ax: Any, court: dict, ps: Any, lo: np.ndarray, hi: np.ndarray) -> None:
    """Court lines and net inside the box [lo, hi], and the box itself as the axes' limits."""
    outline, net = _court_lines(court, lo, hi)
    if outline is not None:
        ax.plot(outline[:, 0], outline[:, 1], outline[:, 2], color="0.55", lw=0.9, label="court lines")
    if net is not None:
        ax.plot(net[:, 0], net[:, 1], net[:, 2], color=ps.PALETTE[2], lw=1.6, ls=(0, (4, 2)), label="net")
        from mpl_toolkits.mplot3d.art3d import Poly3DCollection

        ax.add_collection3d(Poly3DCollection([net[:4]], facecolor=ps.PALETTE[2], alpha=0.12, edgecolor="none"))
    ax.set_xlim(lo[0], hi[0])
    ax.set_ylim(lo[1], hi[1])
    ax.set_zlim(lo[2], hi[2])
    from matplotlib.ticker import MaxNLocator

    for axis in (ax.xaxis, ax.yaxis, ax.zaxis):
        axis.set_major_locator(MaxNLocator(5))
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_zlabel("z [m]")


def _rim(center: np.ndarray, normal: np.ndarray, radius: float, n: int = 48) -> np.ndarray:
    """The face's rim: the circle of `radius` around `center` perpendicular to `normal`."""
    a = np.cross(normal, [0.0, 0.0, 1.0] if abs(normal[2]) < 0.9 else [1.0, 0.0, 0.0])
    a /= np.linalg.norm(a)
    b = np.cross(normal, a)
    w = np.linspace(0.0, 2 * np.pi, n)
    return center + radius * (np.cos(w)[:, None] * a + np.sin(w)[:, None] * b)


def _miss_3d(ax: Any, o: dict, ps: Any) -> None:
    """A miss (its `miss`, learner.wam.play.miss): the face's rim at the closest approach,
    the segment from the face to the shuttle, the point of the shuttle's path the face
    swept, and why, as a label."""
    m = o["miss"]
    c, n = np.asarray(m["face_center"]), np.asarray(m["face_normal"])
    rim = _rim(c, n, float(m["radius"]))
    ax.plot(rim[:, 0], rim[:, 1], rim[:, 2], color=ps.PALETTE[0], lw=1.2, label=f"face at t = {m['t']:.3f} s")
    a, b = np.asarray(m["face_point"]), np.asarray(m["shuttle_point"])
    d = o.get("min_racket_distance")  # the simulator's measure, as the serve's line prints it
    d = float(m["distance"]) if d is None else float(d)
    ax.plot(*np.c_[a, b], color=ps.PALETTE[3], lw=2.5, label=f"closest approach {100 * d:.1f} cm")
    ax.scatter(*b, color=ps.PALETTE[3], s=18)
    if m.get("path_point") is not None:
        q = np.asarray(m["path_point"])
        ax.scatter(*q, color=ps.PALETTE[3], marker="x", s=30, label="path point the face swept nearest its centre")
    ax.text(b[0], b[1], b[2] + 0.3, _wrap(f"missed: {m['text']}", 34), color=ps.PALETTE[3], fontsize=7.5, ha="center")


def _strike_3d(out: Path, serves: Sequence[tuple[dict, dict]], robot: Any, court: dict, label: str, ps: Any) -> str:
    o0, tr = serves[0]
    k = _contact(tr)
    if int(tr["contact_index"]) < 0 and o0.get("miss"):  # the arm where the face came nearest
        k = int(np.argmin(np.abs(tr["t"] - float(o0["miss"]["t"]))))
    fig = ps.figure(width=10.0, height=6.0)[0]
    fig.clf()
    ax = fig.add_axes((0.0, 0.06, 0.62, 0.9), projection="3d")
    arm = _links(robot, tr["q"][k])
    racket = tr["racket_pos"] if bool(tr["has_scene"]) else np.array([robot.racket_pose(q)[0] for q in tr["q"]])
    ax.plot(arm[:, 0], arm[:, 1], arm[:, 2], "o-", color="black", lw=3.0, ms=4, label=f"arm at t = {tr['t'][k]:.3f} s")
    ax.plot(racket[:, 0], racket[:, 1], racket[:, 2], color=ps.PALETTE[0], lw=1.5, label="racket path")
    pts = [arm, racket]
    sh = _flight(tr)
    c_in, c_out = ps.PALETTE[4], ps.PALETTE[1]
    if sh is not None:
        kk = min(k, len(sh) - 1)
        inc, outg = sh[: kk + 1], sh[kk:]
        ax.plot(inc[:, 0], inc[:, 1], inc[:, 2], color=c_in, lw=1.4, ls="--", label="shuttle, incoming")
        _arrows(ax, inc, c_in)
        if int(tr["contact_index"]) >= 0 and len(outg) > 1:
            ax.plot(outg[:, 0], outg[:, 1], outg[:, 2], color=c_out, lw=1.8, label="shuttle, after the hit")
            _arrows(ax, outg, c_out)
        elif len(outg) > 1:
            ax.plot(outg[:, 0], outg[:, 1], outg[:, 2], color=c_in, lw=1.0, ls=":", label="shuttle, missed")
        pts.append(sh)
        if int(tr["contact_index"]) < 0 and o0.get("miss"):  # a miss: the face then, the gap and why
            _miss_3d(ax, o0, ps)
        elif int(tr["contact_index"]) < 0:  # no classification (an older play.json): the closest approach
            a, b = tr["racket_pos"][kk], tr["shuttle_pos"][kk]
            d = o0.get("min_racket_distance")
            d = float(np.linalg.norm(a - b)) if d is None else float(d)
            ax.plot(*np.c_[a, b], color=ps.PALETTE[3], lw=2.0, label=f"closest approach {100 * d:.1f} cm")
            ax.scatter(*a, color=ps.PALETTE[3], s=18)
            ax.text(a[0], a[1], a[2] + 0.25, f"{100 * d:.1f} cm", color=ps.PALETTE[3], fontsize=8, ha="center")
    for i, (o, t) in enumerate(serves[1:], 1):
        s = _flight(t)
        if s is not None:
            ax.plot(s[:, 0], s[:, 1], s[:, 2], color="0.45", lw=0.6, alpha=0.7,
                    label="shuttle, other serves" if i == 1 else None)
            pts.append(s)
    for i, (o, _t) in enumerate(serves):
        if o.get("status", 0) == 0 and o.get("hit") and o.get("landing_x") is not None:
            x, y = float(o["landing_x"]), float(o["landing_y"])
            ax.scatter([x], [y], [0.0], color=ps.PALETTE[2] if o.get("returned") else ps.PALETTE[1],
                       marker="o" if o.get("returned") else "X", s=40, depthshade=False,
                       label=("landing, returned" if o.get("returned") else "landing, not returned")
                       if i == min(j for j, (oo, _) in enumerate(serves) if bool(oo.get("returned")) == bool(o.get("returned"))
                                   and oo.get("hit")) else None)
            ax.text(x, y, 0.15, str(i), fontsize=8, ha="center")
            pts.append(np.array([[x, y, 0.0]]))
    lo, hi = _limits(np.vstack(pts), court)
    _scene(ax, court, ps, lo, hi)
    ax.set_box_aspect((hi - lo) / max(hi - lo))
    ax.view_init(elev=20, azim=-62)
    handles, labels = ax.get_legend_handles_labels()
    fig.legend(handles, labels, loc="upper left", bbox_to_anchor=(0.63, 0.97), fontsize=8, frameon=False)
    lines = [serve_text(i, dict(o, court=court)) for i, (o, _) in enumerate(serves)]
    shown = lines[:12] + ([f"… {len(lines) - 12} more in play.json"] if len(lines) > 12 else [])
    fig.text(0.64, 0.40, "\n".join(_wrap(s, 52) for s in shown), fontsize=7.5, va="top", family="monospace")
    returned = sum(bool(o.get("returned")) for o, _ in serves)
    fig.text(0.01, 0.01, f"{label}: {returned} of {len(serves)} serves returned; serve 0 drawn in full "
             f"({len(tr['t'])} trace samples at dt = {float(tr['dt']) * 1e3:g} ms)", fontsize=8, color="0.25")
    return ps.save(fig, out / "strike_3d", tight=False)["png"]


def _wrap(s: str, width: int) -> str:
    import textwrap

    return "\n".join(textwrap.wrap(s, width, subsequent_indent="  "))


def _animation(out: Path, o0: dict, tr: dict, robot: Any, court: dict, label: str, ps: Any) -> str:
    import matplotlib.animation as animation
    import matplotlib.pyplot as plt

    fig = ps.figure(width=7.2, height=4.4)[0]
    fig.clf()
    ax = fig.add_axes((-0.05, 0.0, 0.80, 0.90), projection="3d")
    racket = tr["racket_pos"] if bool(tr["has_scene"]) else np.array([robot.racket_pose(q)[0] for q in tr["q"]])
    sh = tr["shuttle_pos"] if bool(tr["has_scene"]) else None
    arms = np.vstack([_links(robot, tr["q"][i]) for i in range(0, len(tr["q"]), max(1, len(tr["q"]) // 20))])
    lo, hi = _limits(np.vstack([racket, arms] + ([_flight(tr)] if sh is not None else [])), court)
    _scene(ax, court, ps, lo, hi)
    ax.set_box_aspect((hi - lo) / max(hi - lo), zoom=1.25)
    ax.view_init(elev=18, azim=-65)
    arm_line, = ax.plot([], [], [], "o-", color="black", lw=2.5, ms=3, label="arm")
    rk_line, = ax.plot([], [], [], color=ps.PALETTE[0], lw=1.2, label="racket path")
    sh_line, = ax.plot([], [], [], color=ps.PALETTE[1], lw=1.0, label="shuttle path")
    sh_dot, = ax.plot([], [], [], "o", color=ps.PALETTE[1], ms=4)
    fig.legend(loc="center left", bbox_to_anchor=(0.83, 0.5), fontsize=7, frameon=False)
    n = len(tr["t"])
    frames = np.unique(np.linspace(0, n - 1, min(n, GIF_FRAMES)).astype(int))
    duration = float(tr["t"][-1] - tr["t"][0]) or float(tr["dt"])
    speed = duration / (len(frames) / GIF_FPS)
    verdict = serve_text(0, dict(o0, court=court)).split(": ", 1)[1]
    head = fig.text(0.01, 0.98, "", fontsize=8, va="top")
    fig.text(0.99, 0.98, f"playback {speed:.2g}× real time", fontsize=8, va="top", ha="right", color="0.3")

    def draw(k: int) -> tuple:
        a = _links(robot, tr["q"][k])
        arm_line.set_data_3d(a[:, 0], a[:, 1], a[:, 2])
        rk_line.set_data_3d(racket[: k + 1, 0], racket[: k + 1, 1], racket[: k + 1, 2])
        if sh is not None:
            sh_line.set_data_3d(sh[: k + 1, 0], sh[: k + 1, 1], sh[: k + 1, 2])
            sh_dot.set_data_3d(sh[k: k + 1, 0], sh[k: k + 1, 1], sh[k: k + 1, 2])
        head.set_text(f"{_wrap(label, 60)}\n{_wrap(verdict, 70)}\nt = {tr['t'][k]:.3f} s")
        return arm_line, rk_line, sh_line, sh_dot, head

    anim = animation.FuncAnimation(fig, draw, frames=list(frames) + [frames[-1]] * (GIF_FPS // 2), blit=False)
    gif = out / "strike.gif"
    anim.save(gif, writer=animation.PillowWriter(fps=GIF_FPS), dpi=80)
    plt.close(fig)
    return str(gif)


def _tracking(out: Path, tr: dict, tau_max: np.ndarray, label: str, ps: Any) -> tuple[str, list[dict]]:
    fig, axes = ps.figure(7, 2, width=9.0, height=12.0, sharex=True)
    t = tr["t"]
    k = _contact(tr)
    sats = saturations(tr, tau_max)
    c_des, c_meas, c_cmd, c_lim = ps.PALETTE[0], ps.PALETTE[1], ps.PALETTE[2], ps.PALETTE[3]
    for j in range(7):
        a, b = axes[j, 0], axes[j, 1]
        a.plot(t, tr["q_des"][:, j], color=c_des, lw=1.4, label="desired q_des")
        a.plot(t, tr["q"][:, j], color=c_meas, lw=1.0, ls="--", label="measured q")
        a.set_ylabel(f"q{j + 1} [rad]")
        b.plot(t, tr["tau_cmd"][:, j], color=c_cmd, lw=1.3, label="commanded τ")
        b.plot(t, tr["tau_meas"][:, j], color=c_meas, lw=0.9, ls="--", label="measured τ")
        for sgn in (1, -1):
            b.axhline(sgn * tau_max[j], color=c_lim, lw=0.9, ls=(0, (1, 1.5)), label="±τ_max" if sgn > 0 else None)
        for s in sats:
            if s["joint"] == j + 1:
                b.axvspan(s["t_start"], s["t_start"] + s["duration"], color=c_lim, alpha=0.15, lw=0,
                          label="at the limit" if s is next(x for x in sats if x["joint"] == j + 1) else None)
        b.set_ylabel(f"τ{j + 1} [N·m]")
        for x in (a, b):
            x.axvline(t[k], color="0.5", lw=0.7, ls=":")
    axes[-1, 0].set_xlabel("time since the rollout start [s]")
    axes[-1, 1].set_xlabel("time since the rollout start [s]")
    handles, labels = [], []
    for ax in (axes[0, 0], *axes[:, 1]):
        for h, lab in zip(*ax.get_legend_handles_labels()):
            if lab not in labels:
                handles.append(h)
                labels.append(lab)
    handles.append(axes[0, 0].axvline(np.nan, color="0.5", lw=0.7, ls=":"))
    labels.append("the hit" if int(tr["contact_index"]) >= 0 else "closest approach (no hit)")
    fig.legend(handles, labels, loc="lower center", bbox_to_anchor=(0.5, 1.0), ncol=4, fontsize=8, frameon=False)
    err = float(np.max(np.abs(tr["q_des"] - tr["q"])))
    if sats:
        sat = "; ".join(f"τ{s['joint']} at {s['limit']:+g} N·m for {1e3 * s['duration']:.0f} ms from t = "
                        f"{s['t_start']:.3f} s" for s in sats[:4]) + (" …" if len(sats) > 4 else "")
    else:
        sat = "no torque at its limit"
    path = ps.save(fig, out / "tracking", caption_text=f"{label}: serve 0 at the full control rate; "
                   f"max |q_des − q| = {err:.4f} rad\nsaturation: {sat}")["png"]
    return path, sats


def render(out: Path, serves: Sequence[tuple[dict, dict]], robot: Any, court: dict, label: str,
           tau_max: np.ndarray) -> tuple[dict[str, str], list[dict]]:
    """The figures of the serves ((outcome, trace arrays) each; serve 0 in full); returns
    (name -> path, torque saturation spans of serve 0)."""
    from learner import plot_style as ps

    out.mkdir(parents=True, exist_ok=True)
    paths = {"strike_3d": _strike_3d(out, serves, robot, court, label, ps)}
    paths["animation"] = _animation(out, serves[0][0], serves[0][1], robot, court, label, ps)
    paths["tracking"], sats = _tracking(out, serves[0][1], np.asarray(tau_max, float), label, ps)
    return paths, sats


def load_traces(npz: Path, count: int) -> list[dict[str, np.ndarray]]:
    """The per-serve arrays of a trace.npz as `learner play` wrote it."""
    with np.load(npz) as z:
        data = {k: z[k] for k in z.files}
    out = []
    for k in range(count):
        pre = "" if k == 0 else f"serve{k}_"
        out.append({name[len(pre):]: v for name, v in data.items()
                    if (name.startswith(pre) and (k > 0 or not name.startswith("serve")))})
    return out


def tau_max_of(robot_toml: Path) -> np.ndarray:
    return np.asarray(tomllib.loads(Path(robot_toml).read_text())["limits"]["torque_max"], float)


def render_dir(play_dir: Path, run_dir: Path) -> dict[str, str]:
    """Draw the figures of a `learner play` folder again from its trace.npz and play.json."""
    from learner.wam.strike.task_config import load_task

    doc = json.loads((play_dir / "play.json").read_text())
    traces = load_traces(play_dir / "trace.npz", len(doc["serves"]))
    cfg = run_dir / "config"
    task = load_task(cfg / "task.toml", cfg / "robot.toml", cfg / "tool.toml")
    for o, tr in zip(doc["serves"], traces):  # a play.json from before the why of a miss
        if "miss" not in o:
            from learner.wam.play.miss import classify_miss
            from learner.wam.play.show import cause

            o["miss"] = classify_miss(tr, task.robot.racket.head_radius) if cause(o) == "no_hit" else None
    paths, _ = render(play_dir, list(zip(doc["serves"], traces)), task.robot, task.court,
                      doc["strike"]["description"], tau_max_of(cfg / "robot.toml"))
    return paths
