"""θ with a learnable hitting velocity: the strike's ġ = (1 + s) · q̇_hit,demo.

The seed paper's risk behaviour acts through the hitting velocity (risk-averse policies
hit slower, risk-seeking faster), so the targeted task (config/tasks/wam_badminton_target.toml)
adds one coordinate s, a relative scale of the demonstration's joint velocities at the
hit, to θ = [w, Δq_hit, Δt_hit] (learner.wam.strike.strike.ThetaMap). A task whose [policy] table
has `std_speed_scale` gets this layout; others keep the plain one. The controller's
validation (rt_ctrl/runtime/wire/validate.c: joint speed limits times the validation margin, soft
position limits over the whole swing) rejects a sample whose scaled swing leaves the
limits, with a reason, like any other sample.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from learner.wam.strike.strike import Strike, ThetaMap

__all__ = ["SpeedThetaMap", "theta_map", "policy_std", "SPEED_SCALE_MIN"]

# A scale below this would reverse or stop the swing: such θ are clipped to it.
SPEED_SCALE_MIN = -0.9


@dataclass
class SpeedThetaMap(ThetaMap):
    """θ = [w (7 × n_basis), Δq_hit (7), Δt_hit (1), s (1)]; ġ = (1 + s) q̇_hit,demo."""

    def _plain(self) -> ThetaMap:
        return ThetaMap(self.demo, self.n_basis)

    @property
    def dim(self) -> int:
        return self._plain().dim + 1

    @property
    def slices(self) -> dict[str, slice]:
        s = dict(self._plain().slices)
        n = s["dt_hit"].stop
        s["speed_scale"] = slice(n, n + 1)
        return s

    def theta0(self) -> np.ndarray:
        return np.concatenate([self._plain().theta0(), [0.0]])

    def std(self, std_weights: float, std_q_hit: float | list[float], std_t_hit: float,
            std_speed_scale: float = 0.0) -> np.ndarray:
        return np.concatenate([self._plain().std(std_weights, std_q_hit, std_t_hit), [float(std_speed_scale)]])

    def strike(self, theta: np.ndarray) -> Strike:
        theta = np.asarray(theta, float)
        if theta.shape != (self.dim,):
            raise ValueError(f"θ must have shape ({self.dim},), got {theta.shape}")
        base = self._plain().strike(theta[:-1])
        scale = 1.0 + max(float(theta[-1]), SPEED_SCALE_MIN)
        base.qd_hit = self.demo.qd_hit * scale
        return base

    def theta(self, strike: Strike) -> np.ndarray:
        """Inverse of `strike` (ġ taken along the demonstration's q̇_hit)."""
        d = self.demo.qd_hit
        scale = float(strike.qd_hit @ d / (d @ d)) if float(d @ d) > 0 else 1.0
        return np.concatenate([self._plain().theta(strike), [scale - 1.0]])


def theta_map(demo: Strike, n_basis: int, policy_table: dict) -> ThetaMap:
    """The θ layout of a task: with a speed scale iff [policy] has `std_speed_scale`."""
    if "std_speed_scale" in policy_table:
        return SpeedThetaMap(demo, n_basis)
    return ThetaMap(demo, n_basis)


def policy_std(tmap: ThetaMap, pol: dict) -> np.ndarray:
    """Initial exploration std of θ from the [policy] table."""
    args = (float(pol["std_weights"]), pol["std_q_hit"], float(pol["std_t_hit"]))
    if isinstance(tmap, SpeedThetaMap):
        return tmap.std(*args, float(pol["std_speed_scale"]))
    return tmap.std(*args)



