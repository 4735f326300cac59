"""`learner experiment measure-order`: do the risk measures order the policies the same way?

Given stored experiment outputs (--from DIR ...), each final policy's evaluation returns
are read back: `toy-badminton` keeps them in eval_returns.npz, `wam-risk` per seed in
summary.json ("returns" of each per_seed entry). Every policy is then scored on the *same*
returns by the mean, by J_γ at a few γ, by CVaR_α and by mean–variance (λ), and each
measure's ordering of the policies is compared with every other's by Kendall's τ_b
(1: the same order, −1: reversed; ties count as neither).

Outputs in --out: summary.json (the policies, their scores, the τ matrix, the number of
policies), summary.md and tau.png (a heatmap of τ). No training, no simulator: seconds.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from learner.cli_args import float_list_arg
from learner.files import FileError, check_out_dir, make_out_dir, write_atomic, write_json
from learner.risk.measures import CVaR, Entropic, MeanVariance

__all__ = ["NAME", "Policy", "load_policies", "measures", "kendall_tau", "order_summary", "markdown", "register"]

NAME = "measure-order"
DEFAULT_GAMMAS = (-1.0, 1.0, 5.0)
DEFAULT_ALPHAS = (0.1, 0.25)
DEFAULT_LAMBDAS = (0.5, 1.0)


class Policy:
    """One final policy: where it comes from and its evaluation returns."""

    def __init__(self, label: str, source: str, gamma: float | None, seed: int | None, returns: np.ndarray):
        self.label, self.source, self.gamma, self.seed = label, source, gamma, seed
        self.returns = np.asarray(returns, dtype=float)

    def as_dict(self) -> dict:
        return {"label": self.label, "source": self.source, "gamma": self.gamma, "seed": self.seed,
                "n_returns": int(self.returns.size)}


def _toy(d: Path, summary: dict) -> list[Policy]:
    f = d / "eval_returns.npz"
    if not f.is_file():
        raise ValueError(f"{d}: no eval_returns.npz (made by learner experiment {summary.get('task')} "
                         "since it keeps the evaluation returns; rerun the sweep)")
    with np.load(f) as z:
        r, g, s = z["returns"], z["gamma"], z["seed"]
    if r.ndim != 2 or len(g) != r.shape[0] or len(s) != r.shape[0]:
        raise ValueError(f"{f}: returns, gamma and seed do not match")
    return [Policy(f"γ={gi:+g} s{int(si)}", str(d), None if np.isnan(gi) else float(gi), int(si), ri)
            for ri, gi, si in zip(r, g, s)]


def _wam(d: Path, summary: dict) -> list[Policy]:
    out = []
    for row in summary.get("rows", []):
        for s in row.get("per_seed", []):
            if "returns" not in s:
                raise ValueError(f"{d}: summary.json has no per-serve returns (wam-risk keeps them since "
                                 "measure-order exists; its per-γ J_γ, CVaR and mean are in summary.md)")
            r = np.array([np.nan if v is None else v for v in s["returns"]], float)
            out.append(Policy(f"γ={row['gamma']:+g} s{s['seed']}", str(d), float(row["gamma"]), int(s["seed"]), r))
    return out


def load_policies(dirs: Sequence[str | Path]) -> list[Policy]:
    """The final policies of every DIR (toy-badminton or wam-risk output), in their order."""
    import json

    policies: list[Policy] = []
    for name in dirs:
        d = Path(name)
        try:
            summary = json.loads((d / "summary.json").read_text())
        except (OSError, json.JSONDecodeError) as exc:
            raise ValueError(f"{d}: cannot read summary.json ({exc})") from None
        if summary.get("experiment") == "wam-risk":
            policies += _wam(d, summary)
        elif summary.get("task") == "toy-badminton":
            policies += _toy(d, summary)
        else:
            raise ValueError(f"{d}: not a toy-badminton or wam-risk output")
    if len(policies) < 2:
        raise ValueError(f"{len(policies)} policies: an ordering needs at least 2")
    return policies


def measures(gammas: Sequence[float], alphas: Sequence[float], lambdas: Sequence[float]) -> list[tuple[str, object]]:
    """(name, measure) of the mean and of every J_γ, CVaR_α and mean–variance λ asked for."""
    out: list[tuple[str, object]] = [("mean", Entropic(0.0))]
    out += [(f"J_γ={g:+g}", Entropic(g)) for g in gammas if g != 0.0]
    for flag, values, make, label in (("--alphas", alphas, CVaR, "CVaR_{:g}"),
                                      ("--lambdas", lambdas, MeanVariance, "MV_λ={:g}")):
        for v in values:
            try:
                out.append((label.format(v), make(v)))
            except ValueError as exc:
                raise ValueError(f"{flag} {v:g}: {exc}") from None
    return out


def kendall_tau(x: Sequence[float], y: Sequence[float]) -> float:
    """Kendall's τ_b of two scorings of the same items (ties in either count as neither).
    nan when one of them ties every pair."""
    a, b = np.asarray(x, float), np.asarray(y, float)
    i, j = np.triu_indices(a.size, k=1)
    da, db = np.sign(a[i] - a[j]), np.sign(b[i] - b[j])
    n0 = i.size
    n1, n2 = int(np.sum(da == 0)), int(np.sum(db == 0))
    denom = np.sqrt(float(n0 - n1) * float(n0 - n2))
    return float(np.sum(da * db) / denom) if denom > 0 else float("nan")


def order_summary(policies: Sequence[Policy], named: Sequence[tuple[str, object]]) -> dict:
    """Scores, rankings (1 = best) and the τ matrix. The failed serves of a wam-risk policy
    (no return) are left out of its scores, and counted."""
    names = [n for n, _ in named]
    scores = {n: [] for n in names}
    rows = []
    for p in policies:
        r = p.returns[np.isfinite(p.returns)]
        if r.size == 0:
            raise ValueError(f"{p.label} ({p.source}): no finite return")
        row = p.as_dict() | {"n_failed": int(p.returns.size - r.size), "scores": {}}
        for n, m in named:
            v = float(m.value(r))
            scores[n].append(v)
            row["scores"][n] = v
        rows.append(row)
    tau = [[kendall_tau(scores[a], scores[b]) for b in names] for a in names]
    ranks = {n: (np.argsort(np.argsort(-np.asarray(scores[n]), kind="stable"), kind="stable") + 1).tolist()
             for n in names}
    trained = sorted({p.gamma for p in policies if p.gamma is not None})
    by_gamma = {n: {f"{g:+g}": float(np.mean([rk for rk, p in zip(ranks[n], policies) if p.gamma == g]))
                    for g in trained} for n in names}  # each measure's mean rank of the policies trained at γ
    off = [tau[i][j] for i in range(len(names)) for j in range(i + 1, len(names)) if np.isfinite(tau[i][j])]
    return {"experiment": NAME, "n_policies": len(policies), "measures": names, "policies": rows,
            "ranks": ranks, "mean_rank_by_training_gamma": by_gamma, "tau": tau, "tau_min": min(off) if off else None,
            "sources": sorted({p.source for p in policies})}


def _t(v: float | None) -> str:
    return "–" if v is None or not np.isfinite(v) else f"{v:+.2f}"


def markdown(s: dict) -> str:
    names = s["measures"]
    lines = [f"# measure-order: {s['n_policies']} policies", "",
             "From: " + ", ".join(s["sources"]), "",
             "Kendall's τ_b between the orderings (1 = same order, −1 = reversed):", "",
             "| | " + " | ".join(names) + " |", "|---" * (len(names) + 1) + "|"]
    for n, row in zip(names, s["tau"]):
        lines.append(f"| {n} | " + " | ".join(_t(v) for v in row) + " |")
    lines += ["", f"Smallest τ between two measures: {_t(s['tau_min'])}.", ""]
    by = s["mean_rank_by_training_gamma"]
    trained = list(next(iter(by.values()), {}))
    if trained:
        lines += [f"Mean rank (1 = best of {s['n_policies']}) of the policies trained at each γ:", "",
                  "| measure | " + " | ".join(f"γ = {g}" for g in trained) + " |", "|---" * (len(trained) + 1) + "|"]
        lines += [f"| {n} | " + " | ".join(f"{by[n][g]:.1f}" for g in trained) + " |" for n in names]
        lines.append("")
    lines += ["Scores (rank 1 = best):", "",
              "| policy | n | " + " | ".join(names) + " |", "|---|---" + "|---" * len(names) + "|"]
    for k, p in enumerate(s["policies"]):
        cells = [f"{p['scores'][n]:.4g} ({s['ranks'][n][k]})" for n in names]
        n = f"{p['n_returns']}" + (f" ({p['n_failed']} failed)" if p["n_failed"] else "")
        lines.append(f"| {p['label']} | {n} | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def plot(s: dict, path: Path) -> None:
    """tau.png: the τ matrix as a heatmap, each cell labelled."""
    from learner import plot_style as ps

    names = s["measures"]
    t = np.array(s["tau"], float)
    fig, ax = ps.figure(width=1.2 + 0.75 * len(names), height=0.9 + 0.6 * len(names))
    im = ax.imshow(t, vmin=-1, vmax=1, cmap="RdBu")
    ax.set_xticks(range(len(names)), names, rotation=45, ha="right", fontsize=8)
    ax.set_yticks(range(len(names)), names, fontsize=8)
    for i in range(len(names)):
        for j in range(len(names)):
            ax.text(j, i, _t(t[i, j]), ha="center", va="center", fontsize=7,
                    color="white" if np.isfinite(t[i, j]) and abs(t[i, j]) > 0.6 else "black")
    fig.colorbar(im, ax=ax, label="Kendall's τ_b")
    ax.set_title(f"Agreement of the orderings of {s['n_policies']} policies", loc="left", fontsize=10)
    ps.save(fig, path, caption_text="every measure on the same evaluation returns; " + ", ".join(
        Path(x).name for x in s["sources"]))


def _run_cli(args: argparse.Namespace) -> int:
    try:
        check_out_dir(args.out)
        named = measures(args.gammas, args.alphas, args.lambdas)
        s = order_summary(load_policies(args.dirs), named)
        o = make_out_dir(args.out)
        write_json(o / "summary.json", s)
        write_atomic(o / "summary.md", markdown(s))
        if not args.no_plots:
            plot(s, o / "tau.png")
    except (ValueError, FileError, OSError) as exc:
        print(f"learner experiment {NAME}: error: {exc}", file=sys.stderr)
        return 2
    print(markdown(s))
    return 0


def register(sub: argparse._SubParsersAction) -> argparse.ArgumentParser:
    """Register `measure-order` under `learner experiment`."""
    e = sub.add_parser(NAME, help="rank stored final policies by the mean, J_γ, CVaR_α and mean–variance; "
                                  "Kendall's τ between the orderings",
                       description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter,
                       epilog="examples:\n"
                              "  learner experiment measure-order --from runs/toy --out runs/toy_order\n"
                              "  learner experiment measure-order --from runs/wam_risk --gammas=-3,3 --out runs/wam_order\n")
    e.add_argument("--from", dest="dirs", nargs="+", required=True, metavar="DIR",
                   help="outputs of learner experiment toy-badminton or wam-risk (their policies pooled)")
    e.add_argument("--gammas", type=float_list_arg, default=list(DEFAULT_GAMMAS), metavar="LIST",
                   help="γ of the J_γ orderings (default -1,1,5; write --gammas=-1,1)")
    e.add_argument("--alphas", type=float_list_arg, default=list(DEFAULT_ALPHAS), metavar="LIST",
                   help="α of the CVaR orderings, each in (0, 1] (default 0.1,0.25)")
    e.add_argument("--lambdas", type=float_list_arg, default=list(DEFAULT_LAMBDAS), metavar="LIST",
                   help="λ ≥ 0 of the mean–variance orderings (default 0.5,1)")
    e.add_argument("--out", required=True, help="output directory (summary.json, summary.md, tau.png)")
    e.add_argument("--no-plots", dest="no_plots", action="store_true", help="skip tau.png")
    e.set_defaults(func=_run_cli)
    return e
