"""The serve camera of the rig: what a lab's vision system would estimate of the serve.

On the CAN backend rt_ctrl has no observer of its own; a vision system publishes
``serve_estimate_t`` on WAM_SERVE_<id> (docs/deploy.md "Serve estimate contract"). In
the rig the outcome stand-in (can_mock/outcome.py) feeds this camera the mock's own
simulated flight, and the camera makes the estimates the way rt_ctrl's sim vision model
does (rt_ctrl/observer/vision_model.c, the task's ``[vision]`` table, docs/tasks.md
"Vision model"): one frame every 1/rate_hz s on the control cycle the frame time falls
in, each the true position plus N(0, sigma^2) per axis; after ``min_frames`` frames an
estimate per frame (quadratic fit over the latest ``fit_frames`` frames, or the last two
frames' difference), due ``latency_s`` after its frame. The noise stream is the C
model's (splitmix64 from the sample's noise_seed, Box-Muller), so a seed gives the same
frames in the rig as on the sim.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Sequence

import numpy as np

SEED_SALT = 0x5EEDCA3E7A5EC0DE   # the camera's stream, as in vision_model.c
_M64 = (1 << 64) - 1
_EPS = 1e-9


@dataclass
class VisionParams:
    rate_hz: float
    latency_s: float
    position_sigma_m: float
    fit: bool
    min_frames: int
    fit_frames: int

    @classmethod
    def from_task(cls, task: dict[str, Any]) -> "VisionParams | None":
        """The task's [vision] table (all keys required when it is there), or None: no
        table, no estimates (a contextual sample then takes its fallback)."""
        v = task.get("vision")
        if v is None or float(v["rate_hz"]) <= 0.0:
            return None
        clamp = lambda n: max(2, int(n))  # noqa: E731 - vision_init's floor of two frames
        return cls(rate_hz=float(v["rate_hz"]), latency_s=float(v["latency_s"]),
                   position_sigma_m=float(v["position_sigma_m"]), fit=v["velocity"] == "fit",
                   min_frames=clamp(v["min_frames"]), fit_frames=clamp(v["fit_frames"]))


@dataclass
class Estimate:
    t_obs: float                 # s, plant time of the frame
    x: np.ndarray                # (position, velocity), m and m/s
    cov: np.ndarray              # 6 x 6 over x


@dataclass
class ServeCamera:
    params: VisionParams
    rng: int = 0
    next_frame: float = 0.0
    ended: bool = False
    frames_t: list[float] = field(default_factory=list)
    frames_p: list[np.ndarray] = field(default_factory=list)
    pending: list[Estimate] = field(default_factory=list)

    def reset(self, noise_seed: int) -> None:
        self.rng = (noise_seed ^ SEED_SALT) & _M64
        self.next_frame, self.ended = 0.0, False
        self.frames_t, self.frames_p, self.pending = [], [], []

    def _splitmix(self) -> int:
        self.rng = (self.rng + 0x9E3779B97F4A7C15) & _M64
        z = self.rng
        z = ((z ^ (z >> 30)) * 0xBF58476D1CE4E5B9) & _M64
        z = ((z ^ (z >> 27)) * 0x94D049BB133111EB) & _M64
        return z ^ (z >> 31)

    def _gauss(self) -> float:
        u1 = ((self._splitmix() >> 11) + 1.0) * 2.0 ** -53
        u2 = (self._splitmix() >> 11) * 2.0 ** -53
        return math.sqrt(-2.0 * math.log(u1)) * math.cos(2.0 * math.pi * u2)

    def _estimate(self, t: float) -> Estimate:
        p, s2 = self.params, self.params.position_sigma_m ** 2
        m = min(len(self.frames_t), p.fit_frames)
        x, cov = np.zeros(6), np.zeros((6, 6))
        if p.fit and m >= 3:
            # p(tau) = a + b tau + c tau^2 per axis, tau = t - t_obs; the estimate is (a, b).
            tau = np.array(self.frames_t[-m:]) - t
            A = np.stack([np.ones(m), tau, tau * tau], axis=1)
            inv = np.linalg.inv(A.T @ A)
            coef = inv @ A.T @ np.array(self.frames_p[-m:])
            x[:3], x[3:] = coef[0], coef[1]
            var_p, var_v, cross = s2 * inv[0, 0], s2 * inv[1, 1], s2 * inv[0, 1]
        else:
            dt = self.frames_t[-1] - self.frames_t[-2]
            x[:3] = self.frames_p[-1]
            x[3:] = (self.frames_p[-1] - self.frames_p[-2]) / dt
            var_p, var_v, cross = s2, 2.0 * s2 / (dt * dt), s2 / dt
        for i in range(3):
            cov[i, i], cov[i + 3, i + 3] = var_p, var_v
            cov[i, i + 3] = cov[i + 3, i] = cross
        return Estimate(t, x, cov)

    def step(self, t: float, flying: bool, pos: Sequence[float]) -> list[Estimate]:
        """One control cycle at plant time t: take the frame due (while the served
        shuttle flies: launched, not hit, not landed) and return the estimates due."""
        if not flying and self.frames_t:
            self.ended = True             # hit or landed: the serve is over
        if t + _EPS >= self.next_frame:
            if flying and not self.ended:
                sigma = self.params.position_sigma_m
                self.frames_t.append(t)
                self.frames_p.append(np.array([float(q) + sigma * self._gauss() for q in pos]))
                if len(self.frames_t) >= self.params.min_frames:
                    self.pending.append(self._estimate(t))
            period = 1.0 / self.params.rate_hz
            self.next_frame = (math.floor((t + _EPS) / period) + 1.0) * period
        due = [e for e in self.pending if e.t_obs + self.params.latency_s <= t + _EPS]
        self.pending = self.pending[len(due):]
        return due
