"""The seed-paper tasks: analytic checks of the simulators and config validation."""

from __future__ import annotations

import copy

import numpy as np
import pytest

from learner.experiments import seed_sweep as experiment
from learner.experiments.portfolio import PORTFOLIO
from learner.experiments.toy_badminton import TOY_BADMINTON
from learner.tasks import PortfolioTask, ToyBadmintonTask


@pytest.fixture(scope="module")
def portfolio_config() -> dict:
    return experiment.load_config(PORTFOLIO)


@pytest.fixture(scope="module")
def toy_config() -> dict:
    return experiment.load_config(TOY_BADMINTON)


@pytest.fixture(scope="module")
def portfolio(portfolio_config: dict) -> PortfolioTask:
    return PortfolioTask.from_config(portfolio_config)


@pytest.fixture(scope="module")
def toy(toy_config: dict) -> ToyBadmintonTask:
    return ToyBadmintonTask.from_config(toy_config)


def _noiseless(task: ToyBadmintonTask, **changes: float) -> ToyBadmintonTask:
    fields = {**task.__dict__, "speed_noise": 0.0, "angle_noise": 0.0, "abs_noise": 0.0, **changes}
    return ToyBadmintonTask(**fields)


# ---- portfolio --------------------------------------------------------------------------

def test_default_assets_rise_in_mean_and_risk(portfolio: PortfolioTask) -> None:
    """The config must pose the seed's trade-off: higher mean comes with higher variance."""
    sd = np.sqrt(np.diag(portfolio.asset_cov))
    assert np.all(np.diff(portfolio.asset_mean) > 0)
    assert np.all(np.diff(sd) > 0)
    assert np.allclose(portfolio.asset_cov, portfolio.asset_cov.T)


def test_weights_are_a_softmax_on_the_simplex(portfolio: PortfolioTask) -> None:
    thetas = np.random.default_rng(0).normal(0.0, 3.0, size=(50, portfolio.dim))
    before = thetas.copy()
    x = portfolio.weights(thetas)
    assert np.all(x >= 0.0) and np.allclose(x.sum(axis=1), 1.0)
    assert np.allclose(x, portfolio.weights(thetas + 7.0))  # softmax ignores a common shift
    assert np.allclose(portfolio.weights(np.zeros(portfolio.dim)), 1.0 / portfolio.dim)
    assert np.array_equal(thetas, before)
    with pytest.raises(ValueError, match="dimension"):
        portfolio.weights(np.zeros(portfolio.dim + 1))


def test_portfolio_returns_match_analytic_mean_and_variance(portfolio: PortfolioTask) -> None:
    """R = rᵀx ~ N(μᵀx, xᵀΣx): empirical moments of 200k rollouts within 5 standard errors."""
    theta = np.array([0.3, -0.2, 0.8, 0.1, -0.5])
    n = 200_000
    r = portfolio.returns(np.tile(theta, (n, 1)), np.random.default_rng(1))
    mean, var = portfolio.analytic(portfolio.weights(theta))
    assert r.shape == (n,)
    assert abs(r.mean() - mean) < 5.0 * np.sqrt(var / n)
    assert abs(r.var() - var) < 5.0 * var * np.sqrt(2.0 / n)
    # by hand for a corner portfolio: the asset's own moments
    m1, v1 = portfolio.analytic(np.eye(portfolio.dim)[2])
    assert m1 == pytest.approx(portfolio.asset_mean[2])
    assert v1 == pytest.approx(portfolio.asset_cov[2, 2])


def test_portfolio_returns_are_reproducible_per_seed(portfolio: PortfolioTask) -> None:
    thetas = np.zeros((10, portfolio.dim))
    a = portfolio.returns(thetas, np.random.default_rng(3))
    b = portfolio.returns(thetas, np.random.default_rng(3))
    c = portfolio.returns(thetas, np.random.default_rng(4))
    assert np.array_equal(a, b) and not np.array_equal(a, c)


def test_optimal_weights_follow_gamma(portfolio: PortfolioTask) -> None:
    """Analytic optimum of μᵀx − γ/2 xᵀΣx: best asset for γ ≤ 0, lower variance as γ grows."""
    best = int(np.argmax(portfolio.asset_mean))
    assert np.array_equal(portfolio.optimal_weights(0.0), np.eye(portfolio.dim)[best])
    assert np.array_equal(portfolio.optimal_weights(-10.0), np.eye(portfolio.dim)[best])
    variances = [portfolio.analytic(portfolio.optimal_weights(g))[1] for g in (1.0, 5.0, 20.0, 100.0)]
    assert np.all(np.diff(variances) < 0)
    x = portfolio.optimal_weights(1e4)  # → the global minimum-variance portfolio
    ones = np.ones(portfolio.dim)
    w_mv = np.linalg.solve(portfolio.asset_cov, ones)
    w_mv /= w_mv.sum()
    if np.all(w_mv >= 0):
        assert np.allclose(x, w_mv, atol=1e-3)


