"""``cartpole-rl space``: an agent's search space, as a table, as JSON, or for ``optuna ask``.

``--optuna`` prints exactly what ``optuna ask --search-space`` takes: ``{param:
distribution_to_json(...)}`` of the distributions a sweep of the agent asks its trials from.
"""

from __future__ import annotations

import argparse
import json
from typing import Any

from cartpole_rl.cli._common import print_json, print_table


def add_parser(sub: Any) -> None:
    parser = sub.add_parser(
        "space",
        help="show an agent's search space (--optuna: for `optuna ask --search-space`)",
        description="The agent's default search space from the registry, the one a sweep of it "
        "samples. --optuna prints the JSON that `optuna ask --search-space` takes, so a shell "
        "loop of `optuna ask` / `cartpole-rl evaluate --params -` / `optuna tell` runs the "
        "same study as `cartpole-rl sweep`.",
    )
    parser.add_argument("agent", help="registered agent name (see `cartpole-rl list`)")
    output = parser.add_mutually_exclusive_group()
    output.add_argument(
        "--optuna",
        action="store_true",
        help="print {param: optuna.distributions.distribution_to_json(...)}, the JSON of "
        "`optuna ask --search-space`",
    )
    output.add_argument("--json", action="store_true", help="print one JSON object")
    parser.set_defaults(run=run)


def optuna_search_space(agent: str) -> dict[str, Any]:
    """``{param: distribution_to_json(...) decoded}``: ``optuna ask --search-space``'s JSON."""
    from optuna.distributions import distribution_to_json

    from cartpole_rl.tuning.space import StudySpace

    distributions = StudySpace.build([agent], where="space").distributions()
    return {name: json.loads(distribution_to_json(d)) for name, d in distributions.items()}


def _range(entry: Any) -> str:
    data = entry.to_dict()
    if "choice" in data:
        return "{" + ", ".join(map(str, data["choice"])) + "}"
    low, high = data.get("float") or data["int"]
    return f"[{low}, {high}]"


def run(args: argparse.Namespace) -> int:
    from cartpole_rl.agents import get_spec
    from cartpole_rl.spaces import space_to_dict

    spec = get_spec(args.agent)  # an unknown name: exit 2 with "did you mean"
    if args.optuna:
        print_json(optuna_search_space(spec.name))
        return 0
    if args.json:
        print_json(
            {
                "agent": spec.name,
                "space": space_to_dict(spec.space),
                "defaults": {key: spec.defaults[key] for key in spec.space},
                "valid": {key: str(valid) for key, valid in spec.params.valid_ranges().items()},
            }
        )
        return 0
    if not spec.space:
        print(f"{spec.name} has no search space (nothing to tune).")
        return 0
    rows = []
    valid = spec.params.valid_ranges()
    for name, entry in spec.space.items():
        data = entry.to_dict()
        kind = next(k for k in ("float", "int", "choice") if k in data)
        log = ("yes" if data["log"] else "no") if "log" in data else "-"
        allowed = str(valid[name]) if name in valid else "-"
        rows.append((name, kind, _range(entry), log, spec.defaults[name], allowed))
    print_table(rows, ("name", "type", "range", "log", "default", "valid"))
    return 0
