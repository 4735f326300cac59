"""External rollout observers: who judges a strike on the real arm (docs/deploy.md, "Observer contract").

On the CAN backend rt_ctrl has no observer of its own (no CAP_OUTCOME): it publishes
REJECTED, FAULT and ABORTED results, never OK ones. An external observer publishes the
OK result of each strike the controller played to its end:

- **what**: one `rollout_result_t` on `WAM_RESULT` with STATUS_OK and the outcome (hit,
  cleared_net, landed_in, returned, landing_x/y, net_clearance, min_racket_distance,
  reward per the task's [reward] table), or STATUS_ABORTED with a reason when it could
  not judge (the pool then sends the sample again);
- **matched by** the ids of the sample it judged, copied from the `policy_sample_t` the
  observer heard on `WAM_SAMPLE_<id>`: session, iteration, sample_index, sample_id,
  attempt, token, and `controller_id` = the controller's id. The learner accepts only a
  result naming the controller and the attempt it sent the sample with and echoing that
  send's token (which only the sample carries: an observer must hear the sample);
- **authenticated** with the lab key when the run uses one (`--lab-key FILE`, else
  $WAM_LAB_KEY; lcmtypes/auth.py): the observer then hears only sealed samples
  and heartbeats and seals its results;
- **when**: once per strike that started (the controller's heartbeat on `WAM_STATUS`
  showed the sample in PLAYBACK), as soon as the outcome is known: this operator
  observer asks when the sample is no longer running (the strike ended), the simulated
  one publishes when its shuttle landed. A controller that reports FAULT meanwhile
  publishes the FAULT result itself: the observer publishes nothing for that sample.
  One result per (sample, attempt).

Two observers keep this contract: `learner observe --operator` (`OperatorObserver`: a
person at the terminal answers after each strike) and the simulated one of the
hardware-in-loop tests (`can_mock.outcome.OutcomeStandIn`, which flies the shuttle in
can_mock's plant). A vision system would be a third.
"""

from __future__ import annotations

import argparse
import math
import os
import select
import sys
import time
from collections import OrderedDict
from dataclasses import dataclass
from pathlib import Path
from typing import Callable, TextIO

from learner.files import read_toml
from wamlcm.auth import LabKeyError, MsgAuth
from wamlcm.checks import CONTROLLER_ID_RULE, is_controller_id

__all__ = ["Verdict", "operator_reward", "StrikeWatcher", "OperatorObserver", "LineReader", "ask_line", "add_parser"]

PLAYBACK, FAULT = 3, 4
SAMPLES_KEPT = 1024


@dataclass
class Verdict:
    """What the operator saw: hit, returned, and the landing point if they know it (m, court frame)."""

    hit: bool
    returned: bool
    landing: tuple[float, float] | None = None


def _shortfall(x: float, y: float, court: dict) -> float:
    """Floor-plane distance from (x, y) to the opponent's half (0 inside)."""
    nx, L, W = court["net_x"], court["half_length"], court["half_width"]
    dx = max(nx - x, 0.0, x - (nx + L))
    dy = max(abs(y) - W, 0.0)
    return math.hypot(dx, dy)


def operator_reward(task: dict, v: Verdict) -> float:
    """The task's [reward] (docs/tasks.md) from what a person can tell. A miss scores
    −2P (the racket distance d is not observed: d/s is taken as P), below every hit."""
    r, court = task["reward"], task["court"]
    P = float(r.get("miss_penalty", 1.0))
    if r.get("kind", "return") == "distance":
        if not v.hit:
            return -abs(float(r["x_des"]) - court["net_x"]) - 2.0 * P
        return -abs(float(r["x_des"]) - v.landing[0]) if v.landing else -P
    if v.returned:
        return 1.0
    if v.hit:
        return -min(P, _shortfall(*v.landing, court)) if v.landing else -P
    return -2.0 * P


