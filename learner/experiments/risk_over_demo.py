"""The runs of `learner experiment toy-badminton-system` (learner.experiments.risk_over):
its settings, the estimators' exact optima and the trained means, and the claims.

Exact: ρ(u) = J_γ(R | u) by quadrature over the bounded launch noise
(`ToyBadmintonTask.system_risk`), a Gaussian policy's objective by Gauss-Hermite quadrature
over exploration (`learner.objective.exact_objective`), its optimum on a coarse grid in
speed × angle then by bounded Nelder-Mead. Learned: the policy mean trained from the same
start with the same seeds (the std fixed), averaged over the last `average_last` iterations.
"""

from __future__ import annotations

import sys
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from scipy.optimize import minimize

from learner.cli_args import parse_floats, positive_float, positive_int
from learner.files import read_toml
from learner.objective import RiskObjective, exact_objective, make_updater
from learner.policy import GaussianPolicy
from learner.risk.local_model import check_degree, check_width
from learner.tasks import ToyBadmintonTask
from wampaths import config_dir

__all__ = ["NAME", "CONFIG_FILE", "ESTIMATORS", "DemoSettings", "load", "exact_objective_of", "exact_optimum",
           "landing_mean", "train_mean", "run_demo"]

NAME = "toy-badminton-system"
CONFIG_FILE = config_dir() / "experiments" / "toy_badminton_system.toml"  # packaged config/experiments/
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
        seeds=tuple(range(positive_int(train.get("seeds", 5), "[train] seeds"))),
        iterations=positive_int(_get(train, "train", "iterations"), "[train] iterations"),
        rollouts=positive_int(_get(train, "train", "rollouts"), "[train] rollouts"),
        serves_per_sample=positive_int(_get(train, "train", "serves_per_sample"), "[train] serves_per_sample"),
        bias_correct=bc, average_last=float(average),
        noise_nodes=positive_int(exact.get("noise_nodes", 40), "[exact] noise_nodes"),
        exploration_nodes=positive_int(exact.get("exploration_nodes", 24), "[exact] exploration_nodes"),
        speed_bounds=parse_floats(exact.get("speed_bounds", [2.0, 8.0]), "[exact] speed_bounds", 2),  # type: ignore[arg-type]
        angle_bounds=parse_floats(exact.get("angle_bounds", [0.0, 1.0]), "[exact] angle_bounds", 2),  # type: ignore[arg-type]
        learned_tol=positive_float(claims.get("learned_tol", 0.1), "[claims] learned_tol"),
        shift_ratio=positive_float(claims.get("shift_ratio", 0.5), "[claims] shift_ratio"),
        min_joint_shift=positive_float(claims.get("min_joint_shift", 0.15), "[claims] min_joint_shift"),
        local_width=check_width(train.get("local_width", 0.1), "[train] local_width"),
        local_degree=check_degree(train.get("local_degree", 2), "[train] local_degree"),
        local_max_shift=positive_float(claims.get("local_max_shift", 0.05), "[claims] local_max_shift"),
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
