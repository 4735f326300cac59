"""Risk over the system alone: the per-sample estimator, CRN serves, and how every algorithm uses it."""

from __future__ import annotations

import tomllib
from dataclasses import dataclass

import numpy as np
import pytest

from learner import algos
from learner.experiments.seed_sweep import CONFIG_DIR
from learner.objective import RiskObjective, exact_objective, make_updater, sample_values
from learner.policy import GaussianPolicy
from learner.risk.entropic import entropic_risk, entropic_risk_rows, plugin_bias_correction
from learner.tasks import PortfolioTask, ToyBadmintonTask


@dataclass(frozen=True)
class GaussianNoiseTask:
    """R(θ, ξ) = m(θ) + s(θ) ξ with ξ ~ N(0, 1): J_γ(R | θ) = m − γ s²/2 exactly."""

    dim = 2

    @staticmethod
    def m(t: np.ndarray) -> np.ndarray:
        return -np.sum((t - 0.5) ** 2, axis=1)

    @staticmethod
    def s(t: np.ndarray) -> np.ndarray:
        return 0.3 + 0.5 * np.tanh(np.abs(t[:, 0]))

    def draw_noise(self, n: int, rng: np.random.Generator) -> np.ndarray:
        return rng.standard_normal((n, 1))

    def returns_with_noise(self, thetas: np.ndarray, noise: np.ndarray) -> np.ndarray:
        t = np.atleast_2d(thetas)
        return self.m(t) + self.s(t) * noise[:, 0]

    def returns(self, thetas: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        t = np.atleast_2d(thetas)
        return self.returns_with_noise(t, self.draw_noise(t.shape[0], rng))


@dataclass(frozen=True)
class PureNoiseTask(GaussianNoiseTask):
    """The return does not depend on θ at all: only the serve decides it."""

    def returns_with_noise(self, thetas: np.ndarray, noise: np.ndarray) -> np.ndarray:
        return noise[:, 0] + 0.0 * np.atleast_2d(thetas)[:, 0]


def _toy() -> ToyBadmintonTask:
    return ToyBadmintonTask.from_config(tomllib.loads((CONFIG_DIR / "toy_badminton.toml").read_text()))


# ---- the estimator -------------------------------------------------------------------------

def test_rows_match_the_batch_entropic_risk() -> None:
    r = np.random.default_rng(0).normal(1.0, 0.7, (6, 25))
    for g in (-3.0, -1e-7, 0.0, 1e-9, 0.4, 30.0):
        np.testing.assert_allclose(entropic_risk_rows(r, g), [entropic_risk(x, g) for x in r], rtol=1e-12, atol=1e-14)


def test_system_values_tend_to_the_mean_as_gamma_goes_to_zero() -> None:
    r = np.random.default_rng(1).normal(-2.0, 1.5, (8, 16))
    np.testing.assert_array_equal(sample_values(r, 0.0, "system"), r.mean(axis=1))
    for g in (1e-6, -1e-6):
        v = sample_values(r, g, "system")
        # first order: mean − γ s²/2, so the gap to the mean is O(γ)
        np.testing.assert_allclose(v, r.mean(axis=1) - 0.5 * g * r.var(axis=1), rtol=0, atol=1e-10)
        assert np.max(np.abs(v - r.mean(axis=1))) < 1e-5
    np.testing.assert_allclose(sample_values(r, 1e-9, "system", bias_correct=True), r.mean(axis=1), atol=1e-8)


def test_joint_values_are_the_pooled_returns() -> None:
    r = np.arange(12.0).reshape(4, 3)
    np.testing.assert_array_equal(sample_values(r, 2.0, "joint"), r.ravel())
    t = np.arange(8.0).reshape(4, 2)
    tt, v = RiskObjective(2.0, "joint", 3).update_inputs(t, r)
    np.testing.assert_array_equal(tt, np.repeat(t, 3, axis=0))
    np.testing.assert_array_equal(v, r.ravel())


@pytest.mark.parametrize("gamma", [-1.0, 0.5, 1.5])
def test_system_estimator_matches_the_gaussian_closed_form_per_theta(gamma: float) -> None:
    # K = 4000 serves: the plug-in's standard error is sqrt((e^{γ²s²} − 1)/(γ²K)) ≤ 0.02 here
    # (γ s ≤ 1.2) and its bias ≈ γ s²/(2K) < 1e-4; tolerance 4 standard errors.
    task = GaussianNoiseTask()
    thetas = np.array([[0.0, 0.0], [0.5, 0.5], [1.5, -0.2], [-2.0, 1.0]])
    k = 4000
    obj = RiskObjective(gamma, "system", k)
    returns, _ = obj.evaluate(task, thetas, np.random.default_rng(11))
    exact = task.m(thetas) - 0.5 * gamma * task.s(thetas) ** 2
    se = np.sqrt(np.expm1(gamma**2 * task.s(thetas) ** 2) / (gamma**2 * k))
    assert np.all(np.abs(obj.values(returns) - exact) <= 4 * se)


def test_system_estimator_matches_the_portfolio_closed_form() -> None:
    cfg = tomllib.loads((CONFIG_DIR / "portfolio.toml").read_text())
    task = PortfolioTask.from_config(cfg)
    thetas = np.random.default_rng(2).normal(0.0, 1.0, (5, task.dim))
    gamma, k = 5.0, 20000
    obj = RiskObjective(gamma, "system", k)
    returns, _ = obj.evaluate(task, thetas, np.random.default_rng(3))
    _, var = task.analytic(task.weights(thetas))
    se = np.sqrt(np.expm1(gamma**2 * var) / (gamma**2 * k))  # ≤ 0.0025 for these portfolios
    assert np.all(np.abs(obj.values(returns) - task.system_risk(thetas, gamma)) <= 4 * se)


def test_plugin_bias_is_first_order_gamma_var_over_2k_and_the_correction_removes_most() -> None:
    # R ~ N(0, 1): J_γ = −γ/2; delta method: E[Ĵ_K] − J ≈ (e^{γ²} − 1)/(2γK)
    gamma, k, reps = 0.5, 8, 60000
    r = np.random.default_rng(4).standard_normal((reps, k))
    plug = entropic_risk_rows(r, gamma)
    bias = plug.mean() + gamma / 2
    predicted = np.expm1(gamma**2) / (2 * gamma * k)
    se = plug.std() / np.sqrt(reps)
    assert bias > 0  # γ > 0: the plug-in is optimistic (Jensen)
    assert abs(bias - predicted) < 0.25 * predicted + 4 * se
    corrected = (plug - plugin_bias_correction(r, gamma)).mean() + gamma / 2
    assert abs(corrected) < 0.3 * bias
    # small-γ limit of the correction: γ s²/(2K)
    np.testing.assert_allclose(plugin_bias_correction(r[:5], 1e-6), 1e-6 * r[:5].var(axis=1) / (2 * k), rtol=1e-4)


# ---- common random numbers -------------------------------------------------------------------

def test_system_plays_every_theta_on_the_same_k_serve_seeds() -> None:
    task = PureNoiseTask()
    thetas = np.random.default_rng(5).normal(size=(7, 2))
    obj = RiskObjective(1.0, "system", 5)
    returns, seeds = obj.evaluate(task, thetas, np.random.default_rng(6))
    assert returns.shape == (7, 5) and seeds is not None and seeds.shape == (5,)
    assert np.all(returns == returns[0])  # serve k is the same serve for every θ_i
    assert np.unique(returns[0]).size == 5
    # each entry is reproducible from its own seed: R_ik = R(θ_i, noise of seed k)
    toy = _toy()
    returns, seeds = RiskObjective(1.0, "system", 4).evaluate(toy, thetas + 4.0, np.random.default_rng(7))
    for i in (0, 6):
        for kk in range(4):
            xi = toy.draw_noise(1, np.random.default_rng(int(seeds[kk])))
            assert returns[i, kk] == toy.returns_with_noise(thetas[i:i + 1] + 4.0, xi)[0]
    # a new iteration draws new seeds
    _, seeds2 = RiskObjective(1.0, "system", 4).evaluate(toy, thetas, np.random.default_rng(8))
    assert not np.array_equal(seeds, seeds2)


def test_joint_draws_fresh_noise_and_k1_is_the_plain_task() -> None:
    task = PureNoiseTask()
    thetas = np.zeros((6, 2))
    returns, seeds = RiskObjective(1.0, "joint", 3).evaluate(task, thetas, np.random.default_rng(9))
    assert seeds is None and np.unique(returns).size == returns.size
    toy = _toy()
    u = np.random.default_rng(10).normal(4.0, 0.5, (20, 2))
    r1, _ = RiskObjective(1.0, "joint", 1).evaluate(toy, u, np.random.default_rng(11))
    np.testing.assert_array_equal(r1[:, 0], toy.returns(u, np.random.default_rng(11)))


def test_objective_rejects_bad_settings() -> None:
    with pytest.raises(ValueError, match="risk_over"):
        RiskObjective(1.0, "both", 4)
    with pytest.raises(ValueError, match="serves_per_sample ≥ 2"):
        RiskObjective(1.0, "system", 1)
    with pytest.raises(ValueError, match="serves_per_sample"):
        RiskObjective.from_config({"serves_per_sample": 0}, 1.0, risk_over="system")
    with pytest.raises(ValueError, match=r"\[train\] risk_over"):
        RiskObjective.from_config({"risk_over": "sys"}, 1.0)
    with pytest.raises(ValueError, match="through the objective"):
        make_updater("rspg", RiskObjective(1.0), {"gamma": 1.0})
    assert RiskObjective.from_config({}, 1.0, risk_over="system").serves_per_sample == 16


# ---- what each algorithm does with ρ_i -------------------------------------------------------

def _batch(k: int = 8) -> tuple[GaussianPolicy, np.ndarray, np.ndarray, RiskObjective]:
    task = GaussianNoiseTask()
    policy = GaussianPolicy(np.zeros(2), std=np.full(2, 0.6))
    thetas = policy.sample(40, np.random.default_rng(12))
    obj = RiskObjective(1.5, "system", k)
    returns, _ = obj.evaluate(task, thetas, np.random.default_rng(13))
    return policy, thetas, returns, obj


@pytest.mark.parametrize("algo", sorted(algos.ALGORITHMS))
def test_every_algorithm_accepts_system_values(algo: str) -> None:
    policy, thetas, returns, obj = _batch()
    rho = obj.values(returns)
    new, info = obj.update(make_updater(algo, obj), policy, thetas, returns)
    assert new.dim == 2 and info["J_objective"] == pytest.approx(float(np.mean(rho)))
    assert np.all(np.isfinite(new.mean)) and not np.array_equal(new.mean, policy.mean)
    # the updater saw exactly (θ_i, ρ_i): the same algorithm called directly agrees
    ref, _ = make_updater(algo, RiskObjective(0.0)).update(policy, thetas, rho)
    np.testing.assert_allclose(new.mean, ref.mean, rtol=1e-12)
    np.testing.assert_allclose(new.cov, ref.cov, rtol=1e-12)


@pytest.mark.parametrize("algo", ["rspg", "rsnpg", "rsppo"])
def test_gamma_algorithms_are_risk_neutral_over_the_samples(algo: str) -> None:
    policy, thetas, returns, obj = _batch()
    updater = make_updater(algo, obj)
    assert updater.gamma == 0.0  # γ is inside ρ_i; no second weighting over exploration
    rho = obj.values(returns)
    twice, _ = algos.make(algo, gamma=obj.gamma).update(policy, thetas, rho)
    once, _ = obj.update(updater, policy, thetas, returns)
    assert not np.allclose(once.mean, twice.mean)
    if algo == "rspg":  # the risk-neutral PG with a mean baseline over ρ
        score = policy.score(thetas)
        g = score.T @ (rho - rho.mean()) / rho.size
        np.testing.assert_allclose(once.params(), policy.params() + updater.learning_rate * g, rtol=1e-10)


def test_reps_dual_runs_over_rho_and_cmaes_ranks_by_rho() -> None:
    policy, thetas, returns, obj = _batch()
    rho = obj.values(returns)
    _, info = obj.update(make_updater("reps", obj, {"epsilon": 0.5}), policy, thetas, returns)
    from learner.algos.reps import solve_dual
    assert info["eta"] == pytest.approx(solve_dual(rho, 0.5)[0], rel=1e-9)
    # CMA-ES uses ranks only: a monotone transform of ρ gives the same update
    a, _ = obj.update(make_updater("cmaes", obj), policy, thetas, returns)
    b, _ = make_updater("cmaes", obj).update(policy, thetas, np.exp(3.0 * rho))
    np.testing.assert_allclose(a.mean, b.mean, rtol=1e-12)
    np.testing.assert_allclose(a.cov, b.cov, rtol=1e-12)


# ---- exact objectives -------------------------------------------------------------------------

def test_exact_objective_decomposes_joint_into_system_plus_exploration_risk() -> None:
    task = GaussianNoiseTask()
    gamma = 1.0

    def rho(t: np.ndarray) -> np.ndarray:
        return task.m(t) - 0.5 * gamma * task.s(t) ** 2

    mean, std = np.array([0.3, 0.2]), np.array([0.4, 0.3])
    system = exact_objective(rho, mean, std, gamma, "system", 30)
    joint = exact_objective(rho, mean, std, gamma, "joint", 30)
    # Monte Carlo of both from their definitions
    rng = np.random.default_rng(14)
    th = mean + std * rng.standard_normal((400000, 2))
    r = task.returns(th, rng)
    assert joint == pytest.approx(entropic_risk(r, gamma), abs=0.01)
    assert system == pytest.approx(float(np.mean(rho(th))), abs=0.005)
    assert joint < system  # risk-averse: the joint objective also charges exploration


def test_toy_exact_system_risk_agrees_with_monte_carlo() -> None:
    toy = _toy()
    u = np.array([[4.3, 1.9]])
    rng = np.random.default_rng(15)
    r = toy.returns(np.repeat(u, 400000, axis=0), rng)
    for g in (0.0, 1.0):
        assert toy.system_risk(u, g)[0] == pytest.approx(entropic_risk(r, g), abs=0.01)
    assert toy.system_risk(u, 1.0, 40)[0] == pytest.approx(toy.system_risk(u, 1.0, 80)[0], abs=1e-3)


# ---- toy badminton: the optimum against the exploration std (small budget) --------------------

def test_toy_system_optimum_moves_less_with_exploration_than_joint() -> None:
    """γ = 2, fixed exploration std 0.05 vs 0.5 m/s, 5 seeds, a small budget.

    The full figure (K = 1024, 150 iterations) is in docs/experiments.md. Here K = 256, so
    the plug-in ρ_i keeps a bias that lengthens the learned risk-averse shot by ≲ 0.1 m:
    tolerance 0.15 m between the learned and the exact (coarse quadrature) system optimum.
    The exact system optimum moves too (Gaussian smoothing of a skewed ρ), but at least
    0.2 m less than the exact joint one; the learned system shift follows its exact one
    within 0.1 m, and the learned joint optimum moves further than the learned system one.
    """
    from dataclasses import replace

    from learner.experiments.risk_over_demo import load, run_demo

    task, s = load()
    s = replace(s, gammas=(2.0,), estimators=("joint", "system"), stds=(0.05, 0.5), seeds=tuple(range(5)),
                iterations=80, rollouts=50,
                serves_per_sample=256, noise_nodes=16, exploration_nodes=10)
    summary = run_demo(task, s)
    for c in summary["cells"]:
        if c["estimator"] == "system" or c["exploration_std"] == 0.05:
            assert abs(c["learned_minus_exact"]) <= 0.15, c
    shift = {sh["estimator"]: sh for sh in summary["shifts"]}
    j, y = shift["joint"], shift["system"]
    assert j["exact_shift"] < 0 and j["learned_shift"] < 0  # risk-averse joint: shorter with more exploration
    assert abs(y["exact_shift"]) <= abs(j["exact_shift"]) - 0.2
    assert abs(y["learned_shift"] - y["exact_shift"]) <= 0.1
    assert j["learned_shift"] < y["learned_shift"]
    assert y["exact_rho_loss"] < 0.5 * j["exact_rho_loss"]  # the system shot keeps its J_γ better


# ---- command line -----------------------------------------------------------------------------

def test_cli_risk_over_system_sweeps_gamma_for_every_algorithm(tmp_path, capsys) -> None:  # type: ignore[no-untyped-def]
    import json

    from learner import cli

    out = tmp_path / "sys"
    code = cli.main(["experiment", "toy-badminton", "--algo", "reps", "--risk-over", "system",
                     "--serves-per-sample", "4", "--gammas", "1", "--seeds", "1", "--iterations", "3",
                     "--rollouts", "30", "--quiet", "--no-plots", "--out", str(out)])
    assert code == 0
    summary = json.loads((out / "summary.json").read_text())
    assert summary["sweep"] == "gamma"
    assert summary["settings"]["risk_over"] == "system" and summary["settings"]["serves_per_sample"] == 4
    row = summary["rows"][0]
    assert row["gamma"] == 1.0 and row["epsilon"] == 0.5  # ε from [algos.reps] epsilon
    assert "gamma_equiv" in row
    # bad combinations are refused with a pointer to the right option
    assert cli.main(["experiment", "toy-badminton", "--algo", "reps", "--risk-over", "system",
                     "--epsilons", "0.5", "--out", str(out)]) == 2
    assert "[algos.reps] epsilon" in capsys.readouterr().err
    assert cli.main(["experiment", "toy-badminton", "--risk-over", "system", "--serves-per-sample", "1",
                     "--out", str(out)]) == 2
    assert "serves_per_sample ≥ 2" in capsys.readouterr().err


def test_cli_toy_badminton_system_writes_its_outputs(tmp_path) -> None:  # type: ignore[no-untyped-def]
    import json

    from learner import cli

    text = (CONFIG_DIR / "toy_badminton_system.toml").read_text()
    text = text.replace('config = "toy_badminton.toml"', f'config = "{CONFIG_DIR / "toy_badminton.toml"}"')
    text = text.replace("noise_nodes = 40", "noise_nodes = 8").replace("exploration_nodes = 24", "exploration_nodes = 6")
    cfg = tmp_path / "demo.toml"
    cfg.write_text(text)
    out = tmp_path / "demo"
    code = cli.main(["experiment", "toy-badminton-system", "--config", str(cfg), "--gammas", "1",
                     "--seeds", "2", "--iterations", "3", "--rollouts", "10", "--serves-per-sample", "4",
                     "--quiet", "--out", str(out)])
    assert code == 0
    summary = json.loads((out / "summary.json").read_text())
    assert len(summary["rows"]) == 3 * 2 * 2 and len(summary["cells"]) == 6 and len(summary["shifts"]) == 3
    assert "local_still_learned" in summary["local_claims"][0]
    for key in ("system_learned_within_tol_of_exact", "joint_moves_exact", "system_moves_less_learned",
                "shift_ratio_exact"):
        assert key in summary["claims"][0]
    for name in ("summary.md", "landing_shift.png", "optima.png"):
        assert (out / name).stat().st_size > 0, name
    assert cli.main(["experiment", "toy-badminton-system", "--stds", "0.1", "--out", str(out)]) == 2
    assert cli.main(["experiment", "toy-badminton-system", "--estimators", "system,nope", "--out", str(out)]) == 2
