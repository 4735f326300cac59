"""Children that do not outlive the learner: the death signal of a started process.

`subprocess.Popen(..., preexec_fn=die_with_parent)` runs it in the child before exec: the
child gets SIGTERM (or the signal given) when the process that started it dies, so a crash
or a kill of the learner, a sweep or a Ray worker leaves no orphan controllers, trial runs
or loggers. Linux prctl(PR_SET_PDEATHSIG); elsewhere it does nothing.
"""

from __future__ import annotations

import ctypes
import signal

__all__ = ["die_with_parent"]

PR_SET_PDEATHSIG = 1


def die_with_parent(sig: int = signal.SIGTERM) -> None:
    """In the child: deliver `sig` when the parent dies."""
    try:
        ctypes.CDLL(None, use_errno=True).prctl(PR_SET_PDEATHSIG, int(sig), 0, 0, 0)
    except (OSError, AttributeError):  # no prctl (not Linux): the child is not tied
        pass
