"""The two figures of a `learner train` run, from its store: learning_curve and landing_points.

- `learning_curve`: return and hit rate of each iteration's sampled batch, J_γ and the mean
  reward per iteration (integer iteration ticks); the final evaluation of the mean policy is
  one point after the last iteration, with its 95 % (Wilson) interval, not a line across
  the iterations it did not take part in;
- `landing_points`: where the hit training shuttles landed on the opponent's court,
  coloured by iteration (integer colour-bar ticks), the final evaluation's landings, the
  axes on the opponent's court, and the count of final-evaluation serves not returned and
  why.

`python -m learner.wam.play.run_figures RUN` draws both again from a finished run (`make figures`).
"""

from __future__ import annotations

import json
import sys
import tomllib
from collections import Counter
from pathlib import Path

import numpy as np

from learner.wam.store.store import RunStore, store_file
from learner.wam.store.summary import OK

__all__ = ["caption", "wilson", "plot_run", "main"]


def caption(summary: dict) -> str:
    """Seed, algorithm parameter (ε, kl_bound, σ0, …), γ and N of a run, for figure captions."""
    params = ", ".join(f"{'ε' if k == 'epsilon' else 'σ0' if k == 'sigma0' else k} = {v:g}"
                       for k, v in (summary.get("algo_params") or {}).items()
                       if isinstance(v, (int, float)) and not isinstance(v, bool))
    from learner.wam.config.algo_flags import takes_gamma

    g = f"γ = {summary['gamma']:g}" if takes_gamma(summary["algo"]) else f"J_γ reported at γ = {summary['gamma']:g}"
    bits = [f"{summary['algo']}", f"1 seed (seed {summary.get('seed')})", g]
    if params:
        bits.append(params)
    bits.append(f"N = {summary.get('rollouts_per_iteration')} rollouts per iteration")
    final = summary.get("final_evaluation")
    if final:
        bits.append(f"final evaluation on {final['n']} serves")
    return ", ".join(bits)


def wilson(k: int, n: int, z: float = 1.96) -> tuple[float, float]:
    """The Wilson score interval of a rate k/n (95 % for z = 1.96), as (low, high) in [0, 1]."""
    if n <= 0:
        return 0.0, 1.0
    p = k / n
    d = 1 + z * z / n
    c = (p + z * z / (2 * n)) / d
    h = z * np.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / d
    return max(0.0, c - h), min(1.0, c + h)


def _why(rows: list[dict]) -> Counter:
    from learner.wam.play.show import cause

    return Counter(cause(r) for r in rows)


