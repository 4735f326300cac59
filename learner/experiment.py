"""`learner experiment`: the seed paper's simulated experiments (section III) as sweeps.

For every sweep value (γ for the risk-sensitive gradient methods, the KL bound ε for
REPS, just γ = 0 for the risk-neutral VPG and CMA-ES) and every seed, a Gaussian policy
is trained on the task and its final policy evaluated. Outputs go to --out:

* summary.json   {"task", "algo", "sweep", "settings", "rows": [{"gamma", "seed", ...}],
                  "aggregate": [...]} with one row per (sweep value, seed);
* summary.md     the rows aggregated over seeds (mean ± std) per sweep value;
* *.png          plots (see docs/experiments.md).

The same seed gives the same training random numbers for every sweep value (common random
numbers), so differences between γ come from γ and not from the draw.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from learner import algos
from learner import plot_style as ps
from learner.files import FileError, check_out_dir, make_out_dir, read_toml, write_atomic, write_json
from learner.objective import RISK_OVER, RiskObjective
from learner.objective import make_updater
from learner.policy import GaussianPolicy
from wampaths import config_dir
from learner.risk.entropic import entropic_risk
from learner.tasks import TASKS, PortfolioTask, ToyBadmintonTask

__all__ = ["CONFIG_DIR", "CONFIG_FILES", "load_config", "Settings", "settings_from_config",
           "run_experiment", "train_one", "iterations_to_converge", "aggregate", "write_outputs",
           "add_parser"]

CONFIG_DIR = config_dir() / "experiments"  # packaged config/experiments/
CONFIG_FILES = {"portfolio": "portfolio.toml", "toy-badminton": "toy_badminton.toml"}
RISK_ALGOS = ("rspg", "rsnpg", "rsppo")   # take γ
NEUTRAL_ALGOS = ("vpg", "cmaes")          # no γ: risk-neutral baselines, swept at γ = 0 only
# Convergence: the smoothed curve stays within this fraction of its total improvement.
CONVERGE_TOL = 0.05


def load_config(experiment: str, path: str | Path | None = None) -> dict:
    """Read the experiment's TOML (default: config/experiments/<name>.toml)."""
    if experiment not in CONFIG_FILES:
        raise ValueError(f"unknown experiment {experiment!r}; choose from {sorted(CONFIG_FILES)}")
    p = Path(path) if path is not None else CONFIG_DIR / CONFIG_FILES[experiment]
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
        return RiskObjective(gamma=gamma, risk_over=self.risk_over,
                             serves_per_sample=self.serves_per_sample, bias_correct=self.bias_correct,
                             local_width=self.local_width, local_degree=self.local_degree)

    def updater_params(self, value: float) -> dict:
        """The updater's parameters at sweep value `value`: [algos.<algo>], with ε = value
        for reps at risk over joint (γ reaches the updater through `objective`)."""
        params = dict(self.algo_params)
        if self.algo == "reps" and self.risk_over == "joint":
            params["epsilon"] = value
        return params


INT_MAX = 1_000_000  # seeds, iterations, rollouts, serves: more is a typo, not an experiment


def _positive_int(value: object, name: str) -> int:
    """An integer in 1..INT_MAX (an integral float from a config too)."""
    if (isinstance(value, bool) or not isinstance(value, int | float)
            or (isinstance(value, float) and not np.isfinite(value)) or int(value) != value or not 1 <= value <= INT_MAX):
        raise ValueError(f"{name} must be a positive integer (at most {INT_MAX}), got {value!r}")
    return int(value)


def seed_arg(text: str) -> int:
    """argparse type of a first seed: an integer in 0..2^32-1 (numpy's seed range of the runs)."""
    try:
        n = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r}: not an integer") from None
    if not 0 <= n <= 2**32 - 1:
        raise argparse.ArgumentTypeError(f"{n}: must be in 0..2^32-1")
    return n


