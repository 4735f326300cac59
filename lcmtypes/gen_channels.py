"""Generate the C header and the Python module of the LCM channel names from
lcmtypes/channels.toml (LCM 1.3's lcm-gen has no string constants).

Usage: python3 lcmtypes/gen_channels.py channels.toml OUT.h OUT.py
(either output may be "-": not written)
"""
from __future__ import annotations

import re
import sys
import tomllib
from pathlib import Path

NAME = re.compile(r"^[A-Z][A-Z0-9_]*$")
VALUE = re.compile(r"^[A-Za-z0-9_]+$")
BANNER = "generated from lcmtypes/channels.toml by lcmtypes/gen_channels.py; DO NOT MODIFY"


def load(path: Path) -> dict[str, str]:
    with path.open("rb") as f:
        doc = tomllib.load(f)
    chans = doc.get("channels")
    if not isinstance(chans, dict) or not chans or set(doc) != {"channels"}:
        raise SystemExit(f"{path}: expected exactly one table [channels] with names")
    for k, v in chans.items():
        if not NAME.match(k):
            raise SystemExit(f"{path}: [channels] {k}: names are UPPER_CASE")
        if not isinstance(v, str) or not VALUE.match(v):
            raise SystemExit(f"{path}: [channels] {k}: a channel is letters, digits and '_'")
    return chans


def main(argv: list[str]) -> int:
    if len(argv) != 4:
        print(__doc__, file=sys.stderr)
        return 2
    chans = load(Path(argv[1]))
    h = [f"/* {BANNER} */", "#ifndef WAM_CHANNELS_H", "#define WAM_CHANNELS_H", ""]
    h += [f'#define WAM_CH_{k} "{v}"' for k, v in chans.items()]
    h += ["", "#endif", ""]
    py = [f'"""LCM channel names ({BANNER})."""', ""]
    py += [f'{k}: str = "{v}"' for k, v in chans.items()]
    py += [""]
    for out, text in ((argv[2], "\n".join(h)), (argv[3], "\n".join(py))):
        if out == "-":
            continue
        p = Path(out)
        p.parent.mkdir(parents=True, exist_ok=True)
        if not p.exists() or p.read_text() != text:
            p.write_text(text)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
