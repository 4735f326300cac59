"""LCM channel names come from one source, lcmtypes/channels.toml: the generated C
header (build/gen/wam_channels.h) and Python module (wamlcm.channels) say the same,
rt_ctrl's code uses the header (no channel literal left in its C), and the
generator refuses a malformed source."""
from __future__ import annotations

import re
import subprocess
import sys
import tomllib
from pathlib import Path

from rt_ctrl_util import ROOT

SRC = ROOT / "lcmtypes" / "channels.toml"
GEN = ROOT / "lcmtypes" / "gen_channels.py"


def source() -> dict[str, str]:
    with SRC.open("rb") as f:
        return tomllib.load(f)["channels"]


def test_c_header_and_python_module_match_the_source() -> None:
    want = source()
    assert {"SAMPLE_PREFIX", "RESULT", "STATUS", "STATE_PREFIX"} <= set(want)
    header = (ROOT / "build" / "gen" / "wam_channels.h").read_text()
    c = dict(re.findall(r'#define WAM_CH_(\w+) "([^"]*)"', header))
    assert c == want
    from wamlcm import channels
    assert {k: getattr(channels, k) for k in want} == want


def test_rt_ctrl_has_no_channel_literal() -> None:
    names = set(source().values())
    for path in sorted((ROOT / "rt_ctrl").glob("*.[ch]")):
        code = "\n".join(line for line in path.read_text().splitlines()
                         if not line.lstrip().startswith(('"', "*", "/*")))   # usage text, comments
        for name in names:
            assert f'"{name}' not in code, f"{path.name}: literal {name!r}; use wam_channels.h"


def test_generator_refuses_bad_names(tmp_path: Path) -> None:
    for text, needle in (('[channels]\nresult = "WAM_RESULT"\n', "UPPER_CASE"),
                         ('[channels]\nRESULT = "WAM RESULT"\n', "letters, digits"),
                         ('[other]\nA = "B"\n', "exactly one table")):
        src = tmp_path / "c.toml"
        src.write_text(text)
        r = subprocess.run([sys.executable, str(GEN), str(src), str(tmp_path / "c.h"), "-"],
                           capture_output=True, text=True, timeout=30)
        assert r.returncode != 0 and needle in r.stderr, (text, r.stderr)
        assert not (tmp_path / "c.h").exists()
