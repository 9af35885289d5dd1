"""``cartpole-rl list``: the registered agents, their parameters, presets and search spaces."""

from __future__ import annotations

import argparse
from typing import Any

from cartpole_rl.cli._common import print_json, print_table


def add_parser(sub: Any) -> None:
    parser = sub.add_parser("list", help="list the registered agents")
    parser.add_argument("--kind", choices=("controller", "learner", "framework"))
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    parser.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    from cartpole_rl.agents import list_agents
    from cartpole_rl.spaces import space_to_dict

    specs = list_agents(args.kind)
    if args.json:
        print_json(
            {
                "agents": [
                    {
                        "name": s.name,
                        "kind": s.kind,
                        "summary": s.summary,
                        "defaults": dict(s.defaults),
                        "space": space_to_dict(s.space),
                        "params": s.params.schema(),
                        "presets": {k: v.to_dict() for k, v in s.presets.items()},
                    }
                    for s in specs
                ]
            }
        )
        return 0
    rows = [
        (
            s.name,
            s.kind,
            s.summary,
            ", ".join(s.presets) or "-",
            ", ".join(f"{k}={v}" for k, v in s.defaults.items()) or "-",
        )
        for s in specs
    ]
    print_table(rows, ("agent", "kind", "summary", "presets", "defaults"))
    return 0
