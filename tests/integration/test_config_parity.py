"""Every shipped config (config/**/*.toml) read by Python's tomllib and by the C
configuration library (toml++ in common/toml_parse.cpp, and the loaders, through
tests/tools/config_dump.c) gives the same keys and the same values; so do TOML 1.0
documents beyond what the shipped files use, and both refuse the same invalid ones.

Both read TOML 1.0. For each file the C loader of its
kind (robot + [can], tool, task; raw = parse only for the learner's experiment files)
must accept it, every key C holds must equal tomllib's value exactly (types included:
a bool is not a number), the two key sets must be the same, and every key a C loader
reads is among them.
"""
from __future__ import annotations

import datetime
import json
import math
import subprocess
import tomllib
from pathlib import Path
from typing import Any

import pytest

from rt_ctrl_util import ROOT

CONFIG_DUMP = ROOT / "build" / "tools" / "config_dump"
CONFIGS = sorted((ROOT / "config").glob("**/*.toml"))


def kind_of(doc: dict[str, Any]) -> str:
    if "robot" in doc:
        return "robot"
    if "tool" in doc:
        return "tool"
    if "court" in doc and "serve" in doc:
        return "task"
    return "raw"


def c_entries(kind: str, path: Path) -> list[dict[str, Any]]:
    out = subprocess.run([str(CONFIG_DUMP), kind, str(path)], capture_output=True, text=True,
                         timeout=30)
    assert out.returncode == 0, f"C {kind} loader refused {path}: {out.stderr}"
    return [json.loads(line) for line in out.stdout.splitlines()]


def py_leaves(doc: dict[str, Any], table: str = "") -> dict[tuple[str, str], Any]:
    """(table, key) -> value for every non-table value; dotted table names as C has them."""
    leaves: dict[tuple[str, str], Any] = {}
    for k, v in doc.items():
        if isinstance(v, dict):
            leaves.update(py_leaves(v, f"{table}.{k}" if table else k))
        else:
            leaves[(table, k)] = v
    return leaves


def same(a: Any, b: Any) -> bool:
    """Exact equality with TOML's types kept apart (bool vs number, str vs number); C gives a
    date-time as {"datetime": ISO text} and a table inside an array as an object."""
    if isinstance(b, (datetime.date, datetime.time)):
        return isinstance(a, dict) and a == {"datetime": b.isoformat()}
    if isinstance(a, dict) or isinstance(b, dict):
        return (isinstance(a, dict) and isinstance(b, dict) and a.keys() == b.keys()
                and all(same(a[k], b[k]) for k in a))
    if isinstance(a, float) and isinstance(b, float) and math.isnan(a) and math.isnan(b):
        return True
    if isinstance(a, list) or isinstance(b, list):
        return (isinstance(a, list) and isinstance(b, list) and len(a) == len(b)
                and all(same(x, y) for x, y in zip(a, b)))
    if isinstance(a, bool) or isinstance(b, bool):
        return type(a) is type(b) and a == b
    if isinstance(a, str) or isinstance(b, str):
        return type(a) is type(b) and a == b
    return isinstance(a, (int, float)) and isinstance(b, (int, float)) and a == b


def differences(c: list[dict[str, Any]], py: dict[tuple[str, str], Any]) -> list[str]:
    diffs = []
    c_keys = {(e["table"], e["key"]) for e in c}
    for e in c:
        k = (e["table"], e["key"])
        if k not in py:
            diffs.append(f"[{k[0]}] {k[1]}: C has it, tomllib not")
        elif not same(e["value"], py[k]):
            diffs.append(f"[{k[0]}] {k[1]}: C {e['value']!r} != tomllib {py[k]!r}")
    diffs += [f"[{t}] {k}: tomllib has it, C not" for (t, k) in sorted(set(py) - c_keys)]
    return diffs


def test_the_comparison_can_fail() -> None:
    py = {("a", "x"): 1.5, ("a", "flag"): True, ("a", "v"): [1, 2]}
    ok = [{"table": "a", "key": "x", "value": 1.5}, {"table": "a", "key": "flag", "value": True},
          {"table": "a", "key": "v", "value": [1, 2.0]}]
    assert differences(ok, py) == []
    assert differences(ok[:2], py) == ["[a] v: tomllib has it, C not"]
    bad = [dict(ok[0], value=1.5000000000000002), dict(ok[1], value=1), ok[2]]
    assert len(differences(bad, py)) == 2


@pytest.mark.parametrize("path", CONFIGS, ids=lambda p: str(p.relative_to(ROOT)))
def test_c_and_python_read_the_same(path: Path) -> None:
    assert CONFIG_DUMP.exists(), "make build builds tests/tools/config_dump"
    with path.open("rb") as f:
        doc = tomllib.load(f)
    kind = kind_of(doc)
    c = c_entries(kind, path)
    assert differences(c, py_leaves(doc)) == []
    if kind != "raw":
        read = [e for e in c if e["read"]]
        assert read, f"the {kind} loader read no key of {path}"


def test_every_loader_kind_is_shipped() -> None:
    kinds = set()
    for p in CONFIGS:
        with p.open("rb") as f:
            kinds.add(kind_of(tomllib.load(f)))
    assert {"robot", "tool", "task"} <= kinds


