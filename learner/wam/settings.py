"""`learner train`'s settings: every flag and task-config key checked before anything runs.

A bad value is a `UsageError` whose message names the flag (``--rollouts 0``) or the
file and key (``config/tasks/x.toml:41: [demo] time_offset``) and what is allowed; the
CLI prints it on one line and exits 2. Keys are never silently defaulted: a table the
learner reads must hold every key it needs, and an unknown key (a typo) is an error that
lists the allowed ones.
"""

from __future__ import annotations

import argparse
import inspect
import math
import os
import re
import tomllib
from dataclasses import asdict, dataclass, field, fields
from pathlib import Path
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from learner.algos import PolicyUpdater

__all__ = ["UsageError", "TrainOptions", "TrainSettings", "check_task_file", "check_flags", "MIN_ROLLOUTS", "max_workers",
           "RESUME_FIXED", "RESUME_FREE", "check_resume", "ALGO_PARAM_FLAGS", "parse_set", "algo_overrides",
           "check_algo_flags", "takes_gamma"]


class UsageError(Exception):
    """Bad input: printed as one line, exit code 2."""


# Keys of each task-config table (the sim tables mirror sim/wam_config.c, which rt_ctrl
# checks the same way). Every key listed is required except those in _OPTIONAL.
TASK_KEYS: dict[str, tuple[str, ...]] = {
    "court": ("net_x", "net_height", "half_length", "half_width"),
    "shuttle": ("mass", "aero_length", "gravity", "aero_length_sigma", "restitution_sigma"),
    "serve": ("position", "speed", "elevation", "azimuth", "speed_sigma", "elevation_sigma", "azimuth_sigma",
              "launch_time", "launch_time_sigma", "speed_range", "elevation_range", "azimuth_range",
              "height_range", "launch_time_range"),
    "rollout": ("max_time", "dt_shuttle"),
    "reward": ("kind", "x_des", "miss_penalty", "miss_scale"),
    "dmp": ("n_basis", "alpha_y", "beta_y", "alpha_x", "follow_through"),
    "demo": ("hit_x", "x_land", "out_elevation", "aim_offset", "time_offset", "q_pref", "ik_posture_weight",
             "speed_fraction", "limit_margin", "windup", "bump", "bump_time", "follow_time"),
    "policy": ("std_weights", "std_q_hit", "std_t_hit", "std_speed_scale"),
    "train": ("algo", "gamma", "iterations", "rollouts", "workers", "eval_rollouts", "eval_initial", "seed",
              "reject_penalty", "rate_hz", "heartbeat_timeout_s", "startup_timeout_s", "result_timeout_s",
              "max_attempts", "depth", "realtime", "risk_over", "serves_per_sample", "local_width", "local_degree"),
}
# Optional keys: system variability beyond the launch noise (sim/serve.c, 0 when absent),
# the learnable hitting-velocity scale (learner.wam.theta_speed) and the risk estimator
# (learner.objective; joint with one serve per sample when absent).
_OPTIONAL = {("train", "realtime"), ("shuttle", "aero_length_sigma"), ("shuttle", "restitution_sigma"),
             ("serve", "launch_time_sigma"), ("policy", "std_speed_scale"), ("train", "risk_over"),
             ("train", "serves_per_sample"), ("serve", "speed_range"), ("serve", "elevation_range"),
             ("serve", "azimuth_range"), ("serve", "height_range"), ("serve", "launch_time_range"),
             ("train", "local_width"), ("train", "local_degree")}
# [train] keys that are pool mechanics, not part of the experiment.
_POOL_KEYS = ("rate_hz", "heartbeat_timeout_s", "startup_timeout_s", "result_timeout_s", "max_attempts", "depth",
              "realtime")

MIN_ROLLOUTS = {"cmaes": 4}  # CMA-ES's smallest population; the others need 2 (a spread)
MIN_ROLLOUTS_DEFAULT = 2
MAX_ROLLOUTS = 100_000
MAX_ITERATIONS = 100_000
MAX_EVAL = 100_000
MAX_ATTACH = 256


def max_workers() -> int:
    """Controllers `learner train` will start: 4 per core (a sim controller idles between
    rollouts, but more than this only makes them wait for the CPU)."""
    return 4 * (os.cpu_count() or 1)