class StrikeWatcher:
    """Follows one controller's samples and heartbeats; `on_done(sample)` once per strike
    that ended without a fault (the contract's "when")."""

    def __init__(self, lc: object, controller_id: str, on_done: Callable[[object, float], None],
                 auth: MsgAuth | None = None) -> None:
        import wamlcm
        from wamlcm import channels

        from wamlcm.checks import BadMessage, decode_sample, decode_status

        self.w, self.cid, self.on_done = wamlcm, controller_id, on_done
        self._decode_sample, self._decode_status, self._bad = decode_sample, decode_status, BadMessage
        self.samples: "OrderedDict[tuple[int, int], object]" = OrderedDict()  # (sample_id, attempt) -> sample
        self.latest: dict[int, int] = {}  # sample_id -> latest attempt heard
        self.running: int | None = None
        self.started = 0.0
        self.done: set[tuple[int, int]] = set()
        self.dropped = 0
        self.auth = auth or MsgAuth()
        self.auth.subscribe(lc, channels.SAMPLE_PREFIX + controller_id, self._on_sample)
        self.auth.subscribe(lc, channels.STATUS, self._on_status)

    def _on_sample(self, _ch: str, data: bytes) -> None:
        try:
            m = self._decode_sample(data)  # layout (wamlcm.wire), then the fields
        except self._bad:
            self.dropped += 1
            return
        key = (int(m.sample_id), int(m.attempt))
        self.samples[key] = m
        self.samples.move_to_end(key)
        self.latest[key[0]] = max(key[1], self.latest.get(key[0], -1))
        while len(self.samples) > SAMPLES_KEPT:
            self.samples.popitem(last=False)

    def _on_status(self, _ch: str, data: bytes) -> None:
        try:
            st = self._decode_status(data)
        except self._bad:
            self.dropped += 1
            return
        if st.controller_id != self.cid:
            return
        if st.mode == FAULT:
            self.running = None  # the controller reports the fault itself
            return
        cur = int(st.current_sample_id)
        if self.running is not None and cur != self.running:
            sid, self.running = self.running, None  # ended (the next one may be running already)
            att = self.latest.get(sid)
            sample = self.samples.get((sid, att)) if att is not None else None
            if sample is not None and (sid, att) not in self.done:
                self.done.add((sid, att))
                self.on_done(sample, time.monotonic() - self.started)
        if st.mode == PLAYBACK and cur >= 0 and cur != self.running:
            self.running, self.started = cur, time.monotonic()


class LineReader:
    """Lines from a file descriptor with a timeout. Reads the descriptor itself (no
    buffered text layer that would hold lines select() cannot see), so answers typed
    ahead or piped in from a script are used one per question."""

    def __init__(self, inp: TextIO | int) -> None:
        self.fd = inp if isinstance(inp, int) else inp.fileno()
        self.buf = b""
        self.eof = False

    def readline(self, timeout: float) -> str | None:
        end = time.monotonic() + max(0.0, timeout)
        while b"\n" not in self.buf and not self.eof:
            left = end - time.monotonic()
            if left <= 0 or not select.select([self.fd], [], [], left)[0]:
                return None
            chunk = os.read(self.fd, 4096)
            if not chunk:
                self.eof = True
            self.buf += chunk
        if b"\n" in self.buf:
            line, self.buf = self.buf.split(b"\n", 1)
        elif self.buf:
            line, self.buf = self.buf, b""
        else:
            return None
        return line.decode(errors="replace").strip()


def ask_line(prompt: str, timeout: float, inp: LineReader, out: TextIO) -> str | None:
    """One answer within timeout s (None: no answer, or the input has ended)."""
    out.write(prompt)
    out.flush()
    line = inp.readline(timeout)
    if line is None:
        out.write("\n")
    return line


class OperatorObserver:
    """`learner observe --operator`: after each strike, asks at the terminal and publishes
    the result (module doc). No answer within `timeout` s: STATUS_ABORTED, so the learner
    sends the sample again."""

    def __init__(self, controller_id: str, task_path: Path, *, timeout: float = 60.0, lcm_url: str | None = None,
                 inp: TextIO | int = sys.stdin, out: TextIO = sys.stdout, auth: MsgAuth | None = None) -> None:
        import lcm

        self.task = read_toml(task_path, "task config")[0]  # bounded, regular files only (learner.files)
        self.cid, self.timeout, self.inp, self.out = controller_id, timeout, LineReader(inp), out
        self.lc = lcm.LCM(lcm_url) if lcm_url else lcm.LCM()
        self.queue: list[tuple[object, float]] = []
        self.auth = auth or MsgAuth()
        self.watcher = StrikeWatcher(self.lc, controller_id, lambda s, dur: self.queue.append((s, dur)), self.auth)
        self.published: list[tuple[int, int, int]] = []  # (sample_id, attempt, status)

    def _yes_no(self, prompt: str) -> bool | None:
        while True:
            a = ask_line(prompt, self.timeout, self.inp, self.out)
            if a is None:
                return None
            if a.lower() in ("y", "yes", "1"):
                return True
            if a.lower() in ("n", "no", "0"):
                return False
            self.out.write("  answer y or n\n")

    def _landing(self) -> tuple[float, float] | None | bool:
        while True:
            a = ask_line("  landing point x,y in m (court frame; empty: not seen): ", self.timeout, self.inp, self.out)
            if a is None:
                return False
            if a == "":
                return None
            try:
                x, y = (float(v) for v in a.replace(" ", "").split(","))
                if math.isfinite(x) and math.isfinite(y) and abs(x) < 100 and abs(y) < 100:
                    return (x, y)
            except ValueError:
                pass
            self.out.write("  two numbers x,y in m, e.g. 3.2,-0.5\n")

    def judge(self, sample: object) -> Verdict | None:
        self.out.write(f"strike of sample {sample.sample_id} (iteration {sample.iteration}, attempt {sample.attempt}) "
                       "ended.\n")
        ret = self._yes_no("  returned (over the net, in the opponent's court)? [y/n] ")
        if ret is None:
            return None
        hit = True if ret else self._yes_no("  did the racket hit the shuttle? [y/n] ")
        if hit is None:
            return None
        land = self._landing() if hit else None
        if land is False:
            return None
        return Verdict(bool(hit), bool(ret), land if isinstance(land, tuple) else None)

    def publish(self, sample: object, v: Verdict | None, duration: float) -> None:
        w = self.watcher.w
        R = w.rollout_result_t
        m = R()
        m.utime = int(time.time() * 1e6)
        m.session, m.iteration, m.sample_index = sample.session, sample.iteration, sample.sample_index
        m.sample_id, m.attempt, m.controller_id = sample.sample_id, sample.attempt, self.cid
        m.token = list(sample.token)  # the proof that this answers the sample as sent
        court = self.task["court"]
        if v is None:
            m.status, m.reason = R.STATUS_ABORTED, f"operator observer: no answer within {self.timeout:g} s"
        else:
            m.status, m.reason = R.STATUS_OK, ""
            m.hit, m.returned = v.hit, v.returned
            m.cleared_net = m.landed_in = v.returned
            if v.landing is not None:
                m.landing_x, m.landing_y = v.landing
                m.landed_in = _shortfall(*v.landing, court) == 0.0
                m.cleared_net = m.landed_in or v.landing[0] > court["net_x"]
            m.net_clearance = 0.0
            m.min_racket_distance = 0.0 if v.hit else math.inf
            m.reward = operator_reward(self.task, v)
        m.sim_time = duration
        m.wall_time = duration
        from wamlcm import channels

        self.auth.publish(self.lc, channels.RESULT, m.encode())
        self.published.append((int(m.sample_id), int(m.attempt), int(m.status)))
        word = "no answer: sent back to the learner to repeat" if v is None else f"reward {m.reward:+.3f}"
        self.out.write(f"  result of sample {m.sample_id} published ({word})\n")
        self.out.flush()

    def step(self, timeout_s: float = 0.1) -> None:
        fd = self.lc.fileno()
        if select.select([fd], [], [], timeout_s)[0]:
            self.lc.handle()
        while self.queue:
            sample, dur = self.queue.pop(0)
            self.publish(sample, self.judge(sample), dur)

    def run(self, stop: Callable[[], bool] = lambda: False) -> None:
        while not stop():
            self.step()


