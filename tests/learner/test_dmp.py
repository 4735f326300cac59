"""learner.dmp against the contract in docs/dmp.md."""

from __future__ import annotations

import numpy as np
import pytest

from learner import dmp

C = dmp.DMPConstants(n_basis=5, alpha_y=25.0, beta_y=6.25, alpha_x=4.605, follow_through=0.08)
Y0 = np.array([0.3, 1.0, -0.4, -0.2, -0.4, -1.2, -0.1])
G = np.array([0.1, 1.2, -0.1, 0.5, -0.2, -0.9, 0.3])
GD = np.array([-1.0, 0.6, 1.5, 2.2, 0.9, 1.0, 0.0])

# A demonstration fitted with 5 basis functions per joint is reproduced by the DMP to
# within this RMS joint error (rad) over [0, t_hit] (docs/training.md).
FIT_RMS_RAD = 0.02


def test_phase_and_basis_follow_the_contract() -> None:
    assert dmp.phase(0.8, 0.8, C.alpha_x) == pytest.approx(0.01, rel=1e-3)
    c = dmp.basis_centres(5, C.alpha_x)
    assert c[0] == 1.0 and c[-1] == pytest.approx(np.exp(-C.alpha_x))
    h = dmp.basis_widths(c)
    assert h[-1] == h[-2]
    # neighbours cross at one half
    mid = 0.5 * (c[:-1] + c[1:])
    psi = np.exp(-h[:-1] * (mid - c[:-1]) ** 2)
    np.testing.assert_allclose(psi, 0.5)
    assert dmp.basis_centres(1, C.alpha_x).tolist() == [1.0]


def test_quintic_boundary_conditions() -> None:
    T = 0.7
    y, yd, ydd = dmp.quintic_goal(np.array([0.0, T]), Y0, G, GD, T)
    np.testing.assert_allclose(y[0], Y0)
    np.testing.assert_allclose(yd[0], 0.0, atol=1e-12)
    np.testing.assert_allclose(ydd[0], 0.0, atol=1e-12)
    np.testing.assert_allclose(y[1], G, atol=1e-12)
    np.testing.assert_allclose(yd[1], GD, atol=1e-12)
    np.testing.assert_allclose(ydd[1], 0.0, atol=1e-9)


def test_discrete_zero_weights_converges_without_overshoot() -> None:
    tr = dmp.rollout_discrete(Y0, G, tau=0.5, t_end=2.0, weights=np.zeros((7, 5)), dt=0.002, c=C)
    err = tr.y - G
    # never crosses the goal: the error keeps the sign of the initial error
    assert np.all(err * (Y0 - G) >= -1e-12)
    # monotone approach, converged at the end
    assert np.all(np.diff(np.abs(err), axis=0) <= 1e-12)
    np.testing.assert_allclose(tr.y[-1], G, atol=1e-4)
    np.testing.assert_allclose(tr.yd[-1], 0.0, atol=1e-3)


@pytest.mark.parametrize("dt", [0.002, 0.001, 0.0037])
def test_strike_zero_weights_is_the_moving_goal_exactly(dt: float) -> None:
    t_hit = 0.74
    tr = dmp.rollout_strike(Y0, G, GD, t_hit, t_hit + 0.4, np.zeros((7, 5)), dt, C)
    gm, gmd, _ = dmp.moving_goal(tr.t, Y0, G, GD, t_hit, C.follow_through)
    np.testing.assert_allclose(tr.y, gm, atol=1e-12)
    np.testing.assert_allclose(tr.yd, gmd, atol=1e-12)
    # the hitting pose with the prescribed velocity at t_hit (evaluated on the goal)
    y, yd, _ = dmp.moving_goal(np.array([t_hit]), Y0, G, GD, t_hit, C.follow_through)
    np.testing.assert_allclose(y[0], G, atol=1e-12)
    np.testing.assert_allclose(yd[0], GD, atol=1e-12)
    # follow-through comes to rest at g + ġ τ_f
    late = dmp.moving_goal(np.array([t_hit + 2.0]), Y0, G, GD, t_hit, C.follow_through)[0][0]
    np.testing.assert_allclose(late, G + GD * C.follow_through, atol=1e-9)


def test_strike_with_weights_still_reaches_the_hit() -> None:
    t_hit, dt = 0.8, 0.002
    w = np.random.default_rng(0).normal(0.0, 5.0, (7, 5))
    tr = dmp.rollout_strike(Y0, G, GD, t_hit, t_hit + 0.3, w, dt, C)
    k = int(round(t_hit / dt))
    # the forcing fades with the phase, so the error to the moving goal is small at the hit
    assert np.abs(tr.y[k] - G).max() < 0.01
    assert np.abs(tr.yd[k] - GD).max() < 0.1
    assert np.abs(tr.y[k] - G).max() > 0.0  # but the weights did act


def _demo(t: np.ndarray, t_hit: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A strike with a smooth lift over the first 60 %, like design_demo's."""
    y, yd, ydd = dmp.quintic_goal(t, Y0, G, GD, t_hit)
    amp = np.array([0.0, -0.15, 0.05, 0.2, 0.0, 0.1, 0.0])
    tb = 0.6 * t_hit
    u = np.clip(t / tb, 0, 1)[:, None]
    on = (t < tb)[:, None]
    return (y + amp * np.sin(np.pi * u) ** 2,
            yd + on * amp * (np.pi / tb) * np.sin(2 * np.pi * u),
            ydd + on * amp * 2 * (np.pi / tb) ** 2 * np.cos(2 * np.pi * u))


def test_fit_strike_reproduces_a_demonstration() -> None:
    t_hit, dt = 0.85, 0.002
    t = np.arange(int(round(t_hit / dt)) + 1) * dt
    y, yd, ydd = _demo(t, t_hit)
    w = dmp.fit_strike(t, y, yd, ydd, C)
    assert w.shape == (7, 5)
    tr = dmp.rollout_strike(y[0], y[-1], yd[-1], t_hit, t_hit, w, dt, C)
    rms = np.sqrt(np.mean((tr.y - y) ** 2))
    rms_quintic = np.sqrt(np.mean((dmp.quintic_goal(t, y[0], y[-1], yd[-1], t_hit)[0] - y) ** 2))
    assert rms < FIT_RMS_RAD
    assert rms < 0.3 * rms_quintic  # the weights carry most of the demonstration's shape


def test_fit_of_the_moving_goal_gives_zero_weights() -> None:
    t_hit, dt = 0.6, 0.002
    t = np.arange(int(round(t_hit / dt)) + 1) * dt
    y, yd, ydd = dmp.quintic_goal(t, Y0, G, GD, t_hit)
    np.testing.assert_allclose(dmp.fit_strike(t, y, yd, ydd, C), 0.0, atol=1e-9)


def test_forcing_is_vectorised_over_joints_and_times() -> None:
    w = np.arange(35.0).reshape(7, 5)
    x = np.linspace(1.0, 0.01, 9)
    f = dmp.forcing(x, w, C.alpha_x)
    assert f.shape == (9, 7)
    np.testing.assert_allclose(f[3], dmp.forcing(x[3], w, C.alpha_x))
