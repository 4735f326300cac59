"""The controller (rt_ctrl/core/dmp.c) and the learner (learner/dmp.py) play the same DMPs.

The learner designs and fits movements with learner.dmp and the controller plays them
with its own C code; docs/dmp.md is the contract. This test feeds identical parameters
to both (the C side through tests/tools/dmp_trace.c) and compares every control step.
"""

from __future__ import annotations

import subprocess

import numpy as np
import pytest

from learner.dmp import DMPConstants, rollout_discrete, rollout_strike

from rt_ctrl_util import ROOT

DMP_TRACE = ROOT / "build" / "tools" / "dmp_trace"
CONSTS = DMPConstants(n_basis=5, alpha_y=25.0, beta_y=6.25, alpha_x=4.605, follow_through=0.08)


def c_trace(kind: int, y0, g, gd, tau: float, t_end: float, weights: np.ndarray, dt: float) -> np.ndarray:
    header = [kind, CONSTS.n_basis, CONSTS.alpha_y, CONSTS.beta_y, CONSTS.alpha_x,
              CONSTS.follow_through, dt]
    numbers = [*header, *y0, *g, *gd, tau, t_end, *np.ravel(weights)]
    out = subprocess.run([str(DMP_TRACE)], input=" ".join(repr(float(v)) for v in numbers),
                         capture_output=True, text=True, check=True, timeout=30)
    return np.loadtxt(out.stdout.splitlines(), ndmin=2)


@pytest.fixture(scope="module")
def rng() -> np.random.Generator:
    return np.random.default_rng(7)


@pytest.mark.parametrize("dt", [0.002, 0.001])
def test_strike_matches(rng: np.random.Generator, dt: float) -> None:
    y0 = rng.uniform(-0.5, 0.5, 7)
    g = y0 + rng.uniform(-0.8, 0.8, 7)
    gd = rng.uniform(-3.0, 3.0, 7)
    w = rng.normal(0.0, 0.3, (7, CONSTS.n_basis))
    t_hit, t_end = 0.55, 0.9
    c = c_trace(0, y0, g, gd, t_hit, t_end, w, dt)
    py = rollout_strike(y0, g, gd, t_hit, t_end, w, dt, CONSTS)
    assert c.shape == (py.t.size, 22), "both must play the same number of control steps"
    np.testing.assert_allclose(c[:, 0], py.t, atol=1e-12)
    np.testing.assert_allclose(c[:, 1:8], py.y, atol=1e-9)
    np.testing.assert_allclose(c[:, 8:15], py.yd, atol=1e-8)
    np.testing.assert_allclose(c[:, 15:22], py.ydd, atol=1e-6)


def test_discrete_matches(rng: np.random.Generator) -> None:
    y0 = rng.uniform(-0.5, 0.5, 7)
    g = y0 + rng.uniform(-0.8, 0.8, 7)
    w = rng.normal(0.0, 0.3, (7, CONSTS.n_basis))
    c = c_trace(1, y0, g, np.zeros(7), 0.8, 1.2, w, 0.002)
    py = rollout_discrete(y0, g, 0.8, 1.2, w, 0.002, CONSTS)
    assert c.shape == (py.t.size, 22)
    np.testing.assert_allclose(c[:, 1:8], py.y, atol=1e-9)
    np.testing.assert_allclose(c[:, 8:15], py.yd, atol=1e-8)


def test_a_changed_weight_is_seen() -> None:
    """Guard against comparing two zero trajectories: weights must change the C output."""
    y0, g, gd = np.zeros(7), np.full(7, 0.3), np.zeros(7)
    base = c_trace(0, y0, g, gd, 0.5, 0.6, np.zeros((7, CONSTS.n_basis)), 0.002)
    w = np.zeros((7, CONSTS.n_basis))
    w[2, 2] = 5.0
    bent = c_trace(0, y0, g, gd, 0.5, 0.6, w, 0.002)
    assert np.max(np.abs(bent[:, 3] - base[:, 3])) > 1e-3
    np.testing.assert_allclose(bent[:, 1], base[:, 1], atol=0)
