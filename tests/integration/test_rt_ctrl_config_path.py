"""rt_ctrl finds its default configs wherever it is started from (rt_ctrl/runtime/config_path.h):
$WAM_RISK_CONFIG_DIR, the installed share/wam-risk/config next to its bin/, the build
tree's config/; and --version prints pyproject.toml's version."""

from __future__ import annotations

import os
import shutil
import subprocess
import tomllib
from pathlib import Path

from rt_ctrl_util import ROOT, RT_CTRL

POSE = "0,1.5707963267948966,0,0,0,0,0"


def run(exe: Path, *args: str, cwd: Path, env: dict | None = None) -> subprocess.CompletedProcess:
    assert exe.exists(), f"{exe} not built (run make)"
    e = {k: v for k, v in os.environ.items() if k != "WAM_RISK_CONFIG_DIR"}
    return subprocess.run([str(exe), *args], cwd=cwd, env={**e, **(env or {})}, capture_output=True,
                          text=True, timeout=20)


def test_version_is_pyprojects() -> None:
    want = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]["version"]
    r = run(RT_CTRL, "--version", cwd=ROOT)
    assert r.returncode == 0 and r.stdout == f"rt_ctrl {want}\n"


def test_defaults_found_from_any_directory(tmp_path: Path) -> None:
    """Was: `config/wam7.toml: cannot open` outside the repository root."""
    here = run(RT_CTRL, "--gravity", POSE, cwd=ROOT)
    there = run(RT_CTRL, "--gravity", POSE, cwd=tmp_path)
    assert here.returncode == 0, here.stderr
    assert there.returncode == 0, there.stderr
    assert there.stdout == here.stdout  # the same robot and racket files


def test_env_dir_replaces_the_search(tmp_path: Path) -> None:
    r = run(RT_CTRL, "--gravity", POSE, cwd=ROOT, env={"WAM_RISK_CONFIG_DIR": str(tmp_path)})
    assert r.returncode == 1
    assert "wam7.toml" in r.stderr and str(tmp_path) in r.stderr and "WAM_RISK_CONFIG_DIR" in r.stderr
    shutil.copy(ROOT / "config" / "wam7.toml", tmp_path / "wam7.toml")
    r = run(RT_CTRL, "--tool", "none", "--gravity", POSE, cwd=ROOT, env={"WAM_RISK_CONFIG_DIR": str(tmp_path)})
    assert r.returncode == 0, r.stderr
    # the racket is not there: a default tool is looked for in the same directory only
    r = run(RT_CTRL, "--gravity", POSE, cwd=ROOT, env={"WAM_RISK_CONFIG_DIR": str(tmp_path)})
    assert r.returncode == 1 and "racket.toml" in r.stderr


def test_installed_layout_reads_share_config(tmp_path: Path) -> None:
    """PREFIX/bin/rt_ctrl reads PREFIX/share/wam-risk/config: here a copy whose racket
    is 1 kg heavier, which the gravity torques must show."""
    prefix = tmp_path / "prefix"
    (prefix / "bin").mkdir(parents=True)
    exe = prefix / "bin" / "rt_ctrl"
    shutil.copy(RT_CTRL, exe)
    share = prefix / "share" / "wam-risk" / "config"
    shutil.copytree(ROOT / "config", share)
    text = (share / "racket.toml").read_text()
    mass = tomllib.loads(text)["tool"]["mass"]
    (share / "racket.toml").write_text(text.replace(f"mass = {mass}", f"mass = {mass + 1.0}", 1))
    assert tomllib.loads((share / "racket.toml").read_text())["tool"]["mass"] == mass + 1.0
    base = run(RT_CTRL, "--gravity", POSE, cwd=tmp_path)
    inst = run(exe, "--gravity", POSE, cwd=Path("/"))
    assert base.returncode == 0 and inst.returncode == 0, inst.stderr
    tb = [float(v) for v in base.stdout.split()]
    ti = [float(v) for v in inst.stdout.split()]
    assert ti[1] < tb[1] - 1.0  # shoulder holds the extra kilogram at the arm's length
    h = run(exe, "--help", cwd=tmp_path)
    assert f"1. {prefix}/bin/../share/wam-risk/config" in h.stdout
    assert "--version" in h.stdout and "WAM_RISK_CONFIG_DIR" in h.stdout