def _line_of(text: str, table: str, key: str | None) -> int | None:
    """Line (1-based) of `key` inside `[table]` (or of the header when key is None)."""
    header = re.compile(r"^\s*\[\s*" + re.escape(table) + r"\s*\]\s*(#.*)?$")
    any_header = re.compile(r"^\s*\[")
    inside = False
    for n, line in enumerate(text.splitlines(), 1):
        if header.match(line):
            if key is None:
                return n
            inside = True
            continue
        if inside and any_header.match(line):
            inside = False
        if inside and re.match(r"^\s*\"?" + re.escape(key) + r"\"?\s*=", line):
            return n
    return None


def _where(path: Path, text: str, table: str, key: str | None = None) -> str:
    line = _line_of(text, table, key)
    loc = f"{path}:{line}" if line else str(path)
    return f"{loc}: [{table}]" + (f" {key}" if key else "")


def read_toml(path: Path, what: str) -> tuple[dict, str]:
    """(parsed, text) of a config file, or UsageError naming the file (and line)."""
    from learner.files import FileError, read_toml as read_bounded

    try:  # a regular file of at most 1 MiB, never a FIFO or a device (learner.files)
        return read_bounded(Path(path), what)
    except FileError as exc:
        raise UsageError(str(exc)) from None


def _algo_params(algo: str) -> tuple[str, ...]:
    from learner import algos

    cls = algos.ALGORITHMS[algo]
    return tuple(n for n in inspect.signature(cls.__init__).parameters if n not in ("self", "gamma"))


def check_task_file(path: Path) -> tuple[dict, str]:
    """Parse the task file and check its tables and keys (names, presence, [train] values)."""
    from learner import algos

    raw, text = read_toml(path, "task config")
    for table, keys in TASK_KEYS.items():
        t = raw.get(table)
        if t is None:
            raise UsageError(f"{path}: [{table}] table missing (keys: {', '.join(keys)})")
        if not isinstance(t, dict):
            raise UsageError(f"{path}: {table} must be a table")
        for k, v in t.items():
            if isinstance(v, dict) and table == "train":
                if k not in algos.ALGORITHMS:
                    raise UsageError(f"{_where(path, text, f'train.{k}')}: unknown algorithm table; "
                                     f"allowed: {', '.join(f'[train.{a}]' for a in sorted(algos.ALGORITHMS))}")
                allowed = _algo_params(k)
                for pk in v:
                    if pk not in allowed:
                        raise UsageError(f"{_where(path, text, f'train.{k}', pk)}: unknown key; allowed: "
                                         f"{', '.join(allowed) or '(none)'}")
                continue
            if k not in keys:
                raise UsageError(f"{_where(path, text, table, k)}: unknown key; allowed: {', '.join(keys)}")
        for k in keys:
            if k not in t and (table, k) not in _OPTIONAL:
                raise UsageError(f"{_where(path, text, table)}: key {k} missing (no default: it is part of the "
                                 "experiment)")
    extra = sorted(set(raw) - set(TASK_KEYS) - {"can"})
    if extra:
        raise UsageError(f"{_where(path, text, extra[0])}: unknown table; allowed: "
                         f"{', '.join(f'[{t}]' for t in TASK_KEYS)}")
    _check_numbers(path, text, raw)
    return raw, text


def _num(path: Path, text: str, table: str, key: str, value: Any, *, integer: bool = False,
         lo: float | None = None, hi: float | None = None, lo_open: bool = False) -> None:
    ok_type = isinstance(value, int) if integer else isinstance(value, (int, float))
    if isinstance(value, bool) or not ok_type:
        kind = "an integer" if integer else "a number"
        raise UsageError(f"{_where(path, text, table, key)} = {value!r}: must be {kind}")
    v = float(value)
    bad = not math.isfinite(v) or (lo is not None and (v <= lo if lo_open else v < lo)) or (hi is not None and v > hi)
    if bad:
        rng = f"{'(' if lo_open else '['}{lo if lo is not None else '-inf'}, {hi if hi is not None else 'inf'}]"
        raise UsageError(f"{_where(path, text, table, key)} = {value!r}: must be finite and in {rng}")


