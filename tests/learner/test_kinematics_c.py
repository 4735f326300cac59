"""The Python forward kinematics are copies of the simulator's C model (sim/arm/arm.c
arm_fk, through libwamsim.so wamsim_robot_fk): the learner's numpy FK
(learner.wam.strike.kinematics.Robot) and the CAN mock's safety-board FK
(can_mock.safety.Kinematics.points) are pinned to it over many random joint
configurations, as test_dmp_cross_language.py pins the DMP."""

from __future__ import annotations

import numpy as np
import pytest

from can_mock.arm import RobotConfig
from can_mock.safety import FOREARM_POINT
from wampaths import config_file
from learner.wam.strike.kinematics import Robot, c_frames

ROBOT = config_file("wam7.toml")
N = 2000


def _random_q(robot: Robot, n: int, seed: int) -> np.ndarray:
    """Beyond the soft limits on both sides (the FK has no limits; the stops do)."""
    rng = np.random.default_rng(seed)
    return rng.uniform(robot.soft_min - 1.0, robot.soft_max + 1.0, (n, 7))


def test_learner_fk_is_the_c_fk() -> None:
    robot = Robot.from_files(ROBOT, config_file("racket.toml"))
    q = _random_q(robot, N, 1)
    np.testing.assert_allclose(robot.frames(q), c_frames(ROBOT, q), rtol=0, atol=1e-12)  # m, and unit rotations


def test_mock_safety_fk_is_the_c_fk() -> None:
    """The board's elbow (frame 3 origin) and forearm point (0.35 m along z4 from frame 4),
    in the arm's base frame."""
    robot = Robot.from_files(ROBOT, config_file("racket.toml"))
    kin = RobotConfig.load(ROBOT).kinematics()
    q = _random_q(robot, 500, 2)
    F = c_frames(ROBOT, q)
    base_inv = np.linalg.inv(F[0, 0])  # the base pose does not depend on q
    local = base_inv @ F
    elbow = local[:, 3, :3, 3]
    fore = local[:, 4, :3, 3] + FOREARM_POINT * local[:, 4, :3, 2]
    got = np.array([kin.points(qi.tolist()) for qi in q])
    np.testing.assert_allclose(got[:, 0], elbow, rtol=0, atol=1e-12)
    np.testing.assert_allclose(got[:, 1], fore, rtol=0, atol=1e-12)


def test_c_fk_names_bad_input(tmp_path) -> None:
    with pytest.raises(ValueError, match="not finite"):
        c_frames(ROBOT, np.array([0, 0, np.nan, 0, 0, 0, 0.0]))
    with pytest.raises(ValueError, match="7 angles"):
        c_frames(ROBOT, np.zeros(6))
    with pytest.raises(ValueError, match="nope.toml"):
        c_frames(tmp_path / "nope.toml", np.zeros(7))
