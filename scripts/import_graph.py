#!/usr/bin/env python3
"""The import graph of Python packages, read with `ast`, and its circles.

    scripts/import_graph.py learner can_mock lcmtypes=wamlcm     # exit 1 if there is a circle
    scripts/import_graph.py --edges learner                      # every edge, one per line

Each argument is a folder of the repository, scanned recursively; `DIR=NAME` scans DIR as
the package NAME it is installed as (lcmtypes/*.py become wamlcm.*). What counts:

- every `import` and `from ... import` statement anywhere in a file: at the top, inside
  functions and methods, under `if TYPE_CHECKING:` and in `try:` blocks alike (an import
  that runs late is still a dependency);
- relative imports resolved against the file's package (`from . import x` in a/b/c.py is
  a.b.x; in a/b/__init__.py too);
- `from a.b import c` is an edge to the module a.b.c when there is one, else to a.b (a name
  taken from a/b/__init__.py); `import a.b.c` and `from a.b.c import x` are edges to
  a.b.c;
- only edges between scanned modules; the standard library and other packages are left out.

`__init__.py` is the module named after its package (a/b/__init__.py is a.b) and takes part
like any other: a package whose `__init__` imports its submodules and a submodule that
takes a name from the package (`from a.b import name`, `import a.b`) is a circle. The
parents a Python import runs on the way (importing a.b.c executes a/__init__.py and
a/b/__init__.py) are not edges: nothing is taken from them, and counting them would make
every `__init__` that imports a submodule circular with all of that submodule's siblings.

A circle is a strongly connected component of more than one module (Tarjan's algorithm);
a module importing itself is ignored.
"""

from __future__ import annotations

import argparse
import ast
import sys
from collections.abc import Iterable
from pathlib import Path

__all__ = ["modules_of", "import_graph", "cycles", "main"]

SKIP_DIRS = {"__pycache__", ".venv", "build"}


def modules_of(root: Path, folder: str, name: str | None = None) -> dict[str, Path]:
    """{dotted module name: file} of every .py file under root/folder (package `name`,
    default the folder's own name)."""
    base = root / folder
    pkg = name or folder.replace("/", ".")
    out: dict[str, Path] = {}
    for p in sorted(base.rglob("*.py")):
        rel = p.relative_to(base)
        if any(part in SKIP_DIRS for part in rel.parts):
            continue
        parts = [pkg, *rel.with_suffix("").parts]
        if parts[-1] == "__init__":
            parts = parts[:-1]
        out[".".join(parts)] = p
    return out


def _package_of(module: str, path: Path) -> str:
    """The package a relative import in `module` starts from."""
    return module if path.name == "__init__.py" else module.rpartition(".")[0]


def _targets(node: ast.AST, module: str, path: Path, known: set[str]) -> Iterable[str]:
    if isinstance(node, ast.Import):
        for alias in node.names:
            yield alias.name
        return
    assert isinstance(node, ast.ImportFrom)
    if node.level:
        base = _package_of(module, path)
        for _ in range(node.level - 1):
            base = base.rpartition(".")[0]
        src = f"{base}.{node.module}" if node.module else base
    else:
        src = node.module or ""
    for alias in node.names:
        sub = f"{src}.{alias.name}"
        yield sub if sub in known else src


def _resolve(target: str, known: set[str]) -> str | None:
    """The scanned module a dotted import names: itself, else its longest known prefix
    (`import a.b.c` where only a.b is scanned as a module file); None outside the scan."""
    t = target
    while t:
        if t in known:
            return t
        t = t.rpartition(".")[0]
    return None


def import_graph(mods: dict[str, Path]) -> dict[str, set[str]]:
    """{module: the scanned modules it imports}."""
    known = set(mods)
    graph: dict[str, set[str]] = {m: set() for m in mods}
    for m, path in mods.items():
        tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
        for node in ast.walk(tree):
            if isinstance(node, (ast.Import, ast.ImportFrom)):
                for t in _targets(node, m, path, known):
                    r = _resolve(t, known)
                    if r is not None and r != m:
                        graph[m].add(r)
    return graph


def cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """The strongly connected components of more than one module, each sorted, in order."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    on_stack: set[str] = set()
    stack: list[str] = []
    found: list[list[str]] = []
    counter = 0
    for start in sorted(graph):
        if start in index:
            continue
        # Iterative Tarjan: (node, iterator over its successors) frames.
        work = [(start, iter(sorted(graph[start])))]
        index[start] = low[start] = counter
        counter += 1
        stack.append(start)
        on_stack.add(start)
        while work:
            v, it = work[-1]
            advanced = False
            for w in it:
                if w not in index:
                    index[w] = low[w] = counter
                    counter += 1
                    stack.append(w)
                    on_stack.add(w)
                    work.append((w, iter(sorted(graph[w]))))
                    advanced = True
                    break
                if w in on_stack:
                    low[v] = min(low[v], index[w])
            if advanced:
                continue
            work.pop()
            if work:
                low[work[-1][0]] = min(low[work[-1][0]], low[v])
            if low[v] == index[v]:
                comp = []
                while True:
                    w = stack.pop()
                    on_stack.discard(w)
                    comp.append(w)
                    if w == v:
                        break
                if len(comp) > 1:
                    found.append(sorted(comp))
    return sorted(found)


def scan(root: Path, specs: Iterable[str]) -> dict[str, Path]:
    """The modules of every `DIR` or `DIR=NAME` in specs."""
    mods: dict[str, Path] = {}
    for spec in specs:
        folder, _, name = spec.partition("=")
        mods.update(modules_of(root, folder.rstrip("/"), name or None))
    return mods


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("packages", nargs="+", metavar="DIR[=NAME]", help="folders to scan (default name: the folder's)")
    ap.add_argument("--root", type=Path, default=Path(__file__).resolve().parents[1], help="repository root")
    ap.add_argument("--edges", action="store_true", help="print every edge (module -> module)")
    args = ap.parse_args(argv)
    graph = import_graph(scan(args.root, args.packages))
    if args.edges:
        for m in sorted(graph):
            for t in sorted(graph[m]):
                print(f"{m} -> {t}")
    found = cycles(graph)
    for comp in found:
        print("circle: " + " <-> ".join(comp))
    print(f"{len(graph)} modules, {sum(map(len, graph.values()))} edges, {len(found)} circles", file=sys.stderr)
    return 1 if found else 0


if __name__ == "__main__":
    sys.exit(main())
