"""The aggregate of a sweep (or of runs made separately): sweep.json, sweep.md and the figures.

One row per grid point (the settings without the seed): for each final metric the mean, the
sample standard deviation (ddof = 1; 0 with one seed) and the per-seed values; the learning
curves per point as mean ± sd over seeds. Figures (PNG at 200 dpi + PDF, learner.plot_style):

* learning_curves: each metric per iteration against rollouts, one line per grid point,
  band = mean ± 1 sd over seeds;
* final_vs_<axis>: each final metric against γ (or ε, or whichever numeric axis the grid
  sweeps), one series per value of the other axes, every seed a point, mean ± sd bars.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any, Sequence

import numpy as np

from learner import plot_style as ps

__all__ = ["aggregate", "write_aggregate", "load_runs", "METRIC_LABELS"]

METRIC_LABELS = {
    "return_rate": "return rate (final mean policy)",
    "J_gamma": "J_γ",
    "landing_x": "landing x [m]",
    "impact_speed": "impact speed [m/s]",
    "rollouts_to_95": "rollouts to 95 % return rate",
    "rollouts_to_converge": "rollouts to converge",
    "mean_speed": "launch speed [m/s]",
    "mean_return": "mean return",
    "std_return": "std of return",
    "mean_abs_error": "mean abs. landing error [m]",
}
_SYMBOLS = {"gamma": "γ", "epsilon": "ε", "sigma0": "σ0"}
CENSORED_LABEL = "not reached (≥ budget)"
CENSORED = "_censored"  # final metric NAME + this: True where NAME is only a lower bound (the budget)
CURVE_LABELS = {"return_rate": "return rate (sampled policy)", "J_gamma": "J_γ at the trial's γ"}


def _label(point: dict, axes: Sequence[str]) -> str:
    keys = [k for k in axes if k in point and k != "seed"] or [k for k in ("algo", "gamma", "epsilon") if k in point]
    parts = []
    for k in keys:
        v = point[k]
        if v is None:
            continue
        name = _SYMBOLS.get(k.rsplit(".", 1)[-1], k.rsplit(".", 1)[-1])
        parts.append(f"{name} = {v:g}" if isinstance(v, float) else f"{name} = {v}")
    return ", ".join(parts) or "all"


def _stats(values: list[float | None], censored: list[bool] | None = None) -> dict:
    """Mean, sample sd and per-seed values. With `censored` (a seed whose value is only a
    lower bound, e.g. a run that did not converge within its budget), mean and sd are over
    the other seeds and the censored ones are listed, never averaged in as if measured."""
    v = np.array([np.nan if x is None else float(x) for x in values], dtype=float)
    cens = np.array(censored if censored is not None else [False] * len(v), dtype=bool)
    ok = v[np.isfinite(v) & ~cens]
    out = {"mean": float(ok.mean()) if ok.size else None,
           "sd": float(ok.std(ddof=1)) if ok.size > 1 else (0.0 if ok.size else None),
           "per_seed": [None if not math.isfinite(x) else float(x) for x in v]}
    if censored is not None:
        out["censored"] = [bool(c) for c in cens]
        out["n_censored"] = int(cens.sum())
    return out


def aggregate(runs: list[dict], axes: Sequence[str]) -> list[dict]:
    """Rows of sweep.json from per-trial records {"settings", "metrics"} (finished trials)."""
    groups: dict[str, list[dict]] = {}
    for r in runs:
        point = {k: v for k, v in r["settings"].items() if k != "seed"}
        groups.setdefault(json.dumps(point, sort_keys=True), []).append(r)
    rows = []
    for key, members in groups.items():
        members.sort(key=lambda r: r["settings"].get("seed", 0))
        point = json.loads(key)
        names = sorted({n for m in members for n in m["metrics"]["final"] if not n.endswith(CENSORED)})
        row: dict[str, Any] = {"point": point, "label": _label(point, axes),
                               "seeds": [m["settings"].get("seed") for m in members], "n": len(members),
                               "trials": [m["id"] for m in members],
                               "rollouts_per_iteration": members[0]["metrics"]["rollouts_per_iteration"],
                               "gamma": members[0]["metrics"].get("gamma")}
        if members[0]["metrics"].get("x_des") is not None:
            row["x_des"] = members[0]["metrics"]["x_des"]
        for n in names:
            cens = [m["metrics"]["final"].get(n + CENSORED) for m in members]
            row[n] = _stats([m["metrics"]["final"].get(n) for m in members],
                            [bool(c) for c in cens] if any(c is not None for c in cens) else None)
        if "J_gamma" in row:  # per seed: "final_evaluation", or "last_batch" where a run has no final evaluation
            row["J_gamma_from"] = [m["metrics"].get("J_gamma_from", "final_evaluation") for m in members]
        curves = {}
        for c in sorted({c for m in members for c in m["metrics"]["curves"]}):
            arrs = [m["metrics"]["curves"].get(c) or [] for m in members]
            length = min(len(a) for a in arrs)
            a = np.array([[np.nan if x is None else x for x in arr[:length]] for arr in arrs], dtype=float)
            curves[c] = {"mean": np.nanmean(a, axis=0).tolist() if length else [],
                         "sd": (np.nanstd(a, axis=0, ddof=1) if a.shape[0] > 1 else np.zeros(length)).tolist()
                         if length else [],
                         "per_seed": a.tolist()}
        row["curves"] = curves
        rows.append(row)
    def order(v: Any) -> tuple:
        if isinstance(v, (int, float)) and not isinstance(v, bool):
            return (0, float(v), "")
        return (1, 0.0, json.dumps(v, sort_keys=True, default=str))

    rows.sort(key=lambda r: [order(r["point"].get(k)) for k in axes])
    return rows


def _num(v: float, digits: int) -> str:
    return f"{v:.0f}" if abs(v) >= 10 ** digits else f"{v:.{digits}g}"


def _fmt(s: dict | None, digits: int = 3) -> str:
    if not s:
        return "–"
    k = s.get("n_censored", 0)
    cens = ""
    if k:
        bound = min(v for v, c in zip(s["per_seed"], s["censored"]) if c and v is not None)
        cens = f"{k} of {len(s['per_seed'])} seeds ≥ {_num(bound, digits)} (not reached within the budget)"
    if s.get("mean") is None:
        return cens or "–"
    return f"{_num(s['mean'], digits)} ± {_num(s['sd'], digits)}" + (f"; {cens}" if cens else "")


def markdown(rows: list[dict], title: str, caption: str) -> str:
    metrics = [m for m in METRIC_LABELS if any(m in r for r in rows)]
    lines = [f"# {title}", "", caption + "; mean ± sd over seeds (sd with ddof = 1).", ""]
    head = ["grid point", "seeds"] + [METRIC_LABELS[m] for m in metrics]
    lines.append("| " + " | ".join(head) + " |")
    lines.append("|" + "---|" * len(head))
    fallback = False
    for r in rows:
        cells = []
        for m in metrics:
            cell = _fmt(r.get(m))
            k = (r.get("J_gamma_from") or []).count("last_batch") if m == "J_gamma" else 0
            if k:
                cell += f" (last batch: {k} of {r['n']})"
                fallback = True
            cells.append(cell)
        lines.append("| " + " | ".join([r["label"], str(r["n"])] + cells) + " |")
    if "J_gamma" in metrics:
        lines += ["", "J_γ is the final evaluation's (the final mean policy's rollouts)"
                  + ("; \"last batch: k of n\" marks k seeds without a final evaluation, whose J_γ is the last "
                     "training batch's." if fallback else ".")]
    return "\n".join(lines) + "\n"


def _colors(rows: list[dict], axes: Sequence[str]) -> list:
    gkey = next((k for k in ("gamma", "epsilon") if k in axes), None)
    if gkey == "gamma" and all(isinstance(r["point"].get("gamma"), (int, float)) for r in rows) and \
            len([k for k in axes if k not in ("seed", "gamma")]) == 0:
        return ps.gamma_colors([r["point"]["gamma"] for r in rows])
    return [ps.PALETTE[i % len(ps.PALETTE)] for i in range(len(rows))]


def _long_legend(labels: Sequence[str]) -> bool:
    """True where a legend beside the axes would squeeze them: many or long labels."""
    return len(labels) > 8 or max((len(s) for s in labels), default=0) > 28


def plot_curves(rows: list[dict], axes: Sequence[str], stem: Path, caption: str) -> dict[str, str]:
    names = [c for c in ("return_rate", "J_gamma") if any(c in r["curves"] for r in rows)]
    below = _long_legend([r["label"] for r in rows])
    extra = 0.35 * (-(-len(rows) // 2)) + 0.4 if below else 0.0
    fig, axs = ps.figure(len(names), 1, height=2.6 * len(names) + 0.8 + extra, sharex=True, squeeze=False)
    colors = _colors(rows, axes)
    for ax, name in zip(axs[:, 0], names):
        for i, (r, col) in enumerate(zip(rows, colors)):
            c = r["curves"].get(name)
            if not c or not c["mean"]:
                continue
            per = np.array(c["per_seed"], dtype=float)
            x = np.arange(1, per.shape[1] + 1) * max(1, int(r["rollouts_per_iteration"] or 1))
            rate = name == "return_rate"
            ps.band(ax, x, (100.0 if rate else 1.0) * per, color=col, label=r["label"], ls=ps.series_style(i)["ls"],
                    lo=0.0 if rate else None, hi=100.0 if rate else None)
        if name == "return_rate":
            ax.set_ylim(-2, 102)
        ax.set_ylabel(("return rate [%]" if name == "return_rate" else CURVE_LABELS[name]))
    axs[-1, 0].set_xlabel("training rollouts")
    if below:
        ps.legend_below(axs[-1, 0], ncol=2, fontsize=8)
    else:
        ps.legend_outside(axs[0, 0], fontsize=8)
    return ps.save(fig, stem, caption_text=caption + "; line = mean, band = ± 1 sd over seeds"
                   + (" (a rate's band clipped to 0–100 %)" if "return_rate" in names else ""))


def _has_number(r: dict, k: str) -> bool:
    v = r["point"].get(k)
    return isinstance(v, (int, float)) and not isinstance(v, bool)


def _numeric_axis(rows: list[dict], axes: Sequence[str]) -> str | None:
    """The axis of the final-metric figure: γ if swept, else ε, else the first numeric axis
    with two or more values (rows without it, e.g. REPS in a γ sweep, are left out)."""
    for k in ("gamma", "epsilon", *axes):
        if k in axes and k != "seed" and len({r["point"][k] for r in rows if _has_number(r, k)}) >= 2:
            return k
    return None


def plot_final(rows: list[dict], axes: Sequence[str], stem: Path, caption: str, note: str = "") -> dict[str, str] | None:
    """Each final metric against the numeric axis (γ first), one series per other-axes value."""
    xkey = _numeric_axis(rows, axes)
    if xkey is None:
        return None
    rows = [r for r in rows if _has_number(r, xkey)]
    metrics = [m for m in METRIC_LABELS if any(r.get(m) and (r[m].get("mean") is not None or r[m].get("n_censored"))
                                               for r in rows)]
    if not metrics:
        return None
    others = [k for k in axes if k not in (xkey, "seed")]
    series: dict[str, list[dict]] = {}
    for r in rows:
        series.setdefault(_label({k: r["point"].get(k) for k in others}, others) if others else "", []).append(r)
    xs = sorted({float(r["point"][xkey]) for r in rows})
    ncols = 2 if len(metrics) > 3 else 1
    nrows = -(-len(metrics) // ncols)
    fig, grid = ps.figure(nrows, ncols, width=5.0 + 3.5 * ncols, height=2.3 * nrows + 0.8, squeeze=False)
    for extra_ax in grid.flat[len(metrics):]:
        extra_ax.set_visible(False)
    axs = np.array(list(grid.flat[:len(metrics)]))[:, None]
    rng = np.random.default_rng(0)
    span = (max(xs) - min(xs)) or 1.0
    dodge = 0.012 * span * (1 if len(xs) > 1 else 0)  # seed dots beside the mean marker, not under it
    x_des = next((r["x_des"] for r in rows if r.get("x_des") is not None), None)
    for si, (name, members) in enumerate(series.items()):
        col = ps.PALETTE[si % len(ps.PALETTE)]
        sty = ps.series_style(si)
        members.sort(key=lambda r: r["point"][xkey])
        for ax, m in zip(axs[:, 0], metrics):
            scale = 100.0 if m == "return_rate" else 1.0
            x = np.array([float(r["point"][xkey]) for r in members])
            mean = np.array([np.nan if r.get(m, {}).get("mean") is None else r[m]["mean"] for r in members])
            sd = np.array([np.nan if r.get(m, {}).get("sd") is None else r[m]["sd"] for r in members])
            lo_err = scale * sd
            hi_err = scale * sd
            if m == "return_rate":  # a rate's bar ends at 0 and 100 %
                lo_err = np.clip(np.minimum(lo_err, scale * mean), 0.0, None)
                hi_err = np.clip(np.minimum(hi_err, 100.0 - scale * mean), 0.0, None)
            ax.errorbar(x, scale * mean, yerr=[lo_err, hi_err], color=col, marker=sty["marker"], ms=6, mfc="white",
                        mew=1.4, capsize=3, lw=1.2, ls=sty["ls"], zorder=2, label=name or "mean ± sd")
            for r in members:
                st = r.get(m, {})
                per = st.get("per_seed", [])
                cens = st.get("censored") or [False] * len(per)
                meas = np.array([v for v, c in zip(per, cens) if v is not None and not c], dtype=float)
                jit = dodge + (rng.random(len(meas)) * 0.6) * dodge
                ax.scatter(float(r["point"][xkey]) + jit, scale * meas, s=12, color=col, alpha=0.8, linewidths=0, zorder=4)
                cv = np.array([v for v, c in zip(per, cens) if v is not None and c], dtype=float)
                if cv.size:  # censored: at least this much; an open triangle pointing up, labelled once
                    first = not any(t.get_label() == CENSORED_LABEL for t in ax.collections)
                    ax.scatter(float(r["point"][xkey]) + dodge + (rng.random(cv.size) * 0.6) * dodge, scale * cv,
                               marker="^", s=36, facecolors="none", edgecolors=col, linewidths=1.1, zorder=4,
                               label=CENSORED_LABEL if first else None)
            ax.set_ylabel("return rate [%], final mean policy" if m == "return_rate" else METRIC_LABELS[m])
            if m == "return_rate":
                ax.set_ylim(-2, 102)
    for ax, m in zip(axs[:, 0], metrics):
        if m == "landing_x" and x_des is not None:
            ax.axhline(float(x_des), color="0.3", ls="--", lw=0.9, label=f"x_des = {float(x_des):g} m", zorder=1)
    for ax in axs[:, 0]:
        if xkey == "gamma":
            ps.gamma_axis(ax, xs)
        else:
            ax.set_xticks(xs)
            ax.set_xticklabels([f"{v:g}" for v in xs])
            ax.set_xlabel({"epsilon": "REPS KL bound ε"}.get(xkey, xkey))
    handles, labels = [], []
    for ax in axs[:, 0]:
        for h, lab in zip(*ax.get_legend_handles_labels()):
            if lab not in labels:
                handles.append(h)
                labels.append(lab)
    if len(series) > 1 or next(iter(series)) or len(labels) > 1:
        if _long_legend(labels):  # under the figure: the axes keep their width
            fig.legend(handles, labels, loc="upper center", bbox_to_anchor=(0.5, 0.0), ncol=2, fontsize=8)
        else:
            grid[0, -1].legend(handles, labels, loc="upper left", bbox_to_anchor=(1.01, 1.0), borderaxespad=0.0,
                               fontsize=8)  # right of the last column: covers no data
    return ps.save(fig, stem, caption_text=caption + "; open markers and bars = mean ± 1 sd, dots = seeds"
                   + ("; △ = not reached within the budget (a lower bound, not in the mean)"
                      if any(r.get(m, {}).get("n_censored") for r in rows for m in metrics) else "")
                   + (f"\n{note}" if note else ""))


def caption_of(runs: list[dict], rows: list[dict], task: str) -> str:
    per = sorted({r["n"] for r in rows}) or [0]
    seeds = f"{per[0]}" if per[0] == per[-1] else f"{per[0]}–{per[-1]}"
    ns = sorted({r["metrics"]["rollouts_per_iteration"] for r in runs})
    algos = sorted({str(r["point"]["algo"]) for r in rows if r["point"].get("algo")})
    bits = [task] + (["algo " + "/".join(algos)] if algos else []) + \
        [f"{seeds} seed{'s' if per[-1] != 1 else ''} per point", "N = " + "/".join(map(str, ns))]
    for key, sym in (("epsilon", "ε"), ("reps.epsilon", "ε"), ("kl_bound", "kl_bound"), ("rsnpg.kl_bound", "kl_bound"),
                     ("sigma0", "σ0"), ("cmaes.sigma0", "σ0")):
        vals = sorted({r["point"][key] for r in rows if key in r["point"]})
        if vals:
            bits.append(f"{sym} = " + "/".join(f"{v:g}" for v in vals))
    return ", ".join(bits)


def write_aggregate(runs: list[dict], axes: Sequence[str], out: Path, task: str, extra: dict | None = None,
                    title: str | None = None) -> dict:
    """sweep.json, sweep.md and the figures in `out` (each written atomically, learner.files);
    returns what sweep.json holds."""
    from learner.files import make_out_dir, write_atomic, write_json

    make_out_dir(out)
    rows = aggregate(runs, axes)
    caption = caption_of(runs, rows, task)
    figures: dict[str, dict[str, str]] = {}
    if rows:
        figures["learning_curves"] = plot_curves(rows, axes, out / "learning_curves", caption)
        xkey = _numeric_axis(rows, axes)
        shown = [r for r in rows if _has_number(r, xkey)] if xkey else []
        left = [r["label"] for r in rows if r not in shown]  # said in the caption, not dropped silently
        note = f"not drawn (no {_SYMBOLS.get(xkey, xkey)}): {', '.join(left)}; see sweep.md" if left and xkey else ""
        fin = plot_final(rows, axes, out / f"final_vs_{xkey}", caption_of(runs, shown, task), note) if xkey else None
        if fin:
            figures[f"final_vs_{xkey}"] = fin
    doc = {"task": task, "axes": list(axes), "caption": caption, "rows": rows, "figures": figures, **(extra or {})}
    write_json(out / "sweep.json", doc)
    write_atomic(out / "sweep.md", markdown(rows, title or f"Sweep of {task}", caption))
    return doc


def load_runs(paths: Sequence[Path]) -> tuple[list[dict], str]:
    """Finished runs from sweep folders (DIR/trials/*), trial folders and `learner train` /
    `learner experiment` run folders; returns (records, task name)."""
    from learner.sweep.runner import trial_state
    from learner.sweep.tasks import seed_metrics, sweep_tasks

    tasks = sweep_tasks()
    runs: list[dict] = []
    names: set[str] = set()

    def add(d: Path) -> None:
        rec = trial_state(d)
        if rec is not None:
            if rec.get("state") != "finished":
                return
            t = tasks[rec["task"]]
            runs.append({"id": rec["id"], "settings": rec["settings"], "metrics": t.metrics(d, rec["settings"]),
                         "task": rec["task"], "source": str(d)})
            names.add(rec["task"])
            return
        from learner.files import read_json

        s = read_json(d / "summary.json", "summary")  # bounded, regular files only
        if not isinstance(s, dict):
            raise ValueError(f"{d / 'summary.json'}: not a JSON object")
        if "rows" in s:  # learner experiment: one record per (value, seed)
            t = tasks[s["task"]]
            for i, row in enumerate(s["rows"]):
                settings = {"algo": s["algo"], s["sweep"]: row.get(s["sweep"]) if s["sweep"] == "epsilon" else
                            row.get("gamma"), "seed": row["seed"], "run": str(d)}
                metrics = seed_metrics(dict(s, rows=[row]))
                runs.append({"id": f"{d.name}#{i}", "settings": settings, "metrics": metrics, "task": s["task"],
                             "source": str(d)})
            names.add(s["task"])
            return
        settings = {k: s.get(k) for k in ("algo", "gamma", "seed")}
        settings.update({f"{s['algo']}.{k}": v for k, v in (s.get("algo_params") or {}).items()})
        settings["run"] = str(d)
        t = tasks.get(s.get("task", "wam-badminton"), tasks["wam-badminton"])
        runs.append({"id": d.name, "settings": settings, "metrics": t.metrics(d, settings), "task": t.name,
                     "source": str(d)})
        names.add(t.name)

    for p in paths:
        p = Path(p)
        if (p / "trials").is_dir():
            for d in sorted((p / "trials").iterdir()):
                if d.is_dir() and (d / "trial.json").is_file():
                    add(d)
        elif (p / "summary.json").is_file() or (p / "trial.json").is_file():
            add(p)
        else:
            raise ValueError(f"{p}: neither a sweep folder (trials/) nor a run folder (summary.json)")
    return runs, ", ".join(sorted(names)) or "runs"
