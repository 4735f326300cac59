"""The contextual sample (learner/wam/strike/context_map.py): the controller's
s_sample + G φ is the ThetaMap of W φ + b + ε, exactly where the map is affine."""

from __future__ import annotations

import numpy as np
import pytest

from wampaths import config_file
from learner.wam.strike.context_map import (CONTEXT_DIM, ContextNorm, contextual_sample, first_estimate_delay, serve_state,
                                            strike_from_vector, strike_jacobian, strike_vector)
from learner.wam.strike.demo import design_demo
from learner.wam.strike.strike import ThetaMap
from learner.wam.strike.task_config import TaskConfig, load_task
from learner.wam.strike.theta_speed import SPEED_SCALE_MIN, SpeedThetaMap


@pytest.fixture(scope="module")
def varied() -> TaskConfig:
    return load_task(config_file("tasks/wam_badminton_varied.toml"))


@pytest.fixture(scope="module")
def demo_strike(varied: TaskConfig):
    return design_demo(varied).strike


def _serves(raw: dict, n: int, rng: np.random.Generator) -> np.ndarray:
    """x of n serves drawn uniformly within the task's stated ranges (plus 1 sigma)."""
    s = raw["serve"]
    out = []
    for _ in range(n):
        u = rng.uniform(-1.0, 1.0, 4)
        out.append(serve_state(s, raw["shuttle"], first_estimate_delay(raw),
                               d_speed=u[0] * (s["speed_range"] + s["speed_sigma"]),
                               d_elev=u[1] * (s["elevation_range"] + s["elevation_sigma"]),
                               d_azim=u[2] * (s["azimuth_range"] + s["azimuth_sigma"]),
                               d_height=u[3] * s["height_range"]))
    return np.array(out)


def _policy(tmap, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    b = tmap.theta0() + 0.01 * rng.standard_normal(tmap.dim)
    w = 0.02 * rng.standard_normal((tmap.dim, CONTEXT_DIM))
    eps = 0.01 * rng.standard_normal(tmap.dim)
    return b, w, eps


@pytest.mark.parametrize("speed", [False, True])
def test_sample_plus_gain_is_the_theta_map_of_the_contextual_mean(varied, demo_strike, speed) -> None:
    rng = np.random.default_rng(3)
    tmap = (SpeedThetaMap if speed else ThetaMap)(demo_strike, varied.dmp.n_basis)
    norm = ContextNorm.from_task(varied.raw)
    b, w, eps = _policy(tmap, rng)
    cs = contextual_sample(tmap, b, w, eps)
    assert cs.gain.shape == (2 * 7 + 1 + tmap.n_basis * 7, CONTEXT_DIM)
    np.testing.assert_allclose(strike_vector(cs.strike), strike_vector(tmap.strike(b + eps)))
    phis = norm.features(_serves(varied.raw, 40, rng))
    assert np.all(np.abs(phis) < 4.0)   # the ranges are a few scales wide, not more
    for phi in phis:
        want = strike_vector(tmap.strike(w @ phi + b + eps))
        np.testing.assert_allclose(cs.strike_vector_at(phi), want, rtol=0, atol=1e-12)
        np.testing.assert_allclose(cs.theta_at(w, phi), w @ phi + b + eps, atol=1e-15)


def test_vector_round_trip_and_the_message_order(varied, demo_strike) -> None:
    tmap = ThetaMap(demo_strike, varied.dmp.n_basis)
    s = strike_vector(demo_strike)
    back = strike_from_vector(tmap, s)
    np.testing.assert_allclose(strike_vector(back), s)
    assert back.t_end == pytest.approx(demo_strike.t_end)
    # the wire's (q_hit, qd_hit, t_hit, weights) order, weights as to_message flattens them
    assert s[14] == demo_strike.t_hit
    np.testing.assert_array_equal(s[15:], demo_strike.weights.reshape(-1))


def test_jacobian_matches_finite_differences_away_from_the_clip(varied, demo_strike) -> None:
    tmap = SpeedThetaMap(demo_strike, varied.dmp.n_basis)
    theta = tmap.theta0() + 0.05
    jac = strike_jacobian(tmap, theta)
    h = 1e-6
    fd = np.empty_like(jac)
    for k in range(tmap.dim):
        d = np.zeros(tmap.dim)
        d[k] = h
        fd[:, k] = (strike_vector(tmap.strike(theta + d)) - strike_vector(tmap.strike(theta - d))) / (2 * h)
    np.testing.assert_allclose(jac, fd, atol=1e-7)


def test_the_speed_clip_is_linearised_at_the_nominal_draw(varied, demo_strike) -> None:
    """Nominal below the clip: the gain is zero along s (the map is flat there); nominal
    above it and φ that pushes s past the clip: the linear strike is slower than the
    map's (the controller's validation judges it), and equal once back on the nominal's side."""
    tmap = SpeedThetaMap(demo_strike, varied.dmp.n_basis)
    k = tmap.slices["speed_scale"].start
    w = np.zeros((tmap.dim, CONTEXT_DIM))
    w[k, 0] = 0.2
    b = tmap.theta0()
    below = b.copy()
    below[k] = SPEED_SCALE_MIN - 0.05
    cs = contextual_sample(tmap, below, w, np.zeros(tmap.dim))
    assert not np.any(cs.gain[7:14])
    near = b.copy()
    near[k] = SPEED_SCALE_MIN + 0.1
    cs = contextual_sample(tmap, near, w, np.zeros(tmap.dim))
    phi = np.array([-1.0, 0, 0, 0, 0, 0])            # s = MIN - 0.1: past the clip
    lin = cs.strike_vector_at(phi)[7:14]
    exact = strike_vector(tmap.strike(w @ phi + near))[7:14]
    np.testing.assert_allclose(lin, demo_strike.qd_hit * (1.0 + SPEED_SCALE_MIN - 0.1), atol=1e-12)
    np.testing.assert_allclose(exact, demo_strike.qd_hit * (1.0 + SPEED_SCALE_MIN), atol=1e-12)
    phi = np.array([0.4, 0, 0, 0, 0, 0])
    np.testing.assert_allclose(cs.strike_vector_at(phi), strike_vector(tmap.strike(w @ phi + near)), atol=1e-12)


def test_context_norm_from_the_task(varied) -> None:
    target = load_task(config_file("tasks/wam_badminton_target.toml"))
    nv, nt = ContextNorm.from_task(varied.raw), ContextNorm.from_task(target.raw)
    np.testing.assert_allclose(nv.mean, nt.mean, atol=0.2)     # the same nominal serve
    assert np.all(nv.scale >= nt.scale) and np.any(nv.scale > 2 * nt.scale)   # the ranges widen it
    assert nv.mean[0] < 4.0 and nv.mean[3] < 0.0               # under way toward the robot
    np.testing.assert_allclose(nv.state(nv.features(nv.mean + 1.0)), nv.mean + 1.0)
    assert ContextNorm.from_dict(nv.to_dict()).to_dict() == nv.to_dict()
    with pytest.raises(ValueError):
        ContextNorm(np.zeros(6), np.zeros(6))
