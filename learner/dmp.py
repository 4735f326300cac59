"""Dynamic movement primitives, vectorised over joints, exactly as in docs/dmp.md.

This is the Python side of the DMP contract shared with rt_ctrl (rt_ctrl/core/dmp.c): the
learner uses it to fit demonstrations (imitation), to predict what the controller will
play (demo design, tests), and nothing else, so it follows the contract's equations and
its integration scheme (semi-implicit Euler on the error to the moving goal) literally.

Arrays of joint values have the joints on the last axis; weights are (n_joints, n_basis).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = [
    "DMPConstants",
    "phase",
    "basis_centres",
    "basis_widths",
    "forcing",
    "quintic_goal",
    "moving_goal",
    "DMPTrajectory",
    "rollout_discrete",
    "rollout_strike",
    "fit_strike",
]


@dataclass(frozen=True)
class DMPConstants:
    """The task config's [dmp] table."""

    n_basis: int = 5
    alpha_y: float = 25.0
    beta_y: float = 6.25
    alpha_x: float = 4.605
    follow_through: float = 0.08

    @classmethod
    def from_table(cls, table: dict) -> "DMPConstants":
        return cls(
            n_basis=int(table["n_basis"]),
            alpha_y=float(table["alpha_y"]),
            beta_y=float(table["beta_y"]),
            alpha_x=float(table["alpha_x"]),
            follow_through=float(table["follow_through"]),
        )


@dataclass
class DMPTrajectory:
    """A rolled-out movement: times (T,) and y, ẏ, ÿ of shape (T, n_joints)."""

    t: np.ndarray
    y: np.ndarray
    yd: np.ndarray
    ydd: np.ndarray


def phase(t: np.ndarray | float, tau: float, alpha_x: float) -> np.ndarray:
    """Canonical system in closed form: x(t) = exp(−α_x t / τ)."""
    return np.exp(-alpha_x * np.asarray(t, dtype=float) / tau)


def basis_centres(n_basis: int, alpha_x: float) -> np.ndarray:
    """c_i = exp(−α_x i/(n−1)): centres evenly spaced in time over [0, τ]."""
    if n_basis < 1:
        raise ValueError(f"n_basis must be >= 1, got {n_basis}")
    if n_basis == 1:
        return np.ones(1)
    return np.exp(-alpha_x * np.arange(n_basis) / (n_basis - 1))


def basis_widths(centres: np.ndarray) -> np.ndarray:
    """h_i = 4 ln 2 / (c_{i+1} − c_i)², h_{n−1} = h_{n−2}: neighbours cross at one half."""
    n = centres.size
    if n == 1:
        return np.ones(1)
    h = 4.0 * np.log(2.0) / np.diff(centres) ** 2
    return np.append(h, h[-1])


def _psi(x: np.ndarray, n_basis: int, alpha_x: float) -> np.ndarray:
    """Basis activations ψ_i(x), shape x.shape + (n_basis,)."""
    c = basis_centres(n_basis, alpha_x)
    h = basis_widths(c)
    return np.exp(-h * (np.asarray(x, dtype=float)[..., None] - c) ** 2)


def forcing(x: np.ndarray | float, weights: np.ndarray, alpha_x: float) -> np.ndarray:
    """f_j(x) = x Σ_i ψ_i(x) w_{j,i} / Σ_i ψ_i(x); returns x.shape + (n_joints,)."""
    w = np.atleast_2d(np.asarray(weights, dtype=float))
    x = np.asarray(x, dtype=float)
    psi = _psi(x, w.shape[1], alpha_x)
    return x[..., None] * (psi @ w.T) / psi.sum(axis=-1, keepdims=True)


