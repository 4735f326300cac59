"""`learner experiment toy-badminton-system`: risk over the system alone vs the joint estimator.

On the 2-D toy badminton the exact answer is computable: ρ(u) = J_γ(R | u) by quadrature
over the bounded launch noise (`ToyBadmintonTask.system_risk`), and a Gaussian policy's
objective by Gauss-Hermite quadrature over exploration (`learner.objective.exact_objective`).
For each γ, each estimator (joint, system) and each fixed exploration std, this experiment

* computes the estimator's exact optimum of the policy mean (coarse grid in speed × angle,
  then bounded Nelder-Mead),
* trains the policy mean from the same start with the same seeds (the std stays fixed) and
  takes the learned optimum as the mean of μ over the last `average_last` of iterations,
* compares them, and compares how far each optimum moves between the small and the large
  exploration std.

The estimators are joint, system and local (`learner.risk.local_model`: ρ smoothed at the fixed
width [train] local_width instead of at the exploration std, whose exact objective is the
system one at std min(σ, h)); `local_claims` states whether the local optimum moves less
than [claims] local_max_shift.

Outputs in --out: summary.json (settings, exact optima, per-seed rows, aggregate cells,
shifts, claims), summary.md, landing_shift.png, optima.png.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Mapping
from dataclasses import replace
from pathlib import Path

from learner import plot_style as ps
from learner.cli_args import float_list_arg, positive_int, seed_arg
from learner.experiments.risk_over_demo import CONFIG_FILE, ESTIMATORS, NAME, load, run_demo
from learner.files import check_out_dir, make_out_dir, write_atomic, write_json

__all__ = ["demo_markdown", "write_demo", "register"]


def demo_markdown(summary: Mapping) -> str:
    """Tables of the cells, the shifts and the claims."""
    s = summary["settings"]
    lines = [f"# {NAME}: risk over the system alone vs joint", "",
             f"{s['algo']} ({', '.join(f'{k} = {v}' for k, v in s['algo_params'].items())}), fixed exploration std, "
             f"{len(s['seeds'])} seeds, {s['iterations']} iterations × {s['rollouts']} θ × "
             f"{s['serves_per_sample']} serves; learned = μ averaged over the last "
             f"{s['average_last']:g} of iterations; x_des = {summary['x_des']:g} m; mean ± std over seeds.", "",
             "| γ | estimator | expl. std [m/s] | exact landing x [m] | learned landing x [m] | "
             "exact speed [m/s] | learned speed [m/s] | exact ρ | learned ρ |",
             "|---|---|---|---|---|---|---|---|---|"]
    for c in summary["cells"]:
        lines.append(f"| {c['gamma']:g} | {c['estimator']} | {c['exploration_std']:g} | {c['exact_landing_x']:.3f} | "
                     f"{c['learned_landing_x']:.3f} ± {c['learned_landing_x_sd']:.3f} | {c['exact_speed']:.3f} | "
                     f"{c['learned_speed']:.3f} ± {c['learned_speed_sd']:.3f} | {c['exact_rho']:.3f} | "
                     f"{c['learned_rho']:.3f} |")
    lines += ["", "Shift of the optimum's mean landing x from the small to the large exploration std "
              "(learned: paired by seed), and the loss in ρ(μ) = J_γ of the shot that it costs:", "",
              "| γ | estimator | exact shift [m] | learned shift [m] | exact ρ loss |", "|---|---|---|---|---|"]
    for sh in summary["shifts"]:
        lines.append(f"| {sh['gamma']:g} | {sh['estimator']} | {sh['exact_shift']:+.3f} | "
                     f"{sh['learned_shift']:+.3f} ± {sh['learned_shift_sd']:.3f} | {sh['exact_rho_loss']:.3f} |")
    if summary["claims"]:
        lines += ["", f"Claims (tolerances: learned within {s['learned_tol']:g} m of exact; joint shift ≥ "
                  f"{s['min_joint_shift']:g} m; system shift ≤ {s['shift_ratio']:g} × joint shift):", "",
                  "| γ | learned ≈ exact (system / joint) | joint moves (exact / learned) | "
                  "system moves less (exact / learned) | system/joint shift (exact / learned) |",
                  "|---|---|---|---|---|"]
        yn = {True: "yes", False: "no"}
        for c in summary["claims"]:
            lines.append(f"| {c['gamma']:g} | {yn[c['system_learned_within_tol_of_exact']]} / "
                         f"{yn[c['joint_learned_within_tol_of_exact']]} | "
                         f"{yn[c['joint_moves_exact']]} / {yn[c['joint_moves_learned']]} | "
                         f"{yn[c['system_moves_less_exact']]} / {yn[c['system_moves_less_learned']]} | "
                         f"{c['shift_ratio_exact']:.2f} / {c['shift_ratio_learned']:.2f} |")
    if summary.get("local_claims"):
        yn = {True: "yes", False: "no"}
        lines += ["", f"Local estimator (model width h = {s['local_width']:g} m/s, degree {s['local_degree']}): "
                  f"its optimum \"does not move\" if it shifts < {s['local_max_shift']:g} m:", "",
                  "| γ | exact shift [m] | learned shift [m] | learned ≈ exact | does not move (exact / learned) |",
                  "|---|---|---|---|---|"]
        for c in summary["local_claims"]:
            lines.append(f"| {c['gamma']:g} | {c['exact_shift']:+.3f} | {c['learned_shift']:+.3f} ± "
                         f"{c['learned_shift_sd']:.3f} | {yn[c['local_learned_within_tol_of_exact']]} | "
                         f"{yn[c['local_still_exact']]} / {yn[c['local_still_learned']]} |")
    return "\n".join(lines) + "\n"


def _plots(summary: Mapping, out: Path) -> list[Path]:
    """landing_shift and optima, PNG (200 dpi) + PDF in learner.plot_style."""
    gammas = sorted({c["gamma"] for c in summary["cells"]})
    colors = {"joint": ps.PALETTE[1], "system": ps.PALETTE[0], "local": ps.PALETTE[2]}
    caption = _caption(summary)
    fig, axes = ps.figure(1, len(gammas), width=5.0 * len(gammas) + 2.5, height=4.2, squeeze=False)
    for ax, g in zip(axes[0], gammas):
        for est in ESTIMATORS:
            cs = sorted((c for c in summary["cells"] if c["gamma"] == g and c["estimator"] == est),
                        key=lambda c: c["exploration_std"])
            if not cs:
                continue
            x = [c["exploration_std"] for c in cs]
            ax.plot(x, [c["exact_landing_x"] for c in cs], "-", color=colors[est], label=f"{est}: exact optimum")
            ax.errorbar(x, [c["learned_landing_x"] for c in cs], yerr=[c["learned_landing_x_sd"] for c in cs],
                        fmt="o", color=colors[est], capsize=3, label=f"{est}: learned (± sd over seeds)")
        ax.axhline(summary["x_des"], color="0.3", ls="--", lw=0.8, label="x_des")
        ax.set_xlabel("exploration std [m/s] (fixed)")
        ax.set_ylabel("mean landing x of the learned shot [m]")
        ax.set_title(f"γ = {g:g}", loc="left", fontsize=10)
    ps.legend_outside(axes[0][-1], fontsize=7)
    p1 = Path(ps.save(fig, out / "landing_shift.png", caption_text=caption)["png"])

    fig, ax = ps.figure(width=8.0, height=4.5)
    markers = {v: m for v, m in zip(sorted({c["exploration_std"] for c in summary["cells"]}), "os^vD")}
    for r in summary["rows"]:
        ax.scatter(*r["mean"], s=10, color=colors[r["estimator"]], marker=markers[r["exploration_std"]], alpha=0.4)
    for o in summary["optima"]:
        ax.scatter(*o["mean"], s=90, facecolor="none", edgecolor=colors[o["estimator"]],
                   marker=markers[o["exploration_std"]], lw=1.5,
                   label=f"γ={o['gamma']:g} {o['estimator']} std={o['exploration_std']:g}")
    ax.set_xlabel("v_x0 [m/s]")
    ax.set_ylabel("v_y0 [m/s]")
    ax.set_title("Exact optima (large) and learned means (small)", loc="left", fontsize=10)
    ps.legend_outside(ax, fontsize=6)
    p2 = Path(ps.save(fig, out / "optima.png", caption_text=caption)["png"])
    return [p1, p2]


def _caption(summary: Mapping) -> str:
    """Seeds, N and the algorithm of the demonstration, for its figures."""
    s = summary.get("settings", {})
    bits = [f"{NAME}, {s.get('algo', '')}"]
    seeds = s.get("seeds")
    if seeds is not None:
        bits.append(f"{len(seeds) if isinstance(seeds, (list, tuple)) else seeds} seeds")
    for k, label in (("rollouts", "N"), ("serves_per_sample", "K"), ("iterations", "iterations")):
        if k in s:
            bits.append(f"{label} = {s[k]}")
    for k, v in dict(s.get("algo_params") or {}).items():
        if isinstance(v, (int, float)) and not isinstance(v, bool):
            bits.append(f"{'ε' if k == 'epsilon' else k} = {v:g}")
    return ", ".join(b for b in bits if b)


def write_demo(summary: Mapping, out: str | Path, plots: bool = True) -> list[Path]:
    """Write summary.json, summary.md and (optionally) the plots into `out`."""
    o = make_out_dir(out)
    write_json(o / "summary.json", summary)
    write_atomic(o / "summary.md", demo_markdown(summary))
    written = [o / "summary.json", o / "summary.md"]
    if plots:
        written += _plots(summary, o)
    return written


def _run_cli(args: argparse.Namespace) -> int:
    try:
        check_out_dir(args.out)  # before any work: a bad --out is not found after the runs
        task, s = load(args.config)
        over: dict = {}
        if args.gammas is not None:
            over["gammas"] = tuple(args.gammas)
        if args.estimators is not None:
            bad = [e for e in args.estimators if e not in ESTIMATORS]
            if not args.estimators or bad:
                raise ValueError(f"--estimators must be a comma-separated list from {ESTIMATORS}, got {bad}")
            over["estimators"] = tuple(args.estimators)
        if args.stds is not None:
            if len(args.stds) < 2 or min(args.stds) <= 0:
                raise ValueError("--stds needs at least two exploration stds > 0")
            over["stds"] = tuple(args.stds)
        if args.seeds is not None:
            over["seeds"] = tuple(range(args.first_seed, args.first_seed + positive_int(args.seeds, "--seeds")))
        elif args.first_seed:
            over["seeds"] = tuple(range(args.first_seed, args.first_seed + len(s.seeds)))
        for name in ("iterations", "rollouts", "serves_per_sample"):
            v = getattr(args, name)
            if v is not None:
                over[name] = positive_int(v, "--" + name.replace("_", "-"))
        if args.bias_correct is not None:
            over["bias_correct"] = args.bias_correct
        s = replace(s, **over)
        summary = run_demo(task, s, progress=not args.quiet)
    except ValueError as exc:
        print(f"learner experiment {NAME}: error: {exc}", file=sys.stderr)
        return 2
    written = write_demo(summary, args.out, plots=not args.no_plots)
    print(demo_markdown(summary))
    print("wrote " + ", ".join(str(p) for p in written), file=sys.stderr)
    return 0


def register(sub: argparse._SubParsersAction) -> argparse.ArgumentParser:
    """Add `toy-badminton-system` under `learner experiment`."""
    e = sub.add_parser(NAME, help="risk over the system alone vs joint: optimum against exploration std",
                       description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter,
                       epilog="examples:\n  learner experiment toy-badminton-system --out runs/toy_system\n"
                              "  learner experiment toy-badminton-system --gammas 1 --stds 0.05,0.3 --out runs/toy_system_g1\n"
                              "  learner experiment toy-badminton-system --gammas 2 --estimators local --out runs/toy_local\n")
    e.add_argument("--gammas", type=float_list_arg, metavar="LIST", help="comma-separated γ (default: config)")
    e.add_argument("--estimators", type=lambda v: [x.strip() for x in v.split(",") if x.strip()],
                   metavar="LIST", help=f"comma-separated from {', '.join(ESTIMATORS)} (default: config)")
    e.add_argument("--stds", type=float_list_arg, metavar="LIST", help="fixed exploration stds, m/s (default: config)")
    e.add_argument("--seeds", type=int, help="number of seeds (default: config, 5)")
    e.add_argument("--first-seed", dest="first_seed", type=seed_arg, default=0, help="first seed (default 0)")
    e.add_argument("--iterations", type=int, help="policy updates per run (default: config)")
    e.add_argument("--rollouts", type=int, help="θ samples per iteration (default: config)")
    e.add_argument("--serves-per-sample", dest="serves_per_sample", type=int, metavar="K",
                   help="serves per θ (default: config)")
    e.add_argument("--bias-correct", dest="bias_correct", action=argparse.BooleanOptionalAction, default=None,
                   help="subtract the plug-in ρ_i's first-order bias (default: config)")
    e.add_argument("--config", help=f"demo TOML (default: config/experiments/{CONFIG_FILE.name})")
    e.add_argument("--out", required=True, help="output directory")
    e.add_argument("--no-plots", dest="no_plots", action="store_true", help="skip the PNG plots")
    e.add_argument("--quiet", action="store_true", help="no progress lines")
    e.set_defaults(func=_run_cli)
    return e
