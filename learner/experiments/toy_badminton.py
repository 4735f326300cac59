"""`learner experiment toy-badminton`: the seed paper's 2-D toy badminton (eq. 6) as a γ sweep.

Choose the launch velocity u so that a noisy parabolic shot lands at x_des; per γ the mean
landing x, the mean speed, the mean |error| and the iterations to converge. The sweep
itself is learner.experiments.seed_sweep, its options learner.experiments.seed_cli; the
risk-over-the-system demonstration on the same task is learner.experiments.risk_over.
"""

from __future__ import annotations

import argparse
from collections.abc import Mapping
from pathlib import Path

import numpy as np

from learner import plot_style as ps
from learner.experiments import seed_cli
from learner.experiments.seed_report import caption, gamma_axis, value_colors
from learner.experiments.seed_sweep import SeedExperiment
from learner.policy import GaussianPolicy
from learner.risk.entropic import entropic_risk
from learner.tasks import ToyBadmintonTask

__all__ = ["TOY_BADMINTON", "evaluate", "plots", "register"]


def evaluate(task: ToyBadmintonTask, policy: GaussianPolicy, gamma: float,
             n: int, rng: np.random.Generator) -> tuple[dict, np.ndarray]:
    """n noisy launches of the learned shot u = μ_u: landing statistics and speed."""
    v0 = task.velocities(np.repeat(policy.mean[None, :], n, axis=0), rng)
    landing = task.landing_x(v0)
    rewards = -task.cost(landing)
    row = {
        "mean_landing_x": float(np.mean(landing)),
        "median_landing_x": float(np.median(landing)),
        "std_landing_x": float(np.std(landing)),
        "x_des": task.x_des,
        "mean_speed": float(np.mean(np.hypot(v0[:, 0], v0[:, 1]))),
        "commanded_speed": float(np.hypot(*policy.mean)),
        "mean_abs_error": float(np.mean(-rewards)),
        "J_gamma": entropic_risk(rewards, gamma),
    }
    return row, landing


def plots(summary: Mapping, plot_data: Mapping, out: Path) -> list[str]:
    """landing.png and speed.png (with their PDFs)."""
    landings: Mapping[float, np.ndarray] = plot_data["landings"]
    key = summary["sweep"]
    aggs = summary["aggregate"]
    sym = "γ" if key == "gamma" else "ε"
    x_des = summary["rows"][0]["x_des"]
    fig, (ax1, ax2) = ps.figure(1, 2, width=13, height=4.5)
    pooled = np.concatenate(list(landings.values()))
    span = (min(0.0, float(np.quantile(pooled, 0.001))), float(np.quantile(pooled, 0.995)))
    items = sorted(landings.items())
    for (value, samples), color in zip(items, value_colors(key, [v for v, _ in items])):
        ax1.hist(samples, bins=80, range=span, histtype="step", density=True, color=color, lw=1.3,
                 label=f"{sym} = {value:g}")
    ax1.axvline(x_des, color="0.3", ls="--", label="x_des")
    ax1.set_xlabel("landing x1 [m]")
    ax1.set_ylabel("density (learned shot, pooled over seeds)")
    ax1.set_title("Landing distributions", loc="left", fontsize=10)
    ps.legend_outside(ax1, fontsize=7)
    vals = np.array([a[key] for a in aggs])
    ax2.errorbar(vals, [a["mean_landing_x"] for a in aggs], yerr=[a["mean_landing_x_sd"] for a in aggs],
                 fmt="o-", color=ps.PALETTE[0], capsize=3, label="mean landing x (± sd over seeds)")
    ax2.plot(vals, [a["median_landing_x"] for a in aggs], "s:", color=ps.PALETTE[1], ms=4, label="median landing x")
    for r in summary["rows"]:
        ax2.scatter([r[key]], [r["mean_landing_x"]], s=8, color=ps.PALETTE[0], alpha=0.4, linewidths=0)
    ax2.axhline(x_des, color="0.3", ls="--", label="x_des")
    gamma_axis(ax2, key, vals)
    ax2.set_ylabel("landing x [m]")
    ax2.set_title("Mean landing point vs risk sensitivity (dots: seeds)", loc="left", fontsize=10)
    ps.legend_outside(ax2, fontsize=7)
    ps.save(fig, out / "landing.png", caption_text=caption(summary))

    fig, ax = ps.figure(width=6.5, height=4.5)
    ax.errorbar(vals, [a["mean_speed"] for a in aggs], yerr=[a["mean_speed_sd"] for a in aggs],
                fmt="o-", color=ps.PALETTE[0], capsize=3, label="mean ± sd over seeds")
    for r in summary["rows"]:
        ax.scatter([r[key]], [r["mean_speed"]], s=8, color=ps.PALETTE[0], alpha=0.4, linewidths=0)
    gamma_axis(ax, key, vals)
    ax.set_ylabel("mean launch speed |v0| [m/s]")
    ax.set_title("Launch speed vs risk sensitivity (dots: seeds)", loc="left", fontsize=10)
    ps.save(fig, out / "speed.png", caption_text=caption(summary))
    return ["landing.png", "speed.png"]


def _x_des_note(summary: Mapping) -> list[str]:
    return [f"x_des = {summary['rows'][0]['x_des']:g} m."] if summary["rows"] else []


TOY_BADMINTON = SeedExperiment(
    name="toy-badminton",
    config_file="toy_badminton.toml",
    task=ToyBadmintonTask,
    evaluate=evaluate,
    columns=(("mean_landing_x", "mean landing x [m]", 3), ("mean_speed", "mean speed [m/s]", 3),
             ("mean_abs_error", "mean abs error [m]", 3), ("std_landing_x", "landing std [m]", 3),
             ("iterations_to_converge", "iters to conv.", 0)),
    plots=plots,
    help="γ sweep on the 2-D toy badminton shot",
    description="Seed section III 2-D toy badminton (eq. 6): choose the launch velocity u so that "
                "a noisy parabolic shot lands at x_des. Per γ: mean landing x, mean speed, mean "
                "|error|, iterations to converge. Writes summary.json, summary.md, landing.png, "
                "speed.png, learning_curves.png.",
    markdown_note=_x_des_note,
    returns=lambda task, landing: -task.cost(landing),
)


def register(subparsers: argparse._SubParsersAction) -> argparse.ArgumentParser:
    """Add `toy-badminton` under `learner experiment`."""
    return seed_cli.add_seed_parser(subparsers, TOY_BADMINTON)
