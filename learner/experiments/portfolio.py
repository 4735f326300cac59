"""`learner experiment portfolio`: the seed paper's portfolio (section III) as a γ sweep.

A unit of capital over Gaussian assets, x = softmax(θ); per γ the exact mean and std of
the learned portfolio's return, its J_γ = μ − γσ²/2 and its weights. The sweep itself is
learner.experiments.seed_sweep, its options learner.experiments.seed_cli.
"""

from __future__ import annotations

import argparse
from collections.abc import Mapping
from pathlib import Path

import numpy as np

from learner import plot_style as ps
from learner.experiments import seed_cli
from learner.experiments.seed_report import caption, value_colors
from learner.experiments.seed_sweep import SeedExperiment
from learner.policy import GaussianPolicy
from learner.tasks import PortfolioTask

__all__ = ["PORTFOLIO", "evaluate", "plots", "register"]


def evaluate(task: PortfolioTask, policy: GaussianPolicy, gamma: float, n: int,
             rng: np.random.Generator) -> tuple[dict, None]:
    """Exact mean/std of the learned portfolio x = softmax(μ_θ) and its J_γ = μ − γσ²/2."""
    x = task.weights(policy.mean)
    mean, var = task.analytic(x)
    return {"mean_return": float(mean), "std_return": float(np.sqrt(var)),
            "J_gamma": float(mean - 0.5 * gamma * var), "weights": x.tolist()}, None


def plots(summary: Mapping, plot_data: Mapping, out: Path) -> list[str]:
    """frontier.png and weights.png (with their PDFs)."""
    task: PortfolioTask = plot_data["task"]
    key = summary["sweep"]
    aggs = summary["aggregate"]
    sym = "γ" if key == "gamma" else "ε"
    colors = value_colors(key, [a[key] for a in aggs])
    fig, ax = ps.figure(width=7.5, height=5)
    grid = np.concatenate([[0.0], np.geomspace(0.3, 1000.0, 60)])
    frontier = np.array([task.analytic(task.optimal_weights(g)) for g in grid])
    ax.plot(np.sqrt(frontier[:, 1]), frontier[:, 0], "-", color="0.3", lw=1, label="optimum of μ − γσ²/2, γ ≥ 0")
    sd = np.sqrt(np.diag(task.asset_cov))
    ax.scatter(sd, task.asset_mean, marker="s", color="0.5", label="single assets")
    for name, s, m in zip(task.names, sd, task.asset_mean):
        ax.annotate(name, (s, m), textcoords="offset points", xytext=(4, -10), fontsize=7)
    for agg, color in zip(aggs, colors):
        rows = [r for r in summary["rows"] if float(r[key]) == agg[key]]
        ax.scatter([r["std_return"] for r in rows], [r["mean_return"] for r in rows], color=color, s=12, alpha=0.5)
        ax.scatter([agg["std_return"]], [agg["mean_return"]], color=color, s=60, edgecolor="k",
                   label=f"{sym} = {agg[key]:g}")
    ax.set_xlabel("std of portfolio return")
    ax.set_ylabel("mean portfolio return")
    ax.set_title("Learned portfolios (small: seeds, large: mean over seeds)", loc="left", fontsize=10)
    ps.legend_outside(ax, fontsize=7)
    ps.save(fig, out / "frontier.png", caption_text=caption(summary))

    fig, ax = ps.figure(width=7.5, height=4.5)
    w = np.array([a["weights"] for a in aggs])
    labels = [f"{a[key]:g}" for a in aggs]
    bottom = np.zeros(len(aggs))
    for j in range(task.dim):
        ax.bar(labels, w[:, j], bottom=bottom, color=ps.PALETTE[j % len(ps.PALETTE)], label=task.names[j])
        bottom += w[:, j]
    ax.set_xlabel(f"{sym} (the swept values)")
    ax.set_ylabel("portfolio weight (mean over seeds)")
    ax.set_title("Portfolio weights per sweep value", loc="left", fontsize=10)
    ps.legend_outside(ax, fontsize=7)
    ps.save(fig, out / "weights.png", caption_text=caption(summary))
    return ["frontier.png", "weights.png"]


def _weights_cell(agg: Mapping) -> str:
    return " ".join(f"{w:.2f}" for w in agg["weights"])


PORTFOLIO = SeedExperiment(
    name="portfolio",
    config_file="portfolio.toml",
    task=PortfolioTask,
    evaluate=evaluate,
    columns=(("mean_return", "mean return", 4), ("std_return", "std return", 4),
             ("J_gamma", "J_γ", 4), ("iterations_to_converge", "iters to conv.", 0)),
    plots=plots,
    help="γ sweep on the Gaussian-asset portfolio",
    description="Seed section III portfolio: a unit of capital over Gaussian assets, x = softmax(θ). "
                "Per γ: mean and std of the learned portfolio's return and its weights. "
                "Writes summary.json, summary.md, frontier.png, weights.png, learning_curves.png.",
    markdown_extra=("weights", _weights_cell),
)


def register(subparsers: argparse._SubParsersAction) -> argparse.ArgumentParser:
    """Add `portfolio` under `learner experiment`."""
    return seed_cli.add_seed_parser(subparsers, PORTFOLIO)