def quintic_goal(
    t: np.ndarray, y0: np.ndarray, g: np.ndarray, gd: np.ndarray, t_hit: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Quintic from (y0, 0, 0) at 0 to (g, ġ, 0) at t_hit; values for t in [0, t_hit]."""
    t = np.asarray(t, dtype=float)[..., None]
    T = float(t_hit)
    y0, g, gd = (np.asarray(v, dtype=float) for v in (y0, g, gd))
    d = g - y0
    # y = y0 + a3 t³ + a4 t⁴ + a5 t⁵ with y(T)=g, ẏ(T)=ġ, ÿ(T)=0.
    a3 = (10.0 * d - 4.0 * gd * T) / T**3
    a4 = (-15.0 * d + 7.0 * gd * T) / T**4
    a5 = (6.0 * d - 3.0 * gd * T) / T**5
    y = y0 + a3 * t**3 + a4 * t**4 + a5 * t**5
    yd = 3 * a3 * t**2 + 4 * a4 * t**3 + 5 * a5 * t**4
    ydd = 6 * a3 * t + 12 * a4 * t**2 + 20 * a5 * t**3
    return y, yd, ydd


def moving_goal(
    t: np.ndarray,
    y0: np.ndarray,
    g: np.ndarray,
    gd: np.ndarray,
    t_hit: float,
    follow_through: float,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """g_m, ġ_m, g̈_m of the strike DMP at times t (quintic, then exponential follow-through)."""
    t = np.asarray(t, dtype=float)
    y, yd, ydd = quintic_goal(np.minimum(t, t_hit), y0, g, gd, t_hit)
    after = t > t_hit
    if np.any(after):
        s = (t[after] - t_hit)[:, None]
        decay = np.exp(-s / follow_through)
        gd = np.asarray(gd, dtype=float)
        y[after] = g + gd * follow_through * (1.0 - decay)
        yd[after] = gd * decay
        ydd[after] = -(gd / follow_through) * decay
    return y, yd, ydd


def _time_grid(t_end: float, dt: float) -> np.ndarray:
    n = int(round(t_end / dt))
    return np.arange(n + 1) * dt


def rollout_strike(
    q_start: np.ndarray,
    q_hit: np.ndarray,
    qd_hit: np.ndarray,
    t_hit: float,
    t_end: float,
    weights: np.ndarray,
    dt: float,
    c: DMPConstants,
) -> DMPTrajectory:
    """Play the strike DMP from rest at q_start, sampled every dt on [0, t_end].

    Integrates the error e = y − g_m (τ² ë = −α_y β_y e − α_y τ ė + f(x), τ = t_hit) by
    semi-implicit Euler: at step k, ë_k from (e_k, ė_k, x(t_k)); ė_{k+1} = ė_k + ë_k dt;
    e_{k+1} = e_k + ė_{k+1} dt. The output at t_k is g_m(t_k) + e_k (ÿ uses ë_k).
    """
    t = _time_grid(t_end, dt)
    w = np.atleast_2d(np.asarray(weights, dtype=float))
    gm, gmd, gmdd = moving_goal(t, q_start, q_hit, qd_hit, t_hit, c.follow_through)
    f = forcing(phase(t, t_hit, c.alpha_x), w, c.alpha_x)
    tau = float(t_hit)
    n_j = w.shape[0]
    e = np.zeros((t.size, n_j))
    ed = np.zeros((t.size, n_j))
    edd = np.zeros((t.size, n_j))
    ek = np.zeros(n_j)
    edk = np.zeros(n_j)
    for k in range(t.size):
        eddk = (-c.alpha_y * c.beta_y * ek - c.alpha_y * tau * edk + f[k]) / tau**2
        e[k], ed[k], edd[k] = ek, edk, eddk
        edk = edk + eddk * dt
        ek = ek + edk * dt
    return DMPTrajectory(t, gm + e, gmd + ed, gmdd + edd)


def rollout_discrete(
    y0: np.ndarray,
    g: np.ndarray,
    tau: float,
    t_end: float,
    weights: np.ndarray,
    dt: float,
    c: DMPConstants,
) -> DMPTrajectory:
    """Point-to-point DMP: τ² ÿ = α_y(β_y(g − y) − τ ẏ) + (g − y_0) f(x), same Euler scheme."""
    t = _time_grid(t_end, dt)
    w = np.atleast_2d(np.asarray(weights, dtype=float))
    y0 = np.asarray(y0, dtype=float)
    g = np.asarray(g, dtype=float)
    f = forcing(phase(t, tau, c.alpha_x), w, c.alpha_x) * (g - y0)
    y = np.zeros((t.size, y0.size))
    yd = np.zeros_like(y)
    ydd = np.zeros_like(y)
    yk = y0.copy()
    ydk = np.zeros_like(y0)
    for k in range(t.size):
        yddk = (c.alpha_y * (c.beta_y * (g - yk) - tau * ydk) + f[k]) / tau**2
        y[k], yd[k], ydd[k] = yk, ydk, yddk
        ydk = ydk + yddk * dt
        yk = yk + ydk * dt
    return DMPTrajectory(t, y, yd, ydd)


def fit_strike(
    t: np.ndarray,
    y: np.ndarray,
    yd: np.ndarray,
    ydd: np.ndarray,
    c: DMPConstants,
) -> np.ndarray:
    """Imitation: strike-DMP weights (n_joints, n_basis) for a demonstration on [0, t_hit].

    t_hit = t[-1], g = y[-1], ġ = ẏ[-1], y_0 = y[0]; e_d = y − g_m,
    f_target = τ² ë_d + α_y τ ė_d + α_y β_y e_d, and per basis the locally weighted
    regression w_i = Σ_t ψ_i x f_target / Σ_t ψ_i x².
    """
    t = np.asarray(t, dtype=float)
    y, yd, ydd = (np.atleast_2d(np.asarray(v, dtype=float)) for v in (y, yd, ydd))
    t_hit = float(t[-1] - t[0])
    s = t - t[0]
    gm, gmd, gmdd = quintic_goal(s, y[0], y[-1], yd[-1], t_hit)
    e, ed, edd = y - gm, yd - gmd, ydd - gmdd
    f_target = t_hit**2 * edd + c.alpha_y * t_hit * ed + c.alpha_y * c.beta_y * e
    x = phase(s, t_hit, c.alpha_x)
    psi = _psi(x, c.n_basis, c.alpha_x)  # (T, n_basis)
    num = np.einsum("tb,t,tj->jb", psi, x, f_target)
    den = np.einsum("tb,t->b", psi, x**2)
    return num / den
