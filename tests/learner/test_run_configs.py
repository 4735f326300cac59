"""write_configs: a run directory holds the configs it ran with, as files."""

from __future__ import annotations

import shutil
from pathlib import Path

from learner.resources import config_file
from learner.wam import task as T


def test_copies_task_robot_tool_byte_for_byte(tmp_path: Path) -> None:
    tc = T.load_task(config_file("tasks/wam_badminton.toml"))
    written = T.write_configs(tc, tmp_path / "run" / "config")
    assert [p.name for p in written] == ["wam_badminton.toml", "wam7.toml", "racket.toml"]
    for src, dst in zip((tc.path, tc.robot_path, tc.tool_path), written):
        assert dst.read_bytes() == Path(src).read_bytes()


def test_same_names_from_different_directories_are_both_kept(tmp_path: Path) -> None:
    a, b = tmp_path / "a", tmp_path / "b"
    a.mkdir()
    b.mkdir()
    robot = shutil.copy(config_file("wam7.toml"), a / "x.toml")
    tool = shutil.copy(config_file("racket.toml"), b / "x.toml")
    tc = T.load_task(config_file("tasks/wam_badminton.toml"), robot, tool)
    written = T.write_configs(tc, tmp_path / "out")
    assert len({p.name for p in written}) == 3
    assert written[1].read_bytes() == Path(robot).read_bytes()
    assert written[2].read_bytes() == Path(tool).read_bytes()