def plot_run(out: Path, store: RunStore, court: dict, summary: dict, x_des: float | None = None) -> dict[str, str]:
    """learning_curve and landing_points (PNG at 200 dpi + PDF, learner.plot_style) in
    `out`; returns the PNG paths (the PDFs sit beside them)."""
    from matplotlib.ticker import MaxNLocator

    from learner import plot_style as ps

    its = [s for s in store.iterations() if s["iteration"] < int(summary.get("iterations") or 10 ** 9)]
    x = np.array([s["iteration"] + 1 for s in its])
    paths: dict[str, str] = {}
    cap = caption(summary)
    c_ret, c_hit, c_final, c_ref = ps.PALETTE[0], ps.PALETTE[1], ps.PALETTE[2], ps.PALETTE[6]
    final = summary.get("final_evaluation")
    fin_rows = store.results("eval_final")
    x_fin = (int(x[-1]) if len(x) else 0) + max(1, round(0.04 * max(len(x), 1)))

    fig, ax = ps.figure(2, 1, width=8.0, height=6.0, sharex=True)
    # The return rate is drawn wide and light, the hit rate thin and dashed on top, so
    # the hit rate stays visible where the two coincide (every hit returned).
    ax[0].plot(x, [100 * s["return_rate"] for s in its], "-", color=c_ret, lw=3.0, alpha=0.55,
               label="return rate (sampled policy)")
    ax[0].plot(x, [100 * s["hit_rate"] for s in its], "--", color=c_hit, lw=1.0, marker="x", ms=3, zorder=3,
               label="hit rate (sampled policy)")
    ax[0].axhline(95, color=c_ref, lw=0.8, ls="-.", label="95 % (seed paper)")
    if final:
        k = int(round(final["return_rate"] * final["n"]))
        lo, hi = wilson(k, int(final["n"]))
        r = 100 * final["return_rate"]
        ax[0].errorbar([x_fin], [r], yerr=[[r - 100 * lo], [100 * hi - r]], fmt="D", color=c_final, ms=6, capsize=4,
                       zorder=4, label=f"final mean policy: {r:.1f} % of {final['n']} serves\n(95 % interval)")
        ax[1].plot([x_fin], [final["J_gamma_batch"]], "D", color=c_final, ms=6, zorder=4,
                   label=f"J_γ, final mean policy ({final['n']} serves)")
    ax[0].set_ylabel("rate [%]")
    ax[0].set_ylim(-2, 102)
    ps.legend_outside(ax[0], fontsize=8)
    ax[1].plot(x, [s["J_gamma"] for s in its], "-", color=c_ret, marker="o", ms=2.5, lw=1.0, label="J_γ (batch)")
    ax[1].plot(x, [s["mean_reward"] for s in its], "--", color=c_hit, lw=1.0, label="mean reward (batch)")
    ax[1].set_xlabel("iteration" + (" (◆: the final evaluation, after the last iteration)" if final else ""))
    ax[1].set_ylabel(f"J_γ, γ = {summary['gamma']:g}")
    ax[1].xaxis.set_major_locator(MaxNLocator(integer=True))
    if final:  # the final evaluation inside the axes (its interval's caps too), apart from the iterations
        gap = x_fin - (int(x[-1]) if len(x) else 0)
        ax[1].set_xlim(0.5, x_fin + gap)
        for a in ax:
            a.axvline(x_fin - gap / 2, color="0.6", lw=0.8, ls=":", zorder=1)
        last = int(x[-1]) if len(x) else 0  # no iteration tick past the last iteration
        ax[1].set_xticks([t for t in ax[1].get_xticks() if 0.5 <= t <= last])
    else:
        ax[1].set_xlim(0.5, x[-1] + 0.5 if len(x) else 1.5)
    ps.legend_outside(ax[1], fontsize=8)
    ax[0].set_title(f"WAM badminton, {summary['algo']}: learning curve", loc="left", fontsize=10)
    paths["learning_curve"] = ps.save(fig, out / "learning_curve", caption_text=cap)["png"]

    L, W, nx = float(court["half_length"]), float(court["half_width"]), float(court["net_x"])
    fig, ax = ps.figure(width=8.0, height=5.2)
    ax.plot([nx, nx + L, nx + L, nx, nx], [-W, -W, W, W, -W], "-", color=c_ref, lw=1, label="opponent's court")
    ax.plot([nx, nx], [-W - 0.3, W + 0.3], "-", color=ps.PALETTE[2], lw=3, label="net")
    if x_des is not None:
        ax.axvline(float(x_des), color="0.3", ls="--", lw=0.9, label=f"x_des = {float(x_des):g} m (reward's target)")
    rows = store.results("train")
    pts = [(r["iteration"], r["landing_x"], r["landing_y"]) for r in rows
           if r["status"] == OK and r["hit"] and r["landing_x"] is not None]
    allx, ally = [nx - 0.3, nx + L + 0.3], [-W - 0.3, W + 0.3]
    if pts:
        a = np.array(pts, float)
        sc = ax.scatter(a[:, 1], a[:, 2], c=a[:, 0] + 1, s=8, cmap="viridis", label=f"training hits ({len(a)} of {len(rows)})")
        cb = fig.colorbar(sc, ax=ax, label="iteration", pad=0.02)
        cb.locator = MaxNLocator(integer=True)
        cb.update_ticks()
        allx += [float(a[:, 1].min()), float(a[:, 1].max())]
        ally += [float(a[:, 2].min()), float(a[:, 2].max())]
    ev = [(r["landing_x"], r["landing_y"]) for r in fin_rows
          if r["status"] == OK and r["hit"] and r["landing_x"] is not None]
    if ev:
        e = np.array(ev, float)
        ax.scatter(e[:, 0], e[:, 1], marker="x", color=c_hit, s=18, lw=1.0, label=f"final evaluation hits ({len(e)})")
        allx += [float(e[:, 0].min()), float(e[:, 0].max())]
        ally += [float(e[:, 1].min()), float(e[:, 1].max())]
    ax.set_xlim(min(allx) - 0.2, max(allx) + 0.2)
    ax.set_ylim(min(ally) - 0.2, max(ally) + 0.2)
    ax.set_xlabel("x [m] (net at 0, opponent side > 0)")
    ax.set_ylabel("y [m]")
    if fin_rows:
        why = _why(fin_rows)
        missed = len(fin_rows) - why.get("returned", 0)
        words = {"no_hit": "no hit", "net": "into the net", "out": "landed out", "rejected": "rejected", "fault": "fault",
                 "aborted": "aborted"}
        detail = ", ".join(f"{n} {words.get(c, c)}" for c, n in sorted(why.items()) if c != "returned")
        title = (f"landing points of hit shuttles\nfinal evaluation: {missed} of {len(fin_rows)} serves not returned"
                 + (f" ({detail})" if detail else ""))
    else:
        title = "landing points of hit shuttles (no final evaluation stored)"
    ax.set_title(title, loc="left", fontsize=9)
    ax.set_aspect("equal", adjustable="box")
    ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.13), ncol=2, fontsize=8)
    paths["landing_points"] = ps.save(fig, out / "landing_points", caption_text=cap)["png"]
    return paths


def main(argv: list[str] | None = None) -> int:
    """`python -m learner.wam.play.run_figures RUN [--out DIR]`: draw a run's two figures again."""
    argv = sys.argv[1:] if argv is None else argv
    if not argv or argv[0] in ("-h", "--help"):
        print("usage: python -m learner.wam.play.run_figures RUN [--out DIR]", file=sys.stderr)
        return 2
    run = Path(argv[0])
    out = Path(argv[argv.index("--out") + 1]) if "--out" in argv else run
    path = store_file(run)
    if path is None or not (path.parent / "summary.json").is_file():
        print(f"run_figures: {run}: no run store with summary.json there", file=sys.stderr)
        return 2
    summary = json.loads((path.parent / "summary.json").read_text())
    task = tomllib.loads((path.parent / "config" / "task.toml").read_text())
    with RunStore(path, readonly=True) as store:
        for p in plot_run(out, store, task["court"], summary, task.get("reward", {}).get("x_des")).values():
            print(p)
    return 0


if __name__ == "__main__":
    sys.exit(main())
