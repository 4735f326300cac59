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
- `play.json`: the strike, the serves and their outcomes, and for a serve the racket
  missed, why (`miss`: early or late, over, under or wide, by how much;
  learner.wam.play.miss);
- `strike_3d.png/.pdf`: serve 0's arm at the hit (from the kinematics), racket path and
  shuttle flight (incoming dashed, after the hit solid, with arrows), the other serves'
  flights, every landing point numbered by serve, for a miss of serve 0 the face's rim at
  the closest approach, the segment from the face to the shuttle and why it missed, and
  one line per serve with its outcome;
- `strike.gif`: serve 0 as an animation, with its outcome and playback speed;
- `tracking.png/.pdf`: desired vs measured joint angles, commanded and measured torque
  with the ±τ_max lines (learner.wam.play.play_figures draws all three).

It prints one line per serve: returned or not, where it landed, for a miss why (e.g.
`serve 3: missed, late by 12 ms, shuttle 3.1 cm above the face edge; closest approach
3.2 cm`), and the spans where a joint torque sat at its limit (the controller's
`safety_events`).

With --view it then serves the strike in the browser until Ctrl-C (learner/wam/play/view.py).

Run inside scripts/netns_run.sh (LCM multicast on loopback).
"""

from __future__ import annotations

import argparse
import io
import os
import sqlite3
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

from learner.files import FileError, check_out_dir, make_out_dir, write_atomic, write_json
from learner.wam.play.miss import classify_miss
from learner.wam.play.play_figures import render, saturations, serve_text, tau_max_of
from learner.wam.play.show import cause
from learner.wam.play.strike_file import ExportError, StrikeChoice, check_choice, open_run, strike_document, strike_from_doc
from learner.wam.store.store import store_file

__all__ = ["ARRAYS", "play", "record_traces", "add_parser"]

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


class TraceInbox:
    """The WAM_TRACE_<id> handler: keeps the first trace of each serve this session
    asked for (`serve_of`: sample id -> serve). Every packet is decoded checked
    (wamlcm.checks: the layout, then the fields); a bad one is noted in `problems`
    (the first 100), never raised out of lc.handle()."""

    def __init__(self, session: str, serve_of: dict[int, int], traces: dict[int, dict[str, np.ndarray]],
                 problems: list[str]) -> None:
        self.session, self.serve_of, self.traces, self.problems = session, serve_of, traces, problems
        self.dropped = 0

    def on_trace(self, channel: str, data: bytes) -> None:
        from wamlcm.checks import BadMessage, decode_trace

        try:
            msg = decode_trace(data)
            k = self.serve_of.get(int(msg.sample_id))
            if msg.session == self.session and k is not None and k not in self.traces:
                self.traces[k] = _trace_arrays(msg)
        except (BadMessage, ValueError) as exc:
            self.dropped += 1
            if len(self.problems) < 100:  # a flood is not kept line by line
                self.problems.append(f"{len(data)} bytes on {channel}: {exc}"[:200])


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
    from wamlcm import channels

    from learner.wam.pool.workers import Job, PoolError, WorkerPool, WorkerSpec
    from learner.wam.config.config_hash import config_hash_files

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

        inbox = TraceInbox(pool.session, serve_of, traces, problems)
        pool.auth.subscribe(pool.lc, channels.TRACE_PREFIX + wid, inbox.on_trace)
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


# ---- command ---------------------------------------------------------------------------------


def play(run: Path, choice: StrikeChoice, out: Path, *, serves: int = 1, realtime: bool = False,
         rt_ctrl: Path | None = None, lcm_url: str | None = None) -> dict:
    """Record and render; returns what play.json holds."""
    from wampaths import rt_ctrl_binary
    from learner.wam.strike.task_config import load_task

    path = store_file(run)
    if path is None:
        raise ExportError(f"{run}: no run store (run.sqlite) there")
    run_dir = path.parent
    with open_run(str(run)) as store:  # verified: a corrupted store is one line (ExportError)
        doc = strike_document(store, choice, str(run))
        settings = store.get_meta("settings") or {}
    seeds = [int(doc["noise_seed"])]
    if serves > 1:
        from learner.wam.batch.seeds import serve_seed

        it = int(doc["source"].get("iteration", 0))
        seeds += [serve_seed(int(settings.get("seed", 0)), "eval_final", it, k) for k in range(1, serves)]
    make_out_dir(out)
    got = record_traces(run_dir, doc, seeds, rt_ctrl=Path(rt_ctrl or rt_ctrl_binary()), realtime=realtime,
                        lcm_url=lcm_url, log_dir=out / "workers")
    arrays: dict[str, np.ndarray] = {}
    for k, (_, tr) in enumerate(got):
        for name, v in tr.items():
            arrays[name if k == 0 else f"serve{k}_{name}"] = v
    buf = io.BytesIO()
    np.savez_compressed(buf, **arrays)
    write_atomic(out / "trace.npz", buf.getvalue())
    cfg = run_dir / "config"
    task = load_task(cfg / "task.toml", cfg / "robot.toml", cfg / "tool.toml")
    label = doc["source"]["description"]
    outcomes = []
    for (msg, tr), seed in zip(got, seeds):
        outcomes.append({"noise_seed": seed, "status": int(msg.status), "reason": str(msg.reason), "hit": bool(msg.hit),
                         "cleared_net": bool(msg.cleared_net), "returned": bool(msg.returned),
                         "landing_x": float(msg.landing_x), "landing_y": float(msg.landing_y),
                         "net_clearance": float(msg.net_clearance), "min_racket_distance": float(msg.min_racket_distance),
                         "reward": float(msg.reward), "safety_events": int(msg.safety_events),
                         "samples": int(len(tr["t"])), "dt": float(tr["dt"])})
    radius = task.robot.racket.head_radius
    for o, (_, tr) in zip(outcomes, got):
        o["miss"] = classify_miss(tr, radius) if cause(o) == "no_hit" else None
    tau_max = tau_max_of(cfg / "robot.toml")
    figures, _ = render(out, [(o, tr) for o, (_, tr) in zip(outcomes, got)], task.robot, task.court, label, tau_max)
    for o, (_, tr) in zip(outcomes, got):
        o["torque_saturation"] = saturations(tr, tau_max)
    summary = {"run": str(run), "strike": doc["source"], "config_hash": doc["config_hash"], "stored_outcome":
               doc.get("outcome"), "court": task.court, "serves": outcomes,
               "files": {"trace": str(out / "trace.npz"), **figures}}
    write_json(out / "play.json", summary, default=str)
    return summary


def serve_line(k: int, o: dict, court: dict | None) -> str:
    """One serve's line: its outcome (learner.wam.play.show.outcome_text), noise seed, and what
    the controller counted as safety events (torque at ±τ_max, from the trace)."""
    line = f"{serve_text(k, dict(o, court=court))} (noise seed {o['noise_seed']})"
    sats = o.get("torque_saturation") or []
    if o.get("safety_events") or sats:
        spans = "; ".join(f"τ{x['joint']} at {x['limit']:+g} N·m for {1e3 * x['duration']:.0f} ms" for x in sats[:3])
        line += f"; safety events {o.get('safety_events', 0)}" + (f" (torque saturation: {spans}"
                                                                  + (" …" if len(sats) > 3 else "") + ")" if spans else "")
    return line


def run(args: argparse.Namespace) -> int:
    if args.serves < 1 or args.serves > 100:
        print(f"learner play: --serves {args.serves}: must be in 1..100", file=sys.stderr)
        return 2
    try:  # before any controller starts
        check_choice(args)
        check_out_dir(args.out)
        if args.rt_ctrl is not None and not (os.path.isfile(args.rt_ctrl) and os.access(args.rt_ctrl, os.X_OK)):
            raise ExportError(f"--rt-ctrl {args.rt_ctrl}: controller binary missing or not executable")
        from learner.wam.config.lcm_url import check_lcm_url
        from learner.wam.config.usage import UsageError

        try:
            check_lcm_url(args.lcm_url)
        except UsageError as exc:
            raise ExportError(str(exc)) from None
    except (ExportError, FileError) as exc:
        print(f"learner play: {exc}", file=sys.stderr)
        return 2
    if getattr(args, "view", False):
        from learner.wam.play.view import check_available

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
    except (FileError, sqlite3.Error) as exc:
        print(f"learner play: {exc}", file=sys.stderr)
        return 2
    except OSError as exc:
        print(f"learner play: --out {args.out}: cannot write: {exc.strerror or exc}", file=sys.stderr)
        return 2
    except RuntimeError as exc:
        print(f"learner play: {exc}", file=sys.stderr)
        return 1
    rate = sum(o["returned"] for o in s["serves"])
    print(f"{s['strike']['description']}: {rate} of {len(s['serves'])} serves returned; "
          f"{s['serves'][0]['samples']} trace samples at dt = {s['serves'][0]['dt'] * 1e3:g} ms")
    for k, o in enumerate(s["serves"]):
        print(serve_line(k, o, s["court"]))
    for name, p in s["files"].items():
        print(f"{name:12s} {p}")
    if getattr(args, "view", False):  # the browser view of the trace just recorded (learner/wam/play/view.py)
        from learner.wam.play.view import serve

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
