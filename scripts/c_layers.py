#!/usr/bin/env python3
"""The C code's layers, checked: what each folder may include, how big it may grow,
and (given the built objects) that no two files take symbols from each other.

    scripts/c_layers.py                    includes, folder sizes, file lengths
    scripts/c_layers.py --objs build/obj   also the symbol circles, by `nm`

A folder may include its own headers and those of folders in lower tiers, never a
peer's or a higher one's; generated headers (build/gen, build/lcmgen) are open to
rt_ctrl/ only. Exit status 1 with one line per breach.
"""
from __future__ import annotations

import argparse
import re
import subprocess
import sys
from pathlib import Path

from import_graph import cycles  # scripts/import_graph.py: the one strongly-connected-components search

ROOT = Path(__file__).resolve().parent.parent

# Lowest tier first. Folders of one tier are peers: neither includes the other.
TIERS: list[tuple[str, ...]] = [
    ("common",),                                  # config library (TOML, robot/tool/task)
    ("sim/arm", "sim/shuttle"),                   # the arm's bodies; the shuttle's flight, serve, contact
    ("sim/world",),                               # the ODE world of both, the outcome, the ctypes ABI
    ("rt_ctrl/observer",),                        # who judges a rollout (the sim's judge)
    ("rt_ctrl/hw/api",),                          # the hardware interface: state, vtable, names
    ("rt_ctrl/core",),                            # the pure controller: update, DMP, PD + gravity, safety
    ("rt_ctrl/strike", "rt_ctrl/hw/sim", "rt_ctrl/hw/can/bus", "rt_ctrl/runtime/wire"),
    ("rt_ctrl/hw/can", "rt_ctrl/runtime/loop",    # the CAN backend; the RT thread;
     "rt_ctrl/runtime/serve"),                    # the serve estimate's intake
    ("rt_ctrl/hw", "rt_ctrl/runtime/lcm"),        # the backend registry; the LCM bridge
    ("rt_ctrl/runtime",),                         # the program: main, arguments, --strike
]
# Where a quoted include that names no folder is found (besides the file's own folder).
FLAT_DIRS = {"common": "common"}
GENERATED = re.compile(r"^(wam_(channels|wire|version)\.h|wamlcm_\w+\.h)$")
MAX_FILES = 12          # .c, .cpp and .h of one folder
MAX_LINES = 450
SOURCE_EXT = {".c", ".cpp", ".h"}
INCLUDE = re.compile(r'^\s*#\s*include\s+"([^"]+)"', re.M)

TIER_OF = {folder: i for i, tier in enumerate(TIERS) for folder in tier}


def product_files() -> list[Path]:
    out = []
    for top in ("common", "sim", "rt_ctrl"):
        out += [p for p in sorted((ROOT / top).rglob("*")) if p.suffix in SOURCE_EXT]
    return out


def folder_of(p: Path) -> str:
    return p.parent.relative_to(ROOT).as_posix()


def resolve(inc: str, src: Path) -> str | None:
    """The folder (repository-relative) a quoted include names; None if generated."""
    if (src.parent / inc).is_file():
        return folder_of(src.parent / inc)
    for top in ("rt_ctrl", "sim"):
        if (ROOT / top / inc).is_file():
            return folder_of(ROOT / top / inc)
    if (ROOT / "common" / inc).is_file():
        return "common"
    if GENERATED.match(inc):
        return None
    raise LookupError(inc)


def check_includes(files: list[Path]) -> list[str]:
    bad = []
    for f in files:
        here = folder_of(f)
        if here not in TIER_OF:
            bad.append(f"{f.relative_to(ROOT)}: folder {here} is in no tier (scripts/c_layers.py TIERS)")
            continue
        for inc in INCLUDE.findall(f.read_text()):
            try:
                there = resolve(inc, f)
            except LookupError:
                bad.append(f"{f.relative_to(ROOT)}: includes \"{inc}\", found nowhere")
                continue
            if there is None:
                if not here.startswith("rt_ctrl"):
                    bad.append(f"{f.relative_to(ROOT)}: includes generated \"{inc}\" (rt_ctrl/ only)")
                continue
            if there == here:
                continue
            if TIER_OF[there] >= TIER_OF[here]:
                bad.append(f"{f.relative_to(ROOT)}: includes \"{inc}\" from {there}, "
                           f"not below {here}")
    return bad


def check_sizes(files: list[Path]) -> list[str]:
    bad, count = [], {}
    for f in files:
        count[folder_of(f)] = count.get(folder_of(f), 0) + 1
        n = f.read_text().count("\n")
        if n > MAX_LINES:
            bad.append(f"{f.relative_to(ROOT)}: {n} lines (> {MAX_LINES})")
    bad += [f"{d}/: {n} source files (> {MAX_FILES})" for d, n in sorted(count.items()) if n > MAX_FILES]
    return bad


def symbols(obj: Path) -> tuple[set[str], set[str]]:
    out = subprocess.run(["nm", "-P", str(obj)], capture_output=True, text=True, check=True).stdout
    defined, used = set(), set()
    for line in out.splitlines():
        parts = line.split()
        if len(parts) < 2:
            continue
        name, kind = parts[0], parts[1]
        if kind == "U":
            used.add(name)
        elif kind.isupper() and kind not in "W":
            defined.add(name)
    return defined, used


def check_circles(objdir: Path) -> list[str]:
    """Files (objects) that take symbols from each other, directly or round a longer loop."""
    objs = {}
    for top in ("common", "sim", "rt_ctrl"):
        for o in sorted((objdir / top).rglob("*.o")):
            src = o.relative_to(objdir).with_suffix("")
            if any((ROOT / src).with_suffix(e).is_file() for e in (".c", ".cpp")):
                objs[src.as_posix()] = symbols(o)
    owner = {s: f for f, (d, _) in objs.items() for s in d}
    edges = {f: sorted({owner[s] for s in u if s in owner and owner[s] != f})
             for f, (_, u) in objs.items()}
    # Any strongly connected component of two or more files is a circle.
    return [f"symbol circle: {' <-> '.join(c)}" for c in cycles({f: set(e) for f, e in edges.items()})]


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--objs", type=Path, help="object folder (e.g. build/obj) for the symbol check")
    a = ap.parse_args()
    files = product_files()
    bad = check_includes(files) + check_sizes(files)
    if a.objs:
        bad += check_circles(a.objs)
    for b in bad:
        print(b)
    if bad:
        return 1
    print(f"c_layers: {len(files)} files in {len({folder_of(f) for f in files})} folders, "
          f"{len(TIERS)} tiers: includes downward only, <= {MAX_FILES} files a folder, "
          f"<= {MAX_LINES} lines a file" + (", no symbol circle" if a.objs else ""))
    return 0


if __name__ == "__main__":
    sys.exit(main())
