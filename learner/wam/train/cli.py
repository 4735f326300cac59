"""`learner train`: risk-sensitive policy search for the WAM badminton return.

One iteration: sample M strikes θ ~ N(μ, Σ) (θ = DMP weights, Δq_hit, Δt_hit; see
learner.wam.strike.strike.ThetaMap), run them on the controller workers over LCM, store each
result as it arrives, then update the policy with the chosen algorithm on the rewards
the simulator reports. After the last iteration the final mean policy is evaluated on a
fresh batch of serves; that return rate is `return_rate_final` (docs/training.md).

Every flag and config key is checked before a controller starts (learner.wam.config);
bad input, a store that cannot be written, a full disk and Ctrl-C end with one line on
stderr (exit 2, or 130 after Ctrl-C) and a consistent store that `--resume` continues.
"""

from __future__ import annotations

import argparse

from learner import algos
from learner.cli_args import add_risk_measure_args
from wampaths import rt_ctrl_binary
from learner.wam.config.algo_flags import ALGO_PARAM_FLAGS
from learner.wam.config.options import TrainOptions
from learner.wam.train.loop import train

__all__ = ["add_parser", "main"]

EXAMPLES = """examples:
  learner train --task wam-badminton --algo cmaes --iterations 30 --rollouts 24 --workers 2 --out runs/cma
  learner train --task wam-badminton --algo rsnpg --gamma 0.5 --iterations 60 --rollouts 40 --workers 2 --out runs/rsnpg
  learner train --task wam-badminton --algo reps --epsilon 0.3 --workers 2 --out runs/reps_eps03
  learner train --task wam-badminton --algo reps --set train.reps.kl_regularised=false --out runs/reps_plain
  learner train --task wam-badminton --algo reps --workers 2 --attach --out runs/attached
  learner train --task wam-badminton --out runs/cma --resume          # continue a crashed run
  learner train --out runs/cma --resume --iterations 50               # extend it

Settings not given on the command line come from the task config's [train] table.
With --resume only --workers, --attach, --rt-ctrl and a larger --iterations may differ.
Run inside scripts/netns_run.sh (LCM multicast on loopback only).
"""


def add_parser(subparsers: argparse._SubParsersAction) -> argparse.ArgumentParser:
    p = subparsers.add_parser(
        "train",
        help="learn the WAM badminton return on simulated controllers over LCM",
        description=__doc__,
        epilog=EXAMPLES,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("--task", default="wam-badminton", help="task name (default: wam-badminton)")
    p.add_argument("--config", help="task config file (default: the task's file in config/tasks/)")
    p.add_argument("--robot", help="robot config (default: config/wam7.toml)")
    p.add_argument("--tool", help="tool config (default: config/racket.toml)")
    p.add_argument("--algo", choices=sorted(algos.ALGORITHMS), help="policy-search algorithm")
    p.add_argument("--gamma", type=float, help="risk sensitivity γ (> 0 risk-averse, < 0 risk-seeking)")
    for key, algo in ALGO_PARAM_FLAGS.items():
        p.add_argument(f"--{key.replace('_', '-')}", dest=key, type=float,
                       help=f"{algo}'s {key} (default: the task config's [train.{algo}] {key})")
    p.add_argument("--set", action="append", metavar="train.ALGO.KEY=VALUE",
                   help="any algorithm parameter, e.g. --set train.reps.kl_regularised=false (repeatable)")
    p.add_argument("--iterations", type=int, help="policy updates")
    p.add_argument("--rollouts", type=int, help="rollouts (samples) per iteration")
    p.add_argument("--workers", type=int, help="controller workers (rt_ctrl --backend sim processes)")
    p.add_argument("--attach", action="store_true", help="use WORKERS controllers already running (by heartbeat)")
    p.add_argument("--eval-rollouts", dest="eval_rollouts", type=int,
                   help="fresh serves for evaluating the final mean policy")
    p.add_argument("--eval-initial", dest="eval_initial", type=int, help="serves for evaluating the demonstration")
    p.add_argument("--rt-ctrl", dest="rt_ctrl", default=rt_ctrl_binary(),
                   help="controller binary (default: $WAM_RT_CTRL, build/rt_ctrl of the checkout, or rt_ctrl on PATH)")
    p.add_argument("--seed", type=int, help="seed of policy sampling and serve noise")
    p.add_argument("--risk-over", dest="risk_over", choices=("joint", "system", "local"),
                   help="J_γ over exploration and serves pooled (joint, the seed paper's) or over the serves of each "
                        "sample only (system: K common serves per θ; local: as system, through a model of ρ near "
                        "the mean, [train] local_width/local_degree); default [train] risk_over or joint")
    p.add_argument("--serves-per-sample", dest="serves_per_sample", type=int,
                   help="K serves each sampled θ is played on (default [train] serves_per_sample; 16 for system)")
    add_risk_measure_args(
        p, "the risk the update optimises: entropic (J_γ at --gamma, the seed paper's), cvar (the mean of the worst "
           "α-fraction of returns, --risk-alpha) or mean-variance (mean − λ·variance, --risk-lambda); the last two "
           "take no γ (default [train] risk_measure or entropic)", config_defaults=True)
    p.add_argument("--contextual", action="store_true",
                   help="a serve-aware strike: θ ~ N(W φ + b, Σ) over the features φ of the serve estimate, adapted "
                        "by the controller when the estimate arrives; --algo reps, rspg or rsnpg (docs/training.md "
                        "\"Contextual strikes\"; [train] estimate_deadline, context_fallback)")
    p.add_argument("--context-space", dest="context_space", choices=("hit", "full"),
                   help="the contextual gain: hit (θ = b + A W φ, W 3 × 6 over the racket's hit point y, z and "
                        "t_hit, learner/wam/strike/adaptation.py; default) or full (W dim θ × 6)")
    p.add_argument("--context-prior", dest="context_prior", action=argparse.BooleanOptionalAction, default=None,
                   help="--context-space hit: start W at the flight model's ∂(hit point, time)/∂φ (default: on); "
                        "--no-context-prior starts at W = 0")
    p.add_argument("--out", required=True, help="run directory (store, plots, summary.json)")
    p.add_argument("--resume", action="store_true", help="continue the run stored in --out")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.add_argument("--verbose", action="store_true", help="one line per iteration")
    p.add_argument("--lcm-url", dest="lcm_url", metavar="URL",
                   help="LCM provider of the learner and the controllers it starts (default: $LCM_DEFAULT_URL, "
                   "else LCM's default); e.g. udpm://239.255.76.67:7667?ttl=1 for controllers on other hosts of the LAN")
    p.add_argument("--no-lcm-log", dest="no_lcm_log", action="store_true",
                   help="do not record the run's LCM channels into RUN/lcm.log.NN (docs/lcm.md)")
    p.add_argument("--lab-key", dest="lab_key", metavar="FILE",
                   help="authenticate every LCM message with the key in FILE (mode 0600, >= 32 bytes; default "
                        "$WAM_LAB_KEY, else none); the controllers it starts get it too, attached ones need the same "
                        "key (docs/training.md \"Trust model\")")
    p.set_defaults(func=main)
    return p


def main(args: argparse.Namespace) -> int:
    """The CLI: the parsed flags as TrainOptions, then train()."""
    return train(TrainOptions.from_namespace(args))
