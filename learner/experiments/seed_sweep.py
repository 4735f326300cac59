"""The seed paper's simulated experiments (section III) as sweeps: the part they share.

For every sweep value (γ for the risk-sensitive gradient methods, the KL bound ε for
REPS, just γ = 0 for the risk-neutral VPG and CMA-ES) and every seed, a Gaussian policy
is trained on the task and its final policy evaluated (`run_experiment`):

* summary.json   {"task", "algo", "sweep", "settings", "rows": [{"gamma", "seed", ...}],
                  "aggregate": [...]} with one row per (sweep value, seed);
* summary.md     the rows aggregated over seeds (mean ± std) per sweep value;
* eval_returns.npz  the final evaluation's returns per row (an experiment with `returns`):
                  arrays returns (rows, rollouts), gamma and seed, in the order of "rows";
* *.png          plots (see docs/experiments.md), learner.experiments.seed_report.

The same seed gives the same training random numbers for every sweep value (common random
numbers), so differences between γ come from γ and not from the draw. What differs between
the experiments (task, evaluation, table columns, figures) is a `SeedExperiment`, defined
in the experiment's own module (portfolio.py, toy_badminton.py).
"""

from __future__ import annotations

import sys
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from learner import algos
from learner.cli_args import parse_floats, positive_int
from learner.files import read_toml
from learner.objective import RiskObjective, make_updater
from learner.policy import GaussianPolicy
from learner.risk.entropic import entropic_risk
from learner.tasks import PortfolioTask, ToyBadmintonTask
from wampaths import config_dir

__all__ = ["CONFIG_DIR", "SeedExperiment", "load_config", "Settings", "settings_from_config",
           "run_experiment", "train_one", "iterations_to_converge", "aggregate", "RISK_ALGOS", "NEUTRAL_ALGOS"]

CONFIG_DIR = config_dir() / "experiments"  # packaged config/experiments/
RISK_ALGOS = ("rspg", "rsnpg", "rsppo")   # take γ
NEUTRAL_ALGOS = ("vpg", "cmaes")          # no γ: risk-neutral baselines, swept at γ = 0 only
# Convergence: the smoothed curve stays within this fraction of its total improvement.
CONVERGE_TOL = 0.05

SeedTask = PortfolioTask | ToyBadmintonTask
# (task, learned policy, γ of the evaluation, rollouts, rng) -> (row fields, landing samples or None)
Evaluate = Callable[[Any, GaussianPolicy, float, int, np.random.Generator], tuple[dict, "np.ndarray | None"]]


def _no_note(summary: Mapping) -> list[str]:
    return []


@dataclass(frozen=True)
class SeedExperiment:
    """What one seed experiment adds to the shared sweep (its module defines one)."""

    name: str                  # `learner experiment NAME`, and summary["task"]
    config_file: str           # its TOML in config/experiments/
    task: type                 # the task class: task.from_config(config)
    evaluate: Evaluate         # the learned policy's row fields
    columns: tuple[tuple[str, str, int], ...]   # summary.md: (field, heading, digits)
    plots: Callable[[Mapping, Mapping, Path], list[str]]  # (summary, plot data, out) -> file names
    help: str                  # one line in `learner experiment --help`
    description: str           # its own --help
    markdown_note: Callable[[Mapping], list[str]] = _no_note  # lines under summary.md's heading
    markdown_extra: tuple[str, Callable[[Mapping], str]] | None = None  # a last column: (heading, cell)
    # (task, evaluation samples) -> the per-rollout returns of the evaluation, kept in
    # eval_returns.npz so that other measures can be estimated on the same returns later
    returns: Callable[[Any, np.ndarray], np.ndarray] | None = None


def load_config(experiment: SeedExperiment, path: str | Path | None = None) -> dict:
    """Read the experiment's TOML (default: config/experiments/<its config_file>)."""
    p = Path(path) if path is not None else CONFIG_DIR / experiment.config_file
    return read_toml(p, "config")[0]  # a regular file of at most 1 MiB (learner.files)


