"""Sample efficiency of every learner on CartPole-v0: episodes to solve over seeds, as JSON.

Each learner trains with its default params and default budget from ``seed`` = F..F+N-1 until
solved (mean return >= 195 over 100 consecutive *training* episodes, every episode it plays
counted). Per learner: median and max ``episodes_to_solve`` (unsolved runs count as the
budget, and make ``max`` null), seeds solved, median wall time, and the per-seed figures.

    python benchmarks/sample_efficiency.py [--seeds 10] [--first-seed 0] [--env CartPole-v0]
        [--learners a,b] [--set key=value ...]
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import warnings
from typing import Any

from cartpole_rl import list_agents, make_agent
from cartpole_rl.cli._common import parse_assignments
from cartpole_rl.training import train

#: The issue's targets: median episodes to solve, with every seed solved.
TARGETS = {
    "random-search": 10,
    "hill-climbing": 20,
    "cem": 60,
    "q-learning": 100,
    "sarsa": 150,
    "reinforce": 300,
}


def measure(name: str, env: str, seeds: int, first: int = 0, **params: Any) -> dict:
    per_seed = []
    for seed in range(first, first + seeds):
        agent = make_agent(name, **params)
        result = train(agent, env, seed=seed)
        per_seed.append(
            {
                "seed": seed,
                "solved": result.solved,
                "episodes_to_solve": result.episodes_to_solve,
                "train_episodes": result.n_episodes,
                "wall_time_s": round(result.wall_time_s, 3),
            }
        )
        print(f"{name} seed {seed}: {per_seed[-1]}", file=sys.stderr)
    budget = make_agent(name, **params).default_budget
    counted = [r["episodes_to_solve"] if r["solved"] else budget for r in per_seed]
    solved = sum(r["solved"] for r in per_seed)
    median = statistics.median(counted)
    target = TARGETS.get(name)
    return {
        "median_episodes_to_solve": median,
        "max_episodes_to_solve": max(counted) if solved == seeds else None,
        "seeds_solved": solved,
        "seeds": seeds,
        "median_wall_time_s": round(statistics.median(r["wall_time_s"] for r in per_seed), 3),
        "target_median": target,
        "meets_target": target is not None and solved == seeds and median <= target,
        "params": dict(make_agent(name, **params).params),
        "runs": per_seed,
    }


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=10)
    parser.add_argument("--first-seed", type=int, default=0)
    parser.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                        help="a param of every learner measured (YAML value)")  # fmt: skip
    parser.add_argument("--env", default="CartPole-v0")
    parser.add_argument("--learners", help="comma-separated names (default: every learner)")
    args = parser.parse_args(argv)
    warnings.filterwarnings("ignore", message=".*out of date.*")
    names = args.learners.split(",") if args.learners else [s.name for s in list_agents("learner")]
    params = parse_assignments(args.set)
    results = {
        name: measure(name, args.env, args.seeds, args.first_seed, **params) for name in names
    }
    seeds = {"first": args.first_seed, "count": args.seeds}
    json.dump({"env": args.env, "seeds": seeds, "learners": results}, sys.stdout, indent=2)
    sys.stdout.write("\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