def _check_numbers(path: Path, text: str, raw: dict) -> None:
    from learner import algos

    t = raw["train"]
    if t["algo"] not in algos.ALGORITHMS:
        raise UsageError(f"{_where(path, text, 'train', 'algo')} = {t['algo']!r}: choose from "
                         f"{', '.join(sorted(algos.ALGORITHMS))}")
    n = lambda k, **kw: _num(path, text, "train", k, t[k], **kw)  # noqa: E731
    n("gamma")
    n("iterations", integer=True, lo=1, hi=MAX_ITERATIONS)
    n("rollouts", integer=True, lo=MIN_ROLLOUTS.get(t["algo"], MIN_ROLLOUTS_DEFAULT), hi=MAX_ROLLOUTS)
    n("workers", integer=True, lo=1, hi=max_workers())
    n("eval_rollouts", integer=True, lo=0, hi=MAX_EVAL)
    n("eval_initial", integer=True, lo=0, hi=MAX_EVAL)
    n("seed", integer=True, lo=0, hi=2**63 - 1)
    n("reject_penalty", lo=0, lo_open=True)
    n("rate_hz", lo=50, hi=2000)
    for k in ("heartbeat_timeout_s", "startup_timeout_s", "result_timeout_s"):
        n(k, lo=0, lo_open=True, hi=3600)
    n("max_attempts", integer=True, lo=1, hi=100)
    n("depth", integer=True, lo=1, hi=3)
    if "realtime" in t and not isinstance(t["realtime"], bool):
        raise UsageError(f"{_where(path, text, 'train', 'realtime')} = {t['realtime']!r}: must be true or false")
    p = raw["policy"]
    for k in ("std_weights", "std_t_hit"):
        _num(path, text, "policy", k, p[k], lo=0, lo_open=True)
    for v in (p["std_q_hit"] if isinstance(p["std_q_hit"], list) else [p["std_q_hit"]]):
        _num(path, text, "policy", "std_q_hit", v, lo=0, lo_open=True)
    if "std_speed_scale" in p:
        _num(path, text, "policy", "std_speed_scale", p["std_speed_scale"], lo=0, lo_open=True, hi=0.5)
    if "risk_over" in t and t["risk_over"] not in ("joint", "system", "local"):
        raise UsageError(f"{_where(path, text, 'train', 'risk_over')} = {t['risk_over']!r}: must be \"joint\", "
                         "\"system\" or \"local\"")
    if "serves_per_sample" in t:
        n("serves_per_sample", integer=True, lo=1, hi=1000)
        if t.get("risk_over", "joint") in ("system", "local") and t["serves_per_sample"] < 2:
            raise UsageError(f"{_where(path, text, 'train', 'serves_per_sample')} = {t['serves_per_sample']}: "
                             f"risk_over = \"{t['risk_over']}\" needs at least 2 serves per sample")
    if "local_width" in t:
        n("local_width", lo=0, lo_open=True)
    if "local_degree" in t:
        n("local_degree", integer=True, lo=1, hi=2)
    _num(path, text, "dmp", "n_basis", raw["dmp"]["n_basis"], integer=True, lo=1, hi=50)


@dataclass(kw_only=True)
class TrainOptions:
    """One `learner train` run, as the CLI's flags give it or a library caller does: the
    experiment settings that override the task config's [train] table (None: the
    table's value), the config files (None: the packaged ones), the run directory and
    how the controllers are found. Fields in flag order (the run store keeps them as
    its "args")."""

    task: str = "wam-badminton"
    config: str | Path | None = None
    robot: str | Path | None = None
    tool: str | Path | None = None
    algo: str | None = None
    gamma: float | None = None
    # [train.<algo>] parameters: --epsilon (reps), --kl-bound (rsnpg), --sigma0 (cmaes), and
    # any one as "train.ALGO.KEY=VALUE" (--set)
    epsilon: float | None = None
    kl_bound: float | None = None
    sigma0: float | None = None
    set: list[str] | None = None
    iterations: int | None = None
    rollouts: int | None = None
    workers: int | None = None
    attach: bool = False
    eval_rollouts: int | None = None
    eval_initial: int | None = None
    rt_ctrl: str | Path = field(default_factory=lambda: _rt_ctrl_binary())
    seed: int | None = None
    risk_over: str | None = None
    serves_per_sample: int | None = None
    out: str | Path
    resume: bool = False
    quiet: bool = False
    verbose: bool = False
    lcm_url: str | None = None  # the learner's, its workers' and its log's LCM provider
    no_lcm_log: bool = False  # True: no RUN/lcm.log.NN (docs/lcm.md)
    lab_key: str | None = None  # key file authenticating every message (lcmtypes/auth.py); else $WAM_LAB_KEY

    @classmethod
    def from_namespace(cls, ns: argparse.Namespace) -> "TrainOptions":
        """The options of parsed `learner train` flags (every flag is a field)."""
        return cls(**{f.name: getattr(ns, f.name) for f in fields(cls)})

    def as_args(self) -> dict:
        """The options as JSON values, paths as strings."""
        return {k: (str(v) if isinstance(v, Path) else v) for k, v in asdict(self).items()}


