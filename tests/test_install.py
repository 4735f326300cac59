"""A non-editable wheel of the learner works on its own: built from this checkout,
installed into a scratch venv, run from a directory outside the source tree.

The test runs without network (make test's namespace), so the wheel is built without
build isolation and the scratch venv takes the dependencies (numpy, scipy, …) from the
project venv through a path entry; the package itself, its configs and the LCM types
must come from the wheel.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import sysconfig
import tomllib
import zipfile
from pathlib import Path

import pytest

pytestmark = pytest.mark.slow

ROOT = Path(__file__).resolve().parents[1]
VERSION = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]["version"]


@pytest.fixture(scope="module")
def wheel(tmp_path_factory: pytest.TempPathFactory) -> Path:
    dist = tmp_path_factory.mktemp("dist")
    shutil.rmtree(ROOT / "build" / "lib", ignore_errors=True)  # setuptools' staging: no stale files
    subprocess.run([sys.executable, "-m", "pip", "wheel", "-q", "--no-deps", "--no-build-isolation",
                    "-w", str(dist), str(ROOT)], cwd=ROOT, check=True, capture_output=True, timeout=300)
    (whl,) = dist.glob("*.whl")
    return whl


@pytest.fixture(scope="module")
def venv(wheel: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:
    env_dir = tmp_path_factory.mktemp("venv")
    subprocess.run([sys.executable, "-m", "venv", "--without-pip", str(env_dir)], check=True, timeout=120)
    py = env_dir / "bin" / "python"
    subprocess.run([sys.executable, "-m", "pip", "--python", str(py), "install", "-q", "--no-deps",
                    "--no-index", str(wheel)], check=True, capture_output=True, timeout=300)
    site = subprocess.run([str(py), "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"],
                          check=True, capture_output=True, text=True).stdout.strip()
    # dependencies only: this directory's .pth files (the checkout's editable finder) are not read
    (Path(site) / "project_deps.pth").write_text(sysconfig.get_paths()["purelib"] + "\n")
    return env_dir


def run(venv: Path, *cmd: str, cwd: Path, timeout: float = 300) -> subprocess.CompletedProcess:
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "WAM_SIM_LIB", "WAM_RT_CTRL")}
    env.update(MPLBACKEND="Agg", PATH=f"{venv / 'bin'}:{env.get('PATH', '')}")
    return subprocess.run([*cmd], cwd=cwd, env=env, capture_output=True, text=True, timeout=timeout)


def test_wheel_holds_package_configs_and_lcm_types(wheel: Path) -> None:
    names = set(zipfile.ZipFile(wheel).namelist())
    for f in ("learner/cli.py", "learner/__main__.py", "wampaths/config_data/wam7.toml",
              "wampaths/config_data/racket.toml", "wampaths/config_data/tasks/wam_badminton.toml",
              "wampaths/config_data/experiments/toy_badminton.toml", "wamlcm/__init__.py",
              "wamlcm/policy_sample_t.py", "wamlcm/rollout_result_t.py", "wamlcm/wire.py", "wamlcm/wire_layout.py",
              "wamlcm/checks.py", "wamlcm/auth.py", "wampaths/__init__.py", "can_mock/__main__.py"):
        assert f in names, f
    assert not [n for n in names if n.startswith(("build/", "config/", "tests/"))]


def test_installed_learner_runs_outside_the_checkout(venv: Path, tmp_path: Path) -> None:
    where = run(venv, str(venv / "bin" / "python"), "-c",
                "import learner, wamlcm, wampaths as r; "
                "print(learner.__file__); print(wamlcm.__file__); print(r.config_file('wam7.toml')); "
                "print(r.source_root())", cwd=tmp_path)
    assert where.returncode == 0, where.stderr
    lines = where.stdout.split()
    assert all(line.startswith(str(venv)) for line in lines[:3]), lines
    assert lines[3] == "None"

    h = run(venv, "learner", "--help", cwd=tmp_path)
    assert h.returncode == 0 and "experiment" in h.stdout and "train" in h.stdout, h.stderr
    v = run(venv, "learner", "--version", cwd=tmp_path)
    assert v.returncode == 0 and v.stdout == f"learner {VERSION}\n", v.stderr
    m = run(venv, str(venv / "bin" / "python"), "-m", "learner", "--version", cwd=tmp_path)
    assert m.stdout == f"learner {VERSION}\n", m.stderr

    out = tmp_path / "toy"
    e = run(venv, "learner", "experiment", "toy-badminton", "--gammas=0", "--seeds", "1", "--iterations", "3",
            "--rollouts", "20", "--out", str(out), cwd=tmp_path)
    assert e.returncode == 0, e.stderr
    summary = json.loads((out / "summary.json").read_text())
    assert summary["task"] == "toy-badminton" and len(summary["rows"]) == 1
