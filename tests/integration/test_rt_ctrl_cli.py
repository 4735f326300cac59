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


# ---- rt_ctrl --strike refuses what it cannot play (no LCM: the file is played directly) ----

def _strike_file(tmp_path, name: str = "s.json", **top) -> "Path":
    import json

    doc = json.loads((ROOT / "tests" / "fuzz" / "corpus" / "strike" / "valid").read_text())
    doc["config_hash"] = run("--config-hash").stdout.strip()
    doc.update(top)
    path = tmp_path / name
    path.write_text(json.dumps(doc))
    return path


def _one_line_refusal(r: subprocess.CompletedProcess, *needles: str) -> None:
    assert r.returncode == 2, (r.returncode, r.stderr)
    assert r.stdout == "" and len(r.stderr.strip().splitlines()) == 1, r.stderr
    for n in needles:
        assert n in r.stderr, (n, r.stderr)


@pytest.mark.parametrize("speed", ["1e-17", "1e-6", "0.005", "1e-300"])
def test_strike_speed_below_the_derived_minimum_is_refused(tmp_path, speed):
    # 1e-17 overflowed lround(t_end/dt) and printed "status ok" without playing; 1e-6
    # never ended; --trace 1e-300 asked for -9e18 samples. max_time 5 s / 600 s = 0.00833.
    extra = ["--trace"] if speed == "1e-300" else []
    r = run("--strike", str(_strike_file(tmp_path)), "--speed", speed, *extra, timeout=30)
    _one_line_refusal(r, "--speed: ", "below 0.00833333", "600 s of playback")


def test_strike_speed_at_the_minimum_plays(tmp_path):
    r = run("--strike", str(_strike_file(tmp_path)), "--speed", "0.0084", timeout=120)
    assert r.returncode == 0 and "status ok" in r.stdout, r.stderr
    assert float(r.stdout.split("sim_time ")[1].split()[0]) > 0.8 / 0.0084, r.stdout


@pytest.mark.parametrize("rate", [50, 300, 400])
def test_strike_rate_below_the_pd_stability_bound_is_refused(tmp_path, rate):
    # rate_hz 50 passed every check and then faulted on joint 7's velocity mid-strike
    # (so do 300 and 380 Hz on the sim); the bound is half of lambda_max(M^-1 Kd), 411 Hz
    # at this strike's poses.
    r = run("--strike", str(_strike_file(tmp_path, rate_hz=float(rate))), timeout=30)
    _one_line_refusal(r, f"rate_hz: {rate} Hz below 411 Hz", "joint PD is stable")


def test_strike_rate_flag_is_checked_too(tmp_path):
    r = run("--strike", str(_strike_file(tmp_path)), "--rate", "200", timeout=30)
    assert r.returncode == 2 and "--rate: 200 Hz below 411 Hz" in r.stderr, r.stderr


def test_strike_with_a_huge_t_end_is_refused_at_once(tmp_path):
    import json

    path = _strike_file(tmp_path)
    doc = json.loads(path.read_text())
    doc["dmp"]["t_end"] = 1e9
    path.write_text(json.dumps(doc))
    r = run("--strike", str(path), timeout=10)
    _one_line_refusal(r, "t_end: 1000000000.000000 s exceeds rollout max_time 5.000000")


def test_strike_at_the_learned_rate_plays(tmp_path):
    r = run("--strike", str(_strike_file(tmp_path, rate_hz=500.0)), timeout=60)
    assert r.returncode == 0 and "status ok" in r.stdout, r.stderr


def test_strike_names_its_safety_events(tmp_path):
    # A joint-2 torque limit below the strike's need saturates it; the line says which
    # limit, which joint and for how long, not only how many events.
    import re

    robot = tmp_path / "robot.toml"
    text = (ROOT / "config" / "wam7.toml").read_text()
    robot.write_text(re.sub(r"(?m)^torque_max = \[70.0, 50.0,", "torque_max = [70.0, 30.0,", text))
    assert robot.read_text() != text
    r = run("--strike", str(_strike_file(tmp_path)), "--robot", str(robot), "--allow-config-mismatch",
            timeout=60)
    assert r.returncode == 0 and "status ok" in r.stdout, r.stderr
    line = next(ln for ln in r.stdout.splitlines() if ln.startswith("safety_events "))
    assert re.fullmatch(r"safety_events [1-9]\d* \(torque limit: joint 2 for \d+ cycles?( in \d+ spells)?\)",
                        line), line
    plain = run("--strike", str(_strike_file(tmp_path, name="t.json")), timeout=60)
    assert "safety_events 0\n" in plain.stdout, plain.stdout


@pytest.mark.parametrize("kind", ["fifo", "dir", "dev"])
def test_strike_reads_regular_files_only(tmp_path, kind):
    import os

    if kind == "fifo":
        path = tmp_path / "fifo"
        os.mkfifo(path)   # no writer: opening it blocked rt_ctrl forever
    else:
        path = tmp_path if kind == "dir" else "/dev/zero"
    r = run("--strike", str(path), timeout=10)
    _one_line_refusal(r, "file: not a regular file")


def test_strike_invalid_utf8_is_refused(tmp_path):
    path = _strike_file(tmp_path, source={"description": "XX"})
    path.write_bytes(path.read_bytes().replace(b'"XX"', b'"\xff\xfe"'))
    _one_line_refusal(run("--strike", str(path), timeout=10), "file: not valid UTF-8 (byte")


