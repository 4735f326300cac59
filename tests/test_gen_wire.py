"""lcmtypes/gen_wire.py: the layouts of the bounds-checked decode come from the .lcm
files, and generation fails, naming the file and field, when a string or a variable
array has no cap, a cap of one name has two values, or a type has no receiver; so a
new message cannot come without its limits or its fuzz target."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
GEN = ROOT / "lcmtypes" / "gen_wire.py"

RECEIVERS = """[[receiver]]
name = "rt_ctrl"
lang = "c"
channel = "SAMPLE_PREFIX"
types = [{types}]
"""


def gen(tmp: Path, lcms: dict[str, str], types: list[str] | None = None) -> subprocess.CompletedProcess:
    files = []
    for name, body in lcms.items():
        p = tmp / f"{name}.lcm"
        p.write_text(f"package wamlcm;\nstruct {name}\n{{\n{body}\n}}\n")
        files.append(str(p))
    recv = tmp / "receivers.toml"
    recv.write_text(RECEIVERS.format(types=", ".join(f'"{t}"' for t in (types if types is not None else lcms))))
    return subprocess.run([sys.executable, str(GEN), str(tmp / "w.h"), str(tmp / "w.py"), str(tmp / "w.mk"),
                           str(recv), *files], capture_output=True, text=True)


def test_a_string_without_a_cap_fails(tmp_path: Path) -> None:
    r = gen(tmp_path, {"a_t": "    int64_t utime;\n    string name;"})
    assert r.returncode != 0 and "string name has no cap" in r.stderr and "NAME_MAX" in r.stderr, r.stderr
    assert "a_t.lcm" in r.stderr


def test_a_variable_array_without_a_cap_fails(tmp_path: Path) -> None:
    r = gen(tmp_path, {"a_t": "    int32_t n;\n    double x[n][3];"})
    assert r.returncode != 0 and "variable array x[n] has no cap" in r.stderr and "N_MAX" in r.stderr, r.stderr


def test_one_cap_name_has_one_value(tmp_path: Path) -> None:
    r = gen(tmp_path, {"a_t": "    const int32_t ID_MAX = 8;\n    string id;",
                       "b_t": "    const int32_t ID_MAX = 9;\n    string id;"})
    assert r.returncode != 0 and "ID_MAX = 9" in r.stderr, r.stderr


def test_a_type_without_a_receiver_fails(tmp_path: Path) -> None:
    r = gen(tmp_path, {"a_t": "    int64_t utime;", "b_t": "    int64_t utime;"}, types=["a_t"])
    assert r.returncode != 0 and "no receiver for b_t" in r.stderr, r.stderr


def test_nested_types_are_refused(tmp_path: Path) -> None:
    r = gen(tmp_path, {"a_t": "    other_t inner;"})
    assert r.returncode != 0 and "not a primitive" in r.stderr, r.stderr


def test_the_layout_follows_the_lcm_file(tmp_path: Path) -> None:
    r = gen(tmp_path, {"a_t": "    const int32_t NAME_MAX = 5, N_MAX = 10;\n    string name;\n    int16_t n;\n"
                              "    double x[n][3];\n    int8_t flags[4];"})
    assert r.returncode == 0, r.stderr
    ns: dict = {}
    exec((tmp_path / "w.py").read_text(), ns)
    assert ns["LAYOUTS"]["a_t"] == (("name", "STR", 1, -1, 0, 5), ("n", "I16", 1, -1, 0, 0),
                                    ("x", "F64", 3, 1, 10, 0), ("flags", "I8", 4, -1, 0, 0))
    h = (tmp_path / "w.h").read_text()
    assert "#define WAM_WIRE_A_T_F_X 2" in h and '{ "x", LCM_WIRE_F64, 3, 1, 10LL, 0 }' in h
    assert "FUZZ_RECV := rt_ctrl__a_t" in (tmp_path / "w.mk").read_text()


def test_every_real_type_has_its_caps_and_a_receiver() -> None:
    import wamlcm
    from wamlcm.wire_layout import LAYOUTS, RECEIVERS

    names = {p.stem for p in (ROOT / "lcmtypes").glob("*.lcm")}
    assert set(LAYOUTS) == names == {t for *_, t in RECEIVERS}
    for name, fields in LAYOUTS.items():
        cls = getattr(wamlcm, name)
        for fname, kind, _fixed, var_index, var_max, str_max in fields:
            if kind == "STR":
                assert str_max == getattr(cls, fname.upper() + "_MAX")
            if var_index >= 0:
                assert var_max == getattr(cls, fields[var_index][0].upper() + "_MAX")
    assert wamlcm.policy_sample_t.SESSION_MAX == wamlcm.rollout_result_t.SESSION_MAX == 63
