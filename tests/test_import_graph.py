"""No import circle among the project's modules, also through function-level imports.

Every module under src/ is parsed with ``ast``; each ``import``/``from ... import`` anywhere in it
(module level, inside a function, under ``if TYPE_CHECKING:``) is an edge to the project module it
names: the longest dotted prefix that is a file under src/ (``from envs.smax import world`` names
``envs.smax.world``, ``from envs import REGISTRY`` names ``envs``). A package's ``__init__`` is an
edge only where it is named, not for every module below it: Python runs it first, but a submodule
that needs it back is the usual shape of a registry, not a circle of this code's making.
"""
from __future__ import annotations

import ast
from pathlib import Path

SRC = Path(__file__).resolve().parents[1] / "src"


def module_name(path: Path) -> str:
    """``src/envs/smax/world.py`` -> ``envs.smax.world``; ``src/envs/__init__.py`` -> ``envs``."""
    parts = path.relative_to(SRC).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def project_modules() -> dict[str, Path]:
    return {module_name(path): path for path in sorted(SRC.rglob("*.py")) if "__pycache__" not in path.parts}


def imported_names(tree: ast.AST, module: str, is_package: bool) -> set[str]:
    """The dotted names every import statement in ``tree`` asks for; ``from a import b`` asks for
    ``a.b``, which ``resolve`` takes for module ``a.b`` where that exists, else for ``a``."""
    names: set[str] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            names.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom):
            if node.level:  # relative: from the module's package, one level up per extra dot
                package = module.split(".") if is_package else module.split(".")[:-1]
                base = ".".join(package[:len(package) - node.level + 1] + ([node.module] if node.module else []))
            else:
                base = node.module or ""
            names.update(base if alias.name == "*" else f"{base}.{alias.name}" for alias in node.names)
    return names


def resolve(name: str, modules: dict[str, Path]) -> str | None:
    """The longest leading part of ``name`` that is a project module, or None."""
    parts = name.split(".")
    for end in range(len(parts), 0, -1):
        candidate = ".".join(parts[:end])
        if candidate in modules:
            return candidate
    return None


def import_graph() -> dict[str, set[str]]:
    """Project module -> the project modules it imports (itself excluded)."""
    modules = project_modules()
    graph = {}
    for module, path in modules.items():
        tree = ast.parse(path.read_text(encoding="utf-8"))
        targets = {resolve(name, modules) for name in imported_names(tree, module, path.name == "__init__.py")}
        graph[module] = {t for t in targets if t is not None and t != module}
    return graph


def cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """One circle per strongly connected component of more than one module (Tarjan), each as
    a path ``a -> b -> ... -> a`` through the component."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    components: list[list[str]] = []

    def visit(node: str) -> None:
        index[node] = low[node] = len(index)
        stack.append(node)
        on_stack.add(node)
        for target in sorted(graph.get(node, ())):
            if target not in index:
                visit(target)
                low[node] = min(low[node], low[target])
            elif target in on_stack:
                low[node] = min(low[node], index[target])
        if low[node] == index[node]:
            component = []
            while True:
                member = stack.pop()
                on_stack.discard(member)
                component.append(member)
                if member == node:
                    break
            if len(component) > 1:
                components.append(sorted(component))

    for node in sorted(graph):
        if node not in index:
            visit(node)
    return [circle_through(graph, set(c)) for c in components]


def circle_through(graph: dict[str, set[str]], component: set[str]) -> list[str]:
    """A shortest path from the component's first module back to itself, inside the component."""
    start = min(component)
    paths = {start: [start]}
    frontier = [start]
    while frontier:
        following = []
        for node in frontier:
            for target in sorted(graph[node] & component):
                if target == start:
                    return paths[node] + [start]
                if target not in paths:
                    paths[target] = paths[node] + [target]
                    following.append(target)
        frontier = following
    return sorted(component)


def test_the_rule_finds_a_circle():
    assert cycles({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == [["a", "b", "c", "a"]]
    assert cycles({"a": {"b"}, "b": set()}) == []


def test_the_rule_reads_function_level_relative_and_type_checking_imports():
    source = ("from typing import TYPE_CHECKING\nfrom .world import W\nif TYPE_CHECKING:\n    from envs import smax\n"
              "def f():\n    from sweeps import plan\n    import utils.config\n")
    names = imported_names(ast.parse(source), "envs.smax.spawn", is_package=False)
    assert names == {"typing.TYPE_CHECKING", "envs.smax.world.W", "envs.smax", "sweeps.plan", "utils.config"}
    modules = project_modules()
    assert [resolve(name, modules) for name in ("envs.smax.world.W", "envs.smax", "sweeps.plan", "typing.Any")] == [
        "envs.smax.world", "envs.smax", "sweeps.plan", None]


def test_no_import_circle_among_project_modules():
    found = cycles(import_graph())
    assert not found, "import circles:\n  " + "\n  ".join(" -> ".join(c) for c in found)
