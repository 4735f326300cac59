"""risk_over = "local": a model of ρ near the mean whose optimum does not move with exploration."""

from __future__ import annotations

import numpy as np
import pytest

from learner import algos
from learner.risk.local_model import fit_local_model, local_values, n_coefficients, policy_local_values
from learner.objective import RiskObjective, exact_objective, make_updater
from learner.policy import GaussianPolicy


def _rho(t: np.ndarray) -> np.ndarray:
    """A smooth, skewed, non-polynomial ρ(θ) (its smoothed optimum moves with the width)."""
    return -np.exp(0.8 * (t[:, 0] - 1.0)) + 0.8 * t[:, 0] - 0.5 * t[:, 1] ** 2 + 0.3 * np.sin(t[:, 1])


def test_quadratic_rho_is_recovered_exactly_where_the_weights_leave_enough_samples() -> None:
    rng = np.random.default_rng(0)
    a = np.array([[-2.0, 0.4], [0.4, -1.0]])
    b = np.array([0.7, -0.3])
    mu = np.array([0.2, -0.1])
    for sd in (0.05, 0.3):
        pol = GaussianPolicy(mu, std=np.full(2, sd))
        t = pol.sample(200, rng)
        r = 0.5 * np.einsum("ni,ij,nj->n", t, a, t) + t @ b + 3.0
        m = fit_local_model(t, r, mu, pol.std, pol.log_pdf(t), width=0.1, degree=2)
        np.testing.assert_allclose(m.gradient, a @ mu + b, rtol=0, atol=1e-6)
        np.testing.assert_allclose(m.value, 0.5 * mu @ a @ mu + mu @ b + 3.0, rtol=0, atol=1e-8)
        v = local_values(t, m, mu)
        np.testing.assert_allclose(v - m.value, (t - mu) @ m.gradient, atol=1e-12)


@pytest.mark.parametrize("degree", [1, 2])
def test_model_gradient_is_that_of_rho_smoothed_at_the_width_not_at_the_search_std(degree: int) -> None:
    """Stein: under the importance-weighted design N(μ, h²), the fitted gradient at μ is
    ∇E_{N(μ,h²)}[ρ] (the local objective's), whatever σ ≥ h; the plain fit gives ∇E_π[ρ]."""
    rng = np.random.default_rng(1)
    mu, h, sd = np.array([1.3, 0.4]), 0.1, 0.5
    pol = GaussianPolicy(mu, std=np.full(2, sd))
    t = pol.sample(100_000, rng)
    m = fit_local_model(t, _rho(t), mu, pol.std, pol.log_pdf(t), width=h, degree=degree)

    def grad(mode: str, std: float) -> np.ndarray:
        e = 1e-4
        return np.array([(exact_objective(_rho, mu + e * d, np.full(2, std), 0.0, mode, 30, width=h)
                          - exact_objective(_rho, mu - e * d, np.full(2, std), 0.0, mode, 30, width=h)) / (2 * e)
                         for d in np.eye(2)])

    local, system = grad("local", sd), grad("system", sd)
    assert np.linalg.norm(local - system) > 0.05  # the two objectives differ here
    np.testing.assert_allclose(m.gradient, local, rtol=0, atol=0.015)
    assert 0.02 * 100_000 < m.ess < 0.12 * 100_000  # ≈ N (√2 h/σ)² ·(1 + small)


def test_exact_local_objective_is_system_at_the_clipped_std() -> None:
    mu = np.array([0.9, 0.2])
    for sd, h in ((0.5, 0.1), (0.05, 0.1)):
        want = exact_objective(_rho, mu, np.full(2, min(sd, h)), 2.0, "system", 20)
        assert exact_objective(_rho, mu, np.full(2, sd), 2.0, "local", 20, width=h) == want
    with pytest.raises(ValueError, match="width"):
        exact_objective(_rho, mu, np.full(2, 0.5), 2.0, "local", 20)


