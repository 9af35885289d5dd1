"""Write the whole hostile corpus into a directory, one folder per ``corpus_*`` module.

Run from ``tests/``: ``python -m hostile.generate /tmp/hostile`` prints each case's command.
"""

from __future__ import annotations

import importlib
import pkgutil
import sys
from pathlib import Path

import hostile


def write_corpus(root: Path) -> dict[str, list]:
    """Every corpus module's cases, written under ``root/<module>/``."""
    cases = {}
    for info in sorted(pkgutil.iter_modules(hostile.__path__), key=lambda m: m.name):
        if not info.name.startswith("corpus_"):
            continue
        module = importlib.import_module(f"hostile.{info.name}")
        directory = root / info.name
        directory.mkdir(parents=True, exist_ok=True)
        cases[info.name] = module.write_cases(directory)
    return cases


if __name__ == "__main__":
    root = Path(sys.argv[1] if len(sys.argv) > 1 else "hostile-corpus")
    for module, module_cases in write_corpus(root).items():
        for case in module_cases:
            print(f"{module}/{case.name}: cartpole-rl {' '.join(case.args)}")
