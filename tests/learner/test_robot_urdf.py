"""The URDF generated from config/wam7.toml and config/racket.toml (learner/robot_urdf.py):
Pinocchio, an independent rigid-body library, reads it and computes the same gravity and
inverse dynamics as rt_ctrl's KDL chain (build/tools/kdl_dyn_eval) to 1e-9 N·m at random
states; urdfdom's check_urdf parses it; its limits, damping, friction and flange pose are
the config's."""

from __future__ import annotations

import shutil
import subprocess
import sys
import tomllib
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from learner.robot_urdf import JOINT_NAMES, main, urdf_text, write_urdf
from learner.wam.strike.kinematics import Robot

ROOT = Path(__file__).resolve().parents[2]
ROBOT = ROOT / "config" / "wam7.toml"
TOOL = ROOT / "config" / "racket.toml"
KDL_EVAL = ROOT / "build" / "tools" / "kdl_dyn_eval"
CFG = tomllib.loads(ROBOT.read_text())


def _pin_model(urdf: Path) -> pin.Model:
    model = pin.buildModelFromUrdf(str(urdf))
    model.gravity.linear = np.asarray(CFG["robot"]["gravity"], float)  # URDF has no gravity: the config's
    return model


def _states(n: int, seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    lim = CFG["limits"]
    q = rng.uniform(lim["position_min"], lim["position_max"], (n, 7))
    qd = rng.uniform(-1, 1, (n, 7)) * np.asarray(lim["velocity_max"])
    qdd = rng.uniform(-20, 20, (n, 7))
    return np.hstack([q, qd, qdd])


def _kdl(tool: str, X: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    if not KDL_EVAL.is_file():
        pytest.fail(f"{KDL_EVAL} missing: build it with `make build`")
    text = "\n".join(" ".join(repr(float(v)) for v in x) for x in X) + "\n"
    r = subprocess.run([str(KDL_EVAL), str(ROBOT), tool], input=text, capture_output=True, text=True, timeout=60)
    assert r.returncode == 0, r.stderr
    out = np.array([[float(v) for v in line.split()] for line in r.stdout.splitlines()])
    assert out.shape == (len(X), 14)
    return out[:, :7], out[:, 7:]


@pytest.mark.parametrize("tool", [str(TOOL), "none"], ids=["racket", "bare-flange"])
def test_pinocchio_on_the_urdf_equals_rt_ctrls_gravity_and_inverse_dynamics(tool: str, tmp_path: Path) -> None:
    urdf = write_urdf(ROBOT, None if tool == "none" else Path(tool), tmp_path / "wam.urdf")
    model = _pin_model(urdf)
    data = model.createData()
    assert model.nq == 7 and [model.names[i] for i in range(1, 8)] == list(JOINT_NAMES)
    X = _states(200, 7)
    G_kdl, T_kdl = _kdl(tool, X)
    G = np.array([pin.computeGeneralizedGravity(model, data, x[:7]) for x in X])
    T = np.array([pin.rnea(model, data, x[:7], x[7:14], x[14:]) for x in X])
    assert np.abs(T).max() > 10 and np.abs(G).max() > 10  # the states exercise the dynamics
    np.testing.assert_allclose(G, G_kdl, rtol=0, atol=1e-9)
    np.testing.assert_allclose(T, T_kdl, rtol=0, atol=1e-9)


def test_the_racket_changes_the_dynamics(tmp_path: Path) -> None:
    # guards the test above: a URDF without the racket would not pass for the one with it
    bare = _pin_model(write_urdf(ROBOT, None, tmp_path / "bare.urdf"))
    X = _states(5, 3)
    G_kdl, _ = _kdl(str(TOOL), X)
    G_bare = np.array([pin.computeGeneralizedGravity(bare, bare.createData(), x[:7]) for x in X])
    assert np.abs(G_bare - G_kdl).max() > 0.1


def test_limits_damping_friction_and_the_flange_pose_are_the_configs(tmp_path: Path) -> None:
    model = _pin_model(write_urdf(ROBOT, TOOL, tmp_path / "wam.urdf"))
    lim, sim = CFG["limits"], CFG["sim"]
    np.testing.assert_array_equal(model.lowerPositionLimit, lim["position_min"])
    np.testing.assert_array_equal(model.upperPositionLimit, lim["position_max"])
    np.testing.assert_array_equal(model.velocityLimit, lim["velocity_max"])
    np.testing.assert_array_equal(model.effortLimit, lim["torque_max"])
    np.testing.assert_array_equal(model.damping, sim["damping"])
    np.testing.assert_array_equal(model.friction, sim["friction"])
    total = sum(model.inertias[i].mass for i in range(1, 8))
    assert total == pytest.approx(sum(CFG["links"]["mass"]) + tomllib.loads(TOOL.read_text())["tool"]["mass"], abs=1e-12)
    robot = Robot.from_files(ROBOT, TOOL)
    data = model.createData()
    flange = model.getFrameId("wam/flange")
    for q in _states(20, 11)[:, :7]:
        pin.framesForwardKinematics(model, data, q)
        np.testing.assert_allclose(data.oMf[flange].homogeneous, robot.frames(q)[7], atol=1e-12)


def test_check_urdf_parses_it(tmp_path: Path) -> None:
    exe = shutil.which("check_urdf")
    if exe is None:
        pytest.fail("check_urdf missing: Debian's liburdfdom-tools (scripts/setup_system.sh installs it)")
    urdf = write_urdf(ROBOT, TOOL, tmp_path / "wam.urdf")
    r = subprocess.run([exe, str(urdf)], capture_output=True, text=True, timeout=30)
    assert r.returncode == 0, r.stdout + r.stderr
    assert "Successfully Parsed XML" in r.stdout and "root Link: world" in r.stdout
    assert r.stdout.count("child(1):") == 10  # base, 7 links, flange, racket


def test_make_urdf_is_the_generators_output() -> None:
    built = ROOT / "build" / "urdf" / "wam7_racket.urdf"
    if not built.is_file():
        pytest.fail(f"{built} missing: `make build` (or `make urdf`) writes it")
    assert built.read_text() == urdf_text(ROBOT, TOOL)


def test_a_bad_config_is_one_line_naming_the_key(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    bad = tmp_path / "robot.toml"
    bad.write_text(ROBOT.read_text().replace("velocity_max = [2.0, 3.0, 3.0, 4.5, 15.0, 15.0, 25.0]",
                                             "velocity_max = [2.0, 3.0]"))
    assert main(["--robot", str(bad), "--tool", "none", "--out", str(tmp_path / "x.urdf")]) == 2
    err = capsys.readouterr().err.strip()
    assert err == f"robot_urdf: {bad}: [limits] velocity_max must be 7 finite numbers"
    assert not (tmp_path / "x.urdf").exists()
    r = subprocess.run([sys.executable, "-m", "learner.robot_urdf", "--robot", str(tmp_path / "nope.toml"),
                        "--out", str(tmp_path / "y.urdf")], capture_output=True, text=True, cwd=ROOT)
    assert r.returncode == 2 and r.stderr.count("\n") == 1 and "nope.toml" in r.stderr


def test_the_tool_is_rt_ctrls_own_gravity() -> None:
    # kdl_dyn_eval links rt_ctrl's kdl_dyn; rt_ctrl --gravity prints the same torques (to its 6 decimals)
    rt_ctrl = ROOT / "build" / "rt_ctrl"
    X = _states(3, 5)
    G_kdl, _ = _kdl(str(TOOL), X)
    for x, g in zip(X, G_kdl):
        r = subprocess.run([str(rt_ctrl), "--robot", str(ROBOT), "--tool", str(TOOL), "--gravity",
                            ",".join(repr(float(v)) for v in x[:7])], capture_output=True, text=True, timeout=30)
        assert r.returncode == 0, r.stderr
        np.testing.assert_allclose([float(v) for v in r.stdout.split()], g, rtol=0, atol=5.1e-7)
