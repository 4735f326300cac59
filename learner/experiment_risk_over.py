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
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np
from scipy.optimize import minimize

from learner.experiment import _positive_int, float_list_arg, parse_floats, seed_arg
from learner.files import check_out_dir, make_out_dir, read_toml, write_atomic, write_json
from learner.risk.local_model import check_degree, check_width
from learner.objective import RiskObjective, exact_objective, make_updater
from learner.policy import GaussianPolicy
from learner.tasks import ToyBadmintonTask

__all__ = ["NAME", "CONFIG_FILE", "DemoSettings", "load", "exact_objective_of", "exact_optimum",
           "landing_mean", "train_mean", "run_demo", "demo_markdown", "write_demo", "add_parser"]

NAME = "toy-badminton-system"
CONFIG_FILE = Path(__file__).resolve().parents[1] / "config" / "experiments" / "toy_badminton_system.toml"
ESTIMATORS = ("joint", "system", "local")


@dataclass(frozen=True)
class DemoSettings:
    """Everything the demonstration needs besides the task (from toy_badminton_system.toml)."""

    algo: str
    algo_params: Mapping[str, object]
    gammas: tuple[float, ...]
    estimators: tuple[str, ...]
    stds: tuple[float, ...]
    init_mean: tuple[float, float]
    seeds: tuple[int, ...]
    iterations: int
    rollouts: int
    serves_per_sample: int
    bias_correct: bool
    average_last: float
    noise_nodes: int
    exploration_nodes: int
    speed_bounds: tuple[float, float]
    angle_bounds: tuple[float, float]
    learned_tol: float
    shift_ratio: float
    min_joint_shift: float
    local_width: float = 0.1      # the local estimator's model width h, m/s
    local_degree: int = 2
    local_max_shift: float = 0.05  # m: the local optimum "does not move" below this


def _get(table: Mapping, section: str, key: str) -> object:
    if key not in table:
        raise ValueError(f"[{section}] {key} is missing")
    return table[key]


def _pos_int(v: object, name: str) -> int:
    return _positive_int(v, name)  # 1..INT_MAX (learner.experiment)


def _pos_float(v: object, name: str) -> float:
    if isinstance(v, bool) or not isinstance(v, int | float) or not np.isfinite(v) or v <= 0:
        raise ValueError(f"{name} must be a finite number > 0, got {v!r}")
    return float(v)


