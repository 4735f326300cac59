"""The WAM task modules (learner.wam.strike.kinematics, task_config, flight, strike, demo): kinematics,
flight, θ ↔ policy_sample mapping, the demonstration."""

from __future__ import annotations

import numpy as np
import pytest

from wampaths import config_file
from learner.wam.strike import flight
from learner.wam.strike.demo import Demo, design_demo
from learner.wam.strike.strike import Strike, ThetaMap
from learner.wam.strike.task_config import TaskConfig, load_task
from learner.wam.batch.seeds import noise_seed
from learner.wam.store.summary import batch_returns

CFG = config_file("tasks/wam_badminton.toml")


@pytest.fixture(scope="module")
def tc() -> TaskConfig:
    return load_task(CFG)


@pytest.fixture(scope="module")
def demo(tc: TaskConfig) -> Demo:
    return design_demo(tc)


def test_fk_straight_up(tc: TaskConfig) -> None:
    c, n = tc.robot.racket_pose(np.zeros(7))
    base = tc.robot.base[:3, 3]
    d = tc.robot.dh_d
    np.testing.assert_allclose(c, base + [0, 0, d[2] + d[4] + d[6] + tc.robot.racket.head_center[2]], atol=1e-12)
    np.testing.assert_allclose(n, [1, 0, 0], atol=1e-12)


def test_fk_is_vectorised(tc: TaskConfig) -> None:
    q = np.random.default_rng(1).uniform(-1, 1, (4, 7))
    c, n = tc.robot.racket_pose(q)
    assert c.shape == (4, 3)
    np.testing.assert_allclose(c[2], tc.robot.racket_pose(q[2])[0])
    np.testing.assert_allclose(np.linalg.norm(n, axis=-1), 1.0)


def test_racket_jacobian_matches_finite_differences(tc: TaskConfig) -> None:
    q = np.array([0.3, 0.9, -0.4, 0.2, -0.3, -1.0, 0.1])
    J = tc.robot.racket_jacobian(q)[:3]
    eps = 1e-6
    Jn = np.stack([(tc.robot.racket_pose(q + eps * e)[0] - tc.robot.racket_pose(q - eps * e)[0]) / (2 * eps)
                   for e in np.eye(7)], axis=1)
    np.testing.assert_allclose(J, Jn, atol=1e-6)


def test_flight_reaches_terminal_speed() -> None:
    L, g = 4.6, 9.81
    t, P, V = flight.fly(np.zeros(3), np.array([0.0, 0.0, 0.0]), 6.0, L, g)
    assert np.linalg.norm(V[-1]) == pytest.approx(np.sqrt(g * L), rel=1e-4)


def test_flight_is_vectorised_over_shuttles() -> None:
    v = np.array([[10.0, 0, 5.0], [8.0, 1.0, 6.0]])
    _, P, _ = flight.fly(np.zeros((2, 3)), v, 0.5, 4.6, 9.81)
    _, P1, _ = flight.fly(np.zeros(3), v[1], 0.5, 4.6, 9.81)
    np.testing.assert_allclose(P[:, 1], P1)


def test_impact_restitution_and_tangential() -> None:
    n = np.array([1.0, 0, 0])
    out = flight.impact(np.array([-4.0, 1.0, 0.0]), np.zeros(3), n, 0.65, 0.7)
    np.testing.assert_allclose(out, [2.6, 0.7, 0.0])
    # a separating shuttle is not touched
    np.testing.assert_allclose(flight.impact(np.array([1.0, 0, 0]), np.zeros(3), n, 0.65, 0.7), [1.0, 0, 0])


def test_theta_layout(tc: TaskConfig, demo: Demo) -> None:
    tm = ThetaMap(demo.strike, tc.dmp.n_basis)
    assert tm.dim == 7 * tc.dmp.n_basis + 7 + 1
    s = tm.strike(tm.theta0())
    np.testing.assert_allclose(s.q_hit, demo.strike.q_hit)
    np.testing.assert_allclose(s.weights, demo.strike.weights)
    assert s.t_hit == demo.strike.t_hit and s.t_end == demo.strike.t_end
    std = tm.std(2.0, 0.03, 0.01)
    assert std[tm.slices["weights"]].tolist() == [2.0] * 35 and std[-1] == 0.01


