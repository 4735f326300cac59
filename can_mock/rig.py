"""Hardware-in-loop rig: real rt_ctrl (--backend can) against can_mock on vcan0.

One Rig = candump -L capture + the mock (in this process, a thread on a python-can
socketcan bus; starting Python processes is slow in the emulated VM) + an LCM
listener + one rt_ctrl process, whose [can] keys (lockstep) come from the rig's
robot file (--robot). Everything is functional and counted in bus progress:
each wait has a budget in control cycles of the mocked arm, assertions count
cycles (GET P frames), and the wall clock only catches a rig that stopped (no
frame on the bus for STALL_S seconds), so a loaded host slows a test, it does
not fail it.
"""

from __future__ import annotations

import os
import re
import shutil
import signal
import socket
import subprocess
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

from wampaths import config_file

ROOT = Path(__file__).resolve().parents[1]
CHANNEL = os.environ.get("WAM_HIL_CHANNEL", "vcan0")
CONTROLLER_ID = "hil"
#: HIL control rate: the arm's normal 500 Hz. Under emulation the mock cannot keep
#: a 2 ms period, so rt_ctrl runs in time-dilated lockstep ([can] lockstep): each
#: cycle waits for the mock's seven replies and the mock's plant advances exactly
#: one nominal period per cycle. Only functional checks, counted in cycles, here.
RATE = float(os.environ.get("WAM_HIL_RATE", "500"))
#: Start pose of the mocked arm: inside the soft limits, elbow bent.
Q0 = (0.0, -1.2, 0.0, 2.0, 0.0, 0.4, 0.0)
#: [can] settings for the HIL robot file. lockstep (test rigs only, never the real
#: arm): each cycle ends when the mock has answered a sync GET sent after its
#: requests (docs/can.md), so a slow emulated or loaded mock stretches a cycle
#: instead of losing replies; lockstep_reply_timeout is only the silence after
#: which the bus counts as stopped. missed_reply_cycles stays at rt_ctrl's default
#: 5; the missing-reply fault tests set it to 2 (fault within two cycles).
#: probe_timeout / wake_wait: the mock is slow to answer at start-up in the VM.
CAN_OVERRIDES = {"lockstep": "true", "lockstep_reply_timeout": "30", "missed_reply_cycles": "5",
                 "probe_timeout": "0.5", "wake_wait": "0.2"}
#: Wall-clock seconds without progress (no frame on the bus and no CPU time used by
#: rt_ctrl, whose start-up, mlockall above all, sends nothing for a while) after which a
#: wait gives up: only a rig that stopped gets there. A slow rig is waited for: budgets
#: are in cycles.
STALL_S = float(os.environ.get("WAM_HIL_STALL_S", "300"))
#: Frame ids the rig itself sends to mark the capture: at start (candump records)
#: and at the end (candump has written every frame before it).
START_MARK, END_MARK = 0x7FF, 0x7FE
SIM_OVERRIDES: dict[str, str] = {}
GAIN_OVERRIDES: dict[str, str] = {}


def rt_ctrl_path() -> Path:
    return Path(os.environ.get("WAM_RT_CTRL", ROOT / "build" / "rt_ctrl"))


def sim_lib_path() -> Path:
    return Path(os.environ.get("WAM_SIM_LIB", ROOT / "build" / "libwamsim.so"))


def vcan_ready(channel: str = CHANNEL) -> bool:
    """True if PF_CAN works and `channel` exists (tries to create a vcan as root)."""
    try:
        s = socket.socket(socket.PF_CAN, socket.SOCK_RAW, socket.CAN_RAW)
    except (OSError, AttributeError):
        return False
    try:
        if not Path(f"/sys/class/net/{channel}").exists() and os.geteuid() == 0:
            subprocess.run(["modprobe", "vcan"], capture_output=True)
            subprocess.run(["ip", "link", "add", "dev", channel, "type", "vcan"], capture_output=True)
            subprocess.run(["ip", "link", "set", "up", channel], capture_output=True)
        if not Path(f"/sys/class/net/{channel}").exists():
            return False
        s.bind((channel,))
        return True
    except OSError:
        return False
    finally:
        s.close()