def test_robot_file_can_table_is_read_whole() -> None:
    """Every [can] key of the robot file is read, by its one reader (rt_ctrl/hw/can/can_config.c;
    the robot loader leaves [can] alone): none is only whitelisted."""
    c = c_entries("robot", ROOT / "config" / "wam7.toml")
    unread = [e["key"] for e in c if e["table"] == "can" and not e["read"]]
    assert [e for e in c if e["table"] == "can"], "wam7.toml has a [can] table"
    assert unread == []


# TOML 1.0 beyond the shipped files: each must read the same in C and in tomllib.
VALID_TOML = {
    "inline_tables": 'point = { x = 1, y = { z = -2.5 } }\nempty = {}\n',
    "arrays_of_tables": '[[grid]]\ngamma = 1\n[[grid]]\ngamma = [2, 3]\nname = "b"\n'
                        '[[grid.sub]]\nk = true\n',
    "array_of_inline_tables": 'pts = [ { x = 1 }, { x = 2, y = "two" } ]\n',
    "dotted_keys": 'arm.joint.count = 7\narm.name = "wam"\n"quoted.key" = 1\nsite."a b" = 2\n',
    "multi_line_strings": 's = """\nline one\nline \\\n    two"""\nlit = \'\'\'\nraw \\n\'\'\'\n',
    "strings": 's = "tab\\tq\\"uote\\u00e9\\U0001F600"\nlit = \'C:\\path\'\n',
    "integers": 'h = 0xDEAD_beef\no = 0o755\nb = 0b1101\nbig = 9223372036854775807\n'
                'neg = -9223372036854775808\nu = 1_000_000\n',
    "floats": 'a = 6.626e-34\nb = -0.0\nc = inf\nd = -inf\ne = nan\nf = 1e1_0\n',
    "date_times": 'odt = 1979-05-27T07:32:00Z\nodt2 = 1979-05-27T00:32:00.999999-07:00\n'
                  'ldt = 1979-05-27T07:32:00\nld = 1979-05-27\nlt = 07:32:00.5\n'
                  'spc = 1979-05-27 07:32:00+01:30\n',
    "mixed_arrays": 'm = [1, "two", [3.0, false], { four = 4 }]\nnested = [[1, 2], [3]]\n',
    "super_table_after_sub": '[a.b]\nx = 1\n[a]\ny = 2\n',
    "crlf_and_tabs": '[t]\r\n\tx\t=\t1\r\ny = 2 # comment\r\n',
}

# Not TOML 1.0: both readers must refuse each.
INVALID_TOML = {
    "duplicate_key": 'x = 1\nx = 2\n',
    "table_twice": '[t]\n[t]\n',
    "dotted_over_value": 'a = 1\na.b = 2\n',
    "inline_table_extended": 'p = { x = 1 }\n[p]\ny = 2\n',
    "leading_zero": 'x = 012\n',
    "bad_escape": 'x = "\\q"\n',
    "unterminated_string": 'x = "abc\n',
    "bare_key_space": 'a b = 1\n',
    "static_array_as_table_array": 'a = [1]\n[[a]]\n',
    "bad_date": 'd = 1979-13-27\n',
    "control_char": 'x = "a\x01b"\n',
    "inline_trailing_comma": 'p = { x = 1, }\n',
    "no_value": 'x = \n',
}


def c_raw(tmp_path: Path, name: str, text: str) -> subprocess.CompletedProcess[str]:
    path = tmp_path / f"{name}.toml"
    path.write_bytes(text.encode())
    return subprocess.run([str(CONFIG_DUMP), "raw", str(path)], capture_output=True, text=True,
                          timeout=30)


@pytest.mark.parametrize("name", sorted(VALID_TOML))
def test_toml_1_0_reads_the_same(name: str, tmp_path: Path) -> None:
    text = VALID_TOML[name]
    py = tomllib.loads(text)
    out = c_raw(tmp_path, name, text)
    assert out.returncode == 0, f"C refused valid TOML ({name}): {out.stderr}"
    c = [json.loads(line) for line in out.stdout.splitlines()]
    assert c, f"C read no key of {name}"
    assert differences(c, py_leaves(py)) == []


@pytest.mark.parametrize("name", sorted(INVALID_TOML))
def test_invalid_toml_refused_by_both(name: str, tmp_path: Path) -> None:
    text = INVALID_TOML[name]
    with pytest.raises(tomllib.TOMLDecodeError):
        tomllib.loads(text)
    out = c_raw(tmp_path, name, text)
    assert out.returncode == 1, f"C accepted invalid TOML ({name}): {out.stdout}"
    assert f"{name}.toml:" in out.stderr, f"no file:line in {out.stderr!r}"


def test_getters_refuse_what_no_loader_can_use(tmp_path: Path) -> None:
    """Valid TOML that no parameter can be (inf or nan, a date where a number goes, a table)
    is refused by the C loader with file:line and the key."""
    robot = (ROOT / "config" / "wam7.toml").read_text()
    assert "\nbase_yaw = 0.0\n" in robot
    for bad, hint in (("inf", "finite"), ("nan", "finite"), ("1979-05-27", "date-time"),
                      ("[0.0]", "array")):
        path = tmp_path / "robot.toml"
        path.write_text(robot.replace("\nbase_yaw = 0.0\n", f"\nbase_yaw = {bad}\n"))
        out = subprocess.run([str(CONFIG_DUMP), "robot", str(path)], capture_output=True,
                             text=True, timeout=30)
        assert out.returncode == 1, f"C robot loader took base_yaw = {bad}"
        assert "robot.toml:13:" in out.stderr and "base_yaw" in out.stderr, out.stderr
        assert hint in out.stderr, out.stderr
