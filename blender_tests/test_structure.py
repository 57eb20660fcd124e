"""The add-on's modules, and lib_shading's, import one another top-down,
without circles.

Read statically from the source (every relative import, at module level or
inside a function): module A depends on B if A imports B, or imports a name
from B. The graphs of addon/ and of lib_shading/ (with its subpackages, but
not its tests) must have no cycle, and lib_shading never imports the add-on
or bpy.
"""

import ast
import os

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
ADDON = os.path.join(ROOT, "addon")
LIB = os.path.join(ROOT, "lib_shading")


def package_imports(folder: str, skip=("tests",)) -> dict:
    """``{module: set of modules it imports}`` for every ``.py`` of the
    package in ``folder`` and its subpackages (but those named in ``skip``),
    modules named by dotted path inside the package (``evaluation.sweep``);
    a package's ``__init__`` is the package's own name (``""`` at the top)."""
    sources = {}
    for here, dirs, files in os.walk(folder):
        dirs[:] = sorted(d for d in dirs if d not in skip and not d.startswith(("_", ".")))
        rel = os.path.relpath(here, folder)
        parts = [] if rel == "." else rel.split(os.sep)
        for f in files:
            if f.endswith(".py"):
                name = ".".join(parts + ([] if f == "__init__.py" else [f[:-3]]))
                sources[name] = (os.path.join(here, f), parts)
    graph = {}
    for name, (path, package) in sorted(sources.items()):
        with open(path, encoding="utf-8") as f:
            tree = ast.parse(f.read(), path)
        deps = set()
        for node in ast.walk(tree):
            if not isinstance(node, ast.ImportFrom) or node.level < 1:
                continue
            base = package[:len(package) - (node.level - 1)] if node.level - 1 <= len(package) else None
            if base is None:
                continue                                      # above the package (checked elsewhere)
            target = base + (node.module.split(".") if node.module else [])
            dotted = ".".join(target)
            if node.module:                                   # from .x import y: module (or package) x
                deps.add(dotted)
            for a in node.names:                              # from . import x, y: modules x, y
                sub = ".".join(target + [a.name])
                if sub in sources:
                    deps.add(sub)
        graph[name] = (deps & set(sources)) - {name, ""}
    return graph


def addon_imports() -> dict:
    """``{module: set of addon modules it imports}`` for every ``addon/*.py``."""
    return package_imports(ADDON)


def cycles(graph: dict) -> list:
    """The strongly connected components with more than one module (Tarjan)."""
    index, low, stack, on, out = {}, {}, [], set(), []

    def visit(v):
        index[v] = low[v] = len(index)
        stack.append(v)
        on.add(v)
        for w in sorted(graph[v]):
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
                out.append(sorted(comp))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return out


def test_the_graph_is_read_from_the_source():
    graph = addon_imports()
    assert "shade" in graph["operators"] and "blender_io" in graph["shade"]


def test_the_addon_has_no_import_cycles():
    assert cycles(addon_imports()) == []


def test_the_lib_shading_graph_is_read_from_the_source():
    graph = package_imports(LIB)
    assert {"surface", "raster", "margin", "relight"} <= graph["bake"]
    assert {"bake", "render", "evaluation.analytic", "evaluation.metrics"} <= graph["evaluation.sweep"]   # ``from ..`` and ``from .``
    assert "evaluation.sweep" in graph["evaluation.charts"]
    assert not any(name.startswith("tests") for name in graph)


def test_lib_shading_has_no_import_cycles():
    assert cycles(package_imports(LIB)) == []


def test_the_cycle_finder_finds_a_cycle():
    assert cycles({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == [["a", "b", "c"]]


def test_lib_shading_never_imports_the_addon_or_bpy():
    lib = os.path.join(ROOT, "lib_shading")
    for folder, _dirs, files in os.walk(lib):
        for f in files:
            if not f.endswith(".py"):
                continue
            path = os.path.join(folder, f)
            with open(path, encoding="utf-8") as src:
                tree = ast.parse(src.read(), path)
            for node in ast.walk(tree):
                names = ([a.name for a in node.names] if isinstance(node, ast.Import)
                         else [node.module or ""] if isinstance(node, ast.ImportFrom) else [])
                for n in names:
                    assert n.split(".")[0] not in ("bpy", "addon"), (path, n)
                if isinstance(node, ast.ImportFrom) and node.level >= 2 and folder == lib:
                    raise AssertionError(f"{path} imports from outside lib_shading")
