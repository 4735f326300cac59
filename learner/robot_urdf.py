"""The WAM and its racket as URDF, generated from config/wam7.toml and config/racket.toml
(the one source of every number; `make urdf` writes build/urdf/wam7_racket.urdf).

    python3 learner/robot_urdf.py --robot config/wam7.toml --tool config/racket.toml --out wam.urdf
    python3 learner/robot_urdf.py --tool none --out wam_bare.urdf          # the bare flange

The tree (docs/robot.md "URDF"): world -> wam/base_link (base_position, base_yaw) -> the
seven revolute joints, named as the community's WAM descriptions name them
(wam/base_yaw_joint … wam/palm_yaw_joint) -> wam/wrist_palm_link -> wam/flange (DH frame 7)
-> racket (the tool's mass, COM and inertia in the flange frame).

Standard (distal) DH, T_i = Rz(q_i + θ_i) Tz(d_i) Tx(a_i) Rx(α_i), has its joint rotation
in the middle of a link transform; URDF rotates a joint last. So link i's URDF frame is DH
frame i without its trailing Tx(a_i) Rx(α_i): joint i+1's origin in link i is
Tx(a_i) Rx(α_i) Rz(θ_{i+1}) Tz(d_{i+1}), and link i's inertial origin is Tx(a_i) Rx(α_i)
applied to its COM, with the rotation Rx(α_i), so the inertia tensor stays in DH frame i's
axes as the config gives it. Joint limits: the mechanical stops, velocity_max and
torque_max; <dynamics>: the [sim] viscous damping and Coulomb friction. Gravity is not part
of URDF: [robot] gravity, in the world frame. The shapes are plain cylinders (no meshes).

Standard library only (no numpy), so the build runs it with the system's python3 before any
venv exists: `python3 learner/robot_urdf.py …`.
"""

from __future__ import annotations

import argparse
import math
import sys
import tomllib
from pathlib import Path
from xml.sax.saxutils import quoteattr

Mat = list[list[float]]
Vec = list[float]

__all__ = ["JOINT_NAMES", "LINK_NAMES", "urdf_text", "write_urdf", "main"]

DOF = 7
# The names of the community's WAM descriptions (ROS barrett_model / wam_description), so
# joint states and controllers written for a real WAM map one to one.
JOINT_NAMES = ("wam/base_yaw_joint", "wam/shoulder_pitch_joint", "wam/shoulder_yaw_joint", "wam/elbow_pitch_joint",
               "wam/wrist_yaw_joint", "wam/wrist_pitch_joint", "wam/palm_yaw_joint")
LINK_NAMES = ("wam/base_link", "wam/shoulder_yaw_link", "wam/shoulder_pitch_link", "wam/upper_arm_link",
              "wam/forearm_link", "wam/wrist_yaw_link", "wam/wrist_pitch_link", "wam/wrist_palm_link")


def _eye() -> Mat:
    return [[1.0 if i == j else 0.0 for j in range(4)] for i in range(4)]


def _mul(A: Mat, B: Mat) -> Mat:
    return [[sum(A[i][k] * B[k][j] for k in range(4)) for j in range(4)] for i in range(4)]


def _rx(a: float) -> Mat:
    c, s = math.cos(a), math.sin(a)
    return [[1.0, 0.0, 0.0, 0.0], [0.0, c, -s, 0.0], [0.0, s, c, 0.0], [0.0, 0.0, 0.0, 1.0]]


def _rz(a: float) -> Mat:
    c, s = math.cos(a), math.sin(a)
    return [[c, -s, 0.0, 0.0], [s, c, 0.0, 0.0], [0.0, 0.0, 1.0, 0.0], [0.0, 0.0, 0.0, 1.0]]


def _tr(x: float, y: float, z: float) -> Mat:
    T = _eye()
    T[0][3], T[1][3], T[2][3] = float(x), float(y), float(z)
    return T


def _pos(T: Mat) -> Vec:
    return [T[0][3], T[1][3], T[2][3]]


def _sub(u: Vec, v: Vec) -> Vec:
    return [a - b for a, b in zip(u, v)]


def _add(u: Vec, v: Vec) -> Vec:
    return [a + b for a, b in zip(u, v)]