def test_strike_control_characters_never_reach_the_terminal(tmp_path):
    path = _strike_file(tmp_path, source={"description": "a\u001b[2J\u009bb"})
    assert b"\\u001b" in path.read_bytes()
    r = subprocess.run([str(RT_CTRL), "--strike", str(path)], cwd=ROOT, capture_output=True, timeout=60)
    assert r.returncode == 0, r.stderr
    assert b"\x1b" not in r.stderr + r.stdout and b"\xc2\x9b" not in r.stderr + r.stdout
    assert b"(a\\x1b[2J\\x9bb)" in r.stderr, r.stderr
    # an unknown key is named escaped as well
    bad = _strike_file(tmp_path, "k.json", **{"k\u001b": 1})
    r = subprocess.run([str(RT_CTRL), "--strike", str(bad)], cwd=ROOT, capture_output=True, timeout=10)
    assert r.returncode == 2 and b"k\\x1b: unknown key" in r.stderr and b"\x1b" not in r.stderr, r.stderr


# ---- rt_ctrl --strike of a contextual strike, --serve ESTIMATE (docs/rt_ctrl.md) ----

def _contextual_file(tmp_path, name: str = "c.json", **top) -> "Path":
    import json

    path = _strike_file(tmp_path, name)
    doc = json.loads(path.read_text())
    n_params = 15 + 7 * doc["dmp"]["n_basis"]
    gain = [0.0] * (n_params * 6)
    gain[0] = 0.01   # q_hit[1] moves 0.01 rad per unit of the serve's x
    doc.update(n_context=6, context_mean=[-3.0, 0.0, 1.5, 6.0, 0.0, 2.0], context_scale=[1.0] * 6,
               gain=gain, estimate_deadline=0.3, fallback=0)
    doc.update(top)
    path.write_text(json.dumps(doc))
    return path


def _estimate_file(tmp_path, name: str = "e.json", **fields) -> "Path":
    import json

    doc = {"t_obs": 0.05, "position": [-2.5, 0.1, 1.5], "velocity": [6.0, 0.0, 2.0], "source": "test"}
    doc.update(fields)
    path = tmp_path / name
    path.write_text(json.dumps(doc))
    return path


def test_contextual_strike_plays_the_given_serve_estimate(tmp_path):
    r = run("--strike", str(_contextual_file(tmp_path)), "--serve", str(_estimate_file(tmp_path)), timeout=60)
    assert r.returncode == 0 and "status ok" in r.stdout, (r.stdout, r.stderr)
    assert "context_status APPLIED" in r.stdout, r.stdout
    line = next(ln for ln in r.stdout.splitlines() if ln.startswith("estimate_applied "))
    assert line.startswith("estimate_applied -2.500000 0.100000 1.500000 m 6.000000 0.000000 2.000000 m/s"), line


def test_contextual_strike_without_serve_takes_the_sim_vision_estimate(tmp_path):
    r = run("--strike", str(_contextual_file(tmp_path)), timeout=60)
    assert r.returncode == 0 and "context_status APPLIED" in r.stdout, (r.stdout, r.stderr)
    assert "estimate_applied -2.500000" not in r.stdout


def test_fixed_strike_prints_no_context(tmp_path):
    r = run("--strike", str(_strike_file(tmp_path)), timeout=60)
    assert r.returncode == 0 and "context_status" not in r.stdout, r.stdout


@pytest.mark.parametrize("fields,needle", [
    ({"position": [-2.5, 0.1]}, "position: 2 numbers, expected 3"),
    ({"t_obs": -0.1}, "t_obs: -0.100000 s, must be >= 0"),
    ({"velocity": [6.0, "x", 2.0]}, "velocity[2]: not a finite number"),
    ({"covariance": [-1.0] + [0.0] * 35}, "covariance[1]: variance -1 < 0"),
    ({"speed": 3.0}, "speed: unknown key"),
])
def test_malformed_serve_estimate_is_refused(tmp_path, fields, needle):
    r = run("--strike", str(_contextual_file(tmp_path)), "--serve", str(_estimate_file(tmp_path, **fields)),
            timeout=30)
    _one_line_refusal(r, "--serve ", needle)


@pytest.mark.parametrize("top,needle", [
    ({"gain": [0.0] * 7}, "gain: 7 numbers, expected 300"),
    ({"gain": "x"}, "gain: is a string, expected an array"),
    ({"n_context": 3}, "n_context: not 6"),
    ({"fallback": 2}, "fallback: not 0 (nominal) or 1 (abort)"),
    ({"context_scale": [1.0, 0.0, 1.0, 1.0, 1.0, 1.0]}, "context_scale[2]: 0, must be > 0"),
    ({"estimate_deadline": 0.9}, "estimate_deadline: 0.900000 s outside (0, t_hit 0.500000]"),
])
def test_malformed_contextual_field_is_refused(tmp_path, top, needle):
    r = run("--strike", str(_contextual_file(tmp_path, **top)), "--serve", str(_estimate_file(tmp_path)),
            timeout=30)
    _one_line_refusal(r, needle)


def test_contextual_fields_are_all_or_none(tmp_path):
    import json

    path = _strike_file(tmp_path)
    doc = json.loads(path.read_text())
    doc["n_context"] = 6
    path.write_text(json.dumps(doc))
    _one_line_refusal(run("--strike", str(path), timeout=30), "context_mean: missing")


def test_serve_needs_a_contextual_strike(tmp_path):
    r = run("--strike", str(_strike_file(tmp_path)), "--serve", str(_estimate_file(tmp_path)), timeout=30)
    _one_line_refusal(r, "needs a contextual strike file")
    r = run("--serve", str(_estimate_file(tmp_path)), timeout=30)
    assert r.returncode == 2 and "--serve goes with --strike FILE only" in r.stderr, r.stderr