@dataclass(frozen=True)
class Settings:
    """Everything a sweep needs besides the task; defaults come from the config's [train]."""

    algo: str
    values: tuple[float, ...]          # γ, or ε for REPS
    seeds: tuple[int, ...]
    iterations: int
    rollouts: int
    algo_params: Mapping[str, object] = field(default_factory=dict)
    init_mean: tuple[float, ...] = ()
    init_std: tuple[float, ...] = ()
    eval_rollouts: int = 20000
    curve_samples: int = 2000
    risk_over: str = "joint"
    serves_per_sample: int = 1
    bias_correct: bool = False
    local_width: float = 0.1   # risk_over = "local" (learner.risk.local_model)
    local_degree: int = 2
    measure: str = "entropic"  # "cvar" / "mean_variance": one run per seed at γ = 0, with measure_param
    measure_param: float | None = None

    @property
    def sweep(self) -> str:
        """What the values are: ε for REPS at risk over joint, otherwise γ."""
        return "epsilon" if self.algo == "reps" and self.risk_over == "joint" else "gamma"

    def objective(self, value: float) -> RiskObjective:
        """The estimator of the run at sweep value `value`."""
        if self.risk_over == "joint":
            gamma = value if self.algo in RISK_ALGOS else 0.0
        else:
            gamma = value
        if self.measure != "entropic":
            gamma = 0.0  # γ is the entropic measure's
        return RiskObjective(gamma=gamma, risk_over=self.risk_over,
                             serves_per_sample=self.serves_per_sample, bias_correct=self.bias_correct,
                             measure=self.measure, measure_param=self.measure_param,
                             local_width=self.local_width, local_degree=self.local_degree)

    def updater_params(self, value: float) -> dict:
        """The updater's parameters at sweep value `value`: [algos.<algo>], with ε = value
        for reps at risk over joint (γ reaches the updater through `objective`)."""
        params = dict(self.algo_params)
        if self.algo == "reps" and self.risk_over == "joint":
            params["epsilon"] = value
        return params


def settings_from_config(config: Mapping, dim: int, *, algo: str | None = None,
                         values: Sequence[float] | None = None, seeds: int | None = None,
                         first_seed: int = 0, iterations: int | None = None,
                         rollouts: int | None = None, risk_over: str | None = None,
                         serves_per_sample: int | None = None, measure: str | None = None,
                         measure_param: float | None = None) -> Settings:
    """Merge the config's [train], [policy] and [algos.<algo>] tables with overrides.

    At risk over `system` every algorithm sweeps γ (the risk of ρ_i); REPS then takes its
    KL bound from [algos.reps] epsilon (or a single --epsilons value). A measure other
    than the entropic one (`measure`, `measure_param` over [train] risk_measure and
    risk_alpha / risk_lambda) has no γ: one run per seed.
    """
    train = config.get("train", {})
    policy = config.get("policy", {})
    if not isinstance(train, Mapping) or not isinstance(policy, Mapping):
        raise ValueError("[train] and [policy] must be tables")
    algo = algo or train.get("algo", "rsnpg")
    if algo not in algos.ALGORITHMS:
        raise ValueError(f"unknown algorithm {algo!r}; choose from {sorted(algos.ALGORITHMS)}")
    params = dict(config.get("algos", {}).get(algo, {}))
    epsilons = params.pop("epsilons", None)
    if measure is not None:
        key = {"cvar": "risk_alpha", "mean_variance": "risk_lambda"}.get(measure)
        train = {**train, "risk_measure": measure, **({key: measure_param} if key else {})}
    objective = RiskObjective.from_config(train, 0.0, risk_over=risk_over, serves_per_sample=serves_per_sample)
    if objective.measure != "entropic":
        if values is not None:
            raise ValueError(f"the {objective.measure} measure has no γ or ε to sweep: drop --gammas / --epsilons")
        if objective.risk_over == "joint" and algo not in RISK_ALGOS:
            raise ValueError(f"{algo} takes no risk at risk over joint, so it ignores the {objective.measure} "
                             f"measure: choose {', '.join(RISK_ALGOS)}, or --risk-over system")
        vals: tuple[float, ...] = (0.0,)
    elif objective.risk_over != "joint":
        vals = parse_floats(values if values is not None else train.get("gammas", [0.0]), "gammas")
    elif algo == "reps":
        vals = parse_floats(values if values is not None else epsilons, "reps epsilons")
        if any(v <= 0.0 for v in vals):
            raise ValueError(f"reps epsilons must be > 0, got {list(vals)}")
    elif algo in NEUTRAL_ALGOS:
        if values is not None and any(v != 0.0 for v in values):
            raise ValueError(f"{algo} is risk-neutral and takes no γ (only γ = 0)")
        vals = (0.0,)
    else:
        vals = parse_floats(values if values is not None else train.get("gammas", [0.0]), "gammas")
    n_seeds = positive_int(seeds if seeds is not None else train.get("seeds", 5), "seeds")
    mean = parse_floats(policy.get("init_mean"), "[policy] init_mean")
    std = parse_floats(policy.get("init_std"), "[policy] init_std")
    if len(mean) != dim or len(std) != dim:
        raise ValueError(f"[policy] init_mean and init_std must have {dim} entries, "
                         f"got {len(mean)} and {len(std)}")
    if any(s <= 0.0 for s in std):
        raise ValueError("[policy] init_std must be > 0")
    return Settings(
        algo=algo, values=vals, seeds=tuple(range(first_seed, first_seed + n_seeds)),
        iterations=positive_int(iterations if iterations is not None else train.get("iterations", 100),
                                 "iterations"),
        rollouts=positive_int(rollouts if rollouts is not None else train.get("rollouts", 100), "rollouts"),
        algo_params=params, init_mean=mean, init_std=std,
        eval_rollouts=positive_int(train.get("eval_rollouts", 20000), "[train] eval_rollouts"),
        curve_samples=positive_int(train.get("curve_samples", 2000), "[train] curve_samples"),
        risk_over=objective.risk_over, serves_per_sample=objective.serves_per_sample,
        bias_correct=objective.bias_correct,
        local_width=objective.local_width, local_degree=objective.local_degree,
        measure=objective.measure, measure_param=objective.measure_param,
    )