# ---- toy badminton ----------------------------------------------------------------------

def test_landing_matches_closed_form_parabola(toy: ToyBadmintonTask) -> None:
    """x1 solves y0 + v_y t − g t²/2 = 0 for the positive root, x1 = x0 + v_x t."""
    rng = np.random.default_rng(5)
    v0 = np.column_stack([rng.uniform(0.5, 12.0, 200), rng.uniform(-6.0, 10.0, 200)])
    before = v0.copy()
    x1 = toy.landing_x(v0)
    g, y0 = toy.gravity, toy.y0
    for (vx, vy), x in zip(v0[:10], x1[:10]):
        t = max(np.roots([-0.5 * g, vy, y0]).real)
        assert x == pytest.approx(toy.x0 + vx * t, rel=1e-9)
    t1 = (x1 - toy.x0) / v0[:, 0]
    assert np.allclose(y0 + v0[:, 1] * t1 - 0.5 * g * t1**2, 0.0, atol=1e-9)
    assert np.all(t1 > 0)
    assert np.array_equal(v0, before)
    # textbook range on flat ground from a 45° shot: v²/g
    flat = _noiseless(toy, y0=1e-12, x0=0.0)
    v = 7.0
    assert flat.landing_x(np.array([[v / np.sqrt(2), v / np.sqrt(2)]]))[0] == pytest.approx(v * v / toy.gravity)


def test_noiseless_returns_are_minus_the_landing_error(toy: ToyBadmintonTask) -> None:
    exact = _noiseless(toy)
    u = np.array([[4.0, 3.0], [5.0, 2.0], [2.0, 6.0]])
    assert np.allclose(exact.velocities(u, np.random.default_rng(0)), u, rtol=1e-12)
    r = exact.returns(u, np.random.default_rng(0))
    assert np.allclose(r, -np.abs(toy.x_des - exact.landing_x(u)))


def test_gaussian_noise_has_speed_proportional_covariance(toy: ToyBadmintonTask) -> None:
    """kind = gaussian: v0 ~ N(u, σ_s² uuᵀ + σ_φ² u⊥u⊥ᵀ + σ_a² I)."""
    task = ToyBadmintonTask(**{**toy.__dict__, "noise_kind": "gaussian", "speed_noise": 0.1,
                               "angle_noise": 0.05, "abs_noise": 0.2, "truncate": 0.0})
    u = np.array([4.0, 3.0])
    n = 200_000
    v = task.velocities(np.tile(u, (n, 1)), np.random.default_rng(2))
    perp = np.array([-u[1], u[0]])
    cov = 0.1**2 * np.outer(u, u) + 0.05**2 * np.outer(perp, perp) + 0.2**2 * np.eye(2)
    assert np.allclose(v.mean(axis=0), u, atol=5 * np.sqrt(np.max(cov) / n))
    assert np.allclose(np.cov(v.T), cov, rtol=0.02, atol=2e-3)


def test_lognormal_noise_is_a_speed_factor_and_truncated(toy: ToyBadmintonTask) -> None:
    """kind = lognormal: log(|v0|/|u|) ~ N(0, σ_s²) cut at ±c σ_s; angle error within ±c σ_φ."""
    u = np.array([3.0, 4.0])
    n = 100_000
    v = toy.velocities(np.tile(u, (n, 1)), np.random.default_rng(6))
    log_ratio = np.log(np.hypot(v[:, 0], v[:, 1]) / 5.0)
    angle = np.arctan2(v[:, 1], v[:, 0]) - np.arctan2(u[1], u[0])
    assert toy.noise_kind == "lognormal" and toy.truncate > 0 and toy.abs_noise == 0.0
    assert abs(np.median(log_ratio)) < 0.01
    assert np.max(np.abs(log_ratio)) <= toy.truncate * toy.speed_noise + 1e-12
    assert np.max(np.abs(angle)) <= toy.truncate * toy.angle_noise + 1e-12
    assert np.std(log_ratio) == pytest.approx(toy.speed_noise, rel=0.03)  # ±3σ keeps 98.6 % of it
    # right-skewed landing, the mechanism docs/experiments.md relies on
    x = toy.landing_x(v)
    assert np.mean(x) > np.median(x)


# ---- config errors ----------------------------------------------------------------------

