"""The demonstration's shuttle flight comes from the simulator's C model (libwamsim.so,
sim/shuttle/flight.c): same flights and the same demonstration as the pure-numpy RK4 it
replaced (learner.wam.strike.flight.fly_numpy, the reference), to rounding."""

from __future__ import annotations

import numpy as np
import pytest

from wampaths import config_file
from learner.wam.strike import flight
from learner.wam.strike.flight import fly_numpy as numpy_fly
from learner.wam.strike.demo import design_demo
from learner.wam.strike.task_config import TaskConfig, load_task


@pytest.fixture(scope="module")
def tc() -> TaskConfig:
    return load_task(config_file("tasks/wam_badminton.toml"))


def test_c_flight_matches_numpy_rk4(tc: TaskConfig) -> None:
    serve, sh = tc.serve, tc.shuttle
    p0 = np.asarray(serve["position"], float)
    v0 = flight.serve_velocity(serve)
    args = (float(tc.raw["rollout"]["max_time"]), float(sh["aero_length"]), float(sh["gravity"]))
    t, P, V = flight.fly(p0, v0, *args)
    t_ref, P_ref, V_ref = numpy_fly(p0, v0, *args)
    np.testing.assert_array_equal(t, t_ref)
    np.testing.assert_allclose(P, P_ref, rtol=0, atol=1e-12)  # m
    np.testing.assert_allclose(V, V_ref, rtol=0, atol=1e-12)  # m/s


def test_c_flight_batch_is_each_flight(tc: TaskConfig) -> None:
    v = np.array([[8.0, 1.0, 6.0], [20.0, -2.0, 3.0], [0.0, 0.0, 0.0]])
    _, P, V = flight.fly(np.zeros(3), v, 0.7, 4.6, 9.81, dt=2e-3)
    assert P.shape == (351, 3, 3)
    for i in range(3):
        _, Pi, Vi = numpy_fly(np.zeros(3), v[i], 0.7, 4.6, 9.81, dt=2e-3)
        np.testing.assert_allclose(P[:, i], Pi, rtol=0, atol=1e-12)
        np.testing.assert_allclose(V[:, i], Vi, rtol=0, atol=1e-12)


def test_c_flight_rejects_bad_input() -> None:
    with pytest.raises(ValueError, match="aero_length"):
        flight.fly(np.zeros(3), np.ones(3), 0.1, 0.0, 9.81)
    with pytest.raises(ValueError, match="non-finite"):
        flight.fly(np.zeros(3), np.array([np.nan, 0, 0]), 0.1, 4.6, 9.81)
    with pytest.raises(ValueError, match="3 coordinates"):
        flight.fly(np.zeros(2), np.ones(2), 0.1, 4.6, 9.81)


def test_demo_same_as_with_numpy_flight(tc: TaskConfig, monkeypatch: pytest.MonkeyPatch) -> None:
    """design_demo with the C flight = design_demo with the former numpy flight. The
    flights agree to 1e-12, so what the flight sets agrees to 1e-9 (arrival, face normal,
    racket velocity, hit point, m and m/s); the joint pose comes from an IK of a redundant
    arm that stops at its tolerance along the null space, so joint angles and velocities
    agree to 1e-5 rad, rad/s (measured: 7e-7, 1.4e-6), and the predicted landing to 1e-6 m."""
    new = design_demo(tc)
    monkeypatch.setattr(flight, "fly", numpy_fly)
    old = design_demo(tc)
    assert new.strike.t_hit == pytest.approx(old.strike.t_hit, abs=1e-12)
    assert new.nominal_arrival_time == pytest.approx(old.nominal_arrival_time, abs=1e-12)
    for a, b in ((new.nominal_arrival, old.nominal_arrival), (new.face_normal, old.face_normal),
                 (new.racket_velocity, old.racket_velocity), (new.hit_point, old.hit_point)):
        np.testing.assert_allclose(a, b, rtol=0, atol=1e-9)
    for a, b in ((new.strike.q_hit, old.strike.q_hit), (new.strike.qd_hit, old.strike.qd_hit),
                 (new.strike.q_start, old.strike.q_start), (new.strike.weights, old.strike.weights)):
        np.testing.assert_allclose(a, b, rtol=0, atol=1e-5)
    assert new.predicted["returned"] == old.predicted["returned"]
    assert new.predicted["net_clearance"] == pytest.approx(old.predicted["net_clearance"], abs=1e-6)
    np.testing.assert_allclose(new.predicted["landing"][:2], old.predicted["landing"][:2], rtol=0, atol=1e-6)
