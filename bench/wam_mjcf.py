"""MJCF (MuJoCo XML) of the WAM from config/wam7.toml, for the simulator comparison
in bench/bench_mujoco.sh. Same masses, COMs, inertias, DH kinematics, joint ranges,
damping and Coulomb friction as the project's simulator; the racket's mass is merged
into link 7 as sim/arm/arm.c does.

Kinematics: body i's frame is DH frame i-1 turned by Rz(theta_i) (the joint turns it
about its z axis, q = 0 at the DH zero), and DH frame i = body frame * Tz(d) Tx(a) Rx(alpha).
The inertia of link i (about its COM, frame-i axes) is rotated into the body frame here.

Friction: the project's Coulomb friction F (an explicit stick-slip element, docs/sim.md)
becomes MuJoCo's `frictionloss` F, a friction constraint row per joint solved with the
other constraints; its viscous damping b (explicit in the project) is MuJoCo's joint
`damping` b (implicit in MuJoCo's Euler integrator).

World (--world): a floor plane, the racket face as a 1 mm thin cylinder of the face
radius at `head_center` with its axis along `head_normal`, and the shuttle as a 5 g free
sphere (radius 3 cm, contact with the racket and floor only). Its quadratic drag is
applied by the benchmark each step (MuJoCo's own fluid model is per-axis, not |v| v).

Usage: python bench/wam_mjcf.py [--robot F] [--tool F] [--task F] [--no-friction]
       [--world] [-o OUT.xml]
"""

from __future__ import annotations

import argparse
import math
import sys
import tomllib
from pathlib import Path

Mat = list[list[float]]
Vec = list[float]


def rot_z(t: float) -> Mat:
    c, s = math.cos(t), math.sin(t)
    return [[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]]


def rot_x(a: float) -> Mat:
    c, s = math.cos(a), math.sin(a)
    return [[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]]


def mat_mul(a: Mat, b: Mat) -> Mat:
    return [[sum(a[i][k] * b[k][j] for k in range(3)) for j in range(3)] for i in range(3)]


def mat_vec(a: Mat, v: Vec) -> Vec:
    return [sum(a[i][k] * v[k] for k in range(3)) for i in range(3)]


def transpose(a: Mat) -> Mat:
    return [[a[j][i] for j in range(3)] for i in range(3)]


def sym(i6: list[float]) -> Mat:
    """(xx, yy, zz, xy, xz, yz) -> 3x3."""
    xx, yy, zz, xy, xz, yz = i6
    return [[xx, xy, xz], [xy, yy, yz], [xz, yz, zz]]


def parallel_axis(m: float, d: Vec) -> Mat:
    dd = sum(x * x for x in d)
    return [[m * ((dd if i == j else 0.0) - d[i] * d[j]) for j in range(3)] for i in range(3)]


def quat_of(r: Mat) -> Vec:
    """Rotation matrix -> unit quaternion (w, x, y, z)."""
    tr = r[0][0] + r[1][1] + r[2][2]
    if tr > 0:
        s = math.sqrt(tr + 1.0) * 2
        return [0.25 * s, (r[2][1] - r[1][2]) / s, (r[0][2] - r[2][0]) / s, (r[1][0] - r[0][1]) / s]
    i = max(range(3), key=lambda k: r[k][k])
    j, k = (i + 1) % 3, (i + 2) % 3
    s = math.sqrt(1.0 + r[i][i] - r[j][j] - r[k][k]) * 2
    q = [0.0, 0.0, 0.0, 0.0]
    q[0] = (r[k][j] - r[j][k]) / s
    q[1 + i] = 0.25 * s
    q[1 + j] = (r[j][i] + r[i][j]) / s
    q[1 + k] = (r[k][i] + r[i][k]) / s
    return q


def fmt(v: list[float]) -> str:
    return " ".join(f"{x:.17g}" for x in v)


def merged_link7(link: dict, i: int, tool: dict | None) -> tuple[float, Vec, Mat]:
    """Mass, COM (frame 7) and inertia about the COM (frame-7 axes) of link 7 + tool."""
    m1, c1, i1 = link["mass"][i], list(link["com"][i]), sym(link["inertia"][i])
    if tool is None:
        return m1, c1, i1
    m2, c2, i2 = tool["mass"], list(tool["com"]), sym(tool["inertia"])
    m = m1 + m2
    c = [(m1 * a + m2 * b) / m for a, b in zip(c1, c2)]
    p1 = parallel_axis(m1, [a - b for a, b in zip(c1, c)])
    p2 = parallel_axis(m2, [a - b for a, b in zip(c2, c)])
    inertia = [[i1[r][s] + i2[r][s] + p1[r][s] + p2[r][s] for s in range(3)] for r in range(3)]
    return m, c, inertia