def test_theta_to_sample_round_trip(tc: TaskConfig, demo: Demo) -> None:
    import wamlcm

    tm = ThetaMap(demo.strike, tc.dmp.n_basis)
    th = tm.theta0() + np.random.default_rng(2).normal(0, 0.01, tm.dim)
    msg = tm.strike(th).to_message(session="s1", iteration=3, sample_index=4, sample_id=77, attempt=1, noise_seed=9)
    back = wamlcm.policy_sample_t.decode(msg.encode())
    assert (back.session, back.iteration, back.sample_index, back.sample_id, back.attempt, back.noise_seed) == ("s1", 3, 4, 77, 1, 9)
    assert back.n_basis == tc.dmp.n_basis and back.n_weights == 7 * tc.dmp.n_basis
    np.testing.assert_allclose(tm.theta(Strike.from_message(back)), th, atol=1e-12)
    # joint-major weights: weight (j, i) at j * n_basis + i
    s = tm.strike(th)
    assert back.weights[2 * tc.dmp.n_basis + 3] == s.weights[2, 3]
    assert back.t_hit == pytest.approx(demo.strike.t_hit + th[-1])


def test_theta_shape_checked(tc: TaskConfig, demo: Demo) -> None:
    tm = ThetaMap(demo.strike, tc.dmp.n_basis)
    with pytest.raises(ValueError):
        tm.strike(np.zeros(tm.dim - 1))


def test_demo_stays_inside_the_limits(tc: TaskConfig, demo: Demo) -> None:
    r = tc.robot
    tr = demo.strike.trajectory(tc.control_dt, tc.dmp)
    assert np.all(tr.y >= r.soft_min) and np.all(tr.y <= r.soft_max)
    assert np.all(np.abs(tr.yd) <= r.vel_max)


def test_demo_aims_at_the_guessed_arrival(tc: TaskConfig, demo: Demo) -> None:
    d = tc.table("demo")
    # The guessed point is near the edge of the workspace with the face tilted as asked;
    # the IK then trades a little position for orientation (within 3 cm).
    assert np.linalg.norm(demo.hit_point - demo.nominal_arrival - np.asarray(d["aim_offset"])) < 0.03
    assert demo.strike.t_hit == pytest.approx(demo.nominal_arrival_time + d["time_offset"])
    # string-bed velocity at the hit roughly as designed (joint speed caps take some of it)
    v = tc.robot.racket_jacobian(demo.strike.q_hit)[:3] @ demo.strike.qd_hit
    assert np.dot(v, demo.racket_velocity) > 0.6 * np.dot(demo.racket_velocity, demo.racket_velocity)


def test_demo_without_the_guess_error_would_return_the_nominal_serve(tc: TaskConfig) -> None:
    import copy

    exact = copy.deepcopy(tc)
    exact.raw["demo"]["aim_offset"] = [0.0, 0.0, 0.0]
    exact.raw["demo"]["time_offset"] = 0.0
    d = design_demo(exact)
    assert d.predicted["distance_to_shuttle_at_t_hit"] < 0.01
    assert d.predicted["returned"]


def test_rejected_samples_rank_last() -> None:
    r = batch_returns(np.array([0.5, np.nan, -2.0, 1.0]), np.array([0, 1, 0, 2]), penalty=1.0)
    np.testing.assert_allclose(r, [0.5, -3.0, -2.0, -3.0])
    np.testing.assert_allclose(batch_returns(np.array([np.nan]), np.array([1]), 1.0), [-1.0])


def test_noise_seed_is_stable_per_sample() -> None:
    assert noise_seed(1, 5) == noise_seed(1, 5)
    assert noise_seed(1, 5) != noise_seed(1, 6) != noise_seed(2, 5)
    assert 0 <= noise_seed(1, 5) < 2**63
