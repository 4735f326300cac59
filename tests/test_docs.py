"""Documents that hold: every relative link and every file named in backticks in the
repository's Markdown resolves inside the repository, and no page cites files that are
not part of it."""

from __future__ import annotations

import re
import unicodedata
from functools import lru_cache
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
SKIP_DIRS = {".git", ".venv", "build", "runs", ".pytest_cache", "node_modules", "__pycache__"}
# Outputs and system paths a page may name that are not repository files.
GENERATED_PREFIXES = ("build/", "runs/", ".venv/", "/", "~", "$", "<", "PREFIX/", "share/", "../")
SOURCE_EXTS = {"md", "c", "h", "cpp", "py", "sh", "lcm", "toml", "cff", "txt", "yml", "yaml", "json", "png",
               "csv", "sqlite", "xml", "log", "so", "a", "pth", "whl"}
# Files outside the repository, which the docs must not cite; the facts they held
# are in docs/references.md and the pages that use them.
FOREIGN = [re.compile(p) for p in (r"\bDESIGN\.md\b", r"\becosystem\.md\b", r"\breference/\w+\.md\b",
                                   r"\bwam_can\.md\b", r"\bseed-paper\.txt\b", r"\bstyle-anchors\.md\b",
                                   r"(?<![\w./-])/work/", r"\bshared/reference\b")]

LINK = re.compile(r"(?<!!)\[[^\]]*\]\(([^)\s]+)(?:\s+\"[^\"]*\")?\)|!\[[^\]]*\]\(([^)\s]+)\)")
CODE = re.compile(r"`([^`\n]+)`")
FENCE = re.compile(r"^(```|~~~).*?^\1", re.M | re.S)
PATHLIKE = re.compile(r"^[A-Za-z0-9_.\-/{},*]+$")


def markdown_files() -> list[Path]:
    out = []
    for p in ROOT.rglob("*.md"):
        if not SKIP_DIRS.intersection(p.relative_to(ROOT).parts[:-1]):
            out.append(p)
    return sorted(out)


@lru_cache(maxsize=None)
def basenames() -> frozenset[str]:
    names = set()
    for p in ROOT.rglob("*"):
        rel = p.relative_to(ROOT)
        if p.is_file() and not SKIP_DIRS.intersection(rel.parts[:-1]):
            names.add(p.name)
    return frozenset(names)


@lru_cache(maxsize=None)
def top_level() -> frozenset[str]:
    """Names at the repository's top: a path starting with one is a path of ours."""
    return frozenset(p.name for p in ROOT.iterdir() if p.name not in SKIP_DIRS)


def slug(heading: str) -> str:
    """GitHub's anchor of a heading: lower case, punctuation dropped, spaces to '-'."""
    h = re.sub(r"[`*_]|\[([^\]]*)\]\([^)]*\)", lambda m: m.group(1) or "", heading.strip().lower())
    h = "".join(c for c in h if c in " -" or unicodedata.category(c)[0] in "LNM")
    return h.replace(" ", "-")


@lru_cache(maxsize=None)
def anchors(md: Path) -> frozenset[str]:
    text = FENCE.sub("", md.read_text())
    seen: dict[str, int] = {}
    out = set()
    for m in re.finditer(r"^#{1,6}\s+(.*?)\s*#*\s*$", text, re.M):
        s = slug(m.group(1))
        n = seen.get(s, 0)
        seen[s] = n + 1
        out.add(s if n == 0 else f"{s}-{n}")
    return frozenset(out)


def expand(path: str) -> list[str]:
    """`a/b.{c,h}` -> a/b.c, a/b.h."""
    m = re.search(r"\{([^{}]*)\}", path)
    if not m:
        return [path]
    return [q for alt in m.group(1).split(",") for q in expand(path[:m.start()] + alt + path[m.end():])]


def resolves(md: Path, path: str) -> bool:
    for p in expand(path):
        bases = (ROOT, md.parent)
        if "*" in p:
            if not any(list(b.glob(p)) for b in bases):
                return False
        elif not any((b / p).exists() for b in bases):
            return False
    return True


def file_refs(md: Path) -> list[str]:
    """Backticked spans that name a repository file or directory."""
    text = FENCE.sub("", md.read_text())
    refs = []
    for m in CODE.finditer(text):
        s = m.group(1).strip().rstrip(":,.")
        if not PATHLIKE.match(s) or s.startswith(GENERATED_PREFIXES) or "//" in s:
            continue
        alt = re.fullmatch(r"(.+)\.(\w+)/\.(\w+)", s)  # `loop.c/.h`: loop.c and loop.h
        if alt:
            refs += [f"{alt.group(1)}.{alt.group(2)}", f"{alt.group(1)}.{alt.group(3)}"]
            continue
        if re.fullmatch(r"[A-Z][A-Z_]*", s.split("/", 1)[0]) and "/" in s:
            continue  # a placeholder directory: `OUT/guest.log`, `DIR/workers/`
        ext = s.rsplit(".", 1)[-1] if "." in s.rsplit("/", 1)[-1] else ""
        if "/" in s:
            if ext and ext not in SOURCE_EXTS:
                continue  # e.g. a dotted name such as `learner.wam.task`
            if s.split("/", 1)[0] not in top_level():
                continue  # another project's file (`src/products/puck.cpp`), a unit (`N·m/s`)
            refs.append(s)
        elif ext in {"c", "h", "cpp", "py", "sh", "lcm"} and "*" not in s:
            refs.append(s)  # a bare source file name: some file of that name must exist
            # (bare .md/.toml/.json names are often outputs or a user's copy: `summary.md`)
    return refs


