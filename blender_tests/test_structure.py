"""The add-on's modules import one another top-down, without circles.

Read statically from the source (every relative import, at module level or
inside a function): module A depends on B if A imports B, or imports a name
from B. The graph of addon/ must have no cycle, and lib_shading never
imports the add-on or bpy.
"""

import ast
import os

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
ADDON = os.path.join(ROOT, "addon")


def addon_imports() -> dict:
    """``{module: set of addon modules it imports}`` for every ``addon/*.py``."""
    modules = {f[:-3] for f in os.listdir(ADDON) if f.endswith(".py")}
    graph = {}
    for name in sorted(modules):
        with open(os.path.join(ADDON, name + ".py"), encoding="utf-8") as f:
            tree = ast.parse(f.read(), name)
        deps = set()
        for node in ast.walk(tree):
            if not isinstance(node, ast.ImportFrom) or node.level != 1:
                continue
            if node.module:                                   # from .x import y
                deps.add(node.module.split(".")[0])
            else:                                             # from . import x, y
                deps.update(a.name for a in node.names)
        graph[name] = (deps & modules) - {name, "__init__"}
    return graph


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
