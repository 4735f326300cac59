"""The reports of a seed experiment's sweep: summary.json, summary.md and the figures.

The table's columns and the experiment's own figures come from its `SeedExperiment`
(portfolio.py, toy_badminton.py); the learning curves, the γ / ε axis and colours and the
caption are the same for every seed experiment and live here.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np

from learner import plot_style as ps
from learner.experiments.seed_sweep import SeedExperiment
from learner.files import make_out_dir, write_atomic, write_json

__all__ = ["summary_markdown", "write_outputs", "value_colors", "gamma_axis", "caption", "plot_curves"]


def summary_markdown(summary: Mapping, experiment: SeedExperiment) -> str:
    """The aggregated table as Markdown (mean ± std over seeds), in the experiment's columns."""
    key = summary["sweep"]
    cols = list(experiment.columns)
    s = summary["settings"]
    measure = s.get("risk_measure", "entropic")
    what = "" if measure == "entropic" else f", {measure} ({'α' if measure == 'cvar' else 'λ'} = {s['risk_param']:g})"
    lines = [f"# {summary['task']} with {summary['algo']}{what}", ""]
    lines.append(f"{len(s['seeds'])} seeds, {s['iterations']} iterations × {s['rollouts']} rollouts; "
                 "mean ± std over seeds.")
    lines += experiment.markdown_note(summary)
    lines.append("")
    head = [key] + (["γ (equiv.)"] if key == "epsilon" else []) + [c[1] for c in cols]
    if experiment.markdown_extra is not None:
        head.append(experiment.markdown_extra[0])
    lines.append("| " + " | ".join(head) + " |")
    lines.append("|" + "---|" * len(head))
    for agg in summary["aggregate"]:
        cells = [f"{agg[key]:g}"]
        if key == "epsilon":
            cells.append("undefined" if agg["gamma"] is None else f"{agg['gamma']:.3g}")
        for name, _, digits in cols:
            cells.append(f"{agg[name]:.{digits}f} ± {agg[name + '_sd']:.{digits}f}")
        if experiment.markdown_extra is not None:
            cells.append(experiment.markdown_extra[1](agg))
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def value_colors(key: str, values: Sequence[float]) -> list:
    """γ: the never-white diverging γ scale; ε: the palette in order."""
    if key == "gamma":
        return ps.gamma_colors(values)
    return [ps.PALETTE[i % len(ps.PALETTE)] for i in range(len(values))]


def gamma_axis(ax: object, key: str, values: Sequence[float]) -> None:
    """Ticks at the swept values, printed as plain numbers."""
    if key == "gamma":
        ps.gamma_axis(ax, values, label="γ  (> 0 risk-averse, < 0 risk-seeking)")
    else:
        ax.set_xscale("log")
        ax.set_xticks(list(values))
        ax.set_xticklabels([f"{v:g}" for v in values])
        ax.minorticks_off()
        ax.set_xlabel("REPS KL bound ε")


def caption(summary: Mapping) -> str:
    """Seeds, N and the algorithm parameters of the sweep, for every figure."""
    s = summary["settings"]
    bits = [f"{summary['task']}, {summary['algo']}", f"{len(s['seeds'])} seeds per value",
            f"{s['iterations']} iterations × N = {s['rollouts']} rollouts"]
    params = {k: v for k, v in dict(s.get("algo_params") or {}).items()
              if isinstance(v, (int, float)) and not isinstance(v, bool)}
    if summary["sweep"] != "epsilon" and "epsilon" in params and summary["algo"] == "reps":
        bits.append(f"ε = {params['epsilon']:g}")
    for k in ("kl_bound", "sigma0", "learning_rate", "clip"):
        if k in params:
            bits.append(f"{k} = {params[k]:g}")
    if s.get("risk_over", "joint") != "joint":
        bits.append(f"risk over {s['risk_over']}, K = {s.get('serves_per_sample')}")
    return ", ".join(bits)


def plot_curves(summary: Mapping, path: Path) -> None:
    key = summary["sweep"]
    fig, ax = ps.figure(width=7.5, height=4.5)
    values = [a[key] for a in summary["aggregate"]]
    for value, color in zip(values, value_colors(key, values)):
        curves = np.array([r["learning_curve"] for r in summary["rows"] if float(r[key]) == value])
        x = np.arange(1, curves.shape[1] + 1)
        ps.band(ax, x, curves, color=color, label=f"{'γ' if key == 'gamma' else 'ε'} = {value:g}")
    ax.set_xlabel("iteration")
    ax.set_ylabel("J_γ of the policy\n(γ of the run; mean return for REPS)")
    ax.set_title(f"{summary['task']}: learning curves", loc="left", fontsize=10)
    ps.legend_outside(ax, fontsize=8)
    ps.save(fig, path, caption_text=caption(summary) + "; line = mean, band = ± 1 sd over seeds")


def write_outputs(summary: Mapping, plot_data: Mapping, out: str | Path, experiment: SeedExperiment,
                  plots: bool = True) -> list[Path]:
    """Write summary.json, summary.md and (optionally) the plots (PNG + PDF) into `out`."""
    out = make_out_dir(out)
    write_json(out / "summary.json", summary)
    write_atomic(out / "summary.md", summary_markdown(summary, experiment))
    written = [out / "summary.json", out / "summary.md"]
    if "eval_returns" in plot_data:  # the same returns, for other measures (experiment measure-order)
        np.savez_compressed(out / "eval_returns.npz", **plot_data["eval_returns"])
        written.append(out / "eval_returns.npz")
    if plots:  # PNG (200 dpi) and PDF of each, learner.plot_style
        names = ["learning_curves.png"]
        plot_curves(summary, out / "learning_curves.png")
        names += experiment.plots(summary, plot_data, out)
        written += [out / n for n in names]
    return written

