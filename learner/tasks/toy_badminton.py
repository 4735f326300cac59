"""2-D toy badminton (seed paper section III, eq. 6): hit a shuttle to land at x_des.

The shuttle leaves the hitting point (x0, y0), y0 > 0, with velocity v0 = (v_x0, v_y0)
and flies a drag-free parabola to the floor y = 0:

    t1 = (v_y0 + sqrt(v_y0² + 2 g y0)) / g,    x1 = x0 + v_x0 t1.

The control is the commanded velocity u = θ (the policy is Gaussian over u); the realised
v0 is u plus system noise whose size is proportional to the speed |u| (a faster swing is
less precise). The cost is |x_des − x1| and the reward R = −|x_des − x1|.

Noise kinds ([noise] kind), with ξ ~ N(0, I₄), φ the direction of u and u⊥ = u rotated +90°:

* "lognormal" (default): v0 = |u| e^{σ_s ξ₁} (cos(φ + σ_φ ξ₂), sin(φ + σ_φ ξ₂)) + σ_a (ξ₃, ξ₄).
  A relative speed error and an angle error. Its covariance to first order is the
  Gaussian one below, but the speed factor is log-normal, so the landing distribution is
  right-skewed (mode < median < mean); docs/experiments.md explains why that skew is
  what lets risk-seeking policies overshoot.
* "gaussian": v0 = u + σ_s ξ₁ u + σ_φ ξ₂ u⊥ + σ_a (ξ₃, ξ₄), i.e. v0 ~ N(u, Σ_v0(u)) with
  Σ_v0(u) = σ_s² uuᵀ + σ_φ² u⊥u⊥ᵀ + σ_a² I, the seed's Gaussian model with speed-
  proportional covariance.

With [noise] truncate = c > 0 every ξ_k is a standard normal truncated to [−c, c] (a swing
is never arbitrarily wrong). Bounded noise keeps E[exp(γ·cost)] finite for every γ > 0;
with an untruncated log-normal speed factor it is infinite and the risk-averse estimates
are ruled by single extreme rollouts.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np
from scipy.special import ndtr, ndtri

__all__ = ["ToyBadmintonTask", "NOISE_KINDS"]

NOISE_KINDS = ("lognormal", "gaussian")


def _number(table: Mapping, section: str, key: str, *, default: float | None = None,
            positive: bool = False, nonnegative: bool = False) -> float:
    if key not in table:
        if default is None:
            raise ValueError(f"[{section}] {key} is missing")
        return float(default)
    value = table[key]
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise ValueError(f"[{section}] {key} must be a number, got {value!r}")
    v = float(value)
    if not np.isfinite(v):
        raise ValueError(f"[{section}] {key} must be finite, got {v}")
    if positive and v <= 0.0:
        raise ValueError(f"[{section}] {key} must be > 0, got {v:g}")
    if nonnegative and v < 0.0:
        raise ValueError(f"[{section}] {key} must be ≥ 0, got {v:g}")
    return v


@dataclass(frozen=True)
class ToyBadmintonTask:
    """Parabolic flight from (x0, y0) with speed-proportional launch noise; R = −|x_des − x1|."""

    gravity: float
    x0: float
    y0: float
    x_des: float
    noise_kind: str
    speed_noise: float   # σ_s, relative (1-sigma fraction of the speed)
    angle_noise: float   # σ_φ, rad
    abs_noise: float     # σ_a, m/s, isotropic additive
    truncate: float = 0.0  # |ξ| ≤ truncate (0: plain normals)

    name = "toy-badminton"
    dim = 2

    @classmethod
    def from_config(cls, config: Mapping) -> ToyBadmintonTask:
        """Build from the `[world]` and `[noise]` tables."""
        world = config.get("world")
        noise = config.get("noise", {})
        if not isinstance(world, Mapping):
            raise ValueError("toy-badminton config needs a [world] table")
        if not isinstance(noise, Mapping):
            raise ValueError("[noise] must be a table")
        kind = noise.get("kind", "lognormal")
        if kind not in NOISE_KINDS:
            raise ValueError(f"[noise] kind must be one of {NOISE_KINDS}, got {kind!r}")
        return cls(
            gravity=_number(world, "world", "gravity", default=9.81, positive=True),
            x0=_number(world, "world", "hit_x", default=0.0),
            y0=_number(world, "world", "hit_height", positive=True),
            x_des=_number(world, "world", "x_des"),
            noise_kind=kind,
            speed_noise=_number(noise, "noise", "speed", default=0.0, nonnegative=True),
            angle_noise=_number(noise, "noise", "angle", default=0.0, nonnegative=True),
            abs_noise=_number(noise, "noise", "absolute", default=0.0, nonnegative=True),
            truncate=_number(noise, "noise", "truncate", default=0.0, nonnegative=True),
        )

    def _check_u(self, u: np.ndarray, name: str) -> np.ndarray:
        a = np.atleast_2d(np.asarray(u, dtype=float))
        if a.ndim != 2 or a.shape[1] != 2:
            raise ValueError(f"{name} must have shape (n, 2) = (v_x0, v_y0), got {np.shape(u)}")
        return a

    def landing_x(self, v0: np.ndarray) -> np.ndarray:
        """Closed-form landing x1 = x0 + v_x0 (v_y0 + sqrt(v_y0² + 2 g y0)) / g, shape (n,)."""
        v = self._check_u(v0, "v0")
        vy = v[:, 1]
        t1 = (vy + np.sqrt(vy * vy + 2.0 * self.gravity * self.y0)) / self.gravity
        return self.x0 + v[:, 0] * t1

    def _normals(self, n: int, rng: np.random.Generator) -> np.ndarray:
        """(n, 4) standard normals, truncated to [−c, c] by inverse-CDF sampling if c > 0."""
        if self.truncate == 0.0:
            return rng.standard_normal((n, 4))
        lo = float(ndtr(-self.truncate))
        return ndtri(rng.uniform(lo, 1.0 - lo, size=(n, 4)))

    def velocities(self, u: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        """Realised launch velocities v0 for commanded u (n, 2); four normals per row."""
        c = self._check_u(u, "u")
        return self.velocities_with_noise(c, self._normals(c.shape[0], rng))

    def draw_noise(self, n: int, rng: np.random.Generator) -> np.ndarray:
        """n system-noise draws ξ (n, 4): the (truncated) normals of one launch each."""
        return self._normals(int(n), rng)

    def velocities_with_noise(self, u: np.ndarray, xi: np.ndarray) -> np.ndarray:
        """Launch velocities for commanded u (n, 2) and given noise ξ (n, 4) (see module doc)."""
        c = self._check_u(u, "u")
        xi = np.asarray(xi, dtype=float)
        if xi.shape != (c.shape[0], 4):
            raise ValueError(f"noise must have shape ({c.shape[0]}, 4), got {xi.shape}")
        if self.noise_kind == "lognormal":
            speed = np.hypot(c[:, 0], c[:, 1]) * np.exp(self.speed_noise * xi[:, 0])
            angle = np.arctan2(c[:, 1], c[:, 0]) + self.angle_noise * xi[:, 1]
            v = speed[:, None] * np.column_stack([np.cos(angle), np.sin(angle)])
        else:
            perp = np.column_stack([-c[:, 1], c[:, 0]])
            v = c * (1.0 + self.speed_noise * xi[:, :1]) + self.angle_noise * xi[:, 1:2] * perp
        return v + self.abs_noise * xi[:, 2:]

    def cost(self, landing: np.ndarray) -> np.ndarray:
        """Seed eq. 6 cost |x_des − x1|."""
        return np.abs(self.x_des - np.asarray(landing, dtype=float))

    def returns(self, thetas: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        """R_i = −|x_des − x1(v0_i)| with v0_i the noisy launch of u_i = θ_i."""
        return -self.cost(self.landing_x(self.velocities(thetas, rng)))

    def returns_with_noise(self, thetas: np.ndarray, noise: np.ndarray) -> np.ndarray:
        """`returns` for given noise draws ξ (n, 4) (common random numbers)."""
        return -self.cost(self.landing_x(self.velocities_with_noise(thetas, noise)))

    def noise_quadrature(self, nodes: int = 40) -> tuple[np.ndarray, np.ndarray]:
        """Product Gauss-Legendre rule over the two noise normals that matter: (ξ (Q, 4), w (Q,)).

        Needs truncated noise (truncate > 0: a finite interval) and no absolute noise (the
        speed and angle errors are then the only two). The weights integrate the truncated
        standard normal density, normalised to sum 1.
        """
        if self.truncate <= 0.0:
            raise ValueError("exact system risk needs [noise] truncate > 0 (bounded noise)")
        if self.abs_noise != 0.0:
            raise ValueError("exact system risk needs [noise] absolute = 0 (two noise dimensions)")
        x, w = np.polynomial.legendre.leggauss(int(nodes))
        x = x * self.truncate
        w = w * np.exp(-0.5 * x * x)
        w = w / w.sum()
        a, b = np.meshgrid(x, x, indexing="ij")
        xi = np.zeros((a.size, 4))
        xi[:, 0], xi[:, 1] = a.ravel(), b.ravel()
        return xi, np.outer(w, w).ravel()

    def system_risk(self, u: np.ndarray, gamma: float, nodes: int = 40) -> np.ndarray:
        """Exact ρ(u) = −(1/γ) log E_ξ[exp(−γR(u, ξ))] per commanded u (M, 2), by quadrature.

        The cost is continuous with a kink where x1 = x_des, so the product rule converges
        like h²; 40 nodes per dimension agree with 80 to about 1e-4 m on this task.
        """
        c = self._check_u(u, "u")
        g = float(gamma)
        xi, w = self.noise_quadrature(nodes)
        q = xi.shape[0]
        r = self.returns_with_noise(np.repeat(c, q, axis=0), np.tile(xi, (c.shape[0], 1))).reshape(c.shape[0], q)
        if g == 0.0:
            return r @ w
        y = -g * r
        top = np.max(y, axis=1, keepdims=True)
        return -(top[:, 0] + np.log(np.exp(y - top) @ w)) / g