def load(path: str | Path | None = None) -> tuple[ToyBadmintonTask, DemoSettings]:
    """Read the demonstration's TOML and the toy task it points to; errors name the key."""
    p = Path(path) if path is not None else CONFIG_FILE
    cfg = read_toml(p, "config")[0]  # regular files of at most 1 MiB (learner.files); FileError is a ValueError
    task_file = p.parent / str(_get(cfg.get("task", {}), "task", "config"))
    task = ToyBadmintonTask.from_config(read_toml(task_file, "[task] config")[0])
    train, policy, exact, claims = (cfg.get(k, {}) for k in ("train", "policy", "exact", "claims"))
    estimators = tuple(_get(train, "train", "estimators"))
    if not estimators or any(e not in ESTIMATORS for e in estimators):
        raise ValueError(f"[train] estimators must be a list from {ESTIMATORS}, got {list(estimators)}")
    stds = parse_floats(_get(policy, "policy", "exploration_stds"), "[policy] exploration_stds")
    if any(s <= 0 for s in stds):
        raise ValueError("[policy] exploration_stds must be > 0")
    algo = str(train.get("algo", "rsnpg"))
    params = dict(cfg.get("algos", {}).get(algo, {}))
    average = train.get("average_last", 0.33)
    if isinstance(average, bool) or not isinstance(average, int | float) or not 0 < average <= 1:
        raise ValueError(f"[train] average_last must be in (0, 1], got {average!r}")
    bc = train.get("bias_correct", False)
    if not isinstance(bc, bool):
        raise ValueError(f"[train] bias_correct must be true or false, got {bc!r}")
    settings = DemoSettings(
        algo=algo, algo_params=params,
        gammas=parse_floats(_get(train, "train", "gammas"), "[train] gammas"),
        estimators=estimators, stds=stds,
        init_mean=parse_floats(_get(policy, "policy", "init_mean"), "[policy] init_mean", 2),  # type: ignore[arg-type]
        seeds=tuple(range(_pos_int(train.get("seeds", 5), "[train] seeds"))),
        iterations=_pos_int(_get(train, "train", "iterations"), "[train] iterations"),
        rollouts=_pos_int(_get(train, "train", "rollouts"), "[train] rollouts"),
        serves_per_sample=_pos_int(_get(train, "train", "serves_per_sample"), "[train] serves_per_sample"),
        bias_correct=bc, average_last=float(average),
        noise_nodes=_pos_int(exact.get("noise_nodes", 40), "[exact] noise_nodes"),
        exploration_nodes=_pos_int(exact.get("exploration_nodes", 24), "[exact] exploration_nodes"),
        speed_bounds=parse_floats(exact.get("speed_bounds", [2.0, 8.0]), "[exact] speed_bounds", 2),  # type: ignore[arg-type]
        angle_bounds=parse_floats(exact.get("angle_bounds", [0.0, 1.0]), "[exact] angle_bounds", 2),  # type: ignore[arg-type]
        learned_tol=_pos_float(claims.get("learned_tol", 0.1), "[claims] learned_tol"),
        shift_ratio=_pos_float(claims.get("shift_ratio", 0.5), "[claims] shift_ratio"),
        min_joint_shift=_pos_float(claims.get("min_joint_shift", 0.15), "[claims] min_joint_shift"),
        local_width=check_width(train.get("local_width", 0.1), "[train] local_width"),
        local_degree=check_degree(train.get("local_degree", 2), "[train] local_degree"),
        local_max_shift=_pos_float(claims.get("local_max_shift", 0.05), "[claims] local_max_shift"),
    )
    if settings.serves_per_sample < 2 and {"system", "local"} & set(settings.estimators):
        raise ValueError("[train] serves_per_sample must be ≥ 2 for the system and local estimators")
    return task, settings


def _polar(x: np.ndarray) -> np.ndarray:
    return np.array([x[0] * np.cos(x[1]), x[0] * np.sin(x[1])])