def _scale(u: Vec, k: float) -> Vec:
    return [a * k for a in u]


def _norm(u: Vec) -> float:
    return math.sqrt(sum(a * a for a in u))


def _cross(u: Vec, v: Vec) -> Vec:
    return [u[1] * v[2] - u[2] * v[1], u[2] * v[0] - u[0] * v[2], u[0] * v[1] - u[1] * v[0]]


def _rpy(T: Mat) -> tuple[float, float, float]:
    """URDF's fixed-axis roll, pitch, yaw of T's rotation R = Rz(yaw) Ry(pitch) Rx(roll)."""
    c = math.hypot(T[0][0], T[1][0])
    pitch = math.atan2(-T[2][0], c)
    if c < 1e-12:  # gimbal lock: yaw taken as 0
        return math.atan2(-T[1][2], T[1][1]), pitch, 0.0
    return math.atan2(T[2][1], T[2][2]), pitch, math.atan2(T[1][0], T[0][0])


def _num(v: float) -> str:
    v = float(v)
    return "0" if v == 0 else repr(v)  # repr: the shortest text that reads back to the same double


def _vec(v: Vec | tuple[float, ...]) -> str:
    return " ".join(_num(x) for x in v)


def _origin(T: Mat) -> str:
    return f'<origin xyz="{_vec(_pos(T))}" rpy="{_vec(_rpy(T))}"/>'


def _inertial(mass: float, T_com: Mat, inertia: list[float]) -> str:
    xx, yy, zz, xy, xz, yz = (float(x) for x in inertia)
    return (f"    <inertial>\n      {_origin(T_com)}\n      <mass value=\"{_num(mass)}\"/>\n"
            f"      <inertia ixx=\"{_num(xx)}\" ixy=\"{_num(xy)}\" ixz=\"{_num(xz)}\" iyy=\"{_num(yy)}\" "
            f"iyz=\"{_num(yz)}\" izz=\"{_num(zz)}\"/>\n    </inertial>\n")


def _cylinder(p0: Vec, p1: Vec, radius: float, material: str) -> str:
    """A cylinder from p0 to p1 (link frame); empty for a zero-length segment."""
    v = _sub(p1, p0)
    n = _norm(v)
    if n < 1e-6:
        return ""
    z = _scale(v, 1 / n)
    x = _cross([0.0, 1.0, 0.0] if abs(z[1]) < 0.9 else [1.0, 0.0, 0.0], z)
    x = _scale(x, 1 / _norm(x))
    y = _cross(z, x)
    mid = _scale(_add(p0, p1), 0.5)
    T = [[x[0], y[0], z[0], mid[0]], [x[1], y[1], z[1], mid[1]], [x[2], y[2], z[2], mid[2]], [0.0, 0.0, 0.0, 1.0]]
    return (f"    <visual>\n      {_origin(T)}\n      <geometry><cylinder radius=\"{_num(radius)}\" "
            f"length=\"{_num(n)}\"/></geometry>\n      <material name={quoteattr(material)}/>\n    </visual>\n")


def _read(path: Path | None) -> dict | None:
    if path is None:
        return None
    try:
        return tomllib.loads(Path(path).read_text())
    except (OSError, tomllib.TOMLDecodeError) as exc:
        raise ValueError(f"{path}: {exc}") from None


def _number(x: object) -> float:
    if isinstance(x, bool) or not isinstance(x, (int, float)) or not math.isfinite(x):
        raise TypeError(x)
    return float(x)


def _array(cfg: dict, table: str, key: str, n: int, path: Path, width: int = 0) -> list:
    """[table] key as n finite numbers (width > 0: n rows of width numbers)."""
    what = f"{n} finite numbers" if not width else f"{n} rows of {width} finite numbers"
    try:
        v = cfg[table][key]
    except (KeyError, TypeError):
        raise ValueError(f"{path}: [{table}] {key} is missing") from None
    try:
        if not isinstance(v, list) or len(v) != n:
            raise TypeError(v)
        if not width:
            return [_number(x) for x in v]
        if any(not isinstance(row, list) or len(row) != width for row in v):
            raise TypeError(v)
        return [[_number(x) for x in row] for row in v]
    except TypeError:
        raise ValueError(f"{path}: [{table}] {key} must be {what}") from None


