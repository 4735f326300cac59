"""python -m can_mock: seven WAM motor pucks and the safety board on a CAN bus."""

from __future__ import annotations

import argparse
import json
import signal
import sys
import time
from pathlib import Path

from wampaths import config_file

from . import protocol as pr
from .faults import __doc__ as FAULTS_DOC


EPILOG = """\
What goes on the bus (details: docs/hil.md):
  host GET P to 0x404 (30)      -> 7 replies 0x423..0x4E3, DLC 3, 22-bit counts, bit 7 set
  host GET prop to 0x00n        -> reply 0x4n6 (0x400|n<<5|6), DLC 4 or 6, SET layout
  host packed torques 0x401/0x402 (AA ...) -> applied by PIDX in MODE 2 only
  safety board mode change      -> 0x540 88 00 MM 00 (SET MODE=MM to group 0)
  safety board GET replies      -> 0x546
The plant steps once per control cycle (when both torque frames arrived, else
at the next GET P). Start-up: pucks READY (--asleep: RESET until SET STAT=2),
arm zeroed (--unzeroed: counts 0 at power-on, safety ZERO=0), safety IDLE.

Control commands (--control SOCKET, --stdin, or --fault at start):
""" + "\n".join(FAULTS_DOC.split("\n")[6:24]) + """

Examples:
  python -m can_mock --channel vcan0 --control /tmp/mock.sock --activate-after 50
  python -m can_mock --channel vcan0 --plant static --stdin
  python -m can_mock --channel vcan0 --fault "at 300 drop 3" --fault "at 100 activate"
  echo "estop" | socat - UNIX-CONNECT:/tmp/mock.sock
"""