def float_list_arg(text: str) -> list[float]:
    """argparse type of a comma-separated list of numbers (--gammas -3,0,3): every item a
    finite number, none empty ("1,,2") and none twice ("1,1": a run made twice)."""
    items = [t.strip() for t in text.split(",")]
    if len(text) > 10_000 or len(items) > 1000:
        raise argparse.ArgumentTypeError(f"{len(items)} items; at most 1000")
    if not text.strip() or any(not t for t in items):
        raise argparse.ArgumentTypeError(f"expected a comma-separated list of numbers, got {text!r} (an empty item)")
    try:
        out = [float(t) for t in items]
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a comma-separated list of numbers, got {text!r}") from None
    if not all(np.isfinite(out)):
        raise argparse.ArgumentTypeError(f"{text!r}: every value must be a finite number")
    if len(set(out)) != len(out):
        raise argparse.ArgumentTypeError(f"{text!r}: a value repeats (its runs would be made twice)")
    return out


def parse_floats(value: object, name: str, n: int | None = None) -> tuple[float, ...]:
    """A config list of finite numbers (exactly n of them when n is given), as floats."""
    if not isinstance(value, list | tuple) or not value or (n is not None and len(value) != n):
        what = "a non-empty list of numbers" if n is None else f"a list of {n} numbers"
        raise ValueError(f"{name} must be {what}, got {value!r}")
    out = []
    for v in value:
        if isinstance(v, bool) or not isinstance(v, int | float) or not np.isfinite(v):
            raise ValueError(f"{name} must hold finite numbers, got {v!r}")
        out.append(float(v))
    return tuple(out)


