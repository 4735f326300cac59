"""summary.json, summary.md and the per-serve figures of `learner experiment serve-aware`.

The serve of each evaluation seed is known through the contextual runs: the controller
reports the estimate it applied (context_used), and every policy met the same serve on
that seed (the simulator's serve is drawn from the sample's noise seed). A serve no
contextual run had an estimate for is left out of the figures, not of the return rates."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from learner.wam.store.summary import write_json

__all__ = ["write_report", "serve_parameters", "PARAMETERS"]

# What the figures bin the serves by, from x = (position, velocity) of the estimate.
PARAMETERS = {
    "speed (m/s)": lambda x: float(np.linalg.norm(x[3:6])),
    "direction (deg, + toward +y)": lambda x: float(np.degrees(np.arctan2(x[4], -x[3]))),
    "height (m)": lambda x: float(x[2]),
}


def serve_parameters(per_policy: dict[str, list[list[dict]]]) -> list[np.ndarray | None]:
    """x of each evaluation serve, from the first run that had an estimate applied for it."""
    n = max((len(rows) for runs in per_policy.values() for rows in runs), default=0)
    xs: list[np.ndarray | None] = [None] * n
    for runs in per_policy.values():
        for rows in runs:
            for k, r in enumerate(rows):
                if xs[k] is None and r.get("context_used"):
                    xs[k] = np.asarray(r["context_used"], float)
    return xs


def _figure(out: Path, task: str, per_policy: dict[str, list[list[dict]]], bins: int = 5) -> str | None:
    from learner.plot_style import PALETTE, figure, save

    xs = serve_parameters(per_policy)
    known = [k for k, x in enumerate(xs) if x is not None]
    if len(known) < bins:
        return None
    fig, axes = figure(1, len(PARAMETERS), width=10.0, height=3.4)
    for ax, (name, f) in zip(np.atleast_1d(axes), PARAMETERS.items()):
        v = np.array([f(xs[k]) for k in known])
        edges = np.quantile(v, np.linspace(0.0, 1.0, bins + 1))
        which = np.clip(np.searchsorted(edges, v, side="right") - 1, 0, bins - 1)
        mids = 0.5 * (edges[:-1] + edges[1:])
        for i, (policy, runs) in enumerate(per_policy.items()):
            ret = np.array([[bool(rows[k].get("returned")) and rows[k].get("status") == 0 for k in known]
                            for rows in runs], float).mean(axis=0)
            rate = [float(ret[which == b].mean()) if np.any(which == b) else np.nan for b in range(bins)]
            ax.plot(mids, rate, marker="o", color=PALETTE[i % len(PALETTE)], label=policy)
        ax.set_xlabel(name)
        ax.set_ylim(-0.02, 1.02)
    np.atleast_1d(axes)[0].set_ylabel("return rate")
    np.atleast_1d(axes)[0].legend()
    fig.suptitle(f"{task}: return rate per serve parameter (serve estimate)")
    return save(fig, out / f"serve_{task}")["png"]


def _md(settings: dict, rows: list[dict]) -> str:
    def pct(v: float | None) -> str:
        return "—" if v is None else f"{100 * v:.1f} %"

    lines = [f"# serve-aware: fixed and contextual strikes ({settings['algo']}, {settings['iterations']} × "
             f"{settings['rollouts']} rollouts, seeds {settings['seeds']}, {settings['eval_serves']} fresh serves, "
             f"eval seed {settings['eval_seed']})", "",
             "| task | policy | return rate | per seed | landing x sd (m) | rollouts to 95 % |",
             "|---|---|---|---|---|---|"]
    for r in rows:
        per = ", ".join(pct(v) for v in r["return_rate_per_seed"])
        sd = "—" if r["landing_x_sd"] is None else f"{r['landing_x_sd']:.3f}"
        r95 = "—" if r["rollouts_to_95"] is None else f"{r['rollouts_to_95']:.0f}"
        lines.append(f"| {r['task']} | {r['policy']} | {pct(r['return_rate'])} | {per} | {sd} | {r95} |")
    return "\n".join(lines) + "\n"


def write_report(out: Path, settings: dict, rows: list[dict], serves: dict[str, dict]) -> list[str]:
    """Writes the three outputs; returns the paths written."""
    from learner.files import write_atomic

    figures = {t: _figure(out, t, per_policy) for t, per_policy in serves.items()}
    write_json(out / "summary.json", {"settings": settings, "rows": rows,
                                      "figures": {t: p for t, p in figures.items() if p}})
    write_atomic(out / "summary.md", _md(settings, rows))
    return [str(out / "summary.json"), str(out / "summary.md")] + [p for p in figures.values() if p]
