"""No import circles in the product's Python packages (scripts/import_graph.py): every
import counts, inside functions too, and a package's `__init__` is a module like any other."""

from __future__ import annotations

import importlib.util
import sys
import tomllib
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def _tool():  # type: ignore[no-untyped-def]
    spec = importlib.util.spec_from_file_location("import_graph", ROOT / "scripts" / "import_graph.py")
    assert spec is not None and spec.loader is not None
    mod = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = mod
    spec.loader.exec_module(mod)
    return mod


ig = _tool()


def product_packages() -> list[str]:
    """Every top-level folder holding an `__init__.py` (a new package is scanned without
    being listed here), under the name it is installed as, and lcmtypes as wamlcm."""
    mapped = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"].get("package-dir", {})
    name_of = {folder: name for name, folder in mapped.items()}
    specs = ["lcmtypes=wamlcm"]
    for d in sorted(p for p in ROOT.iterdir() if p.is_dir() and (p / "__init__.py").is_file()):
        if d.name in ("tests", "build", ".venv"):
            continue
        specs.append(f"{d.name}={name_of[d.name]}" if d.name in name_of else d.name)
    return specs


def test_the_product_has_no_import_circle() -> None:
    specs = product_packages()
    assert {"learner", "can_mock", "lcmtypes=wamlcm"} <= set(specs)
    graph = ig.import_graph(ig.scan(ROOT, specs))
    assert len(graph) > 50 and sum(map(len, graph.values())) > 100  # the scan found the code
    found = ig.cycles(graph)
    assert not found, "import circles:\n" + "\n".join(" <-> ".join(c) for c in found)


def test_the_wam_subpackages_are_layers() -> None:
    """learner.wam's folders by concern use each other one way only (strike, config, batch,
    store, pool, play, train; docs/architecture.md)."""
    graph = ig.import_graph(ig.scan(ROOT, ["learner"]))

    def folder(m: str) -> str | None:
        parts = m.split(".")
        return ".".join(parts[:3]) if len(parts) >= 3 and parts[1] == "wam" else None

    layers: dict[str, set[str]] = {}
    for m, targets in graph.items():
        if folder(m) is not None:
            layers.setdefault(folder(m), set()).update(
                f for f in map(folder, targets) if f is not None and f != folder(m))
    assert {"learner.wam.train", "learner.wam.store", "learner.wam.pool"} <= set(layers)
    assert not ig.cycles(layers), ig.cycles(layers)


def _tree(tmp_path: Path, files: dict[str, str]) -> dict[str, set[str]]:
    for rel, text in files.items():
        p = tmp_path / rel
        p.parent.mkdir(parents=True, exist_ok=True)
        p.write_text(text)
    return ig.import_graph(ig.scan(tmp_path, ["pkg"]))


def test_imports_inside_functions_and_relative_ones_count(tmp_path: Path) -> None:
    g = _tree(tmp_path, {
        "pkg/__init__.py": "",
        "pkg/a.py": "def f():\n    from pkg.b import g\n",
        "pkg/sub/__init__.py": "",
        "pkg/sub/c.py": "from .. import a\nfrom . import d\nimport numpy\n",
        "pkg/sub/d.py": "",
        "pkg/b.py": "from typing import TYPE_CHECKING\nif TYPE_CHECKING:\n    from .sub.c import x\n",
    })
    assert g["pkg.a"] == {"pkg.b"} and g["pkg.b"] == {"pkg.sub.c"} and g["pkg.sub.c"] == {"pkg.a", "pkg.sub.d"}
    assert ig.cycles(g) == [["pkg.a", "pkg.b", "pkg.sub.c"]]


def test_an_init_that_imports_a_submodule_taking_names_from_it_is_a_circle(tmp_path: Path) -> None:
    g = _tree(tmp_path, {
        "pkg/__init__.py": "from pkg.core import run\nNAME = 1\n",
        "pkg/core.py": "from pkg import NAME\n",
        "pkg/other.py": "import pkg.core\n",
    })
    assert ig.cycles(g) == [["pkg", "pkg.core"]]
    assert g["pkg.other"] == {"pkg.core"}  # the parent __init__ an import runs on the way is no edge


@pytest.mark.parametrize("text", ["import pkg.b\n", "from pkg import b\n", "from . import b\n", "from .b import x\n"])
def test_every_spelling_of_an_import_is_the_same_edge(tmp_path: Path, text: str) -> None:
    g = _tree(tmp_path, {"pkg/__init__.py": "", "pkg/a.py": text, "pkg/b.py": ""})
    assert g["pkg.a"] == {"pkg.b"}
