"""The import graph of the package, read with ``ast`` (nothing is imported).

docs/architecture.md states it: no circle, counting the imports inside functions too,
and the package's own modules imported at module top, but for the few deferred imports
it names. A new import inside a function, or a new circle, fails here with its place.
"""

from __future__ import annotations

import ast
from pathlib import Path

PKG = Path(__file__).resolve().parents[1] / "tvof_control"
NAME = PKG.name

# Own-module imports inside functions outside plotting/, app/ and exercises/ (the
# presentation layer, which has its own .plot() conveniences): module -> functions.
DEFERRED = {
    "synthesis.deferred": {"load_lmi", "load_spectral", "load_bracket"},  # cvxpy, spectral
    "simulation.kernels": {"kernels"},                   # the numba kernels on first use
    "simulation.results": {"plot"},                      # Simulation.plot()
    "analysis.roots": {"plot"},                          # CharacteristicRoots/TopologyRoots.plot()
    "analysis.delays": {"plot"},                         # DelayStudy.plot()
}
PRESENTATION = ("plotting", "app", "exercises")


def _modname(path: Path) -> str:
    rel = path.relative_to(PKG.parent).with_suffix("")
    parts = list(rel.parts)
    if parts[-1] == "__init__":
        parts = parts[:-1]
    return ".".join(parts)


def _imports():
    """(module, function or None, target module) of every import of the package's own."""
    modules = {_modname(p): p for p in PKG.rglob("*.py") if "__pycache__" not in p.parts}
    out = []
    for mod, path in modules.items():
        tree = ast.parse(path.read_text(encoding="utf-8"))
        owner = {}
        for fn in ast.walk(tree):
            if isinstance(fn, (ast.FunctionDef, ast.AsyncFunctionDef)):
                for node in ast.walk(fn):
                    owner.setdefault(id(node), fn.name)  # walk order: outermost first
        for node in ast.walk(tree):
            if isinstance(node, ast.Import):
                targets = [a.name for a in node.names if a.name.split(".")[0] == NAME]
            elif isinstance(node, ast.ImportFrom):
                if node.level:
                    base = mod.split(".")
                    if path.name != "__init__.py":
                        base = base[:-1]
                    base = base[: len(base) - (node.level - 1)]
                    t = ".".join(base + ([node.module] if node.module else []))
                else:
                    t = node.module or ""
                if t.split(".")[0] != NAME:
                    continue
                targets = [f"{t}.{a.name}" if f"{t}.{a.name}" in modules else t
                           for a in node.names]
            else:
                continue
            for t in targets:
                while t not in modules and "." in t:
                    t = t.rsplit(".", 1)[0]
                if t != mod:
                    out.append((mod, owner.get(id(node)), t))
    return modules, out


def _cycles(edges: dict[str, set[str]]) -> list[list[str]]:
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on: set[str] = set()
    found = []

    def visit(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        on.add(v)
        for w in edges.get(v, ()):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                found.append(sorted(comp))

    for v in sorted(edges):
        if v not in index:
            visit(v)
    return found


def test_the_import_graph_has_no_circle_counting_imports_inside_functions():
    modules, imports = _imports()
    assert len(modules) > 100 and len(imports) > 300      # the walk sees the package
    edges: dict[str, set[str]] = {}
    for mod, _, target in imports:
        edges.setdefault(mod, set()).add(target)
    assert _cycles(edges) == []
    # the check finds a circle when there is one
    assert _cycles({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == [["a", "b", "c"]]


def test_own_modules_are_imported_at_module_top_but_for_the_deferred_ones():
    _, imports = _imports()
    inner: dict[str, set[str]] = {}
    for mod, fn, _ in imports:
        short = mod.split(".", 1)[1] if "." in mod else ""
        if fn is None or short.split(".")[0] in PRESENTATION:
            continue
        inner.setdefault(short, set()).add(fn)
    assert inner == DEFERRED
