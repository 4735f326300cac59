"""The process that holds one trial's run: `python -m learner.sweep.guard -- ARGV...`.

A trial's run (`learner train`, or a toy trial) starts processes of its own: controllers, an
lcm-logger. The guard makes sure none of them outlives the trial, whatever ends it:

* it asks the kernel for SIGTERM when the process that started it dies (PR_SET_PDEATHSIG; a
  Ray worker killed with its node, or a sweep killed with -9), and it is a child subreaper
  (PR_SET_CHILD_SUBREAPER), so every process of the run that loses its parent becomes its
  child instead of init's;
* it starts the run in a process group of its own and forwards SIGTERM/SIGINT to it (the run
  stores what it has and exits); a run still there `GRACE_S` later is killed;
* the run, too, gets SIGTERM when the guard dies (PR_SET_PDEATHSIG): a guard killed with -9
  (Ray ends a cancelled task's worker and its children that way) leaves no run behind;
* when the run has ended, every process still below the guard gets SIGTERM, and SIGKILL one
  second later, and the guard exits with the run's exit code (128 + signal if it was killed).
"""

from __future__ import annotations

import ctypes
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

__all__ = ["main", "descendants", "GRACE_S"]

GRACE_S = 30.0  # a signalled run has this long to store what it has
PR_SET_PDEATHSIG, PR_SET_CHILD_SUBREAPER = 1, 36


def descendants(pid: int) -> list[int]:
    """Every process below `pid` (from /proc/PID/task/*/children), children before their own."""
    out: list[int] = []
    todo = [pid]
    while todo:
        p = todo.pop()
        for task in Path(f"/proc/{p}/task").glob("*"):
            try:
                kids = [int(x) for x in (task / "children").read_text().split()]
            except (OSError, ValueError):
                continue
            out.extend(kids)
            todo.extend(kids)
    return out


def _reap() -> None:
    while True:
        try:
            pid, _ = os.waitpid(-1, os.WNOHANG)
        except ChildProcessError:
            return
        if pid == 0:
            return


def _end_all() -> None:
    """SIGTERM to every process left below the guard, SIGKILL a second later."""
    for sig, wait in ((signal.SIGTERM, 1.0), (signal.SIGKILL, 0.5)):
        left = descendants(os.getpid())
        if not left:
            return
        for pid in left:
            try:
                os.kill(pid, sig)
            except ProcessLookupError:
                pass
        end = time.monotonic() + wait
        while time.monotonic() < end and descendants(os.getpid()):
            _reap()
            time.sleep(0.05)
        _reap()


def main(argv: list[str] | None = None) -> int:
    args = sys.argv[1:] if argv is None else argv
    if args[:1] == ["--"]:
        args = args[1:]
    if not args:
        print("usage: python -m learner.sweep.guard -- ARGV...", file=sys.stderr)
        return 2
    libc = ctypes.CDLL(None, use_errno=True)
    libc.prctl(PR_SET_PDEATHSIG, int(signal.SIGTERM), 0, 0, 0)
    libc.prctl(PR_SET_CHILD_SUBREAPER, 1, 0, 0, 0)
    stop = {"at": None}

    def on_signal(signum: int, _frame: object) -> None:
        if stop["at"] is None:
            stop["at"] = time.monotonic()
        try:
            os.killpg(proc.pid, signal.SIGTERM)
        except (ProcessLookupError, PermissionError):
            pass

    guard_pid = os.getpid()

    def run_dies_with_guard() -> None:  # in the child, before exec
        libc.prctl(PR_SET_PDEATHSIG, int(signal.SIGTERM), 0, 0, 0)
        if os.getppid() != guard_pid:  # the guard was gone before the prctl took
            os.kill(os.getpid(), signal.SIGTERM)

    proc = subprocess.Popen(args, stdin=subprocess.DEVNULL, start_new_session=True, preexec_fn=run_dies_with_guard)
    signal.signal(signal.SIGTERM, on_signal)
    signal.signal(signal.SIGINT, on_signal)
    if os.getppid() == 1:  # the parent was gone before PR_SET_PDEATHSIG took
        on_signal(signal.SIGTERM, None)
    while True:
        try:
            rc = proc.wait(timeout=0.5)
            break
        except subprocess.TimeoutExpired:
            if stop["at"] is not None and time.monotonic() - stop["at"] > GRACE_S:
                try:
                    os.killpg(proc.pid, signal.SIGKILL)
                except ProcessLookupError:
                    pass
    _end_all()
    return rc if rc >= 0 else 128 - rc


if __name__ == "__main__":
    sys.exit(main())