def run(args: argparse.Namespace) -> int:
    if not args.operator:
        print("learner observe: choose an observer: --operator (the only one here; the simulated one is can_mock's)",
              file=sys.stderr)
        return 2
    if not is_controller_id(args.id):
        print(f"learner observe: --id {args.id!r}: must be {CONTROLLER_ID_RULE}",
              file=sys.stderr)
        return 2
    if not (0 < args.timeout <= 3600):
        print(f"learner observe: --timeout {args.timeout}: must be in (0, 3600] s", file=sys.stderr)
        return 2
    from wampaths import config_file

    task = Path(args.task) if args.task is not None else config_file("tasks/wam_badminton.toml")
    from learner.wam.config.task_file import check_task_file
    from learner.wam.config.usage import UsageError

    try:  # the run's task file, checked as `learner train` checks it, before anything listens
        check_task_file(task)
    except UsageError as exc:
        print(f"learner observe: --task: {exc}", file=sys.stderr)
        return 2
    from learner.wam.config.lcm_url import check_lcm_url

    try:  # the URL's form first: LCM prints a line of its own for one it cannot parse
        check_lcm_url(args.lcm_url)
    except UsageError as exc:
        print(f"learner observe: {exc}", file=sys.stderr)
        return 2
    try:
        auth = MsgAuth.from_file(getattr(args, "lab_key", None))
        obs = OperatorObserver(args.id, task, timeout=args.timeout, lcm_url=args.lcm_url, auth=auth)
    except (OSError, RuntimeError, KeyError, ValueError, LabKeyError) as exc:
        print(f"learner observe: {exc}", file=sys.stderr)
        return 2
    print(f"observing controller {args.id}: after each strike, answer the questions "
          f"(no answer in {args.timeout:g} s: the strike is repeated); Ctrl-C to stop", flush=True)
    try:
        obs.run()
    except KeyboardInterrupt:
        print(f"\nlearner observe: stopped after {len(obs.published)} results", file=sys.stderr)
        return 130
    return 0


def add_parser(subparsers: argparse._SubParsersAction) -> argparse.ArgumentParser:
    p = subparsers.add_parser("observe", help="judge strikes on the real arm (the external observer of the CAN backend)",
                              description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--operator", action="store_true", help="a person at this terminal answers after each strike")
    p.add_argument("--id", default="wam0", help="controller id (rt_ctrl --id; default wam0)")
    p.add_argument("--task", help="task config of the run, for the reward (default: the packaged one)")
    p.add_argument("--timeout", type=float, default=60.0, help="seconds to answer (default 60)")
    p.add_argument("--lcm-url", dest="lcm_url", help="LCM provider (default: $LCM_DEFAULT_URL or LCM's default)")
    p.add_argument("--lab-key", dest="lab_key", metavar="FILE",
                   help="the run's lab key: hear only authenticated messages, seal the results (default $WAM_LAB_KEY)")
    p.set_defaults(func=run)
    return p
