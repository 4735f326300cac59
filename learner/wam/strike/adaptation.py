"""The contextual strike's adaptation space (issue 16): the few physical coordinates a
serve-aware gain acts on, instead of every entry of θ.

a = (Δy, Δz, Δt): Δy and Δz (m) move the racket centre's position at the hit along the
court frame's y (sideways) and z (up) axes, Δt (s) moves t_hit. A contextual policy of this
space plays θ = b + ε + A (W φ) with A = ∂θ/∂a at the nominal strike (dim θ × 3) and W
(3 × 6) over the normalised serve features φ, and the controller gets the gain
G = J_S · A · W as always (learner.wam.strike.context_map): the wire does not change.

A's columns: Δy and Δz change Δq_hit by the damped least-norm solution of the string-bed
centre's position Jacobian (learner.wam.strike.kinematics, 3 × 7) for a translation of 1 m
along the axis (the other two coordinates held to first order); the face turns with the
pose. Holding the face's orientation as well needs about three times the joint motion at
the demonstration's pose (its 6 × 7 Jacobian is close to singular) and pushes joint 6 past
its soft limit, so the controller rejects most adapted strikes; weighting the joints by
their room to the limits moved the motion into other joints near theirs (both measured,
docs/training.md). The DMP weights and t_hit stay. Δt changes t_hit alone (the swing is
stretched in time, its end pose and velocity unchanged). Why: the gain REPS must learn is
then 3 × 6 = 18 numbers instead of dim θ × 6 (hundreds); a batch of 30 rollouts can
estimate the former.

The physics prior W0 = ∂a/∂φ (`flight_prior`): for each feature φ_j the serve state at
the first estimate, mean ± h · scale_j, is flown with the simulator's C flight
(learner.wam.strike.flight) to the nominal strike's hitting plane x = x_hit (the x of the
racket centre at the nominal q_hit); the central differences of where (y, z) and when
(time after the estimate) it crosses give column j. The estimate's time is the nominal one
(launch + the vision model's frames), so a later crossing asks for the same delay of t_hit.
It is where the learning starts, not a constraint: the learner corrects W from the returns.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from learner.wam.strike.context_map import CONTEXT_DIM, ContextNorm
from learner.wam.strike.kinematics import Robot
from learner.wam.strike.strike import ThetaMap

__all__ = ["COORDS", "SPACES", "Adaptation", "adaptation_space", "flight_prior"]

COORDS = ("y", "z", "t")          # Δy (m), Δz (m), Δt_hit (s)
SPACES = ("full", "hit")          # the full gain (dim θ × 6) or this adaptation space
DLS_DAMPING = 1e-2                # of the racket Jacobian's inverse: keeps Δq bounded near singular poses
PRIOR_STEP = 0.5                  # h: the central difference's step, in units of the feature's scale


@dataclass(frozen=True)
class Adaptation:
    """The adaptation space of a run: its coordinates, A (dim θ × k) and the prior W0 (k × 6)."""

    coords: tuple[str, ...]
    basis: np.ndarray
    prior: np.ndarray | None

    def to_dict(self) -> dict:
        return {"coords": list(self.coords), "basis": self.basis.tolist(),
                "prior": None if self.prior is None else self.prior.tolist()}

    @classmethod
    def from_dict(cls, d: dict) -> Adaptation:
        prior = d.get("prior")
        return cls(tuple(d["coords"]), np.asarray(d["basis"], float),
                   None if prior is None else np.asarray(prior, float))

    def initial_weights(self) -> np.ndarray:
        """The full gain A W0 the learning starts from (zero without a prior), dim θ × 6."""
        if self.prior is None:
            return np.zeros((self.basis.shape[0], CONTEXT_DIM))
        return self.basis @ self.prior


def adaptation_space(tmap: ThetaMap, robot: Robot, q_hit: np.ndarray | None = None) -> np.ndarray:
    """A = ∂θ/∂(Δy, Δz, Δt) at the hitting pose q_hit (default the demonstration's)."""
    q = np.asarray(tmap.demo.q_hit if q_hit is None else q_hit, float)
    jac = robot.racket_jacobian(q)[:3]                                # the string-bed centre's position rows
    sl = tmap.slices
    basis = np.zeros((tmap.dim, len(COORDS)))
    for k, axis in enumerate((1, 2)):                                 # y, z of the court frame
        e = np.zeros(3)
        e[axis] = 1.0
        basis[sl["dq_hit"], k] = jac.T @ np.linalg.solve(jac @ jac.T + DLS_DAMPING**2 * np.eye(3), e)
    basis[sl["dt_hit"].start, 2] = 1.0
    return basis


def _crossing(state: np.ndarray, x_plane: float, shuttle: dict, horizon: float = 2.0) -> np.ndarray:
    """(y, z, time after `state`) where a flight from `state` first crosses x = x_plane."""
    from learner.wam.strike.flight import fly, flight_until

    t, P, V = fly(state[:3], state[3:], horizon, float(shuttle["aero_length"]), float(shuttle["gravity"]), dt=2.5e-4)
    tc, pc, _ = flight_until(t, P, V, 0, x_plane)
    if not np.isfinite(tc):
        raise ValueError(f"the serve from the estimate {state.tolist()} never reaches the hitting plane x = {x_plane:g}")
    return np.array([pc[1], pc[2], tc])


def flight_prior(tmap: ThetaMap, robot: Robot, norm: ContextNorm, shuttle: dict) -> np.ndarray:
    """W0 = ∂a/∂φ (3 × 6) from the flight model (see the module docstring)."""
    c_hit, _ = robot.racket_pose(tmap.demo.q_hit)
    x_plane = float(c_hit[0])
    w0 = np.zeros((len(COORDS), CONTEXT_DIM))
    for j in range(CONTEXT_DIM):
        step = np.zeros(CONTEXT_DIM)
        step[j] = PRIOR_STEP
        up = _crossing(norm.state(step), x_plane, shuttle)
        down = _crossing(norm.state(-step), x_plane, shuttle)
        w0[:, j] = (up - down) / (2.0 * PRIOR_STEP)
    return w0