def iterations_to_converge(curve: Sequence[float], tol: float = CONVERGE_TOL) -> int:
    """First iteration after which the smoothed curve stays within tol·|improvement| of its end.

    The curve (J_γ per iteration) is smoothed by a centred moving average over
    max(3, n/20) iterations; "final" is the mean of its last 10 %. A curve that never moved
    counts as converged at 0.
    """
    c = np.asarray(curve, dtype=float)
    n = c.size
    if n == 0:
        return 0
    w = max(3, n // 20)
    kernel = np.ones(w) / w
    padded = np.concatenate([np.full(w // 2, c[0]), c, np.full(w - 1 - w // 2, c[-1])])
    smooth = np.convolve(padded, kernel, mode="valid")
    final = float(np.mean(smooth[-max(1, n // 10):]))
    band = tol * abs(smooth[0] - final)
    outside = np.flatnonzero(np.abs(smooth - final) > band)
    return 0 if outside.size == 0 else int(outside[-1] + 1)


def _curve_gamma(settings: Settings, value: float) -> float:
    """γ of the learning curve: the run's own γ, 0 (expected return) for reps/vpg/cmaes at
    risk over joint; the γ of ρ at risk over system."""
    return settings.objective(value).gamma


def _seeds(seed: int) -> tuple[np.random.Generator, int, np.random.Generator]:
    """(training rng, curve seed, evaluation rng): independent streams of one seed."""
    train, curve, evaluate = np.random.SeedSequence(seed).spawn(3)
    return (np.random.default_rng(train), int(curve.generate_state(1)[0]),
            np.random.default_rng(evaluate))


def train_one(task: SeedTask, settings: Settings, value: float, seed: int,
              on_iteration: Callable[[], None] | None = None) -> dict:
    """Train one policy; returns {"policy", "curve", "gamma_equiv"} (curve = J_γ per iteration).

    The curve evaluates each iterate's policy on a fixed set of standard normals and task
    noise (the same every iteration), so it is smooth and shows learning, not sampling noise.
    """
    rng, curve_seed, _ = _seeds(seed)
    updater = make_updater(settings.algo, settings.objective(value), settings.updater_params(value))
    objective = settings.objective(value)
    policy = GaussianPolicy(np.array(settings.init_mean), std=np.array(settings.init_std))
    z = np.random.default_rng(curve_seed).standard_normal((settings.curve_samples, task.dim))
    g_curve = _curve_gamma(settings, value)

    def curve_value(p: GaussianPolicy) -> float:
        thetas = p.mean + z @ p.chol.T
        if objective.risk_over != "joint":  # mean ρ over the same θ and the same K serves
            returns, _ = objective.evaluate(task, thetas, np.random.default_rng(curve_seed + 1))
            return objective.estimate(returns)
        return entropic_risk(task.returns(thetas, np.random.default_rng(curve_seed + 1)), g_curve)

    curve = []
    gamma_equiv: list[float | None] = []
    for _ in range(settings.iterations):
        thetas = policy.sample(settings.rollouts, rng)
        returns, _ = objective.evaluate(task, thetas, rng)
        policy, info = objective.update(updater, policy, thetas, returns)
        curve.append(curve_value(policy))
        if "gamma_equiv" in info:
            gamma_equiv.append(None if info["gamma_equiv"] is None else float(info["gamma_equiv"]))
        if on_iteration is not None:
            on_iteration()
    return {"policy": policy, "curve": curve, "gamma_equiv": gamma_equiv}


def run_experiment(experiment: SeedExperiment, settings: Settings, config: Mapping,
                   progress: bool = False) -> tuple[dict, dict]:
    """Run the sweep; returns (summary dict as written to summary.json, plot data).

    Plot data maps each sweep value to its landing samples (toy badminton, pooled over
    seeds) and holds the learning curves; it is not written to JSON.
    """
    task = experiment.task.from_config(config)
    total = len(settings.values) * len(settings.seeds) * settings.iterations
    bar = None
    if progress:
        from tqdm import tqdm
        bar = tqdm(total=total, desc=f"{experiment.name} {settings.algo}", unit="it", file=sys.stderr,
                   dynamic_ncols=True)
    rows = []
    landings: dict[float, list[np.ndarray]] = {}
    eval_returns: list[np.ndarray] = []
    try:
        for value in settings.values:
            for seed in settings.seeds:
                if bar is not None:
                    bar.set_postfix_str(f"{settings.sweep}={value:g} seed={seed}")
                run = train_one(task, settings, value, seed, bar.update if bar is not None else None)
                policy = run["policy"]
                gamma: float | None = settings.objective(value).gamma
                equiv = None
                if settings.algo == "reps":
                    tail = [g for g in run["gamma_equiv"][-max(1, settings.iterations // 10):] if g is not None]
                    equiv = float(np.mean(tail)) if tail else None  # None: η undefined throughout
                    if settings.risk_over == "joint":
                        gamma = equiv
                row: dict = {"gamma": gamma, "seed": seed}
                if settings.algo == "reps":
                    row["epsilon"] = value if settings.risk_over == "joint" else make_updater(
                        settings.algo, settings.objective(value), settings.updater_params(value)).epsilon
                    row["gamma_equiv"] = equiv
                g_eval = 0.0 if gamma is None else gamma
                ev, landing = experiment.evaluate(task, policy, g_eval, settings.eval_rollouts, _seeds(seed)[2])
                row.update(ev)
                if landing is not None and experiment.returns is not None:
                    eval_returns.append(np.asarray(experiment.returns(task, landing), dtype=float))
                if landing is not None:
                    landings.setdefault(value, []).append(landing[: max(1, 20000 // len(settings.seeds))])
                row.update({
                    "iterations_to_converge": iterations_to_converge(run["curve"]),
                    "final_curve_J": run["curve"][-1],
                    "policy_mean": policy.mean.tolist(),
                    "policy_std": policy.std.tolist(),
                    "learning_curve": [float(c) for c in run["curve"]],
                })
                rows.append(row)
    finally:
        if bar is not None:
            bar.close()
    summary = {
        "task": experiment.name,
        "algo": settings.algo,
        "sweep": settings.sweep,
        "settings": {"values": list(settings.values), "seeds": list(settings.seeds),
                     "iterations": settings.iterations, "rollouts": settings.rollouts,
                     "algo_params": dict(settings.algo_params),
                     "eval_rollouts": settings.eval_rollouts, "risk_over": settings.risk_over,
                     "serves_per_sample": settings.serves_per_sample,
                     "bias_correct": settings.bias_correct,
                     "risk_measure": settings.measure, "risk_param": settings.measure_param},
        "rows": rows,
    }
    summary["aggregate"] = aggregate(rows, settings.sweep)
    plot_data = {"landings": {k: np.concatenate(v) for k, v in landings.items()},
                 "task": task}
    if eval_returns and len(eval_returns) == len(rows):
        plot_data["eval_returns"] = {"returns": np.stack(eval_returns),
                                     "gamma": np.array([np.nan if r["gamma"] is None else r["gamma"] for r in rows]),
                                     "seed": np.array([r["seed"] for r in rows])}
    return summary, plot_data


_AGG_SKIP = ("seed", "learning_curve", "policy_mean", "policy_std", "x_des")


def aggregate(rows: Sequence[Mapping], key: str = "gamma") -> list[dict]:
    """Per sweep value: mean and std over seeds of every numeric field (lists element-wise).

    Returns [{key: value, "n": seeds, "<field>": mean, "<field>_sd": std, ...}] sorted by key.
    """
    groups: dict[float, list[Mapping]] = {}
    for r in rows:
        groups.setdefault(float(r[key]) if r[key] is not None else float("nan"), []).append(r)
    out = []
    for value in sorted(groups):
        group = groups[value]
        agg: dict = {key: value, "n": len(group)}
        for name in group[0]:
            if name == key or name in _AGG_SKIP:
                continue
            vals = np.array([np.nan if r[name] is None else r[name] for r in group], dtype=float)
            if np.all(np.isnan(vals)):  # undefined in every seed (e.g. REPS γ_equiv)
                agg[name] = agg[name + "_sd"] = None
                continue
            with np.errstate(invalid="ignore"):
                agg[name] = np.nanmean(vals, axis=0).tolist()
                agg[name + "_sd"] = np.nanstd(vals, axis=0).tolist()
        if "x_des" in group[0]:
            agg["x_des"] = group[0]["x_des"]
        out.append(agg)
    return out

