"""README's measured tables, generated: each block between ``<!-- benchmark PLAN ENV -->``
and ``<!-- /benchmark -->`` is the table of ENV in ``benchmarks/results/PLAN/results.json``
(the committed report of ``cartpole-rl benchmark PLAN --report benchmarks/results/PLAN``);
ENV ``generalization`` is the report's Packer et al. table (a ``packer_table`` plan's).

    python benchmarks/readme_tables.py          # rewrite README.md's blocks
    python benchmarks/readme_tables.py --check  # exit 1 if README.md and the reports differ
"""

from __future__ import annotations

import argparse
import json
import re
import sys
from pathlib import Path

from cartpole_rl.benchmark.generalization import generalization_markdown
from cartpole_rl.benchmark.report import markdown_tables

ROOT = Path(__file__).resolve().parent.parent
BLOCK = re.compile(r"(<!-- benchmark (\S+) (\S+) -->\n)(.*?)(<!-- /benchmark -->)", re.S)


def spliced(readme: str, results: Path = ROOT / "benchmarks" / "results") -> str:
    """``readme`` with every block replaced by its report's table."""

    def table(match: re.Match[str]) -> str:
        plan, env = match.group(2), match.group(3)
        path = results / plan / "results.json"
        if not path.exists():
            print(f"{path}: no report yet; its README block is left as it is", file=sys.stderr)
            return match.group(0)
        return match.group(1) + tables(json.loads(path.read_text()))[env] + match.group(5)

    return BLOCK.sub(table, readme)


def tables(data: dict) -> dict[str, str]:
    """A report's tables by env label, and its Packer et al. table as ``generalization``."""
    found = markdown_tables(data)
    if data.get("generalization"):
        reference = data.get("reference")
        found["generalization"] = generalization_markdown(data["generalization"], reference)
    return found


def blocks(readme: str) -> list[tuple[str, str]]:
    """The ``(plan, env)`` of each block."""
    return [(m.group(2), m.group(3)) for m in BLOCK.finditer(readme)]


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--check", action="store_true")
    args = parser.parse_args(argv)
    path = ROOT / "README.md"
    text = path.read_text()
    new = spliced(text)
    if args.check:
        if new != text:
            print(
                "README.md's benchmark tables differ from the reports; run "
                "python benchmarks/readme_tables.py",
                file=sys.stderr,
            )
            return 1
        return 0
    path.write_text(new)
    print(f"{len(blocks(text))} tables written", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
