"""The config hash is defined once and computed identically by rt_ctrl (C) and the
learner (Python): known FNV-1a vectors, the framing vectors tests/c/test_strike_file.c
pins too, and `rt_ctrl --config-hash` against learner.wam.config.config_hash on the shipped
configs and on edited copies (one byte more, a non-ASCII comment, a bare flange)."""

from __future__ import annotations

import subprocess
from pathlib import Path

import pytest

from wampaths import config_file
from learner.wam.config.config_hash import _OFFSET, _fnv1a, config_hash, config_hash_files, config_hash_texts

ROOT = Path(__file__).resolve().parents[2]
RT_CTRL = ROOT / "build" / "rt_ctrl"
ROBOT, TOOL, TASK = config_file("wam7.toml"), config_file("racket.toml"), config_file("tasks/wam_badminton.toml")


def test_fnv1a_64_reference_vectors() -> None:
    # The published FNV-1a 64-bit test vectors.
    assert _fnv1a(_OFFSET, b"") == 0xCBF29CE484222325
    assert _fnv1a(_OFFSET, b"a") == 0xAF63DC4C8601EC8C
    assert _fnv1a(_OFFSET, b"foobar") == 0x85944171F73967E8


def test_framing_vectors_match_the_c_unit_test() -> None:
    assert config_hash({"robot": b"a", "tool": None, "task": b"xyz"}) == "2927d99eaa093450"
    assert config_hash({"robot": b"", "tool": b"", "task": b""}) == "e66ac08e092f06cc"
    # Framing: moving a byte from one part to the next changes the hash.
    assert config_hash({"robot": b"ab", "tool": b"", "task": b""}) != config_hash({"robot": b"a", "tool": b"b", "task": b""})


def _rt_hash(robot: Path, tool: Path | str, task: Path) -> str:
    r = subprocess.run([str(RT_CTRL), "--robot", str(robot), "--tool", str(tool), "--task", str(task), "--config-hash"],
                       capture_output=True, text=True, timeout=30)
    assert r.returncode == 0, r.stderr
    return r.stdout.strip()


@pytest.mark.skipif(not RT_CTRL.exists(), reason="needs build/rt_ctrl (make build)")
def test_c_and_python_agree(tmp_path: Path) -> None:
    assert _rt_hash(ROBOT, TOOL, TASK) == config_hash_files(ROBOT, TOOL, TASK)
    edited = tmp_path / "task.toml"
    edited.write_bytes(TASK.read_bytes() + "# kommentar: Schläger\n".encode())
    h_edit = config_hash_files(ROBOT, TOOL, edited)
    assert _rt_hash(ROBOT, TOOL, edited) == h_edit
    assert h_edit != config_hash_files(ROBOT, TOOL, TASK)
    assert _rt_hash(ROBOT, "none", TASK) == config_hash_files(ROBOT, "none", TASK) != config_hash_files(ROBOT, TOOL, TASK)
    texts = {"robot": ROBOT.read_text(), "tool": TOOL.read_text(), "task": edited.read_text()}
    assert config_hash_texts(texts) == h_edit