def _rt_ctrl_binary() -> str:
    from wampaths import rt_ctrl_binary

    return rt_ctrl_binary()


@dataclass
class TrainSettings:
    """What defines an experiment (stored in the run's meta "settings")."""

    algo: str
    gamma: float
    iterations: int
    rollouts: int
    workers: int
    eval_rollouts: int
    eval_initial: int
    seed: int
    algo_params: dict
    reject_penalty: float
    # The risk estimator (learner.objective.RiskObjective); runs stored before it have the
    # defaults: joint, one serve per sample.
    risk_over: str = "joint"
    serves_per_sample: int = 1
    # risk_over = "local" (learner.risk.local_model): the model's width (θ units) and degree.
    local_width: float = 0.1
    local_degree: int = 2

    @classmethod
    def resolve(cls, args: TrainOptions, table: dict) -> "TrainSettings":
        """Flags where given, else the (already checked) [train] table."""
        def pick(name: str) -> Any:
            v = getattr(args, name, None)
            return table[name] if v is None else v

        algo = str(pick("algo"))
        risk_over = str(pick("risk_over") if getattr(args, "risk_over", None) else table.get("risk_over", "joint"))
        k = getattr(args, "serves_per_sample", None)
        k = int(k if k is not None else table.get("serves_per_sample", 1 if risk_over == "joint" else 16))
        return cls(
            algo=algo,
            gamma=float(pick("gamma")),
            iterations=int(pick("iterations")),
            rollouts=int(pick("rollouts")),
            workers=int(pick("workers")),
            eval_rollouts=int(pick("eval_rollouts")),
            eval_initial=int(pick("eval_initial")),
            seed=int(pick("seed")),
            algo_params={**dict(table.get(algo, {})), **algo_overrides(args, algo)},
            reject_penalty=float(table["reject_penalty"]),
            risk_over=risk_over,
            serves_per_sample=k,
            local_width=float(table.get("local_width", 0.1)),
            local_degree=int(table.get("local_degree", 2)),
        )

    def as_dict(self) -> dict:
        return asdict(self)

    def updater(self) -> "PolicyUpdater":
        """The updater (learner.objective.make_updater) with the [train.<algo>] parameters,
        and the run's γ for the algorithms that weight by γ (risk over the joint; over the
        system they weight the ρ_i at γ = 0, learner.wam.risk_batch)."""
        from learner.objective import RiskObjective, make_updater

        mode = self.risk_over
        objective = RiskObjective(self.gamma, mode, max(self.serves_per_sample, 1 if mode == "joint" else 2),
                                  local_width=self.local_width, local_degree=self.local_degree)
        return make_updater(self.algo, objective, self.algo_params)


def check_flags(args: TrainOptions) -> None:
    """Flag values that are wrong whatever the config says."""
    def bad(flag: str, value: Any, allowed: str) -> UsageError:
        return UsageError(f"--{flag} {value}: {allowed}")

    if args.gamma is not None and not math.isfinite(args.gamma):
        raise bad("gamma", args.gamma, "must be a finite number (> 0 risk-averse, < 0 risk-seeking)")
    if args.iterations is not None and not 1 <= args.iterations <= MAX_ITERATIONS:
        raise bad("iterations", args.iterations, f"must be in 1..{MAX_ITERATIONS}")
    if args.rollouts is not None:
        algo = args.algo
        lo = MIN_ROLLOUTS.get(algo, MIN_ROLLOUTS_DEFAULT) if algo else MIN_ROLLOUTS_DEFAULT
        if not lo <= args.rollouts <= MAX_ROLLOUTS:
            who = f"{algo} needs" if algo in MIN_ROLLOUTS else "an update needs"
            raise bad("rollouts", args.rollouts, f"must be in {lo}..{MAX_ROLLOUTS} ({who} at least {lo} per iteration)")
    for flag in ("eval_rollouts", "eval_initial"):
        v = getattr(args, flag)
        if v is not None and not 0 <= v <= MAX_EVAL:
            raise bad(flag.replace("_", "-"), v, f"must be in 0..{MAX_EVAL} (0: no evaluation)")
    k = getattr(args, "serves_per_sample", None)
    if k is not None and not 1 <= k <= 1000:
        raise bad("serves-per-sample", k, "must be in 1..1000")
    if getattr(args, "risk_over", None) in ("system", "local") and k is not None and k < 2:
        raise bad("serves-per-sample", k, f"--risk-over {args.risk_over} needs at least 2 serves per sample")
    if args.seed is not None and not 0 <= args.seed <= 2**63 - 1:
        raise bad("seed", args.seed, "must be an integer in 0..2^63-1")
    if args.workers is not None:
        hi = MAX_ATTACH if args.attach else max_workers()
        why = "controllers to attach to" if args.attach else f"4 per core on this machine's {os.cpu_count()} cores"
        if not 1 <= args.workers <= hi:
            raise bad("workers", args.workers, f"must be in 1..{hi} ({why})")
    from learner.files import FileError, check_out_dir

    try:  # a folder or nothing yet, in an existing folder; never / (learner.files)
        check_out_dir(args.out if args.out is not None else "", "--out")
    except FileError as exc:
        raise UsageError(str(exc)) from None


