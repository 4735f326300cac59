"""`learner reactivate`: send one controller_command_t the way rt_ctrl accepts it.

A command (docs/rt_ctrl.md "Commands") is done only if it names the controller
(controller_id), its current run (instance) and its next command number (command_seq),
all three read from the controller's own heartbeat on WAM_STATUS, is fresh (utime within
COMMAND_MAX_AGE_US of the controller's clock) and, when the controller has a lab key,
is sealed with it. So this tool first waits for a heartbeat, then sends, then waits for
the heartbeat whose command_seq has moved on (accepted) or says it was not accepted.
"""

from __future__ import annotations

import argparse
import select
import sys
import time

from wamlcm.auth import LabKeyError, MsgAuth
from wamlcm.checks import CONTROLLER_ID_RULE, is_controller_id

__all__ = ["command_for", "send_command", "add_parser"]


def command_for(status: object, command: int, utime_us: int | None = None) -> object:
    """The controller_command_t for the controller whose heartbeat is `status`."""
    import wamlcm

    m = wamlcm.controller_command_t()
    m.utime = int(time.time() * 1e6) if utime_us is None else int(utime_us)
    m.controller_id = status.controller_id
    m.instance = status.instance
    m.seq = status.command_seq
    m.command = int(command)
    return m


def _wait_status(lc: object, auth: MsgAuth, controller_id: str, pred, timeout: float) -> object | None:
    from wamlcm import channels

    from wamlcm.checks import BadMessage, decode_status

    seen: list[object] = []

    def on_status(_ch: str, data: bytes) -> None:
        try:
            st = decode_status(data)
        except BadMessage:
            return
        if st.controller_id == controller_id and pred(st):
            seen.append(st)

    sub = auth.subscribe(lc, channels.STATUS, on_status)
    end = time.monotonic() + timeout
    try:
        while not seen and time.monotonic() < end:
            if select.select([lc.fileno()], [], [], max(0.0, min(0.1, end - time.monotonic())))[0]:
                lc.handle()
    finally:
        lc.unsubscribe(sub)
    return seen[-1] if seen else None


def send_command(lc: object, auth: MsgAuth, controller_id: str, command: int, timeout: float = 5.0) -> tuple[bool, str]:
    """(accepted, what happened): wait for a heartbeat, send, wait for command_seq to move."""
    from wamlcm import channels

    st = _wait_status(lc, auth, controller_id, lambda s: True, timeout)
    if st is None:
        key = " with this lab key" if auth.enabled else ""
        return False, f"no heartbeat from controller {controller_id!r}{key} within {timeout:g} s"
    m = command_for(st, command)
    auth.publish(lc, channels.COMMAND_PREFIX + controller_id, m.encode())
    done = _wait_status(lc, auth, controller_id, lambda s: s.instance == st.instance and s.command_seq > st.command_seq,
                        timeout)
    if done is None:
        return False, (f"controller {controller_id!r} did not accept command {m.seq} within {timeout:g} s "
                       "(its stderr says why: e.g. it cannot be re-activated, or another command came first)")
    return True, f"controller {controller_id!r} accepted command {m.seq}; mode now {done.mode}"


def run(args: argparse.Namespace) -> int:
    import lcm
    import wamlcm

    from learner.wam.config.lcm_url import check_lcm_url
    from learner.wam.config.usage import UsageError

    if not (0 < args.timeout <= 600):
        print(f"learner reactivate: --timeout {args.timeout}: must be in (0, 600] s", file=sys.stderr)
        return 2
    try:
        check_lcm_url(args.lcm_url)   # before LCM parses it (LCM prints a line of its own)
        auth = MsgAuth.from_file(args.lab_key)
        lc = lcm.LCM(args.lcm_url) if args.lcm_url else lcm.LCM()
    except (UsageError, LabKeyError, RuntimeError, OSError) as exc:
        print(f"learner reactivate: {exc}", file=sys.stderr)
        return 2
    ok, what = send_command(lc, auth, args.id, wamlcm.controller_command_t.COMMAND_REACTIVATE, args.timeout)
    print(f"learner reactivate: {what}", file=sys.stdout if ok else sys.stderr)
    return 0 if ok else 1


def _controller_id(v: str) -> str:
    if not is_controller_id(v):
        raise argparse.ArgumentTypeError(f"'{v}' must be {CONTROLLER_ID_RULE}")
    return v


def add_parser(subparsers: argparse._SubParsersAction) -> argparse.ArgumentParser:
    p = subparsers.add_parser("reactivate", help="clear a latched fault of a controller (COMMAND_REACTIVATE; CAN backend)",
                              description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--id", required=True, type=_controller_id, help="controller id (rt_ctrl --id)")
    p.add_argument("--lab-key", dest="lab_key", metavar="FILE",
                   help="the controller's lab key (default $WAM_LAB_KEY, else none)")
    p.add_argument("--timeout", type=float, default=5.0, help="seconds to wait for each heartbeat (default 5)")
    p.add_argument("--lcm-url", dest="lcm_url", help="LCM provider (default: $LCM_DEFAULT_URL or LCM's default)")
    p.set_defaults(func=run)
    return p