def test_a_flat_model_leaves_the_mean_in_place_and_a_slope_moves_it_uphill() -> None:
    rng = np.random.default_rng(2)
    pol = GaussianPolicy(np.zeros(2), std=np.full(2, 0.5))
    t = pol.sample(30, rng)
    objective = RiskObjective(gamma=1.0, risk_over="local", serves_per_sample=4, local_width=0.1)
    for algo in ("rspg", "rsnpg", "reps", "cmaes"):
        up = make_updater(algo, objective, {"update_std": False} if algo in ("rspg", "rsnpg") else {})
        flat = np.full((30, 4), -1.0)
        new, info = objective.update(up, pol, t, flat)
        assert info["J_objective"] == pytest.approx(-1.0)
        if algo in ("rspg", "rsnpg"):  # REPS and CMA-ES recombine the samples even when all tie
            np.testing.assert_allclose(new.mean, pol.mean, atol=1e-12, err_msg=algo)
        slope = np.repeat((t @ np.array([1.0, -2.0]))[:, None], 4, axis=1)  # ρ_i = θ₁ − 2θ₂
        new, _ = objective.update(up, pol, t, slope)
        step = new.mean - pol.mean
        assert step[0] > 0 and step[1] < 0, (algo, step)


def test_local_values_follow_the_fit() -> None:
    rng = np.random.default_rng(3)
    pol = GaussianPolicy(np.array([0.5, -0.2]), std=np.array([0.3, 0.6]))
    t = pol.sample(50, rng)
    rho = _rho(t)
    v, m = policy_local_values(pol, t, rho, 0.2, 2)
    np.testing.assert_allclose(m.widths, [0.2, 0.2])
    np.testing.assert_allclose(v, m.value + (t - pol.mean) @ m.gradient)
    assert isinstance(make_updater("rsnpg", RiskObjective(1.0, "local", 2)), algos.PolicyUpdater)


def test_bad_settings_are_refused_with_the_field_named() -> None:
    with pytest.raises(ValueError, match="local_width"):
        RiskObjective(1.0, "local", 8, local_width=0.0)
    with pytest.raises(ValueError, match="local_degree"):
        RiskObjective(1.0, "local", 8, local_degree=3)
    with pytest.raises(ValueError, match="serves_per_sample ≥ 2"):
        RiskObjective(1.0, "local", 1)
    with pytest.raises(ValueError, match=r"\[train\] local_width"):
        RiskObjective.from_config({"risk_over": "local", "local_width": -1}, 1.0)
    with pytest.raises(ValueError, match=r"\[train\] local_degree"):
        RiskObjective.from_config({"risk_over": "local", "local_degree": True}, 1.0)
    o = RiskObjective.from_config({"risk_over": "local", "local_width": 0.2, "bias_correct": True}, 1.0)
    assert (o.local_width, o.local_degree, o.serves_per_sample, o.bias_correct, o.updater_gamma) == (0.2, 2, 16, True, 0.0)
    pol = GaussianPolicy(np.zeros(3), std=np.ones(3))
    t = pol.sample(n_coefficients(3, 2) - 1, np.random.default_rng(4))
    with pytest.raises(ValueError, match="needs at least 10 samples per iteration, got 9"):
        fit_local_model(t, np.zeros(9), pol.mean, pol.std, pol.log_pdf(t), 0.1, 2)


def test_toy_local_optimum_does_not_move_with_exploration() -> None:
    """γ = 2, fixed exploration std 0.05 vs 0.5 m/s, 3 seeds, a small budget (K = 256).

    The local optimum (ρ smoothed at h = 0.1 m/s) is the same at both stds by quadrature,
    and the learned one moves < 0.05 m (paired by seed) where the system one moves ≈ 0.3 m.
    K = 256 leaves the plug-in bias of ρ_i, which lengthens the learned shot by ≲ 0.1 m at
    both stds alike: tolerance 0.15 m between learned and exact.
    """
    from dataclasses import replace

    from learner.experiments.risk_over_demo import load, run_demo

    task, s = load()
    s = replace(s, gammas=(2.0,), estimators=("local",), stds=(0.05, 0.5), seeds=tuple(range(3)),
                iterations=80, rollouts=100, serves_per_sample=256, noise_nodes=16, exploration_nodes=10)
    summary = run_demo(task, s)
    for c in summary["cells"]:
        assert abs(c["learned_minus_exact"]) <= 0.15, c
    (sh,) = summary["shifts"]
    assert abs(sh["exact_shift"]) < 0.05
    assert abs(sh["learned_shift"]) < 0.05, sh
    (claim,) = summary["local_claims"]
    assert claim["local_still_exact"] and claim["local_still_learned"]