MD_FILES = markdown_files()
IDS = [str(p.relative_to(ROOT)) for p in MD_FILES]


def test_there_are_pages() -> None:
    assert len(MD_FILES) >= 10 and ROOT / "README.md" in MD_FILES


@pytest.mark.parametrize("md", MD_FILES, ids=IDS)
def test_relative_links_resolve(md: Path) -> None:
    bad = []
    for m in LINK.finditer(FENCE.sub("", md.read_text())):
        target = m.group(1) or m.group(2)
        if re.match(r"^[a-z][a-z0-9+.-]*:", target):  # http:, https:, mailto:
            continue
        path, _, frag = target.partition("#")
        dest = (md.parent / path).resolve() if path else md
        if not dest.exists():
            bad.append(f"{target}: no such file")
        elif frag and dest.suffix == ".md" and frag not in anchors(dest):
            bad.append(f"{target}: no heading #{frag} in {dest.relative_to(ROOT)}")
    assert not bad, f"{md.relative_to(ROOT)}: " + "; ".join(bad)


@pytest.mark.parametrize("md", MD_FILES, ids=IDS)
def test_file_references_resolve(md: Path) -> None:
    bad = []
    for ref in file_refs(md):
        if "/" in ref:
            if not resolves(md, ref):
                bad.append(ref)
        elif ref not in basenames():
            bad.append(ref)
    assert not bad, f"{md.relative_to(ROOT)} names files that are not in the repository: {sorted(set(bad))}"


@pytest.mark.parametrize("md", MD_FILES, ids=IDS)
def test_no_foreign_files_cited(md: Path) -> None:
    text = md.read_text()
    hits = [f"line {text.count(chr(10), 0, m.start()) + 1}: {m.group(0)}" for pat in FOREIGN
            for m in pat.finditer(text)]
    assert not hits, f"{md.relative_to(ROOT)} cites files outside the repository: {hits}"


def test_checker_catches_what_it_should(tmp_path: Path) -> None:
    """The checks fail on a missing file, a missing anchor and a foreign file."""
    page = ROOT / "docs" / "architecture.md"
    assert resolves(page, "rt_ctrl/hw/can/bus/wam_can.{c,h}") and resolves(page, "sim/arm/*.c")
    assert not resolves(page, "rt_ctrl/nothing_here.c") and not resolves(page, "rt_ctrl/hw/can/bus/wam_can.{c,x}")
    assert slug("Where it differs from the design") == "where-it-differs-from-the-design"
    refs = ROOT / "docs" / "references.md"
    assert "gravity-test-vectors" in anchors(refs) and "no-such-section" not in anchors(refs)
    assert slug("`learner train`: the run store") == "learner-train-the-run-store"
    fake = tmp_path / "x.md"
    fake.write_text("see `docs/none.md`, `DESIGN.md` and `rt_ctrl/main.c`; `learner.wam.task`; `N·m/s`; "
                    "`loop.c/.h`; `OUT/guest.log`; `nothing.c`; `src/products/puck.cpp`")
    assert file_refs(fake) == ["docs/none.md", "rt_ctrl/main.c", "loop.c", "loop.h", "nothing.c"]
    assert "nothing.c" not in basenames() and "loop.h" in basenames()
    assert any(p.search(fake.read_text()) for p in FOREIGN)


def test_license_matches_the_spdx_headers() -> None:
    text = (ROOT / "LICENSE").read_text()
    assert text.startswith("MIT License") and "The wam-risk authors" in text
    c_files = [p for top in ("common", "rt_ctrl", "sim") for p in (ROOT / top).rglob("*")
               if p.suffix in (".c", ".h", ".cpp")]
    assert c_files
    no_header = [str(p.relative_to(ROOT)) for p in c_files
                 if "SPDX-License-Identifier: MIT" not in p.read_text().split("\n", 1)[0]]
    assert not no_header, f"C files without the MIT SPDX header: {no_header}"


def test_citation_cites_the_paper_and_the_project() -> None:
    import tomllib

    import yaml

    cff = yaml.safe_load((ROOT / "CITATION.cff").read_text())
    assert cff["cff-version"] == "1.2.0" and cff["type"] == "software" and cff["license"] == "MIT"
    assert cff["authors"] == [{"name": "The wam-risk authors"}]
    assert cff["version"] == tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]["version"]
    for paper in (cff["preferred-citation"], *cff["references"]):
        assert paper["title"] == "Entropic Risk Measure in Policy Search"
        assert [a["family-names"] for a in paper["authors"]] == ["Nass", "Belousov", "Peters"]
        assert paper["year"] == 2019 and "IROS" in paper["collection-title"]
