"""Which risk the policy update optimises: over everything (`joint`) or over the system only.

A batch is N policy samples θ_i ~ π, each played on K serves (system-noise draws), giving
an (N, K) matrix of returns R_ik. The two estimators turn it into what the updater sees:

* ``joint`` (the seed paper's, and the default): J_γ = −(1/γ) log E_{θ~π, ξ}[exp(−γR)].
  The N·K pairs (θ_i, R_ik) are pooled, each θ_i repeated K times, and the updater applies
  its own γ-weighting over them. Serves are drawn independently for every rollout. The
  spread of R inside a batch is exploration plus system noise, so exploration counts as
  risk.
* ``system``: J = E_{θ~π}[ρ(θ)] with ρ(θ) = J_γ(R | θ), the entropic risk over the
  system's noise alone. Every θ_i of an iteration is played on the *same* K serve seeds
  (common random numbers); the sample's value is the plug-in ρ_i = −(1/γ) log mean_k
  exp(−γR_ik) (optionally bias-corrected, see `learner.risk.entropic.plugin_bias_correction`), and
  the updater gets one (θ_i, ρ_i) per sample and is risk-neutral over them: exploration is
  search, not risk, so its own γ-weighting must not be applied a second time.
* ``local``: ρ near the mean rather than averaged over π. The batch is played as under
  ``system``; a polynomial model of ρ is fitted to the (θ_i, ρ_i), importance-weighted to
  N(μ, diag(h²)) with h = min(`local_width`, σ), and the updater gets the model linearised
  at the mean, so its optimum does not move with the exploration width
  (`learner.risk.local_model`).

How each algorithm consumes the values (`update_inputs` + `make_updater`):

| algo   | joint: sees (θ_i repeated, R_ik), N·K values | system: sees (θ_i, ρ_i), N values      |
|--------|-----------------------------------------------|----------------------------------------|
| rspg   | eq. 3 at γ (weights softmax(−γR))             | eq. 3 at γ = 0: ∇ mean_i ρ_i, baseline ρ̄ |
| rsnpg  | natural eq. 3 at γ                            | natural gradient of mean ρ (γ = 0)     |
| rsppo  | PPO on the entropic advantage at γ            | PPO on the advantage ρ_i − ρ̄ (γ = 0)  |
| reps   | dual over the R_ik (γ_equiv = −1/η)           | dual over the ρ_i; exp(ρ_i/η) weights  |
| cmaes  | ranks of the R_ik (population N·K)            | ranks of the ρ_i                       |
| vpg    | mean_i ∇log π · R_ik, no baseline             | mean_i ∇log π · ρ_i, no baseline       |

REPS and CMA-ES keep their own rank/temperature weighting in both modes: under `system` it
acts on ρ, which already holds the risk. The derivation (what the system gradient
estimates, its O(1/K) bias and why CRN helps) is in docs/algorithms.md.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Protocol

import numpy as np

from learner import algos
from learner.risk.entropic import check_gamma, entropic_risk, entropic_risk_rows, plugin_bias_correction
from learner.risk.measures import MEASURES, Entropic, RiskMeasure, make_measure

__all__ = ["RISK_OVER", "CRN_MODES", "GAMMA_ALGOS", "RiskObjective", "NoiseTask", "sample_values",
           "make_updater", "exact_objective"]

RISK_OVER = ("joint", "system", "local")
CRN_MODES = ("system", "local")  # ρ_i per sample over K common serves
GAMMA_ALGOS = ("rspg", "rsnpg", "rsppo")  # updaters with their own γ-weighting over samples


class NoiseTask(Protocol):
    """What `RiskObjective.evaluate` needs: returns from θ and explicit system-noise draws."""

    dim: int

    def draw_noise(self, n: int, rng: np.random.Generator) -> np.ndarray: ...

    def returns_with_noise(self, thetas: np.ndarray, noise: np.ndarray) -> np.ndarray: ...

    def returns(self, thetas: np.ndarray, rng: np.random.Generator) -> np.ndarray: ...


def _check_risk_over(value: object) -> str:
    if value not in RISK_OVER:
        raise ValueError(f"risk_over must be one of {RISK_OVER}, got {value!r}")
    return str(value)


def sample_values(returns: np.ndarray, gamma: float, risk_over: str,
                  bias_correct: bool = False, measure: RiskMeasure | None = None) -> np.ndarray:
    """Per-sample values of an (N, K) return matrix for each estimator.

    joint: the N·K returns, row-major (sample i's K returns together), for the updater to
    weight at γ. system: ρ_i = plug-in J_γ of row i (minus its first-order bias if
    `bias_correct`), N values for a risk-neutral update.
    """
    mode = _check_risk_over(risk_over)
    r = np.asarray(returns, dtype=float)
    if r.ndim != 2:
        raise ValueError(f"returns must be an (N, K) matrix (samples × serves), got shape {r.shape}")
    if mode == "joint":
        return np.array(r.ravel(), dtype=float)
    if measure is not None and not isinstance(measure, Entropic):
        if bias_correct:
            raise ValueError("bias_correct is the entropic plug-in's correction; "
                             f"the {measure.name} measure has none")
        return measure.rows(r)
    rho = entropic_risk_rows(r, gamma)
    if bias_correct:
        rho = rho - plugin_bias_correction(r, gamma)
    return rho


@dataclass(frozen=True)
class RiskObjective:
    """The risk estimator of a run: γ, joint or system, K serves per sample.

    Build it from a config table with `from_config` (keys `risk_over`, `serves_per_sample`,
    `bias_correct`, `risk_measure` with `risk_alpha` or `risk_lambda`) and give it the run's γ.
    `measure` is "entropic" (J_γ, the default), "cvar" (`measure_param` = α) or
    "mean_variance" (`measure_param` = λ); the last two need γ = 0.
    """

    gamma: float = 0.0
    risk_over: str = "joint"
    serves_per_sample: int = 1
    bias_correct: bool = False
    measure: str = "entropic"
    measure_param: float | None = None
    local_width: float = 0.1   # risk_over = "local": the model's width h (θ units)
    local_degree: int = 2      # risk_over = "local": degree of the model (1 or 2)

    def __post_init__(self) -> None:
        object.__setattr__(self, "gamma", check_gamma(self.gamma))
        if self.measure not in MEASURES:
            raise ValueError(f"risk measure {self.measure!r}: choose from {', '.join(MEASURES)}")
        if self.measure != "entropic":
            if self.gamma != 0.0:
                raise ValueError(f"gamma = {self.gamma:g} with the {self.measure} measure: γ is the entropic one's")
            if self.measure_param is None:
                raise ValueError(f"the {self.measure} measure needs its parameter "
                                 f"({'alpha' if self.measure == 'cvar' else 'lambda'})")
            make_measure(self.measure, self.measure_param)   # checks the range
        elif self.measure_param is not None:
            raise ValueError("the entropic measure's parameter is gamma, not measure_param")
        _check_risk_over(self.risk_over)
        k = self.serves_per_sample
        if isinstance(k, bool) or not isinstance(k, int | np.integer) or k < 1:
            raise ValueError(f"serves_per_sample must be a positive integer, got {k!r}")
        if self.risk_over in CRN_MODES and k < 2:
            raise ValueError(f"risk_over = \"{self.risk_over}\" needs serves_per_sample ≥ 2 (J_γ of one "
                             "return is that return: no risk is left)")
        if self.bias_correct and self.risk_over not in CRN_MODES:
            raise ValueError("bias_correct applies to risk_over = \"system\" or \"local\" only")
        if self.risk_over == "local":
            from learner.risk.local_model import check_degree, check_width
            object.__setattr__(self, "local_width", check_width(self.local_width))
            object.__setattr__(self, "local_degree", check_degree(self.local_degree))

    @classmethod
    def from_config(cls, table: Mapping, gamma: float, *, risk_over: str | None = None,
                    serves_per_sample: int | None = None) -> RiskObjective:
        """From a [train] table (with CLI overrides); errors name the key."""
        mode = risk_over if risk_over is not None else table.get("risk_over", "joint")
        if mode not in RISK_OVER:
            raise ValueError(f"[train] risk_over must be one of {RISK_OVER}, got {mode!r}")
        default_k = 1 if mode == "joint" else 16
        k = serves_per_sample if serves_per_sample is not None else table.get("serves_per_sample", default_k)
        if isinstance(k, bool) or not isinstance(k, int) or k < 1:
            raise ValueError(f"[train] serves_per_sample must be a positive integer, got {k!r}")
        bc = table.get("bias_correct", False)
        if not isinstance(bc, bool):
            raise ValueError(f"[train] bias_correct must be true or false, got {bc!r}")
        measure = table.get("risk_measure", "entropic")
        if measure not in MEASURES:
            raise ValueError(f"[train] risk_measure must be one of {MEASURES}, got {measure!r}")
        key = {"cvar": "risk_alpha", "mean_variance": "risk_lambda"}.get(measure)
        param = None
        if key is not None:
            param = table.get(key)
            if isinstance(param, bool) or not isinstance(param, int | float):
                raise ValueError(f"[train] {key} must be a number for risk_measure = \"{measure}\", got {param!r}")
        local = {}
        if mode == "local":
            from learner.risk.local_model import check_degree, check_width
            local = {"local_width": check_width(table.get("local_width", 0.1), "[train] local_width"),
                     "local_degree": check_degree(table.get("local_degree", 2), "[train] local_degree")}
        return cls(gamma=gamma, risk_over=mode, serves_per_sample=int(k),
                   bias_correct=bc and mode in CRN_MODES, measure=measure,
                   measure_param=None if param is None else float(param), **local)

    @property
    def risk_measure(self) -> RiskMeasure:
        """The measure object (Entropic at γ for the default)."""
        if self.measure == "entropic":
            return Entropic(self.gamma)
        return make_measure(self.measure, float(self.measure_param))

    @property
    def updater_gamma(self) -> float:
        """γ of the updater's own weighting over samples: γ for joint, 0 for system and local."""
        return self.gamma if self.risk_over == "joint" else 0.0

    def serve_seeds(self, rng: np.random.Generator) -> np.ndarray:
        """The K serve seeds of one iteration (shared by every θ_i under `system`)."""
        return rng.integers(0, 2**63 - 1, size=self.serves_per_sample, dtype=np.int64)

    def evaluate(self, task: NoiseTask, thetas: np.ndarray,
                 rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray | None]:
        """Play every θ_i on K serves: (returns (N, K), the K serve seeds or None).

        joint draws fresh noise for every rollout from `rng` (K = 1 is exactly
        `task.returns(thetas, rng)`); system draws K seeds from `rng` and plays each θ_i on
        serve k with the noise of seed k (common random numbers).
        """
        t = np.atleast_2d(np.asarray(thetas, dtype=float))
        n, k = t.shape[0], self.serves_per_sample
        if self.risk_over == "joint":
            return task.returns(np.repeat(t, k, axis=0), rng).reshape(n, k), None
        seeds = self.serve_seeds(rng)
        noise = np.concatenate([task.draw_noise(1, np.random.default_rng(int(s))) for s in seeds])
        flat = task.returns_with_noise(np.repeat(t, k, axis=0), np.tile(noise, (n,) + (1,) * (noise.ndim - 1)))
        return flat.reshape(n, k), seeds

    def values(self, returns: np.ndarray) -> np.ndarray:
        """`sample_values` with this objective's γ, mode and bias correction."""
        return sample_values(returns, self.gamma, self.risk_over, self.bias_correct, self.risk_measure)

    def update_inputs(self, thetas: np.ndarray, returns: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(θ, values) for `updater.update`: pooled pairs (joint) or (θ_i, ρ_i) (system)."""
        t = np.atleast_2d(np.asarray(thetas, dtype=float))
        r = np.asarray(returns, dtype=float)
        if r.ndim != 2 or r.shape[0] != t.shape[0]:
            raise ValueError(f"returns must be ({t.shape[0]}, K) for {t.shape[0]} samples, got shape {r.shape}")
        v = self.values(r)
        if self.risk_over == "joint":
            return np.repeat(t, r.shape[1], axis=0), v
        return t, v

    def estimate(self, returns: np.ndarray) -> float:
        """This batch's estimate of the objective: J_γ of all returns (joint), mean ρ_i (system)."""
        r = np.asarray(returns, dtype=float)
        if self.risk_over == "joint":
            return self.risk_measure.value(r.ravel())
        return float(np.mean(self.values(r)))

    def update(self, updater: algos.PolicyUpdater, policy: object, thetas: np.ndarray,
               returns: np.ndarray) -> tuple[object, dict]:
        """One update from an (N, K) return matrix; info gains "J_objective"."""
        if self.risk_over == "local":  # the model's ρ at the mean (learner.risk.local_model)
            from learner.risk.local_model import policy_local_values
            t, rho = self.update_inputs(thetas, returns)
            v, model = policy_local_values(policy, t, rho, self.local_width, self.local_degree)
            new, info = updater.update(policy, t, v)
            return new, {**info, "J_objective": model.value, "local_ess": model.ess}
        t, v = self.update_inputs(thetas, returns)
        new, info = updater.update(policy, t, v)
        info = dict(info)
        info["J_objective"] = self.estimate(returns)
        return new, info


def make_updater(algo: str, objective: RiskObjective, params: Mapping[str, object] | None = None
                 ) -> algos.PolicyUpdater:
    """The updater `algo` with `params`; γ-algorithms get `objective.updater_gamma`.

    Under `system` that γ is 0, so rspg/rsnpg/rsppo are risk-neutral over the ρ_i; REPS,
    VPG and CMA-ES take no γ in either mode.
    """
    p = dict(params or {})
    if "gamma" in p:
        raise ValueError(f"give γ through the objective, not as a {algo} parameter")
    if "measure" in p:
        raise ValueError(f"give the risk measure through the objective, not as a {algo} parameter")
    if algo in GAMMA_ALGOS:
        p["gamma"] = objective.updater_gamma
        if objective.measure != "entropic" and objective.risk_over == "joint":
            p["measure"] = objective.risk_measure
    elif objective.measure != "entropic" and objective.risk_over == "joint":
        raise ValueError(f"{algo} has no risk weighting of its own: use risk_over = \"system\" "
                         f"for the {objective.measure} measure, or one of {', '.join(GAMMA_ALGOS)}")
    return algos.make(algo, **p)


def exact_objective(rho: Callable[[np.ndarray], np.ndarray], mean: np.ndarray, std: np.ndarray,
                    gamma: float, risk_over: str, nodes: int = 24, width: float | None = None) -> float:
    """The exact objective of a diagonal Gaussian policy N(mean, diag(std²)) by quadrature.

    `rho(thetas (M, d)) -> (M,)` must be the exact system risk ρ(θ) = J_γ(R | θ). Since
    E_ξ[exp(−γR(θ, ξ))] = exp(−γρ(θ)), the joint objective is the entropic risk of ρ over
    exploration, −(1/γ) log E_θ[exp(−γρ(θ))], and the system objective is E_θ[ρ(θ)]:
    the joint one adds the risk over exploration on top. The local objective (`width` = h)
    is the system one at std min(σ, h). Gauss-Hermite, `nodes` per dimension (product grid,
    so keep d small).
    """
    mode = _check_risk_over(risk_over)
    g = check_gamma(gamma)
    mu = np.asarray(mean, dtype=float)
    sd = np.asarray(std, dtype=float)
    if mode == "local":
        if width is None:
            raise ValueError("the local objective needs its width")
        sd, mode = np.minimum(sd, width), "system"
    x, w = np.polynomial.hermite_e.hermegauss(int(nodes))
    w = w / w.sum()
    grids = np.meshgrid(*([x] * mu.size), indexing="ij")
    z = np.column_stack([gr.ravel() for gr in grids])
    weight = np.prod(np.meshgrid(*([w] * mu.size), indexing="ij"), axis=0).ravel()
    r = np.asarray(rho(mu[None, :] + sd[None, :] * z), dtype=float)
    if mode == "system" or g == 0.0:
        return float(weight @ r)
    y = -g * r
    top = float(np.max(y))
    return -(top + float(np.log(weight @ np.exp(y - top)))) / g
