"""The WAM task's configuration on the learner side: the task file's tables and the
robot and racket it runs on, read with tomllib from the packaged config/ files."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from learner import dmp as dmpmod
from learner.files import read_toml
from wampaths import config_file
from learner.wam.strike.kinematics import Robot

__all__ = ["TASK_FILES", "TaskConfig", "load_task"]

# --task names -> task config (packaged default config, relative to config/).
TASK_FILES = {"wam-badminton": "tasks/wam_badminton.toml"}


@dataclass
class TaskConfig:
    """The task file's tables plus the robot it runs on."""

    path: Path
    raw: dict
    robot: Robot
    dmp: dmpmod.DMPConstants
    robot_path: Path
    tool_path: Path

    @property
    def serve(self) -> dict:
        return self.raw["serve"]

    @property
    def court(self) -> dict:
        return self.raw["court"]

    @property
    def shuttle(self) -> dict:
        return self.raw["shuttle"]

    def table(self, name: str) -> dict:
        return self.raw.get(name, {})

    @property
    def control_dt(self) -> float:
        return 1.0 / float(self.table("train").get("rate_hz", 500.0))


def load_task(path: str | Path, robot_path: str | Path | None = None, tool_path: str | Path | None = None) -> TaskConfig:
    """Read a task file; robot and tool files default to the packaged config/wam7.toml and
    config/racket.toml."""
    path = Path(path)
    raw = read_toml(path, "task config")[0]  # bounded, regular files only (learner.files)
    robot_path = Path(robot_path) if robot_path else config_file("wam7.toml")
    tool_path = Path(tool_path) if tool_path else config_file("racket.toml")
    robot = Robot.from_files(robot_path, tool_path)
    return TaskConfig(path, raw, robot, dmpmod.DMPConstants.from_table(raw["dmp"]), robot_path, tool_path)
