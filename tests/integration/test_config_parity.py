"""Every shipped config (config/**/*.toml) read by Python's tomllib and by the C
configuration library (common/toml_lite.c and the loaders, through
tests/tools/config_dump.c) gives the same keys and the same values.

C reads a strict TOML subset; Python reads full TOML. For each file the C loader of its
kind (robot + [can], tool, task; raw = parse only for the learner's experiment files)
must accept it, every key C holds must equal tomllib's value exactly (types included:
a bool is not a number), the two key sets must be the same, and every key a C loader
reads is among them.
"""
from __future__ import annotations

import json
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
    """Exact equality with TOML's types kept apart (bool vs number, str vs number)."""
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
    """Every [can] key of the robot file is read, by its one reader (rt_ctrl/can_config.c;
    the robot loader leaves [can] alone): none is only whitelisted."""
    c = c_entries("robot", ROOT / "config" / "wam7.toml")
    unread = [e["key"] for e in c if e["table"] == "can" and not e["read"]]
    assert [e for e in c if e["table"] == "can"], "wam7.toml has a [can] table"
    assert unread == []