@pytest.mark.parametrize(("section", "key", "value", "message"), [
    ("assets", "std", [0.02, -0.06, 0.12, 0.2, 0.3], r"std must be > 0"),
    ("assets", "std", [0.02, 0.06], r"std has 2 entries but mean has 5"),
    ("assets", "mean", [0.1], r"mean must be a list of at least 2"),
    ("assets", "mean", ["a", "b"], r"mean must be a list of numbers"),
    ("assets", "correlation", 1.5, r"not positive definite"),
    ("assets", "correlation", -0.5, r"not positive definite"),
    ("assets", "correlation", [[1.0, 0.2], [0.2, 1.0]], r"5×5 matrix"),
    ("assets", "names", ["a", "b"], r"names must be a list of 5 strings"),
])
def test_bad_portfolio_config_is_rejected(portfolio_config: dict, section: str, key: str,
                                          value: object, message: str) -> None:
    cfg = copy.deepcopy(portfolio_config)
    cfg[section][key] = value
    with pytest.raises(ValueError, match=message):
        PortfolioTask.from_config(cfg)


@pytest.mark.parametrize(("section", "key", "value", "message"), [
    ("world", "hit_height", 0.0, r"\[world\] hit_height must be > 0"),
    ("world", "hit_height", -1.0, r"\[world\] hit_height must be > 0"),
    ("world", "gravity", "9.81", r"\[world\] gravity must be a number"),
    ("world", "x_des", float("nan"), r"\[world\] x_des must be finite"),
    ("noise", "speed", -0.1, r"\[noise\] speed must be ≥ 0"),
    ("noise", "kind", "uniform", r"\[noise\] kind must be one of"),
    ("noise", "truncate", True, r"\[noise\] truncate must be a number"),
])
def test_bad_toy_config_is_rejected(toy_config: dict, section: str, key: str, value: object,
                                    message: str) -> None:
    cfg = copy.deepcopy(toy_config)
    cfg[section][key] = value
    with pytest.raises(ValueError, match=message):
        ToyBadmintonTask.from_config(cfg)


def test_missing_tables_and_keys_are_named(toy_config: dict, portfolio_config: dict) -> None:
    cfg = copy.deepcopy(toy_config)
    del cfg["world"]["x_des"]
    with pytest.raises(ValueError, match=r"\[world\] x_des is missing"):
        ToyBadmintonTask.from_config(cfg)
    with pytest.raises(ValueError, match=r"needs a \[world\] table"):
        ToyBadmintonTask.from_config({})
    with pytest.raises(ValueError, match=r"needs an \[assets\] table"):
        PortfolioTask.from_config({})
    cfg = copy.deepcopy(portfolio_config)
    del cfg["assets"]["std"]
    with pytest.raises(ValueError, match=r"\[assets\] std is missing"):
        PortfolioTask.from_config(cfg)


@pytest.mark.parametrize(("train", "kwargs", "message"), [
    ({"seeds": 0}, {}, r"seeds must be a positive integer"),
    ({"iterations": 2.5}, {}, r"iterations must be a positive integer"),
    ({"gammas": []}, {}, r"gammas must be a non-empty list"),
    ({"gammas": [0.0, float("inf")]}, {}, r"gammas must hold finite numbers"),
    ({}, {"algo": "sgd"}, r"unknown algorithm 'sgd'"),
    ({}, {"algo": "vpg", "values": [1.0]}, r"vpg is risk-neutral"),
    ({}, {"algo": "reps", "values": [0.0]}, r"reps epsilons must be > 0"),
])
def test_bad_experiment_settings_are_rejected(toy_config: dict, train: dict, kwargs: dict,
                                              message: str) -> None:
    cfg = copy.deepcopy(toy_config)
    cfg["train"].update(train)
    with pytest.raises(ValueError, match=message):
        experiment.settings_from_config(cfg, 2, **kwargs)


def test_bad_policy_init_and_config_file_are_rejected(toy_config: dict, tmp_path) -> None:
    cfg = copy.deepcopy(toy_config)
    cfg["policy"]["init_std"] = [0.5, 0.0]
    with pytest.raises(ValueError, match=r"init_std must be > 0"):
        experiment.settings_from_config(cfg, 2)
    cfg["policy"]["init_mean"] = [1.0, 2.0, 3.0]
    with pytest.raises(ValueError, match=r"must have 2 entries"):
        experiment.settings_from_config(cfg, 2)
    bad = tmp_path / "bad.toml"
    bad.write_text("[world\nx = 1\n")
    with pytest.raises(ValueError, match=r"bad\.toml:1: not valid TOML"):  # file:line
        experiment.load_config(TOY_BADMINTON, bad)
    with pytest.raises(ValueError, match="missing.toml: cannot read: no such file"):
        experiment.load_config(TOY_BADMINTON, tmp_path / "missing.toml")


def test_iterations_to_converge() -> None:
    """First iteration after which the smoothed curve stays in the 5 % band around its end."""
    curve = np.concatenate([np.linspace(-10.0, 0.0, 50), np.zeros(50)])
    k = experiment.iterations_to_converge(curve)
    assert 45 <= k <= 52
    assert experiment.iterations_to_converge(np.zeros(30)) == 0
    noisy = np.random.default_rng(0).normal(size=100)
    assert experiment.iterations_to_converge(noisy) > 80  # never settles