def check_settings(s: TrainSettings, where: str) -> None:
    """The resolved settings (flags over [train]): the combination must work. `where`
    names the source of the rollouts ("--rollouts" or "file: [train] rollouts =")."""
    lo = MIN_ROLLOUTS.get(s.algo, MIN_ROLLOUTS_DEFAULT)
    if s.rollouts < lo:
        raise UsageError(f"{where} {s.rollouts}: {s.algo} needs at least {lo} rollouts per iteration")
    if s.risk_over in ("system", "local") and s.serves_per_sample < 2:
        raise UsageError(f"risk_over {s.risk_over} with serves_per_sample {s.serves_per_sample}: needs at least 2 serves "
                         "per sample (J_γ of one return is that return)")


# ---- algorithm parameters on the command line ---------------------------------------------
# Flags for the parameters a sweep changes most; any other one is `--set train.ALGO.KEY=VALUE`.
ALGO_PARAM_FLAGS: dict[str, str] = {"epsilon": "reps", "kl_bound": "rsnpg", "sigma0": "cmaes"}


def takes_gamma(algo: str) -> bool:
    """True if the algorithm's update uses γ (rspg, rsnpg, rsppo); REPS, CMA-ES and VPG do not."""
    from learner import algos

    return "gamma" in inspect.signature(algos.ALGORITHMS[algo].__init__).parameters


def _set_value(text: str) -> Any:
    """A --set value as TOML reads it (0.3, true, [1, 2], "x"); a bare word is a string."""
    try:
        return tomllib.loads(f"v = {text}")["v"]
    except tomllib.TOMLDecodeError:
        return text


def parse_set(items: list[str] | None) -> dict[tuple[str, str], Any]:
    """--set train.ALGO.KEY=VALUE (or ALGO.KEY=VALUE) items as {(algo, key): value}."""
    from learner import algos

    out: dict[tuple[str, str], Any] = {}
    for item in items or []:
        name, eq, value = item.partition("=")
        parts = name.strip().split(".")
        if parts and parts[0] == "train":
            parts = parts[1:]
        if not eq or len(parts) != 2 or not value.strip():
            raise UsageError(f"--set {item}: expected train.ALGO.KEY=VALUE, e.g. --set train.reps.epsilon=0.3 "
                             "(the other train settings have flags: --gamma, --iterations, ...)")
        algo, key = parts
        if algo not in algos.ALGORITHMS:
            raise UsageError(f"--set {item}: unknown algorithm {algo!r}; allowed: {', '.join(sorted(algos.ALGORITHMS))}")
        allowed = _algo_params(algo)
        if key not in allowed:
            raise UsageError(f"--set {item}: {algo} has no parameter {key!r}; allowed: {', '.join(allowed) or '(none)'}")
        out[(algo, key)] = _set_value(value.strip())
    return out


def algo_overrides(args: "TrainOptions | argparse.Namespace", algo: str) -> dict:
    """The [train.<algo>] values the command line sets (--epsilon, --kl-bound, --sigma0, --set)."""
    got = {k: v for (a, k), v in parse_set(getattr(args, "set", None)).items() if a == algo}
    for key in ALGO_PARAM_FLAGS:
        v = getattr(args, key, None)
        if v is not None and key in _algo_params(algo):
            got[key] = float(v)
    return got


