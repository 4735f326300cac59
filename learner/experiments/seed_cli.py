"""The options and the run of a seed experiment's sweep (`learner experiment portfolio`,
`learner experiment toy-badminton`): one parser per `SeedExperiment`, the same options."""

from __future__ import annotations

import argparse
import sys

from learner import algos
from learner.cli_args import add_risk_measure_args, float_list_arg, risk_measure_flags, seed_arg
from learner.experiments.seed_report import summary_markdown, write_outputs
from learner.experiments.seed_sweep import SeedExperiment, load_config, run_experiment, settings_from_config
from learner.files import FileError, check_out_dir
from learner.objective import RISK_OVER

__all__ = ["EXAMPLES", "add_seed_parser"]

EXAMPLES = """examples:
  learner experiment portfolio --out runs/portfolio
  learner experiment portfolio --algo rspg --gammas=-20,0,20 --seeds 10 --out runs/portfolio_rspg
  learner experiment toy-badminton --out runs/toy
  learner experiment toy-badminton --algo reps --epsilons 0.1,0.5,2 --out runs/toy_reps
  learner experiment toy-badminton --gammas=-10,0,10 --iterations 50 --rollouts 300 --out runs/toy_quick
  learner experiment toy-badminton --risk-over system --serves-per-sample 16 --rollouts 100 --out runs/toy_sys
  learner experiment toy-badminton --risk-measure cvar --risk-alpha 0.25 --out runs/toy_cvar
"""


def _run_cli(args: argparse.Namespace) -> int:
    spec: SeedExperiment = args.seed_experiment
    experiment = spec.name
    try:
        check_out_dir(args.out)  # before any work: a bad --out is not found after the runs
        config = load_config(spec, args.config)
        system = (args.risk_over or config.get("train", {}).get("risk_over", "joint")) != "joint"
        if args.gammas is not None and args.algo == "reps" and not system:
            raise ValueError("reps has no γ input at risk over joint (its γ_equiv = −1/η is chosen by "
                             "the KL bound); sweep its KL bound with --epsilons, or use --risk-over system")
        if args.epsilons is not None and (args.algo not in (None, "reps") or system):
            raise ValueError("--epsilons is only for --algo reps at risk over joint "
                             "(at risk over system set [algos.reps] epsilon in the config)")
        measure, param = risk_measure_flags(args.risk_measure, args.risk_alpha, args.risk_lambda,
                                            config.get("train", {}))
        task = spec.task.from_config(config)
        algo = args.algo or ("reps" if args.epsilons is not None else None)
        settings = settings_from_config(
            config, task.dim, algo=algo, values=args.gammas if args.gammas is not None else args.epsilons,
            seeds=args.seeds, first_seed=args.first_seed, iterations=args.iterations, rollouts=args.rollouts,
            risk_over=args.risk_over, serves_per_sample=args.serves_per_sample, measure=measure, measure_param=param)
        summary, plot_data = run_experiment(spec, settings, config, progress=not args.quiet)
    except ValueError as exc:
        print(f"learner experiment {experiment}: error: {exc}", file=sys.stderr)
        return 2
    try:
        written = write_outputs(summary, plot_data, args.out, spec, plots=not args.no_plots)
    except (FileError, OSError) as exc:
        print(f"learner experiment {experiment}: --out {args.out}: cannot write: {exc}", file=sys.stderr)
        return 2
    print(summary_markdown(summary, spec))
    print("wrote " + ", ".join(str(p) for p in written), file=sys.stderr)
    return 0


def add_seed_parser(subparsers: argparse._SubParsersAction, experiment: SeedExperiment) -> argparse.ArgumentParser:
    """Add `experiment` under `learner experiment` with the sweep's options."""
    name = experiment.name
    e = subparsers.add_parser(name, help=experiment.help, description=experiment.description,
                              epilog="examples:\n" + "\n".join(
                                  line for line in EXAMPLES.splitlines() if f" {name} " in line),
                              formatter_class=argparse.RawDescriptionHelpFormatter)
    e.add_argument("--algo", choices=sorted(algos.ALGORITHMS),
                   help="policy-search algorithm (default: the config's [train] algo, rsnpg)")
    e.add_argument("--gammas", type=float_list_arg, metavar="LIST",
                   help="comma-separated γ values (default: the config's sweep; write --gammas=-5,0,5 "
                        "when the list starts with a minus)")
    e.add_argument("--epsilons", type=float_list_arg, metavar="LIST",
                   help="comma-separated REPS KL bounds ε (reps only; its γ_equiv is reported)")
    e.add_argument("--seeds", type=int, help="number of seeds per sweep value (default: config, 5)")
    e.add_argument("--first-seed", dest="first_seed", type=seed_arg, default=0,
                   help="first seed (seeds are FIRST..FIRST+N-1; default 0)")
    e.add_argument("--iterations", type=int, help="policy updates per run (default: config)")
    e.add_argument("--rollouts", type=int, help="policy samples θ per iteration (default: config)")
    e.add_argument("--risk-over", dest="risk_over", choices=RISK_OVER,
                   help="joint: J_γ over exploration and system noise pooled (the seed's); system: "
                        "J_γ over each θ's own K serves, risk-neutral over θ; local: as system, "
                        "through a model of ρ near the mean ([train] local_width, local_degree) "
                        "(default: config [train] risk_over, joint)")
    e.add_argument("--serves-per-sample", dest="serves_per_sample", type=int, metavar="K",
                   help="serves (system-noise draws) per θ; the same K for every θ at risk over "
                        "system (default: config [train] serves_per_sample; 1 joint, 16 system)")
    add_risk_measure_args(
        e, "the risk the update optimises: entropic (J_γ, the seed's), cvar (the mean of the worst α-fraction, "
           "--risk-alpha) or mean-variance (mean − λ·variance, --risk-lambda); the last two take no γ: one run per "
           "seed (default: config [train] risk_measure, entropic)", config_defaults=False)
    e.add_argument("--config", help=f"experiment TOML (default: config/experiments/{experiment.config_file})")
    e.add_argument("--out", required=True, help="output directory (summary.json, summary.md, PNGs)")
    e.add_argument("--no-plots", dest="no_plots", action="store_true", help="skip the PNG plots")
    e.add_argument("--quiet", action="store_true", help="no progress bar")
    e.set_defaults(func=_run_cli, seed_experiment=experiment)
    return e
