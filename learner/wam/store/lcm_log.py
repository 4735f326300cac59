"""An lcm-logger of a run's channels, started and ended by the learner.

`learner train` records every message on its LCM channels (`WAM_.*`: samples, results,
heartbeats, arm states, traces) into `RUN/lcm.log.NN` (one file per session: NN = 00,
01, … after each --resume), for `lcm-logplayer` and `lcm-spy` (docs/lcm.md).

The logger must end with the learner, whatever happens to it. The `lcm-logger` on the
venv's PATH is a Python wrapper that runs the real program as its child: ending the
wrapper left the real logger running. So the real executable is started directly (from
the `lcm` wheel's `bin/`, else `lcm-logger` on PATH), in a process group of its own, with
PR_SET_PDEATHSIG so the kernel ends it if the learner dies (kill -9 included), and
`stop()` sends SIGINT to the whole group (the logger flushes and exits), then SIGKILL.
"""

from __future__ import annotations

import os
import shutil
import signal
import subprocess
from functools import partial
from pathlib import Path

from learner.child_process import die_with_parent

__all__ = ["LcmLogger", "logger_binary", "lcm_tool", "CHANNELS"]

CHANNELS = "WAM_.*"  # every channel of lcmtypes/channels.toml starts with WAM_


def _is_elf(p: Path) -> bool:
    try:
        with open(p, "rb") as f:
            return f.read(4) == b"\x7fELF"
    except OSError:
        return False


def lcm_tool(name: str) -> Path | None:
    """The real executable of an LCM tool (lcm-logger, lcm-logplayer; not a wrapper
    script): the lcm wheel's, else the first on PATH; None if there is none."""
    try:
        import lcm

        cand = Path(lcm.__file__).resolve().parent.parent / "bin" / name
        if cand.is_file() and os.access(cand, os.X_OK) and _is_elf(cand):
            return cand
    except ImportError:
        pass
    for d in os.environ.get("PATH", "").split(os.pathsep):
        p = Path(d) / name
        if p.is_file() and os.access(p, os.X_OK) and _is_elf(p):
            return p
    found = shutil.which(name)
    return Path(found) if found and _is_elf(Path(found)) else None


def logger_binary() -> Path | None:
    """The real lcm-logger executable, or None."""
    return lcm_tool("lcm-logger")


class LcmLogger:
    """`with LcmLogger(run_dir, url):` records the run's channels while the block runs."""

    def __init__(self, run_dir: Path, url: str | None = None, base: str = "lcm.log") -> None:
        self.run_dir = Path(run_dir)
        self.url = url
        self.base = base
        self.proc: subprocess.Popen | None = None
        self.binary = logger_binary()

    def start(self) -> Path | None:
        """Start it; returns the binary used, or None when there is no lcm-logger."""
        if self.binary is None:
            return None
        cmd = [str(self.binary), "--quiet", "--increment", f"--channel={CHANNELS}"]  # it takes "--opt=value" only
        if self.url:
            cmd.append(f"--lcm-url={self.url}")
        cmd.append(str(self.run_dir / self.base))
        (self.run_dir / "workers").mkdir(parents=True, exist_ok=True)
        with open(self.run_dir / "workers" / "lcm-logger.log", "ab") as err:
            self.proc = subprocess.Popen(cmd, stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL, stderr=err,
                                         start_new_session=True, preexec_fn=partial(die_with_parent, signal.SIGINT))
        return self.binary

    def stop(self, timeout: float = 5.0) -> None:
        p = self.proc
        if p is None:
            return
        self.proc = None
        if p.poll() is None:
            try:
                os.killpg(p.pid, signal.SIGINT)  # the group: nothing it started outlives it
            except ProcessLookupError:
                pass
            try:
                p.wait(timeout=timeout)
            except subprocess.TimeoutExpired:
                try:
                    os.killpg(p.pid, signal.SIGKILL)
                except ProcessLookupError:
                    pass
                p.wait()

    @property
    def pid(self) -> int | None:
        return self.proc.pid if self.proc else None

    def __enter__(self) -> "LcmLogger":
        self.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self.stop()