def mjcf(robot: dict, tool: dict | None, task: dict | None, friction: bool, world: bool) -> str:
    dh, links, lim, sim = robot["dh"], robot["links"], robot["limits"], robot["sim"]
    n = robot["robot"]["dof"]
    g = robot["robot"]["gravity"]
    yaw = robot["robot"]["base_yaw"]
    out = [
        '<mujoco model="wam7_bench">',
        '  <compiler angle="radian" inertiafromgeom="false" autolimits="true"/>',
        f'  <option timestep="0.001" integrator="Euler" gravity="{fmt(g)}"/>',
        "  <worldbody>",
    ]
    if world:
        out.append('    <geom name="floor" type="plane" size="20 20 0.1" contype="1" conaffinity="2"/>')
    base_pos = robot["robot"]["base_position"]
    out.append(f'    <body name="base" pos="{fmt(base_pos)}" quat="{fmt(quat_of(rot_z(yaw)))}">')
    indent = "      "
    # Rotation from the current body frame to the next body frame, and its offset.
    rel_r, rel_p = rot_z(dh["theta"][0]), [0.0, 0.0, 0.0]
    for i in range(n):
        out.append(f'{indent}<body name="link{i + 1}" pos="{fmt(rel_p)}" quat="{fmt(quat_of(rel_r))}">')
        # DH frame i+1 in this body's frame: Tz(d) Tx(a) Rx(alpha).
        fr = rot_x(dh["alpha"][i])
        fp = [dh["a"][i], 0.0, dh["d"][i]]
        if i == n - 1:
            m, com, inertia = merged_link7(links, i, tool)
        else:
            m, com, inertia = links["mass"][i], list(links["com"][i]), sym(links["inertia"][i])
        c_body = [a + b for a, b in zip(fp, mat_vec(fr, com))]
        ib = mat_mul(mat_mul(fr, inertia), transpose(fr))
        full = [ib[0][0], ib[1][1], ib[2][2], ib[0][1], ib[0][2], ib[1][2]]
        out.append(f'{indent}  <inertial pos="{fmt(c_body)}" mass="{m:.17g}" fullinertia="{fmt(full)}"/>')
        fl = sim["friction"][i] if friction else 0.0
        out.append(
            f'{indent}  <joint name="j{i + 1}" type="hinge" axis="0 0 1" '
            f'range="{lim["position_min"][i]:.17g} {lim["position_max"][i]:.17g}" '
            f'damping="{sim["damping"][i]:.17g}" frictionloss="{fl:.17g}"/>'
        )
        if i == n - 1 and world and tool is not None:
            hc = [a + b for a, b in zip(fp, mat_vec(fr, tool["head_center"]))]
            hn = mat_vec(fr, tool["head_normal"])
            out.append(
                f'{indent}  <geom name="racket_face" type="cylinder" size="{tool["head_radius"]:.17g} 0.001" '
                f'pos="{fmt(hc)}" zaxis="{fmt(hn)}" contype="2" conaffinity="2" mass="0"/>'
            )
        rel_p = fp
        rel_r = mat_mul(fr, rot_z(dh["theta"][i + 1])) if i + 1 < n else fr
        indent += "  "
    for i in range(n):
        indent = indent[:-2]
        out.append(f"{indent}</body>")
    out.append("    </body>")
    if world and task is not None:
        sh = task["shuttle"]
        pos = task["serve"]["position"]
        out.append(f'    <body name="shuttle" pos="{fmt(pos)}">')
        out.append("      <freejoint/>")
        i_s = 0.4 * sh["mass"] * 0.03**2
        out.append(f'      <inertial pos="0 0 0" mass="{sh["mass"]:.17g}" diaginertia="{fmt([i_s] * 3)}"/>')
        out.append('      <geom type="sphere" size="0.03" contype="2" conaffinity="3"/>')
        out.append("    </body>")
    out.append("  </worldbody>")
    out.append("</mujoco>")
    return "\n".join(out) + "\n"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--robot", type=Path, default=Path("config/wam7.toml"))
    ap.add_argument("--tool", type=Path, default=Path("config/racket.toml"))
    ap.add_argument("--task", type=Path, default=Path("config/tasks/wam_badminton.toml"))
    ap.add_argument("--no-friction", action="store_true", help="frictionloss 0 (damping kept)")
    ap.add_argument("--world", action="store_true", help="add floor, racket face and shuttle")
    ap.add_argument("-o", "--out", type=Path, help="output file (default: stdout)")
    a = ap.parse_args(argv)
    robot = tomllib.loads(a.robot.read_text())
    tool = tomllib.loads(a.tool.read_text())["tool"] if a.tool else None
    task = tomllib.loads(a.task.read_text()) if a.world else None
    text = mjcf(robot, tool, task, not a.no_friction, a.world)
    if a.out:
        a.out.write_text(text)
    else:
        sys.stdout.write(text)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
