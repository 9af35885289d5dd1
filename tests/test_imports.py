"""No import cycle inside the package: a static walk of every module's imports, and every
module imported in a fresh interpreter.

The walk counts every ``import`` statement of a module wherever it is: at module level, inside
a function or method (run later, but a cycle all the same), in a ``try`` and under
``if TYPE_CHECKING`` (a type-only import still ties the two modules). How a name resolves:

- a package is its ``__init__``: ``from cartpole_rl.training import train`` is an edge to
  ``cartpole_rl.training``, and ``from cartpole_rl.tuning import writer`` one to
  ``cartpole_rl.tuning`` and one to ``cartpole_rl.tuning.writer``;
- ``import a.b.c`` is an edge to ``a.b.c`` only, not to the packages ``a`` and ``a.b`` that
  Python runs first: a package ``__init__`` that re-exports its submodules is the normal
  shape, and counting the way back would make each such re-export a cycle. A submodule that
  imports its own package's ``__init__`` (``from cartpole_rl import make_agent`` in
  ``cartpole_rl/training/loop.py``) is an edge, and a cycle;
- relative imports are resolved against the module's package.

Imports made by name at run time (``importlib.import_module``) are not statements and are not
walked.
"""

from __future__ import annotations

import ast
import itertools
import subprocess
import sys
from pathlib import Path

import cartpole_rl

ROOT = Path(cartpole_rl.__file__).parent


def _modules() -> dict[str, Path]:
    """Every module of the package by dotted name; a package by its name, as its ``__init__``."""
    out = {}
    for path in sorted(ROOT.rglob("*.py")):
        parts = list(path.relative_to(ROOT.parent).with_suffix("").parts)
        if parts[-1] == "__init__":
            parts = parts[:-1]
        out[".".join(parts)] = path
    return out


def _imports(source: str, name: str, is_package: bool, modules: set[str]) -> dict[str, int]:
    """The package modules that module ``name`` imports anywhere in ``source``, each with the
    line of its first import."""
    package = name.split(".") if is_package else name.split(".")[:-1]
    found: dict[str, int] = {}

    def add(target: str, line: int) -> None:
        if target in modules and target != name:
            found.setdefault(target, line)

    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.Import):
            for alias in node.names:
                add(alias.name, node.lineno)
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                parent = package[: len(package) - (node.level - 1)]
                base = ".".join([*parent, *([node.module] if node.module else [])])
            add(base, node.lineno)
            for alias in node.names:
                add(f"{base}.{alias.name}", node.lineno)
    return found


def _graph() -> dict[str, dict[str, int]]:
    modules = _modules()
    names = set(modules)
    return {
        name: _imports(path.read_text(), name, path.name == "__init__.py", names)
        for name, path in modules.items()
    }


def _cycles(graph: dict[str, dict[str, int]]) -> list[list[str]]:
    """One shortest cycle through each strongly connected part of ``graph`` with more than one
    module, as ``[a, b, ..., a]``."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    parts: list[set[str]] = []

    def connect(node: str) -> None:  # Tarjan's algorithm
        index[node] = low[node] = len(index)
        stack.append(node)
        for target in sorted(graph[node]):
            if target not in index:
                connect(target)
                low[node] = min(low[node], low[target])
            elif target in stack:
                low[node] = min(low[node], index[target])
        if low[node] == index[node]:
            part = set()
            while True:
                member = stack.pop()
                part.add(member)
                if member == node:
                    break
            if len(part) > 1:
                parts.append(part)

    for node in sorted(graph):
        if node not in index:
            connect(node)
    return [_shortest_cycle(graph, part) for part in parts]


def _shortest_cycle(graph: dict[str, dict[str, int]], part: set[str]) -> list[str]:
    start = min(part)
    paths = {start: [start]}
    frontier = [start]
    while frontier:
        following = []
        for node in frontier:
            for target in sorted(graph[node]):
                if target == start:
                    return [*paths[node], start]
                if target in part and target not in paths:
                    paths[target] = [*paths[node], target]
                    following.append(target)
        frontier = following
    raise AssertionError(f"no cycle through {start}")  # pragma: no cover - part is a cycle


def _shown(graph: dict[str, dict[str, int]], cycle: list[str]) -> str:
    steps = [f"{a} (line {graph[a][b]})" for a, b in itertools.pairwise(cycle)]
    return " -> ".join([*steps, cycle[-1]])


def test_the_walk_finds_function_level_type_checking_and_relative_imports() -> None:
    modules = {"p", "p.a", "p.b", "p.c", "p.sub", "p.sub.d"}
    source = (
        "from typing import TYPE_CHECKING\n"
        "if TYPE_CHECKING:\n    from p.b import B\n"
        "def f():\n    import p.c\n"
        "from .sub import d\n"
    )
    assert _imports(source, "p.a", False, modules) == {"p.b": 3, "p.c": 5, "p.sub": 6, "p.sub.d": 6}
    assert _imports("from . import a\n", "p", True, modules) == {"p.a": 1}
    graph = {"p.a": {"p.b": 3}, "p.b": {"p.c": 1}, "p.c": {"p.a": 2, "p.b": 4}, "p.d": {}}
    assert _cycles(graph) == [["p.a", "p.b", "p.c", "p.a"]]
    assert _shown(graph, ["p.b", "p.c", "p.b"]) == "p.b (line 1) -> p.c (line 4) -> p.b"


def test_the_module_import_graph_has_no_cycle() -> None:
    graph = _graph()
    assert sum(map(len, graph.values())) > 50  # the walk found the imports
    found = [_shown(graph, cycle) for cycle in _cycles(graph)]
    assert not found, "import cycles:\n" + "\n".join(found)


def test_every_module_imports_in_a_fresh_interpreter() -> None:
    names = sorted(name for name in _modules() if not name.endswith(".__main__"))
    code = (
        "import importlib, sys\n"
        f"for name in {names!r}:\n"
        "    importlib.import_module(name)\n"
        "print(len(sys.modules))\n"
    )
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
