"""θ ↔ strike: one strike DMP as the policy_sample message carries it (docs/dmp.md), and
the mapping of the policy vector θ onto a strike around the demonstration."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from learner import dmp as dmpmod
from learner.wam.strike.kinematics import DOF

__all__ = ["Strike", "ThetaMap"]


@dataclass
class Strike:
    """One strike DMP as the policy_sample message carries it (docs/dmp.md)."""

    q_start: np.ndarray
    q_hit: np.ndarray
    qd_hit: np.ndarray
    t_hit: float
    t_end: float
    weights: np.ndarray  # (7, n_basis), rad

    def to_message(self, **ids) -> "object":
        """A wamlcm.policy_sample_t; ids: session, iteration, sample_index, sample_id,
        attempt, noise_seed, utime, token (16 bytes; zeros if not given)."""
        import wamlcm

        from wamlcm.checks import TOKEN_LEN, token_field

        m = wamlcm.policy_sample_t()
        m.utime = int(ids.get("utime", 0))
        m.session = str(ids.get("session", ""))
        m.iteration = int(ids.get("iteration", 0))
        m.sample_index = int(ids.get("sample_index", 0))
        m.sample_id = int(ids.get("sample_id", 0))
        m.attempt = int(ids.get("attempt", 0))
        m.noise_seed = int(ids.get("noise_seed", 0))
        m.token = token_field(bytes(ids.get("token", bytes(TOKEN_LEN))))
        m.q_start = [float(v) for v in self.q_start]
        m.q_hit = [float(v) for v in self.q_hit]
        m.qd_hit = [float(v) for v in self.qd_hit]
        m.t_hit = float(self.t_hit)
        m.t_end = float(self.t_end)
        m.n_basis = int(self.weights.shape[1])
        m.n_weights = int(self.weights.size)
        m.weights = [float(v) for v in self.weights.reshape(-1)]
        return m

    @classmethod
    def from_message(cls, m) -> "Strike":
        w = np.asarray(m.weights, float).reshape(DOF, int(m.n_basis))
        return cls(np.asarray(m.q_start, float), np.asarray(m.q_hit, float), np.asarray(m.qd_hit, float), float(m.t_hit), float(m.t_end), w)

    def trajectory(self, dt: float, c: dmpmod.DMPConstants) -> dmpmod.DMPTrajectory:
        return dmpmod.rollout_strike(self.q_start, self.q_hit, self.qd_hit, self.t_hit, self.t_end, self.weights, dt, c)


@dataclass
class ThetaMap:
    """θ = [w (7 × n_basis, joint-major, rad), Δq_hit (7, rad), Δt_hit (1, s)].

    q_hit = q_hit,demo + Δq_hit, t_hit = t_hit,demo + Δt_hit, t_end = t_hit + the demo's
    follow-through time; q_start and ġ = qd_hit come from the demonstration.
    """

    demo: Strike
    n_basis: int
    follow_time: float = field(init=False)

    def __post_init__(self) -> None:
        self.follow_time = self.demo.t_end - self.demo.t_hit

    @property
    def dim(self) -> int:
        return DOF * self.n_basis + DOF + 1

    @property
    def slices(self) -> dict[str, slice]:
        nw = DOF * self.n_basis
        return {"weights": slice(0, nw), "dq_hit": slice(nw, nw + DOF), "dt_hit": slice(nw + DOF, nw + DOF + 1)}

    def theta0(self) -> np.ndarray:
        """θ of the demonstration itself (its weights, no offsets)."""
        return np.concatenate([self.demo.weights.reshape(-1), np.zeros(DOF + 1)])

    def std(self, std_weights: float, std_q_hit: float | list[float], std_t_hit: float) -> np.ndarray:
        """Per-coordinate exploration standard deviation of θ."""
        s = self.slices
        out = np.empty(self.dim)
        out[s["weights"]] = std_weights
        out[s["dq_hit"]] = np.broadcast_to(np.asarray(std_q_hit, float), (DOF,))
        out[s["dt_hit"]] = std_t_hit
        return out

    def strike(self, theta: np.ndarray) -> Strike:
        theta = np.asarray(theta, float)
        if theta.shape != (self.dim,):
            raise ValueError(f"θ must have shape ({self.dim},), got {theta.shape}")
        s = self.slices
        t_hit = self.demo.t_hit + float(theta[s["dt_hit"]][0])
        return Strike(
            self.demo.q_start.copy(),
            self.demo.q_hit + theta[s["dq_hit"]],
            self.demo.qd_hit.copy(),
            t_hit,
            t_hit + self.follow_time,
            theta[s["weights"]].reshape(DOF, self.n_basis).copy(),
        )

    def theta(self, strike: Strike) -> np.ndarray:
        """Inverse of `strike` (for samples that share the demo's q_start, ġ, follow-through)."""
        return np.concatenate(
            [strike.weights.reshape(-1), strike.q_hit - self.demo.q_hit, [strike.t_hit - self.demo.t_hit]]
        )