def settings_from_config(config: Mapping, dim: int, *, algo: str | None = None,
                         values: Sequence[float] | None = None, seeds: int | None = None,
                         first_seed: int = 0, iterations: int | None = None,
                         rollouts: int | None = None, risk_over: str | None = None,
                         serves_per_sample: int | None = None) -> Settings:
    """Merge the config's [train], [policy] and [algos.<algo>] tables with overrides.

    At risk over `system` every algorithm sweeps γ (the risk of ρ_i); REPS then takes its
    KL bound from [algos.reps] epsilon (or a single --epsilons value).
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
    objective = RiskObjective.from_config(train, 0.0, risk_over=risk_over, serves_per_sample=serves_per_sample)
    if objective.risk_over != "joint":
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
    n_seeds = _positive_int(seeds if seeds is not None else train.get("seeds", 5), "seeds")
    mean = parse_floats(policy.get("init_mean"), "[policy] init_mean")
    std = parse_floats(policy.get("init_std"), "[policy] init_std")
    if len(mean) != dim or len(std) != dim:
        raise ValueError(f"[policy] init_mean and init_std must have {dim} entries, "
                         f"got {len(mean)} and {len(std)}")
    if any(s <= 0.0 for s in std):
        raise ValueError("[policy] init_std must be > 0")
    return Settings(
        algo=algo, values=vals, seeds=tuple(range(first_seed, first_seed + n_seeds)),
        iterations=_positive_int(iterations if iterations is not None else train.get("iterations", 100),
                                 "iterations"),
        rollouts=_positive_int(rollouts if rollouts is not None else train.get("rollouts", 100), "rollouts"),
        algo_params=params, init_mean=mean, init_std=std,
        eval_rollouts=_positive_int(train.get("eval_rollouts", 20000), "[train] eval_rollouts"),
        curve_samples=_positive_int(train.get("curve_samples", 2000), "[train] curve_samples"),
        risk_over=objective.risk_over, serves_per_sample=objective.serves_per_sample,
        bias_correct=objective.bias_correct,
        local_width=objective.local_width, local_degree=objective.local_degree,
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


def train_one(task: PortfolioTask | ToyBadmintonTask, settings: Settings, value: float, seed: int,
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


def _evaluate_portfolio(task: PortfolioTask, policy: GaussianPolicy, gamma: float) -> dict:
    """Exact mean/std of the learned portfolio x = softmax(μ_θ) and its J_γ = μ − γσ²/2."""
    x = task.weights(policy.mean)
    mean, var = task.analytic(x)
    return {"mean_return": float(mean), "std_return": float(np.sqrt(var)),
            "J_gamma": float(mean - 0.5 * gamma * var), "weights": x.tolist()}


def _evaluate_toy(task: ToyBadmintonTask, policy: GaussianPolicy, gamma: float,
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


def run_experiment(experiment: str, settings: Settings, config: Mapping,
                   progress: bool = False) -> tuple[dict, dict]:
    """Run the sweep; returns (summary dict as written to summary.json, plot data).

    Plot data maps each sweep value to its landing samples (toy badminton, pooled over
    seeds) and holds the learning curves; it is not written to JSON.
    """
    task = TASKS[experiment].from_config(config)
    total = len(settings.values) * len(settings.seeds) * settings.iterations
    bar = None
    if progress:
        from tqdm import tqdm
        bar = tqdm(total=total, desc=f"{experiment} {settings.algo}", unit="it", file=sys.stderr,
                   dynamic_ncols=True)
    rows = []
    landings: dict[float, list[np.ndarray]] = {}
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
                if isinstance(task, PortfolioTask):
                    row.update(_evaluate_portfolio(task, policy, g_eval))
                else:
                    ev, landing = _evaluate_toy(task, policy, g_eval, settings.eval_rollouts,
                                                _seeds(seed)[2])
                    row.update(ev)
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
        "task": experiment,
        "algo": settings.algo,
        "sweep": settings.sweep,
        "settings": {"values": list(settings.values), "seeds": list(settings.seeds),
                     "iterations": settings.iterations, "rollouts": settings.rollouts,
                     "algo_params": dict(settings.algo_params),
                     "eval_rollouts": settings.eval_rollouts, "risk_over": settings.risk_over,
                     "serves_per_sample": settings.serves_per_sample,
                     "bias_correct": settings.bias_correct},
        "rows": rows,
    }
    summary["aggregate"] = aggregate(rows, settings.sweep)
    plot_data = {"landings": {k: np.concatenate(v) for k, v in landings.items()},
                 "task": task}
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


# ---- reports ---------------------------------------------------------------------------

_MD_COLUMNS = {
    "portfolio": [("mean_return", "mean return", 4), ("std_return", "std return", 4),
                  ("J_gamma", "J_γ", 4), ("iterations_to_converge", "iters to conv.", 0)],
    "toy-badminton": [("mean_landing_x", "mean landing x [m]", 3), ("mean_speed", "mean speed [m/s]", 3),
                      ("mean_abs_error", "mean abs error [m]", 3), ("std_landing_x", "landing std [m]", 3),
                      ("iterations_to_converge", "iters to conv.", 0)],
}


def summary_markdown(summary: Mapping) -> str:
    """The aggregated table as Markdown (mean ± std over seeds)."""
    key = summary["sweep"]
    cols = list(_MD_COLUMNS[summary["task"]])
    lines = [f"# {summary['task']} with {summary['algo']}", ""]
    s = summary["settings"]
    lines.append(f"{len(s['seeds'])} seeds, {s['iterations']} iterations × {s['rollouts']} rollouts; "
                 "mean ± std over seeds.")
    if summary["task"] == "toy-badminton" and summary["rows"]:
        lines.append(f"x_des = {summary['rows'][0]['x_des']:g} m.")
    lines.append("")
    head = [key] + (["γ (equiv.)"] if key == "epsilon" else []) + [c[1] for c in cols]
    if summary["task"] == "portfolio":
        head.append("weights")
    lines.append("| " + " | ".join(head) + " |")
    lines.append("|" + "---|" * len(head))
    for agg in summary["aggregate"]:
        cells = [f"{agg[key]:g}"]
        if key == "epsilon":
            cells.append("undefined" if agg["gamma"] is None else f"{agg['gamma']:.3g}")
        for name, _, digits in cols:
            cells.append(f"{agg[name]:.{digits}f} ± {agg[name + '_sd']:.{digits}f}")
        if summary["task"] == "portfolio":
            cells.append(" ".join(f"{w:.2f}" for w in agg["weights"]))
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def _value_colors(key: str, values: Sequence[float]) -> list:
    """γ: the never-white diverging γ scale; ε: the palette in order."""
    if key == "gamma":
        return ps.gamma_colors(values)
    return [ps.PALETTE[i % len(ps.PALETTE)] for i in range(len(values))]


def _gamma_axis(ax: object, key: str, values: Sequence[float]) -> None:
    """Ticks at the swept values, printed as plain numbers."""
    if key == "gamma":
        ps.gamma_axis(ax, values, label="γ  (> 0 risk-averse, < 0 risk-seeking)")
    else:
        ax.set_xscale("log")
        ax.set_xticks(list(values))
        ax.set_xticklabels([f"{v:g}" for v in values])
        ax.minorticks_off()
        ax.set_xlabel("REPS KL bound ε")


def _caption(summary: Mapping) -> str:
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


def _plot_curves(summary: Mapping, path: Path) -> None:
    key = summary["sweep"]
    fig, ax = ps.figure(width=7.5, height=4.5)
    values = [a[key] for a in summary["aggregate"]]
    for value, color in zip(values, _value_colors(key, values)):
        curves = np.array([r["learning_curve"] for r in summary["rows"] if float(r[key]) == value])
        x = np.arange(1, curves.shape[1] + 1)
        ps.band(ax, x, curves, color=color, label=f"{'γ' if key == 'gamma' else 'ε'} = {value:g}")
    ax.set_xlabel("iteration")
    ax.set_ylabel("J_γ of the policy\n(γ of the run; mean return for REPS)")
    ax.set_title(f"{summary['task']}: learning curves", loc="left", fontsize=10)
    ps.legend_outside(ax, fontsize=8)
    ps.save(fig, path, caption_text=_caption(summary) + "; line = mean, band = ± 1 sd over seeds")


def _plot_portfolio(summary: Mapping, task: PortfolioTask, out: Path) -> list[str]:
    key = summary["sweep"]
    aggs = summary["aggregate"]
    sym = "γ" if key == "gamma" else "ε"
    colors = _value_colors(key, [a[key] for a in aggs])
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
    ps.save(fig, out / "frontier.png", caption_text=_caption(summary))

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
    ps.save(fig, out / "weights.png", caption_text=_caption(summary))
    return ["frontier.png", "weights.png"]


def _plot_toy(summary: Mapping, landings: Mapping[float, np.ndarray], out: Path) -> list[str]:
    key = summary["sweep"]
    aggs = summary["aggregate"]
    sym = "γ" if key == "gamma" else "ε"
    x_des = summary["rows"][0]["x_des"]
    fig, (ax1, ax2) = ps.figure(1, 2, width=13, height=4.5)
    pooled = np.concatenate(list(landings.values()))
    span = (min(0.0, float(np.quantile(pooled, 0.001))), float(np.quantile(pooled, 0.995)))
    items = sorted(landings.items())
    for (value, samples), color in zip(items, _value_colors(key, [v for v, _ in items])):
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
    _gamma_axis(ax2, key, vals)
    ax2.set_ylabel("landing x [m]")
    ax2.set_title("Mean landing point vs risk sensitivity (dots: seeds)", loc="left", fontsize=10)
    ps.legend_outside(ax2, fontsize=7)
    ps.save(fig, out / "landing.png", caption_text=_caption(summary))

    fig, ax = ps.figure(width=6.5, height=4.5)
    ax.errorbar(vals, [a["mean_speed"] for a in aggs], yerr=[a["mean_speed_sd"] for a in aggs],
                fmt="o-", color=ps.PALETTE[0], capsize=3, label="mean ± sd over seeds")
    for r in summary["rows"]:
        ax.scatter([r[key]], [r["mean_speed"]], s=8, color=ps.PALETTE[0], alpha=0.4, linewidths=0)
    _gamma_axis(ax, key, vals)
    ax.set_ylabel("mean launch speed |v0| [m/s]")
    ax.set_title("Launch speed vs risk sensitivity (dots: seeds)", loc="left", fontsize=10)
    ps.save(fig, out / "speed.png", caption_text=_caption(summary))
    return ["landing.png", "speed.png"]


def write_outputs(summary: Mapping, plot_data: Mapping, out: str | Path, plots: bool = True) -> list[Path]:
    """Write summary.json, summary.md and (optionally) the plots (PNG + PDF) into `out`."""
    out = make_out_dir(out)
    write_json(out / "summary.json", summary)
    write_atomic(out / "summary.md", summary_markdown(summary))
    written = [out / "summary.json", out / "summary.md"]
    if plots:  # PNG (200 dpi) and PDF of each, learner.plot_style
        names = ["learning_curves.png"]
        _plot_curves(summary, out / "learning_curves.png")
        if summary["task"] == "portfolio":
            names += _plot_portfolio(summary, plot_data["task"], out)
        else:
            names += _plot_toy(summary, plot_data["landings"], out)
        written += [out / n for n in names]
    return written


# ---- command line ------------------------------------------------------------------------

EXAMPLES = """examples:
  learner experiment portfolio --out runs/portfolio
  learner experiment portfolio --algo rspg --gammas=-20,0,20 --seeds 10 --out runs/portfolio_rspg
  learner experiment toy-badminton --out runs/toy
  learner experiment toy-badminton --algo reps --epsilons 0.1,0.5,2 --out runs/toy_reps
  learner experiment toy-badminton --gammas=-10,0,10 --iterations 50 --rollouts 300 --out runs/toy_quick
  learner experiment toy-badminton --risk-over system --serves-per-sample 16 --rollouts 100 --out runs/toy_sys
