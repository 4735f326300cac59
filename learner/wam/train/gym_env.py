"""The WAM badminton strike as a Gymnasium environment: one step is one strike.

    import gymnasium as gym
    import learner.wam.train.gym_env  # registers "wam_risk/WamStrike-v0"

    env = gym.make("wam_risk/WamStrike-v0", out="runs/gym", workers=1, seed=0)
    obs, info = env.reset()
    obs, reward, terminated, truncated, info = env.step(env.unwrapped.theta0)
    env.close()

The action is θ, the strike's parameter vector (learner.wam.strike.strike.ThetaMap: DMP weights,
Δq_hit, Δt_hit; `theta0` is the demonstration's, `sigma0` the task's initial exploration σ),
unbounded: rt_ctrl checks every strike, and a refused or faulted one gets −reject_penalty
of the task as its reward (learner train's rule for a batch without a valid rollout). The reward is the strike's (the task's graded return reward, docs/tasks.md).
Each episode is one step (terminated = True). There is no serve estimate yet (the serve
is drawn when the strike is played), so the observation is a constant 0 of shape (1,);
it becomes the estimate of the incoming serve once the task has one. `info` holds the
rollout's outcome (status, hit, returned, landing point, …).

The steps run on learner.wam.train.ask_tell.WamArm with a batch of one: the worker pool,
rt_ctrl's checks and the run store of `learner train` (each step one stored iteration in
`out`; the serve noise of step k is fixed by the seed and k, whatever reset(seed=...)
says). Run inside scripts/netns_run.sh (LCM).
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from learner.wam.train.ask_tell import WamArm

__all__ = ["WamStrikeEnv", "ENV_ID"]

ENV_ID = "wam_risk/WamStrike-v0"
_INFO_KEYS = ("status", "reason", "hit", "returned", "landing_x", "landing_y", "reward", "controller_id")


class WamStrikeEnv(gym.Env):
    """One strike per step on simulated (or, with attach=True, running) controllers."""

    metadata: dict[str, Any] = {"render_modes": []}

    def __init__(self, out: str, workers: int | None = 1, seed: int = 0, **arm_options: Any) -> None:
        super().__init__()
        self.arm = WamArm(out, batch=1, workers=workers, seed=seed, optimiser="gymnasium", **arm_options).start()
        self.theta0, self.sigma0 = self.arm.theta0, self.arm.sigma0
        self.action_space = spaces.Box(-np.inf, np.inf, shape=self.theta0.shape, dtype=np.float64)
        self.observation_space = spaces.Box(-np.inf, np.inf, shape=(1,), dtype=np.float64)

    def _obs(self) -> np.ndarray:
        return np.zeros(1, np.float64)

    def reset(self, *, seed: int | None = None, options: dict | None = None) -> tuple[np.ndarray, dict]:
        super().reset(seed=seed)
        return self._obs(), {}

    def step(self, action: Any) -> tuple[np.ndarray, float, bool, bool, dict]:
        theta = np.asarray(action, float).reshape(1, -1)
        reward = float(self.arm.evaluate(theta)[0])
        row = self.arm.last_rows[0]
        info = {k: row.get(k) for k in _INFO_KEYS}
        info["strike"] = self.arm.iteration - 1
        return self._obs(), reward, True, False, info

    def close(self) -> None:
        if getattr(self, "arm", None) is not None:
            self.arm.close()
        super().close()


if ENV_ID not in gym.registry:
    gym.register(id=ENV_ID, entry_point="learner.wam.train.gym_env:WamStrikeEnv", disable_env_checker=False)