def parse_args(argv: list[str] | None) -> argparse.Namespace:
    ap = argparse.ArgumentParser(prog="python -m can_mock", description=__doc__,
                                 epilog=EPILOG, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--channel", default="vcan0", help="CAN interface or virtual channel (default vcan0)")
    ap.add_argument("--interface", default="socketcan", help="python-can interface (socketcan, virtual)")
    ap.add_argument("--robot", default=str(config_file("wam7.toml")), help="robot TOML ([can], [dh], [home])")
    ap.add_argument("--tool", default=str(config_file("racket.toml")), help="tool TOML for the sim plant ('' = none)")
    ap.add_argument("--task", default=str(config_file("tasks/wam_badminton.toml")),
                    help="task TOML for the sim plant's shuttle ('' = arm only)")
    ap.add_argument("--rate", type=float, default=500.0, help="control rate the host runs at, Hz (plant step = 1/rate)")
    ap.add_argument("--plant", choices=("sim", "static"), default="sim",
                    help="sim: libwamsim.so (ODE); static: the arm never moves")
    ap.add_argument("--sim-lib", default=None, help="path of libwamsim.so (default $WAM_SIM_LIB, else build/libwamsim.so of the checkout)")
    ap.add_argument("--q0", default=None, help="initial joint pose, comma-separated rad (default [home] q)")
    ap.add_argument("--asleep", action="store_true", help="pucks start in RESET (Monitor) and need SET STAT=2")
    ap.add_argument("--unzeroed", action="store_true", help="encoders read 0 at power-on, safety ZERO=0")
    ap.add_argument("--safety-mode", choices=("estop", "idle", "active"), default="idle",
                    help="initial safety board mode (default idle: Shift-Idle already pressed)")
    ap.add_argument("--activate-after", type=int, default=None, metavar="N",
                    help="press Shift-Activate when cycle N starts (N GET P requests seen)")
    ap.add_argument("--heartbeat-timeout", type=float, default=0.5, help="s without position replies -> fault")
    ap.add_argument("--lockstep", action="store_true",
                    help="the host runs [can] lockstep (a test rig): no wall-clock heartbeat, "
                         "only --heartbeat-cycles (a slow host stretches cycles, it is not silent)")
    ap.add_argument("--heartbeat-cycles", type=int, default=10,
                    help="GET P cycles in a row with missing replies -> heartbeat fault")
    ap.add_argument("--control", default=None, metavar="SOCKET", help="UNIX socket for commands")
    ap.add_argument("--stdin", action="store_true", help="read commands from stdin (replies on stdout)")
    ap.add_argument("--fault", action="append", default=[], metavar="CMD", help="command to run at start (repeatable)")
    ap.add_argument("--outcome", action="store_true", help="run the shuttle-outcome stand-in (LCM)")
    ap.add_argument("--controller-id", default="hil", help="controller id for the stand-in's channels")
    ap.add_argument("--lcm-url", default=None, help="LCM URL (default $LCM_DEFAULT_URL)")
    ap.add_argument("--lab-key", default=None, metavar="FILE",
                    help="the stand-in's lab key (lcmtypes/auth.py; default $WAM_LAB_KEY, else none)")
    ap.add_argument("--status-file", default=None, help="write the final status JSON here on exit")
    ap.add_argument("--ready-file", default=None, help="touch this file once the bus is open")
    ap.add_argument("-v", "--verbose", action="store_true", help="log commands and events to stderr")
    return ap.parse_args(argv)


def main(argv: list[str] | None = None) -> int:
    args = parse_args(argv)
    import can

    from .arm import MockArm, RobotConfig
    from .faults import execute
    from .physics import SimPlant, StaticPlant
    from .runner import Runner

    log = (lambda s: print(f"can_mock: {s}", file=sys.stderr, flush=True)) if args.verbose else (lambda s: None)
    robot = RobotConfig.load(args.robot)
    q0 = [float(v) for v in args.q0.split(",")] if args.q0 else list(robot.home)
    dt = 1.0 / args.rate
    if args.plant == "sim":
        plant = SimPlant(args.robot, args.tool or None, args.task or None, dt, args.sim_lib)
    else:
        plant = StaticPlant(q0, dt)
    plant.reset(q0, 0)
    mode = {"estop": pr.SAFETY_ESTOP, "idle": pr.SAFETY_IDLE, "active": pr.SAFETY_ACTIVE}[args.safety_mode]
    arm = MockArm(robot=robot, plant=plant, period=dt, awake=not args.asleep, zeroed=not args.unzeroed,
                  safety_mode=mode, heartbeat_timeout=None if args.lockstep else args.heartbeat_timeout,
                  heartbeat_cycles=args.heartbeat_cycles)
    if mode == pr.SAFETY_ACTIVE:
        for p in arm.pucks:
            p.mode = pr.MODE_TORQUE
    if args.activate_after is not None:
        arm.faults.scheduled.append((args.activate_after, "activate"))
    bus = can.Bus(interface=args.interface, channel=args.channel, receive_own_messages=False)
    runner = Runner(bus, arm, log=log)
    for cmd in args.fault:
        text, frames = execute(arm, cmd)
        log(f"--fault {cmd!r}: {text}")
        if text.startswith("error"):
            print(f"can_mock: {text}", file=sys.stderr)
            return 2
        runner._send(frames)
    standin = None
    if args.outcome:
        from .outcome import OutcomeStandIn
        if not args.task:
            print("can_mock: --outcome needs --task", file=sys.stderr)
            return 2
        from wamlcm.auth import LabKeyError, MsgAuth
        try:
            auth = MsgAuth.from_file(args.lab_key)
        except LabKeyError as exc:
            print(f"can_mock: {exc}", file=sys.stderr)
            return 2
        standin = OutcomeStandIn(arm, args.controller_id, args.task, args.lcm_url, log=log, auth=auth)
        standin.start()
    if args.control:
        runner.serve_unix(args.control)
    if args.stdin:
        runner.serve_stdin()

    def on_signal(signum, _frame):
        runner.stop()

    signal.signal(signal.SIGTERM, on_signal)
    signal.signal(signal.SIGINT, on_signal)
    if args.ready_file:
        Path(args.ready_file).write_text(f"{time.time()}\n")
    log(f"serving 7 pucks + safety board on {args.interface}:{args.channel}, plant {args.plant}, {args.rate:g} Hz")
    try:
        runner.run()
    finally:
        if standin:
            standin.stop()
        if args.status_file:
            st = arm.status()
            st["outcome_published"] = standin.published if standin else []
            Path(args.status_file).write_text(json.dumps(st, indent=1) + "\n")
        bus.shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(main())