"""


def _run_cli(args: argparse.Namespace) -> int:
    experiment = args.experiment
    try:
        check_out_dir(args.out)  # before any work: a bad --out is not found after the runs
        config = load_config(experiment, args.config)
        system = (args.risk_over or config.get("train", {}).get("risk_over", "joint")) != "joint"
        if args.gammas is not None and args.algo == "reps" and not system:
            raise ValueError("reps has no γ input at risk over joint (its γ_equiv = −1/η is chosen by "
                             "the KL bound); sweep its KL bound with --epsilons, or use --risk-over system")
        if args.epsilons is not None and (args.algo not in (None, "reps") or system):
            raise ValueError("--epsilons is only for --algo reps at risk over joint "
                             "(at risk over system set [algos.reps] epsilon in the config)")
        task_cls = TASKS[experiment]
        task = task_cls.from_config(config)
        algo = args.algo or ("reps" if args.epsilons is not None else None)
        settings = settings_from_config(
            config, task.dim, algo=algo, values=args.gammas if args.gammas is not None else args.epsilons,
            seeds=args.seeds, first_seed=args.first_seed, iterations=args.iterations, rollouts=args.rollouts,
            risk_over=args.risk_over, serves_per_sample=args.serves_per_sample)
        summary, plot_data = run_experiment(experiment, settings, config, progress=not args.quiet)
    except ValueError as exc:
        print(f"learner experiment {experiment}: error: {exc}", file=sys.stderr)
        return 2
    try:
        written = write_outputs(summary, plot_data, args.out, plots=not args.no_plots)
    except (FileError, OSError) as exc:
        print(f"learner experiment {experiment}: --out {args.out}: cannot write: {exc}", file=sys.stderr)
        return 2
    print(summary_markdown(summary))
    print("wrote " + ", ".join(str(p) for p in written), file=sys.stderr)
    return 0


_HELP = {
    "portfolio": "γ sweep on the Gaussian-asset portfolio",
    "toy-badminton": "γ sweep on the 2-D toy badminton shot",
}
_DESCRIPTIONS = {
    "portfolio": "Seed section III portfolio: a unit of capital over Gaussian assets, x = softmax(θ). "
                 "Per γ: mean and std of the learned portfolio's return and its weights. "
                 "Writes summary.json, summary.md, frontier.png, weights.png, learning_curves.png.",
    "toy-badminton": "Seed section III 2-D toy badminton (eq. 6): choose the launch velocity u so that "
                     "a noisy parabolic shot lands at x_des. Per γ: mean landing x, mean speed, mean "
                     "|error|, iterations to converge. Writes summary.json, summary.md, landing.png, "
                     "speed.png, learning_curves.png.",
}


def add_parser(subparsers: argparse._SubParsersAction) -> argparse.ArgumentParser:
    """Register `experiment` with one sub-subcommand per task."""
    p = subparsers.add_parser(
        "experiment",
        help="the seed paper's simulated experiments (portfolio, 2-D toy badminton) as γ sweeps",
        description=__doc__,
        epilog=EXAMPLES,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    sub = p.add_subparsers(dest="experiment", metavar="EXPERIMENT", required=True)
    for name in CONFIG_FILES:
        e = sub.add_parser(name, help=_HELP[name], description=_DESCRIPTIONS[name],
                           epilog="examples:\n" + "\n".join(
                               line for line in EXAMPLES.splitlines() if f" {name} " in line),
                           formatter_class=argparse.RawDescriptionHelpFormatter)
        e.add_argument("--algo", choices=sorted(algos.ALGORITHMS),
                       help="policy-search algorithm (default: the config's [train] algo, rsnpg)")
        e.add_argument("--gammas", type=float_list_arg, metavar="LIST",
                       help="comma-separated γ values (default: the config's sweep; write --gammas=-5,0,5 "
                            "when the list starts with a minus)")
        e.add_argument("--epsilons", type=float_list_arg, metavar="LIST",
                       help="comma-separated REPS KL bounds ε (reps only; its γ_equiv is reported)")
        e.add_argument("--seeds", type=int, help="number of seeds per sweep value (default: config, 5)")
        e.add_argument("--first-seed", dest="first_seed", type=seed_arg, default=0,
                       help="first seed (seeds are FIRST..FIRST+N-1; default 0)")
        e.add_argument("--iterations", type=int, help="policy updates per run (default: config)")
        e.add_argument("--rollouts", type=int, help="policy samples θ per iteration (default: config)")
        e.add_argument("--risk-over", dest="risk_over", choices=RISK_OVER,
                       help="joint: J_γ over exploration and system noise pooled (the seed's); system: "
                            "J_γ over each θ's own K serves, risk-neutral over θ; local: as system, "
                            "through a model of ρ near the mean ([train] local_width, local_degree) "
                            "(default: config [train] risk_over, joint)")
        e.add_argument("--serves-per-sample", dest="serves_per_sample", type=int, metavar="K",
                       help="serves (system-noise draws) per θ; the same K for every θ at risk over "
                            "system (default: config [train] serves_per_sample; 1 joint, 16 system)")
        e.add_argument("--config", help=f"experiment TOML (default: config/experiments/{CONFIG_FILES[name]})")
        e.add_argument("--out", required=True, help="output directory (summary.json, summary.md, PNGs)")
        e.add_argument("--no-plots", dest="no_plots", action="store_true", help="skip the PNG plots")
        e.add_argument("--quiet", action="store_true", help="no progress bar")
        e.set_defaults(func=_run_cli)
    from learner import experiment_risk_over  # the joint-vs-system demonstration (its own options)
    experiment_risk_over.add_parser(sub)
    from learner import experiment_wam_risk  # the WAM experiment (runs controllers; its own options)
    experiment_wam_risk.add_parser(sub)
    return p