def hil_robot_file(dst: Path, can: dict[str, str] | None = None, gains: dict[str, str] | None = None) -> Path:
    """config/wam7.toml with keys replaced/added in [can] and [gains]."""
    text = config_file("wam7.toml").read_text()
    for table, kv in (("can", {**CAN_OVERRIDES, **(can or {})}), ("gains", {**GAIN_OVERRIDES, **(gains or {})}),
                      ("sim", SIM_OVERRIDES)):
        for k, v in kv.items():
            pat = re.compile(rf"(^\[{table}\]\n(?:(?!^\[).*\n)*?)^{k}\s*=.*$", re.M)
            if pat.search(text):
                text = pat.sub(lambda m: f"{m.group(1)}{k} = {v}", text, count=1)
            else:
                text = re.sub(rf"^\[{table}\]\n", f"[{table}]\n{k} = {v}\n", text, count=1, flags=re.M)
    dst.write_text(text)
    return dst


@dataclass
class LcmLog:
    status: list = field(default_factory=list)
    results: list = field(default_factory=list)
    states: list = field(default_factory=list)


class Rig:
    def __init__(self, tmp: Path, *, asleep: bool = True, outcome: bool = False,
                 activate_after: int | None = 5, rt_args: tuple[str, ...] = (),
                 can: dict[str, str] | None = None, q0=Q0, heartbeat_cycles: int = 10) -> None:
        self.tmp = tmp
        self.capture = tmp / "candump.log"
        self.robot_file = hil_robot_file(tmp / "wam7_hil.toml", can)
        self.asleep, self.outcome, self.q0 = asleep, outcome, q0
        self.activate_after = activate_after
        self.rt_args = rt_args
        self.heartbeat_cycles = heartbeat_cycles
        self.lcm_log = LcmLog()
        self.procs: list[subprocess.Popen] = []
        self._stop = threading.Event()
        self.rt: subprocess.Popen | None = None
        self.standin = None

    # -- lifecycle ---------------------------------------------------------------
    def __enter__(self) -> "Rig":
        import can
        import lcm

        from can_mock import protocol as pr
        from can_mock.arm import MockArm, RobotConfig
        from can_mock.physics import SimPlant
        from can_mock.runner import Runner

        import sys
        sys.setswitchinterval(0.0005)       # hand the GIL to the mock thread quickly
        dump_out = open(self.capture, "w")
        self.procs.append(subprocess.Popen(["stdbuf", "-oL", "candump", "-L", CHANNEL], stdout=dump_out,
                                           stderr=subprocess.DEVNULL))
        dt = 1.0 / RATE
        robot = RobotConfig.load(self.robot_file)
        plant = SimPlant(str(self.robot_file), str(config_file("racket.toml")),
                         str(config_file("tasks/wam_badminton.toml")), dt, str(sim_lib_path()))
        plant.reset(self.q0, 0)
        # Lockstep: the safety board's heartbeat counts cycles short of replies, never
        # seconds (a loaded host is not a silent controller).
        self.arm = MockArm(robot=robot, plant=plant, period=dt, awake=not self.asleep,
                           heartbeat_timeout=None, heartbeat_cycles=self.heartbeat_cycles)
        if self.activate_after is not None:
            self.arm.faults.scheduled.append((self.activate_after, "activate"))
        self._can = can
        self.bus = can.Bus(interface="socketcan", channel=CHANNEL)
        # Wait until candump records: send a marker frame until it shows up.
        t0 = time.monotonic()
        while self.capture.stat().st_size == 0:
            if time.monotonic() - t0 > STALL_S or self.procs[0].poll() is not None:
                raise AssertionError(f"candump -L {CHANNEL} recorded nothing within {STALL_S:.0f} s")
            self.bus.send(can.Message(arbitration_id=START_MARK, data=b"", is_extended_id=False))
            time.sleep(0.05)
        self.runner = Runner(self.bus, self.arm)
        self.mock_thread = threading.Thread(target=self.runner.run, name="mock", daemon=True)
        self.mock_thread.start()

        self.lc = lcm.LCM()
        import wamlcm
        from wamlcm import channels
        self.wamlcm = wamlcm
        from wamlcm.wire import WireError, decode

        def keep(into: list, cls: type):  # the layout check first; a bad packet is counted, not raised
            def on(_c: str, d: bytes) -> None:
                try:
                    into.append(decode(cls, d))
                except WireError:
                    self.lcm_malformed += 1
            return on
        self.lcm_malformed = 0
        self.lc.subscribe(channels.STATUS, keep(self.lcm_log.status, wamlcm.controller_status_t))
        self.lc.subscribe(channels.RESULT, keep(self.lcm_log.results, wamlcm.rollout_result_t))
        self.lc.subscribe(f"{channels.STATE_PREFIX}{CONTROLLER_ID}", keep(self.lcm_log.states, wamlcm.arm_state_t))
        self.lcm_thread = threading.Thread(target=self._lcm_loop, name="lcm", daemon=True)
        self.lcm_thread.start()
        if self.outcome:
            from can_mock.outcome import OutcomeStandIn
            self.standin = OutcomeStandIn(self.arm, CONTROLLER_ID, str(config_file("tasks/wam_badminton.toml")))
            self.standin.start()
        self.pr = pr
        self.rt_err = open(self.tmp / "rt_ctrl.stderr", "w")
        self.rt = subprocess.Popen(
            [str(rt_ctrl_path()), "--backend", "can", "--can-if", CHANNEL,
             "--id", CONTROLLER_ID,
             "--robot", str(self.robot_file), "--tool", str(config_file("racket.toml")),
             "--task", str(config_file("tasks/wam_badminton.toml")), "--rate", f"{RATE:g}", *self.rt_args],
            stdout=self.rt_err, stderr=subprocess.STDOUT, cwd=ROOT)
        self.procs.append(self.rt)
        return self

    def _lcm_loop(self) -> None:
        while not self._stop.is_set():
            self.lc.handle_timeout(50)

    def stop_controller(self, timeout: float = 120.0) -> int | None:
        if self.rt and self.rt.poll() is None:
            self.rt.send_signal(signal.SIGINT)
            try:
                self.rt.wait(timeout)
            except subprocess.TimeoutExpired:
                self.rt.kill()
                self.rt.wait()
        return self.rt.returncode if self.rt else None

    def __exit__(self, *exc) -> None:
        self.stop_controller()
        self.runner.stop()
        self.mock_thread.join(STALL_S)
        if self.standin:
            self.standin.stop()
        self._stop.set()
        self._flush_capture()
        for p in self.procs:
            if p.poll() is None:
                p.send_signal(signal.SIGINT)
                try:
                    p.wait(10)
                except subprocess.TimeoutExpired:
                    p.kill()
        self.bus.shutdown()
        self.rt_err.close()
        self.write_timing()
        with open(self.tmp / "arm_states.txt", "w") as f:
            for m in self.lcm_log.states:
                f.write(f"{m.t:.3f} {m.mode} q={[round(v, 4) for v in m.q]} q_des={[round(v, 4) for v in m.q_des]} "
                        f"tau={[round(v, 2) for v in m.tau_cmd]}\n")
        out = os.environ.get("WAM_VM_OUT")
        if out:   # keep the evidence where the host can read it
            dst = Path(out) / "hil" / self.tmp.name
            shutil.copytree(self.tmp, dst, dirs_exist_ok=True)

    def write_timing(self) -> dict:
        """Cycle rate seen on the bus and the mock's reply latency (emulated VM: not representative)."""
        import json
        import statistics as stats
        from can_mock import candump as cd
        recs = cd.parse(self.capture.read_text()) if self.capture.exists() else []
        t = [r.t for r in recs if cd.is_get_p(r)]
        periods = sorted(b - a for a, b in zip(t, t[1:]))
        lat = sorted(self.runner.reply_latency)
        pick = lambda xs, q: xs[min(len(xs) - 1, int(q * len(xs)))] if xs else float("nan")  # noqa: E731
        out = {"rate_configured_hz": RATE, "cycles": len(t),
               "rate_measured_hz": (len(t) - 1) / (t[-1] - t[0]) if len(t) > 2 else float("nan"),
               "period_median_ms": 1e3 * (stats.median(periods) if periods else float("nan")),
               "period_p99_ms": 1e3 * pick(periods, 0.99),
               "mock_reply_median_ms": 1e3 * (stats.median(lat) if lat else float("nan")),
               "mock_reply_p99_ms": 1e3 * pick(lat, 0.99)}
        (self.tmp / "timing.json").write_text(json.dumps(out, indent=1) + "\n")
        return out

    def _flush_capture(self) -> None:
        """Make the capture complete before candump stops: send END_MARK and wait until
        candump has written it (it reads the bus in order, so every frame before the
        marker is in the file, however far behind a loaded host kept it)."""
        dump = self.procs[0]
        mark = f" {END_MARK:03X}#"
        self.bus.send(self._can.Message(arbitration_id=END_MARK, data=b"", is_extended_id=False))
        t0 = time.monotonic()
        while dump.poll() is None and time.monotonic() - t0 < STALL_S:
            if mark in self.capture.read_text():
                return
            time.sleep(0.05)

    # -- helpers -------------------------------------------------------------------
    def cmd(self, line: str) -> str:
        reply = self.runner.command(line, timeout=STALL_S)
        assert reply.startswith("ok"), reply
        return reply

    def rt_log(self) -> str:
        self.rt_err.flush()
        return (self.tmp / "rt_ctrl.stderr").read_text()

    def wait(self, pred: Callable[[], bool], what: str, cycles: int | None = None,
             fault_ok: bool = False, stall: float = STALL_S) -> None:
        """Wait until pred() holds, within `cycles` more control cycles of the mocked arm.

        The rig runs in time-dilated lockstep, so the budget of a functional check is arm
        time (cycles), not wall time: a loaded machine slows the cycles, not the verdict.
        cycles=None: no budget in cycles (the predicate is itself a cycle count). The wall
        clock only catches a rig that stopped: `stall` seconds in which the mock received
        no frame at all (before rt_ctrl's first frame, counted from the call)."""
        limit = None if cycles is None else self.arm.cycle + cycles
        mark, seen = self._progress(), time.monotonic()
        while True:
            if pred():
                return
            st = self.last_status()
            if not fault_ok and st is not None and st.mode == 4:
                raise AssertionError(f"controller fault while waiting for {what}: {st.fault_reason}")
            if self.rt and self.rt.poll() is not None:
                raise AssertionError(f"rt_ctrl exited ({self.rt.returncode}) while waiting for {what}:\n{self.rt_log()}")
            if limit is not None and self.arm.cycle >= limit:
                raise AssertionError(f"{what} did not happen within {cycles} control cycles; "
                                     f"mock {self.arm.status()}\nrt_ctrl:\n{self.rt_log()}")
            now, progress = time.monotonic(), self._progress()
            if progress != mark:
                mark, seen = progress, now
            elif now - seen > stall:
                raise AssertionError(f"no frame on {CHANNEL} and no rt_ctrl CPU time for {stall:.0f} s while "
                                     f"waiting for {what} (the rig stopped); mock {self.arm.status()}\n"
                                     f"rt_ctrl:\n{self.rt_log()}")
            time.sleep(0.05)

    def _progress(self) -> tuple[int, int]:
        """(frames the mock received, rt_ctrl's CPU clock ticks): changes while the rig works."""
        ticks = 0
        if self.rt is not None:
            try:
                fields = Path(f"/proc/{self.rt.pid}/stat").read_text().rsplit(")", 1)[1].split()
                ticks = int(fields[11]) + int(fields[12])      # utime + stime
            except (OSError, IndexError, ValueError):
                pass
        return self.arm.stats.frames_in, ticks

    def wait_cycles(self, n: int, fault_ok: bool = False) -> None:
        target = self.arm.cycle + n
        self.wait(lambda: self.arm.cycle >= target, f"cycle {target}", None, fault_ok)

    def last_status(self):
        st = [s for s in self.lcm_log.status if s.controller_id == CONTROLLER_ID]
        return st[-1] if st else None

    def torque_active(self) -> bool:
        return self.arm.board.mode == self.pr.SAFETY_ACTIVE and self.arm.stats.torque_frames > 4

    def records(self):
        """The capture's records; complete once the rig has exited (__exit__ flushes it)."""
        from can_mock import candump as cd
        return cd.parse(self.capture.read_text())
