"""The `learner` command: one subcommand per job; each module adds its own parser."""

from __future__ import annotations

import argparse
import importlib
import sys
from typing import NoReturn

from learner import __version__
from learner.blas import pin_blas_threads

# subcommand -> module that defines add_parser(subparsers) and sets args.func
SUBCOMMANDS = {
    "train": "learner.wam.train.cli",
    "experiment": "learner.experiments.cli",
    "show": "learner.wam.play.show",
    "check-store": "learner.wam.store.store_check",
    "export-store": "learner.wam.play.export",
    "sweep": "learner.sweep.cli",
    "compare": "learner.sweep.compare",
    "export": "learner.wam.play.strike_file",
    "play": "learner.wam.play.play",
    "observe": "learner.wam.pool.observer",
    "reactivate": "learner.wam.pool.command",
}

EPILOG = """examples:
  learner train --task wam-badminton --algo reps --iterations 40 --rollouts 50 --workers 2 --out runs/demo
  learner experiment portfolio --algo rspg --seeds 5 --out runs/portfolio
  learner experiment toy-badminton --algo rsnpg --out runs/toy
  learner show runs/demo                   # settings, iterations, final evaluation, best and missed samples
  learner check-store runs/demo            # counts, duplicates, missing results, replayed updates
  learner export-store runs/demo --format csv
  learner sweep config/sweeps/toy_gamma.toml --out runs/sweep_toy --local
  learner compare runs/a runs/b --out runs/cmp
  learner export runs/demo --out strike.json   # the final mean strike, for rt_ctrl --strike
  learner observe --operator --id wam0      # judge strikes on the real arm at the terminal
  learner reactivate --id wam0              # clear a latched fault of the arm (after Shift-Idle)
  learner play runs/demo --out runs/demo/play   # replay it on the simulator: trace.npz, 3-D figure, GIF, tracking
"""


class OneLineParser(argparse.ArgumentParser):
    """A parser whose usage errors are one line (the sub-commands' parsers are of this
    class too): `learner train: error: argument --rollouts: invalid int value: 'x' (learner
    train --help)`, exit 2."""

    def error(self, message: str) -> NoReturn:
        self.exit(2, f"{self.prog}: error: {' '.join(message.split())} (see {self.prog} --help)\n")


def build_parser() -> argparse.ArgumentParser:
    parser = OneLineParser(
        prog="learner",
        description="Risk-sensitive policy search (entropic risk J_γ = −(1/γ) log E[exp(−γR)], "
        "γ > 0 risk-averse, γ < 0 risk-seeking) for the WAM badminton system and the seed "
        "paper's simulated experiments.",
        epilog=EPILOG,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("--version", action="version", version=f"learner {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)
    for module_name in SUBCOMMANDS.values():
        importlib.import_module(module_name).add_parser(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    pin_blas_threads()  # small matrices: one BLAS thread is fastest (learner/blas.py)
    args = build_parser().parse_args(argv)
    return int(args.func(args) or 0)


if __name__ == "__main__":
    sys.exit(main())
