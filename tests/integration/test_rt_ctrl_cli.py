"""rt_ctrl's command line: --help, --gravity against the gravity test vectors
(docs/references.md), bad arguments."""

from __future__ import annotations

import subprocess

import pytest

from rt_ctrl_util import GRAVITY_MODEL, ROOT, RT_CTRL
from wamlcm import channels


def run(*args: str, timeout: float = 20) -> subprocess.CompletedProcess:
    assert RT_CTRL.exists(), f"{RT_CTRL} not built (run make)"
    return subprocess.run([str(RT_CTRL), *args], cwd=ROOT, capture_output=True, text=True,
                          timeout=timeout)


def test_help_documents_every_option():
    r = run("--help")
    assert r.returncode == 0
    assert r.stdout.startswith("Usage:")
    for opt in ("--backend", "--can-if", "--robot", "--tool", "--task", "--rate", "--id",
                "--realtime", "--lcm-url", "--max-rollouts", "--gravity", "--priority",
                "--no-feedforward", "Examples:", channels.SAMPLE_PREFIX, channels.RESULT, channels.STATUS):
        assert opt in r.stdout, opt


@pytest.mark.parametrize("q,expected", GRAVITY_MODEL)
def test_gravity_matches_model_rows(q, expected):
    r = run("--tool", "none", "--gravity", ",".join(repr(float(v)) for v in q))
    assert r.returncode == 0, r.stderr
    lines = r.stdout.strip().splitlines()
    assert len(lines) == 1
    tau = [float(v) for v in lines[0].split(" ")]
    assert len(tau) == 7
    for got, want in zip(tau, expected):
        assert abs(got - want) <= 1e-3, (tau, expected)


def test_gravity_with_racket_differs_by_its_weight():
    bare = run("--tool", "none", "--gravity", "0,1.5707963267948966,0,0,0,0,0")
    racket = run("--gravity", "0,1.5707963267948966,0,0,0,0,0")
    assert bare.returncode == 0 and racket.returncode == 0
    tb = [float(v) for v in bare.stdout.split()]
    tr = [float(v) for v in racket.stdout.split()]
    # Racket 0.095 kg with COM 0.33 m beyond the flange, arm horizontal: J2 loses more.
    assert tr[1] < tb[1] - 0.5


@pytest.mark.parametrize(
    "args,needle",
    [
        (["--gravity", "1,2,3"], "--gravity"),
        (["--gravity", "0,0,0,0,0,0,x"], "--gravity"),
        (["--gravity", "0,,0,0,0,0,0,0"], "exactly 7 finite numbers"),
        (["--gravity", "0,0,0,0,0,0,0,"], "exactly 7 finite numbers"),
        (["--gravity", ",0,0,0,0,0,0,0"], "exactly 7 finite numbers"),
        (["--gravity", "0,0,0,0,0,0,0,0"], "exactly 7 finite numbers"),
        (["--gravity", "0,0,0,0,0,0,inf"], "exactly 7 finite numbers"),
        (["--gravity", "0,0,0,0,0,0, 1"], "exactly 7 finite numbers"),
        (["--gravity", ""], "exactly 7 finite numbers"),
        (["--rate", "abc"], "--rate"),
        (["--rate", "0"], "--rate"),
        (["--rate", "100000"], "--rate"),
        (["--backend", "ros"], "--backend"),
        (["--id", "bad id!"], "--id"),
        (["--max-rollouts", "-1"], "--max-rollouts"),
        (["--priority", "99"], "--priority"),
        (["--frobnicate"], "unknown option"),
        (["--rate"], "needs an argument"),
        (["stray"], "unexpected argument"),
    ],
)
def test_bad_arguments_exit_2_with_a_clear_error(args, needle):
    r = run(*args)
    assert r.returncode == 2
    assert needle in r.stderr
    assert "--help" in r.stderr


def test_missing_config_file_is_an_error():
    r = run("--robot", "config/does_not_exist.toml", "--gravity", "0,0,0,0,0,0,0")
    assert r.returncode == 1
    assert "does_not_exist" in r.stderr


@pytest.mark.parametrize("flag", ["--task", "--robot", "--tool"])
@pytest.mark.parametrize("path,needle", [("/dev/zero", "not a regular file (a device)"),
                                         ("config", "not a regular file (a directory)")])
def test_config_must_be_a_regular_file(flag, path, needle):
    # /dev/zero used to be read until memory ran out (about 500 MB/s).
    r = run(flag, path, "--max-rollouts", "1", timeout=10)
    assert r.returncode == 1
    assert path in r.stderr and needle in r.stderr


def test_oversized_config_is_refused(tmp_path):
    big = tmp_path / "big.toml"
    big.write_text("# padding\n" * 200_000)       # 2 MB, the limit is 1 MiB
    r = run("--task", str(big), timeout=10)
    assert r.returncode == 1
    assert "limit for a config file" in r.stderr


@pytest.mark.parametrize(
    "edit,needle",
    [
        (("d     = [0.0, 0.0, 0.55", "d     = [0.0, 0.0, -1e9"), ":19: [dh] d[2] = -1e+09 out of range (must be in [-2, 2])"),
        (("gravity = [0.0, 0.0, -9.805]", "gravity = [0.0, 0.0, -1e9]"), ":10: [robot] gravity[2] = -1e+09 out of range (must be in [-20, 20])"),
    ],
)
def test_absurd_robot_values_name_file_line_and_range(tmp_path, edit, needle):
    text = (ROOT / "config" / "wam7.toml").read_text()
    assert edit[0] in text
    bad = tmp_path / "robot.toml"
    bad.write_text(text.replace(edit[0], edit[1], 1))
    r = run("--robot", str(bad), "--gravity", "0,0,0,0,0,0,0")
    assert r.returncode == 1
    assert str(bad) + needle in r.stderr, r.stderr
