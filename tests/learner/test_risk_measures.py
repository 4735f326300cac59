"""CVaR and mean–variance beside the entropic risk: closed forms (Gaussian, uniform),
the bias of their plug-in estimators, their gradient weights, and how the objective and the
updaters take them (learner/risk/measures.py, learner/objective.py)."""
from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.stats import norm

from learner.algos.rspg import gradient
from learner.objective import RiskObjective, make_updater
from learner.policy import GaussianPolicy
from learner.risk.measures import CVaR, Entropic, MeanVariance, make_measure, risk_summary

RNG = np.random.default_rng(0)
GAUSS = RNG.normal(1.0, 2.0, 2_000_000)
UNIFORM = RNG.uniform(-1.0, 3.0, 2_000_000)


def gauss_cvar(m: float, s: float, alpha: float) -> float:
    return m - s * norm.pdf(norm.ppf(alpha)) / alpha


def uniform_entropic(a: float, b: float, g: float) -> float:
    return -math.log((math.exp(-g * a) - math.exp(-g * b)) / (g * (b - a))) / g


@pytest.mark.parametrize("alpha", [0.05, 0.1, 0.5, 1.0])
def test_cvar_closed_forms(alpha: float) -> None:
    assert CVaR(alpha).value(GAUSS) == pytest.approx(gauss_cvar(1.0, 2.0, alpha), abs=0.02)
    assert CVaR(alpha).value(UNIFORM) == pytest.approx(-1.0 + alpha * 4.0 / 2.0, abs=0.01)


@pytest.mark.parametrize("lam", [0.0, 0.3, 2.0])
def test_mean_variance_closed_forms(lam: float) -> None:
    assert MeanVariance(lam).value(GAUSS) == pytest.approx(1.0 - lam * 4.0, abs=0.02)
    assert MeanVariance(lam).value(UNIFORM) == pytest.approx(1.0 - lam * 16.0 / 12.0, abs=0.01)


@pytest.mark.parametrize("gamma", [-0.5, 0.5, 2.0])
def test_entropic_closed_forms(gamma: float) -> None:
    if abs(gamma) <= 0.5:   # at larger γ·σ the Gaussian's exp(−γR) is too heavy-tailed to sample
        assert Entropic(gamma).value(GAUSS) == pytest.approx(1.0 - gamma * 4.0 / 2.0, abs=0.05)
    assert Entropic(gamma).value(UNIFORM) == pytest.approx(uniform_entropic(-1.0, 3.0, gamma), abs=0.01)


def test_plug_in_biases_as_stated() -> None:
    """CVaR's plug-in is biased high (it understates the tail) by O(1/N); mean–variance
    (ddof = 1) is unbiased."""
    rng = np.random.default_rng(1)
    exact = gauss_cvar(0.0, 1.0, 0.1)
    bias = {}
    for n in (20, 80):
        r = rng.standard_normal((40000, n))
        bias[n] = float(np.mean(CVaR(0.1).rows(r))) - exact
    assert bias[20] > 0.0 and bias[80] > 0.0
    assert 2.0 < bias[20] / bias[80] < 8.0
    r = rng.normal(0.0, 1.0, (100000, 10))
    est = MeanVariance(0.5).rows(r)
    assert abs(float(np.mean(est)) - (0.0 - 0.5)) < 3.0 * float(np.std(est)) / math.sqrt(est.size)


@pytest.mark.parametrize("measure,d_sigma", [
    (CVaR(0.2), -norm.pdf(norm.ppf(0.2)) / 0.2),
    (MeanVariance(0.5), -2.0 * 0.5 * 1.5),
    (Entropic(0.4), -0.4 * 1.5),
])
def test_gradient_weights_match_the_closed_form_gradient(measure, d_sigma: float) -> None:
    """θ ~ N(μ, σ²) and R = θ: ρ(μ, σ) is closed form for each measure, with ∂ρ/∂μ = 1."""
    policy = GaussianPolicy(np.array([0.7]), std=np.array([1.5]))
    rng = np.random.default_rng(2)
    t = policy.sample(1_000_000, rng)
    gamma = measure.gamma if isinstance(measure, Entropic) else 0.0
    g = gradient(policy, t, t[:, 0], gamma, True, None if isinstance(measure, Entropic) else measure)
    assert g[0] == pytest.approx(1.0, abs=0.02)
    assert g[1] == pytest.approx(d_sigma, abs=0.03)


def test_objective_system_rows_and_joint_estimate() -> None:
    r = np.array([[1.0, 2.0, 3.0, 4.0], [0.0, -1.0, 5.0, 5.0]])
    obj = RiskObjective(risk_over="system", serves_per_sample=4, measure="cvar", measure_param=0.25)
    assert np.allclose(obj.values(r), [1.0, -1.0])
    joint = RiskObjective(measure="mean_variance", measure_param=0.5)
    assert joint.estimate(r) == pytest.approx(np.mean(r) - 0.5 * np.var(r, ddof=1))
    assert obj.risk_measure == CVaR(0.25)


def test_updaters_take_the_measure_where_it_means_something() -> None:
    joint = RiskObjective(measure="cvar", measure_param=0.1)
    up = make_updater("rspg", joint)
    assert up.measure == CVaR(0.1) and up.gamma == 0.0
    with pytest.raises(ValueError, match="risk_over"):
        make_updater("reps", joint)
    system = RiskObjective(risk_over="system", serves_per_sample=4, measure="cvar", measure_param=0.1)
    assert make_updater("reps", system).name == "reps"
    with pytest.raises(ValueError, match="entropic"):
        RiskObjective(gamma=1.0, measure="cvar", measure_param=0.1)
    with pytest.raises(ValueError, match=r"\(0, 1\]"):
        RiskObjective(measure="cvar", measure_param=1.5)
    with pytest.raises(ValueError, match="lambda"):
        RiskObjective(measure="mean_variance")
    with pytest.raises(ValueError, match="choose from"):
        make_measure("var", 0.1)


def test_from_config_reads_the_keys() -> None:
    obj = RiskObjective.from_config({"risk_measure": "cvar", "risk_alpha": 0.2}, 0.0)
    assert obj.risk_measure == CVaR(0.2)
    with pytest.raises(ValueError, match=r"\[train\] risk_lambda"):
        RiskObjective.from_config({"risk_measure": "mean_variance"}, 0.0)


def test_a_cvar_update_lowers_the_spread_of_a_noisy_task() -> None:
    """R = θ₁ − |θ₂|·ξ (ξ ~ N(0, 1)): the mean ignores θ₂, CVaR_0.1 drives it to 0."""
    rng = np.random.default_rng(3)
    policy = GaussianPolicy(np.array([0.0, 1.0]), std=np.array([0.3, 0.3]))
    up = make_updater("rsnpg", RiskObjective(measure="cvar", measure_param=0.1), {"kl_bound": 0.02})
    for _ in range(80):
        t = policy.sample(400, rng)
        r = t[:, 0] - np.abs(t[:, 1]) * rng.standard_normal(400)
        policy, info = up.update(policy, t, r)
    assert abs(policy.mean[1]) < 0.3
    assert "J_measure" in info


def test_risk_summary_keys() -> None:
    s = risk_summary(np.arange(10.0), 1.0)
    assert set(s) == {"J_gamma", "CVaR_0.1", "mean"}
    assert s["CVaR_0.1"] == 0.0 and s["mean"] == 4.5
