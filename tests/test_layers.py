"""The import structure stays a hierarchy: no import cycle anywhere in ``ddpgfd_core`` (imports inside functions
count too), the book's support modules import no chapter, and a chapter imports no other chapter (the modules of
one chapter, ``chNN_...``, ``chNN_..._figures``, ``chNN_..._results``, may import each other)."""

from __future__ import annotations

import ast
import os
import re

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
PACKAGE = os.path.join(ROOT, "ddpgfd_core")
CHAPTER = re.compile(r"^ddpgfd_core\.book\.(ch\d\d)_")


def modules() -> dict[str, str]:
    found = {}
    for folder, _, files in os.walk(PACKAGE):
        for name in files:
            if name.endswith(".py"):
                path = os.path.join(folder, name)
                module = os.path.relpath(path, ROOT)[:-3].replace(os.sep, ".")
                found[module.removesuffix(".__init__")] = path
    return found


def import_graph() -> dict[str, set[str]]:
    """module -> the ddpgfd_core modules it imports (``from a.b import c`` counts as a.b.c where that is a module)."""
    mods = modules()
    graph = {}
    for module, path in mods.items():
        with open(path) as f:
            tree = ast.parse(f.read())
        out = set()
        for node in ast.walk(tree):
            if isinstance(node, ast.ImportFrom) and node.level == 0 and (node.module or "").startswith("ddpgfd_core"):
                subs = {f"{node.module}.{a.name}" for a in node.names} & mods.keys()
                out |= subs or {node.module}
            elif isinstance(node, ast.Import):
                out |= {a.name for a in node.names if a.name.startswith("ddpgfd_core")}
        graph[module] = {m for m in out if m in mods and m != module}
    return graph


def cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """The strongly connected components with more than one module (Tarjan)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    found: list[list[str]] = []

    def visit(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        on_stack.add(v)
        for w in sorted(graph[v]):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            component = []
            while True:
                w = stack.pop()
                on_stack.discard(w)
                component.append(w)
                if w == v:
                    break
            if len(component) > 1:
                found.append(sorted(component))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return found


def test_the_cycle_finder_finds_a_cycle():
    assert cycles({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == [["a", "b", "c"]]
    assert cycles({"a": {"b"}, "b": set()}) == []


def test_no_import_cycle_in_the_package():
    graph = import_graph()
    assert len(graph) > 30 and "ddpgfd_core.analysis.statistics" in graph
    assert cycles(graph) == []


def test_book_support_modules_import_no_chapter_and_chapters_no_other_chapter():
    graph = import_graph()
    for module, imports in graph.items():
        if not module.startswith("ddpgfd_core.book."):
            continue
        own = CHAPTER.match(module)
        for target in imports:
            other = CHAPTER.match(target)
            if other is None:
                continue
            assert own is not None, f"the support module {module} imports the chapter {target}"
            assert own.group(1) == other.group(1), f"{module} imports another chapter's module {target}"
    # the library below the book never imports it
    for module, imports in graph.items():
        if not module.startswith("ddpgfd_core.book") and module != "ddpgfd_core.cli":
            assert not any(t.startswith("ddpgfd_core.book") for t in imports), f"{module} imports the book"


LAYERS: tuple[tuple[str, ...], ...] = (
    ("ddpgfd_core.machine", "ddpgfd_core.envs"),
    ("ddpgfd_core", "ddpgfd_core.config", "ddpgfd_core.migrate"),
    ("ddpgfd_core.algo",),
    ("ddpgfd_core.presets",),
    ("ddpgfd_core.run",),
    ("ddpgfd_core.analysis",),
    ("ddpgfd_core.book",),
    ("ddpgfd_core.cli",),
    ("ddpgfd_core.__main__",),
)
"""The package's layers, lowest first: a module imports modules of its own group (its package's siblings) or of
a lower layer, never of a higher one nor of another group of the same layer."""


def group_of(module: str) -> tuple[int, str]:
    """(layer, group) of a module: the longest group name that is the module or a package above it."""
    best: tuple[int, str] | None = None
    for layer, groups in enumerate(LAYERS):
        for group in groups:
            if module == group or (group != "ddpgfd_core" and module.startswith(group + ".")):
                if best is None or len(group) > len(best[1]):
                    best = (layer, group)
    assert best is not None, f"{module} is in no layer of tests/test_layers.py: add it to LAYERS"
    return best


def upward_imports(graph: dict[str, set[str]]) -> list[str]:
    found = []
    for module, imports in sorted(graph.items()):
        layer, group = group_of(module)
        for target in sorted(imports):
            t_layer, t_group = group_of(target)
            if t_layer > layer or (t_layer == layer and t_group != group):
                found.append(f"{module} -> {target}")
    return found


def test_the_layer_check_finds_an_upward_import():
    graph = {"ddpgfd_core.algo.agent": {"ddpgfd_core.run.build"}, "ddpgfd_core.run.build": {"ddpgfd_core.algo.agent"}}
    assert upward_imports(graph) == ["ddpgfd_core.algo.agent -> ddpgfd_core.run.build"]
    assert upward_imports({"ddpgfd_core.config": {"ddpgfd_core"}}) == ["ddpgfd_core.config -> ddpgfd_core"]


def test_every_import_points_down_the_layers():
    graph = import_graph()
    assert {group_of(m)[1] for m in graph} == {g for groups in LAYERS for g in groups}  # every layer has modules
    assert upward_imports(graph) == []
