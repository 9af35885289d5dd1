"""No import cycle inside the package: a static walk of every module's imports, and every
module imported in a fresh interpreter."""

from __future__ import annotations

import ast
import subprocess
import sys
from pathlib import Path

import cartpole_rl

ROOT = Path(cartpole_rl.__file__).parent


def _modules() -> dict[str, Path]:
    out = {}
    for path in sorted(ROOT.rglob("*.py")):
        parts = list(path.relative_to(ROOT.parent).with_suffix("").parts)
        if parts[-1] == "__init__":
            parts = parts[:-1]
        if parts[-1] != "__main__":  # runs the command line when imported
            out[".".join(parts)] = path
    return out


def _module_level_imports(path: Path, modules: dict[str, Path]) -> set[str]:
    """The package modules ``path`` imports when it is imported (not inside functions, not
    under ``if TYPE_CHECKING``)."""
    found: set[str] = set()
    for node in ast.parse(path.read_text()).body:
        if isinstance(node, ast.If) and "TYPE_CHECKING" in ast.unparse(node.test):
            continue
        statements = [node] if not isinstance(node, ast.Try) else node.body
        for statement in statements:
            if isinstance(statement, ast.Import):
                found.update(a.name for a in statement.names if a.name in modules)
            elif isinstance(statement, ast.ImportFrom) and statement.module in modules:
                found.add(statement.module)
                found.update(
                    f"{statement.module}.{a.name}"
                    for a in statement.names
                    if f"{statement.module}.{a.name}" in modules
                )
    return found


def test_the_module_import_graph_has_no_cycle() -> None:
    modules = _modules()
    graph = {name: _module_level_imports(path, modules) - {name} for name, path in modules.items()}
    assert sum(map(len, graph.values())) > 50  # the walk found the imports
    state: dict[str, str] = {}

    def visit(name: str, trail: list[str]) -> None:
        state[name] = "open"
        for target in sorted(graph[name]):
            assert state.get(target) != "open", " -> ".join([*trail, name, target])
            if target not in state:
                visit(target, [*trail, name])
        state[name] = "done"

    for name in sorted(graph):
        if name not in state:
            visit(name, [])


def test_every_module_imports_in_a_fresh_interpreter() -> None:
    names = sorted(_modules())
    code = (
        "import importlib, sys\n"
        f"for name in {names!r}:\n"
        "    importlib.import_module(name)\n"
        "print(len(sys.modules))\n"
    )
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
