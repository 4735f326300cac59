"""Layout rules: the benchmarks use the package (and bench/), never the tests."""

from __future__ import annotations

import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def test_bench_does_not_import_or_run_tests() -> None:
    files = [p for p in sorted((ROOT / "bench").rglob("*")) if p.is_file() and p.suffix in (".py", ".sh", ".c", "")]
    assert files
    bad = []
    for p in files:
        for n, line in enumerate(p.read_text(errors="replace").splitlines(), 1):
            if re.search(r"\b(from|import)\s+tests\b|\btests/[\w/]+\.py\b|\btests\.(hil|learner|integration)\b", line):
                bad.append(f"{p.relative_to(ROOT)}:{n}: {line.strip()}")
    assert not bad, "\n".join(bad)


def test_channel_names_come_from_the_generated_module() -> None:
    """LCM channel names are written once (lcmtypes/channels.toml); Python code uses
    wamlcm.channels. Prose (docstrings, comments) may name them; code may not."""
    pattern = re.compile(r"""f?["']WAM_(RESULT|STATUS|SAMPLE_|STATE_)[^"'<]*["']""")
    bad = []
    for top in ("learner", "can_mock", "bench", "tests"):
        for p in sorted((ROOT / top).rglob("*.py")):
            if p.name == "test_channels.py":  # tests the generator on literal input
                continue
            for n, line in enumerate(p.read_text().splitlines(), 1):
                code = line.split("#", 1)[0]
                if pattern.search(code) and not code.lstrip().startswith(('"""', "- ", "'")):
                    bad.append(f"{p.relative_to(ROOT)}:{n}: {line.strip()}")
    assert not bad, "\n".join(bad)


PY_PACKAGES = ("learner", "can_mock", "wampaths", "lcmtypes")
MAX_PY_FILES = 12   # .py files of one folder, __init__.py included (as scripts/c_layers.py for C)
MAX_PY_LINES = 450


def _py_folders() -> dict[Path, list[Path]]:
    folders: dict[Path, list[Path]] = {}
    for top in PY_PACKAGES:
        for p in sorted((ROOT / top).rglob("*.py")):
            if "__pycache__" not in p.parts:
                folders.setdefault(p.parent, []).append(p)
    return folders


def test_every_python_folder_holds_at_most_twelve_modules_of_at_most_450_lines() -> None:
    """A folder a newcomer can read at a glance: the limit new code meets by finding its
    folder (or making one), not by growing the nearest module."""
    folders = _py_folders()
    assert ROOT / "learner" / "wam" / "train" in folders  # the scan sees the subpackages
    bad = [f"{d.relative_to(ROOT)}/: {len(fs)} .py files (> {MAX_PY_FILES})"
           for d, fs in folders.items() if len(fs) > MAX_PY_FILES]
    for fs in folders.values():
        for p in fs:
            n = len(p.read_text().splitlines())
            if n > MAX_PY_LINES:
                bad.append(f"{p.relative_to(ROOT)}: {n} lines (> {MAX_PY_LINES})")
    assert not bad, "\n".join(bad)