def exact_objective_of(task: ToyBadmintonTask, mean: np.ndarray, std: float, gamma: float,
                       estimator: str, s: DemoSettings, coarse: bool = False) -> float:
    """The estimator's exact objective of N(mean, std² I) (coarse: fewer quadrature nodes)."""
    nn = max(8, s.noise_nodes // 2) if coarse else s.noise_nodes
    ne = max(6, s.exploration_nodes // 2) if coarse else s.exploration_nodes
    return exact_objective(lambda th: task.system_risk(th, gamma, nn), np.asarray(mean, float),
                           np.full(2, std), gamma, estimator, ne, width=s.local_width)


def exact_optimum(task: ToyBadmintonTask, std: float, gamma: float, estimator: str,
                  s: DemoSettings) -> np.ndarray:
    """argmax over the policy mean of the exact objective, in the speed × angle search box."""
    (s0, s1), (a0, a1) = s.speed_bounds, s.angle_bounds
    speeds, angles = np.linspace(s0, s1, 13), np.linspace(a0, a1, 11)
    grid = [(sp, an) for sp in speeds for an in angles]
    vals = [exact_objective_of(task, _polar(np.array(g)), std, gamma, estimator, s, coarse=True) for g in grid]
    start = np.array(grid[int(np.argmax(vals))])
    res = minimize(lambda x: -exact_objective_of(task, _polar(x), std, gamma, estimator, s), start,
                   method="Nelder-Mead", bounds=[(s0, s1), (a0, a1)],
                   options={"xatol": 1e-4, "fatol": 1e-8, "maxiter": 400})
    return _polar(res.x)


def landing_mean(task: ToyBadmintonTask, u: np.ndarray, nodes: int) -> float:
    """Exact mean landing x of the shot u under the system noise (quadrature)."""
    xi, w = task.noise_quadrature(nodes)
    c = np.repeat(np.asarray(u, float)[None, :], xi.shape[0], axis=0)
    return float(w @ task.landing_x(task.velocities_with_noise(c, xi)))


def train_mean(task: ToyBadmintonTask, s: DemoSettings, gamma: float, estimator: str, std: float,
               seed: int) -> np.ndarray:
    """Train μ at fixed std; the learned optimum is μ averaged over the last iterations.

    The training stream depends on the seed only, so both estimators and both stds see the
    same random numbers for the same seed.
    """
    objective = RiskObjective(gamma=gamma, risk_over=estimator, serves_per_sample=s.serves_per_sample,
                              bias_correct=s.bias_correct and estimator != "joint",
                              local_width=s.local_width, local_degree=s.local_degree)
    updater = make_updater(s.algo, objective, s.algo_params)
    rng = np.random.default_rng(np.random.SeedSequence([seed, 7]))
    policy = GaussianPolicy(np.array(s.init_mean), std=np.full(2, std))
    keep = max(1, int(round(s.average_last * s.iterations)))
    means = []
    for _ in range(s.iterations):
        thetas = policy.sample(s.rollouts, rng)
        returns, _ = objective.evaluate(task, thetas, rng)
        policy, _ = objective.update(updater, policy, thetas, returns)
        means.append(policy.mean)
    return np.mean(means[-keep:], axis=0)


def _shot(task: ToyBadmintonTask, u: np.ndarray, std: float, gamma: float, estimator: str,
          s: DemoSettings) -> dict:
    return {"mean": [float(v) for v in u], "speed": float(np.hypot(*u)),
            "angle_deg": float(np.degrees(np.arctan2(u[1], u[0]))),
            "landing_x": landing_mean(task, u, s.noise_nodes),
            "rho": float(task.system_risk(u[None, :], gamma, s.noise_nodes)[0]),
            "objective": exact_objective_of(task, u, std, gamma, estimator, s)}


def run_demo(task: ToyBadmintonTask, s: DemoSettings, progress: bool = False) -> dict:
    """Exact optima, learned optima over seeds, shifts and claims (the summary.json dict)."""
    optima, rows, cells, shifts, claims, local_claims = [], [], [], [], [], []
    total = len(s.gammas) * len(s.estimators) * len(s.stds)
    done = 0
    for gamma in s.gammas:
        by: dict[tuple[str, float], dict] = {}
        for est in s.estimators:
            for std in s.stds:
                u_star = exact_optimum(task, std, gamma, est, s)
                opt = {"gamma": gamma, "estimator": est, "exploration_std": std,
                       **_shot(task, u_star, std, gamma, est, s)}
                optima.append(opt)
                learned = []
                for seed in s.seeds:
                    u = train_mean(task, s, gamma, est, std, seed)
                    row = {"gamma": gamma, "estimator": est, "exploration_std": std, "seed": seed,
                           **_shot(task, u, std, gamma, est, s)}
                    rows.append(row)
                    learned.append(row)
                land = np.array([r["landing_x"] for r in learned])
                speed = np.array([r["speed"] for r in learned])
                cell = {"gamma": gamma, "estimator": est, "exploration_std": std, "n": len(learned),
                        "exact_landing_x": opt["landing_x"], "exact_speed": opt["speed"],
                        "exact_mean": opt["mean"], "exact_rho": opt["rho"],
                        "learned_landing_x": float(land.mean()), "learned_landing_x_sd": float(land.std()),
                        "learned_speed": float(speed.mean()), "learned_speed_sd": float(speed.std()),
                        "learned_mean": np.mean([r["mean"] for r in learned], axis=0).tolist(),
                        "learned_rho": float(np.mean([r["rho"] for r in learned])),
                        "learned_minus_exact": float(land.mean() - opt["landing_x"])}
                cells.append(cell)
                by[(est, std)] = {"cell": cell, "land": land}
                done += 1
                if progress:
                    print(f"[{done}/{total}] γ={gamma:g} {est} std={std:g}: exact landing "
                          f"{opt['landing_x']:.3f} m, learned {cell['learned_landing_x']:.3f} ± "
                          f"{cell['learned_landing_x_sd']:.3f} m", file=sys.stderr, flush=True)
        lo, hi = min(s.stds), max(s.stds)
        per_est = {}
        for est in s.estimators:
            a, b = by[(est, lo)], by[(est, hi)]
            paired = b["land"] - a["land"]  # same seed, same random numbers
            sh = {"gamma": gamma, "estimator": est, "std_small": lo, "std_large": hi,
                  "exact_shift": b["cell"]["exact_landing_x"] - a["cell"]["exact_landing_x"],
                  "learned_shift": float(paired.mean()), "learned_shift_sd": float(paired.std()),
                  "exact_rho_loss": by[(est, lo)]["cell"]["exact_rho"] - b["cell"]["exact_rho"]}
            shifts.append(sh)
            per_est[est] = sh
        def learned_ok(est: str) -> bool:
            return all(abs(c["learned_minus_exact"]) <= s.learned_tol
                       for c in cells if c["gamma"] == gamma and c["estimator"] == est)

        if "local" in per_est:
            loc = per_est["local"]
            local_claims.append({
                "gamma": gamma, "exact_shift": loc["exact_shift"], "learned_shift": loc["learned_shift"],
                "learned_shift_sd": loc["learned_shift_sd"],
                "local_learned_within_tol_of_exact": learned_ok("local"),
                "local_still_exact": bool(abs(loc["exact_shift"]) < s.local_max_shift),
                "local_still_learned": bool(abs(loc["learned_shift"]) < s.local_max_shift),
            })
        if {"joint", "system"} <= set(per_est):
            j, y = per_est["joint"], per_est["system"]

            claims.append({
                "gamma": gamma,
                "system_learned_within_tol_of_exact": learned_ok("system"),
                "joint_learned_within_tol_of_exact": learned_ok("joint"),
                "joint_moves_exact": bool(abs(j["exact_shift"]) >= s.min_joint_shift),
                "joint_moves_learned": bool(abs(j["learned_shift"]) >= s.min_joint_shift),
                "system_moves_less_exact": bool(abs(y["exact_shift"]) <= s.shift_ratio * abs(j["exact_shift"])),
                "system_moves_less_learned": bool(abs(y["learned_shift"]) <= s.shift_ratio * abs(j["learned_shift"])),
                "shift_ratio_exact": abs(y["exact_shift"]) / max(abs(j["exact_shift"]), 1e-12),
                "shift_ratio_learned": abs(y["learned_shift"]) / max(abs(j["learned_shift"]), 1e-12),
            })
    settings = {k: (list(v) if isinstance(v, tuple) else v) for k, v in vars(s).items()}
    settings["algo_params"] = dict(s.algo_params)
    return {"task": NAME, "x_des": task.x_des, "settings": settings, "optima": optima, "rows": rows,
            "cells": cells, "shifts": shifts, "claims": claims, "local_claims": local_claims}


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
    from learner import plot_style as ps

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
            over["seeds"] = tuple(range(args.first_seed, args.first_seed + _pos_int(args.seeds, "--seeds")))
        elif args.first_seed:
            over["seeds"] = tuple(range(args.first_seed, args.first_seed + len(s.seeds)))
        for name in ("iterations", "rollouts", "serves_per_sample"):
            v = getattr(args, name)
            if v is not None:
                over[name] = _pos_int(v, "--" + name.replace("_", "-"))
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


def add_parser(sub: argparse._SubParsersAction) -> argparse.ArgumentParser:
    """Register the `toy-badminton-system` experiment under `learner experiment`."""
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