def urdf_text(robot_path: Path, tool_path: Path | None) -> str:
    """The URDF of the robot file (and the tool file; None: the bare flange). Raises
    ValueError naming the file, table and key of a missing or bad entry."""
    robot_path = Path(robot_path)
    r = _read(robot_path)
    assert r is not None
    alpha, a, d, theta = (_array(r, "dh", k, DOF, robot_path) for k in ("alpha", "a", "d", "theta"))
    mass = _array(r, "links", "mass", DOF, robot_path)
    com = _array(r, "links", "com", DOF, robot_path, 3)
    inertia = _array(r, "links", "inertia", DOF, robot_path, 6)
    lo, hi = _array(r, "limits", "position_min", DOF, robot_path), _array(r, "limits", "position_max", DOF, robot_path)
    soft_lo = _array(r, "limits", "soft_position_min", DOF, robot_path)
    soft_hi = _array(r, "limits", "soft_position_max", DOF, robot_path)
    vmax, tmax = _array(r, "limits", "velocity_max", DOF, robot_path), _array(r, "limits", "torque_max", DOF, robot_path)
    damping, friction = _array(r, "sim", "damping", DOF, robot_path), _array(r, "sim", "friction", DOF, robot_path)
    base = _array(r, "robot", "base_position", 3, robot_path)
    try:
        yaw = _number(r["robot"]["base_yaw"])
        name = str(r["robot"].get("name", "wam"))
    except (KeyError, TypeError):
        raise ValueError(f"{robot_path}: [robot] base_yaw must be a finite number") from None
    gravity = _array(r, "robot", "gravity", 3, robot_path)

    tool = _read(tool_path)
    out = ['<?xml version="1.0"?>',
           f"<!-- Generated by learner/robot_urdf.py from {robot_path.name}"
           + (f" and {Path(tool_path).name}" if tool_path is not None else "") + "; do not edit.",
           f"     Gravity (not part of URDF): {_vec(gravity)} m/s^2 in the world frame.",
           "     Soft limits rt_ctrl enforces every cycle (rad): "
           + ", ".join(f"{JOINT_NAMES[i]} [{_num(soft_lo[i])}, {_num(soft_hi[i])}]" for i in range(DOF)) + ". -->",
           f"<robot name={quoteattr(name + ('_' + str(tool['tool'].get('name', 'tool')) if tool else ''))}>",
           '  <material name="wam_grey"><color rgba="0.75 0.75 0.78 1"/></material>',
           '  <material name="racket_frame"><color rgba="0.1 0.2 0.6 1"/></material>',
           '  <material name="racket_strings"><color rgba="0.9 0.9 0.85 0.6"/></material>',
           '  <link name="world"/>',
           '  <joint name="wam/world_joint" type="fixed">',
           f"    <parent link=\"world\"/>\n    <child link=\"{LINK_NAMES[0]}\"/>",
           f"    {_origin(_mul(_tr(*base), _rz(yaw)))}",
           "  </joint>"]
    # link 0 (the base, DH frame 0): no inertia of its own (it does not move)
    nxt = [_mul(_tr(0, 0, d[0]), _rz(theta[0]))]  # joint 1's origin in the base frame
    out.append(f'  <link name="{LINK_NAMES[0]}">\n' + _cylinder([0.0, 0.0, -0.35], [0.0, 0.0, 0.0], 0.08, "wam_grey")
               + "  </link>")
    for i in range(DOF):
        tail = _mul(_tr(a[i], 0, 0), _rx(alpha[i]))  # link i's URDF frame -> DH frame i
        T_com = _mul(tail, _tr(*com[i]))
        T_next = _mul(tail, _mul(_tr(0, 0, d[i + 1]), _rz(theta[i + 1])) if i + 1 < DOF else _eye())
        out.append(f"  <joint name=\"{JOINT_NAMES[i]}\" type=\"revolute\">\n"
                   f"    <parent link=\"{LINK_NAMES[i]}\"/>\n    <child link=\"{LINK_NAMES[i + 1]}\"/>\n"
                   f"    {_origin(nxt[-1])}\n    <axis xyz=\"0 0 1\"/>\n"
                   f"    <limit lower=\"{_num(lo[i])}\" upper=\"{_num(hi[i])}\" effort=\"{_num(tmax[i])}\" "
                   f"velocity=\"{_num(vmax[i])}\"/>\n"
                   f"    <dynamics damping=\"{_num(damping[i])}\" friction=\"{_num(friction[i])}\"/>\n  </joint>")
        # the link drawn as the segment to the next joint's origin (via DH frame i's origin)
        corner = _pos(tail)
        vis = _cylinder([0.0, 0.0, 0.0], corner, 0.05, "wam_grey") + _cylinder(corner, _pos(T_next), 0.045, "wam_grey")
        out.append(f"  <link name=\"{LINK_NAMES[i + 1]}\">\n" + _inertial(mass[i], T_com, inertia[i]) + vis + "  </link>")
        nxt.append(T_next)
    out += ['  <joint name="wam/flange_joint" type="fixed">',
            f"    <parent link=\"{LINK_NAMES[-1]}\"/>\n    <child link=\"wam/flange\"/>",
            f"    {_origin(nxt[-1])}", "  </joint>", '  <link name="wam/flange"/>']
    if tool is not None:
        out += _racket(tool, Path(tool_path))  # type: ignore[arg-type]
    out.append("</robot>")
    return "\n".join(out) + "\n"