def check_algo_flags(args: "TrainOptions | argparse.Namespace", algo: str, table: dict | None = None) -> None:
    """A setting the run's algorithm ignores is an error, not a silent no-op: --gamma for an
    algorithm without γ (REPS: γ_equiv = −1/η follows from its KL bound ε; CMA-ES and VPG are
    risk-neutral), --epsilon / --kl-bound / --sigma0 / --set for a parameter it does not have."""
    g = getattr(args, "gamma", None)
    if g is not None and not takes_gamma(algo):
        why = ("its γ_equiv = −1/η follows from the KL bound epsilon (--epsilon)" if algo == "reps"
               else "it is risk-neutral")
        raise UsageError(f"--gamma {g:g}: {algo} ignores γ ({why}); drop --gamma or choose rspg, rsnpg or rsppo "
                         "(J_γ is reported at the task config's [train] gamma)")
    for key in ALGO_PARAM_FLAGS:
        v = getattr(args, key, None)
        if v is not None:
            if key not in _algo_params(algo):
                has = [a for a in sorted(_algos()) if key in _algo_params(a)]
                raise UsageError(f"--{key.replace('_', '-')} {v:g}: {algo} has no {key} (it is a parameter of "
                                 f"{', '.join(has)}); drop it or choose that --algo")
            if not math.isfinite(v) or v <= 0:
                raise UsageError(f"--{key.replace('_', '-')} {v:g}: must be a finite number > 0")
    for (a, k), _v in parse_set(getattr(args, "set", None)).items():
        if a != algo:
            raise UsageError(f"--set train.{a}.{k}: the run's algorithm is {algo}, which ignores [train.{a}]; "
                             f"set train.{algo}.KEY or choose --algo {a}")
    over = algo_overrides(args, algo)
    if table is not None and over:
        from learner import algos

        try:  # the algorithm's own checks, so a bad value is named by its flag before anything starts
            algos.ALGORITHMS[algo](**{**dict(table.get(algo, {})), **over})
        except (TypeError, ValueError) as exc:
            names = ", ".join(f"train.{algo}.{k}={v!r}" for k, v in over.items())
            raise UsageError(f"{names}: {exc}") from None


def _algos() -> dict:
    from learner import algos

    return algos.ALGORITHMS


# ---- resume --------------------------------------------------------------------------------
# A resumed run is the same experiment: these settings (flags or config) cannot change.
RESUME_FIXED = ("algo", "gamma", "rollouts", "eval_rollouts", "eval_initial", "seed", "algo_params", "reject_penalty",
                "risk_over", "serves_per_sample", "local_width", "local_degree")
# These may: the number of controllers and how they are found change nothing in the results;
# --iterations may grow (the run is extended; the earlier final evaluation stays stored).
RESUME_FREE = ("workers", "attach", "rt_ctrl", "quiet", "verbose", "iterations")


def check_resume(stored: dict, args: TrainOptions, done_iterations: int) -> dict:
    """The settings to continue with: the stored ones, with the allowed flags applied;
    UsageError naming the flag, the stored and the new value for anything else."""
    s = dict(stored)
    for name in RESUME_FIXED:
        v = getattr(args, name, None)
        if v is not None and v != stored.get(name):
            raise UsageError(f"--{name.replace('_', '-')} {v}: the run in --out was made with {stored.get(name)!r}; "
                             "--resume continues the same experiment (start a new --out to change it)")
    over = algo_overrides(args, str(stored.get("algo")))
    changed = {k: v for k, v in over.items() if stored.get("algo_params", {}).get(k) != v}
    if changed:
        k, v = next(iter(changed.items()))
        raise UsageError(f"train.{stored.get('algo')}.{k} = {v!r}: the run in --out was made with "
                         f"{stored.get('algo_params', {}).get(k)!r}; --resume continues the same experiment "
                         "(start a new --out to change it)")
    if args.iterations is not None:
        if args.iterations < max(done_iterations, 1):
            raise UsageError(f"--iterations {args.iterations}: the run in --out has {done_iterations} iterations done "
                             f"(stored --iterations {stored['iterations']}); --resume can keep or extend it, not cut it")
        s["iterations"] = int(args.iterations)
    if args.workers is not None:
        s["workers"] = int(args.workers)
    return s