def _racket(cfg: dict, path: Path) -> list[str]:
    """The tool as a rigid link on the flange: its inertial data, a shaft and a string bed."""
    if "tool" not in cfg:
        raise ValueError(f"{path}: [tool] is missing")
    try:
        mass = _number(cfg["tool"].get("mass"))
        if not mass > 0:
            raise TypeError(mass)
    except TypeError:
        raise ValueError(f"{path}: [tool] mass must be a number > 0") from None
    com = _array(cfg, "tool", "com", 3, path)
    inertia = _array(cfg, "tool", "inertia", 6, path)
    head = _array(cfg, "tool", "head_center", 3, path)
    normal = _array(cfg, "tool", "head_normal", 3, path)
    try:
        radius = _number(cfg["tool"].get("head_radius"))
    except TypeError:
        raise ValueError(f"{path}: [tool] head_radius must be a finite number") from None
    if _norm(normal) == 0:
        raise ValueError(f"{path}: [tool] head_normal must not be zero")
    normal = _scale(normal, 1 / _norm(normal))
    grip_end = _sub(head, _scale(head, radius / max(_norm(head), 1e-9)))
    vis = (_cylinder([0.0, 0.0, 0.0], grip_end, 0.012, "racket_frame")
           + _cylinder(_sub(head, _scale(normal, 0.002)), _add(head, _scale(normal, 0.002)), radius, "racket_strings"))
    return ['  <joint name="racket_joint" type="fixed">',
            '    <parent link="wam/flange"/>\n    <child link="racket"/>',
            '    <origin xyz="0 0 0" rpy="0 0 0"/>', "  </joint>",
            '  <link name="racket">\n' + _inertial(mass, _tr(*com), inertia) + vis + "  </link>"]


def write_urdf(robot_path: Path, tool_path: Path | None, out: Path) -> Path:
    text = urdf_text(robot_path, tool_path)
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = out.with_suffix(out.suffix + ".tmp")
    tmp.write_text(text)
    tmp.replace(out)
    return out


def _default_config(name: str) -> Path:
    try:
        from wampaths import config_file
    except ImportError:  # run as a script from the checkout (the build): its config/
        return Path(__file__).resolve().parents[1] / "config" / name
    return config_file(name)


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="robot_urdf", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--robot", help="robot config (default: config/wam7.toml)")
    p.add_argument("--tool", help="tool config, or none for the bare flange (default: config/racket.toml)")
    p.add_argument("--out", required=True, help="URDF file to write")
    args = p.parse_args(argv)
    robot = Path(args.robot) if args.robot else _default_config("wam7.toml")
    tool = None if args.tool == "none" else Path(args.tool) if args.tool else _default_config("racket.toml")
    try:
        path = write_urdf(robot, tool, Path(args.out))
    except (ValueError, OSError) as exc:
        print(f"robot_urdf: {exc}", file=sys.stderr)
        return 2
    print(path)
    return 0


if __name__ == "__main__":
    sys.exit(main())
