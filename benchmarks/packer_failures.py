"""Where on E do the agents of the ``packer`` plan fail? Re-run a few of the plan's runs (the
record is its spec's, so the stored success rate comes back) and split each run's E test
episodes by the side of each physics constant they drew (below / above the nominal value),
and by force and pole length together. Prints JSON.

    python benchmarks/packer_failures.py > benchmarks/results/packer/failures.json
"""

from __future__ import annotations

import json
import warnings
from typing import Any

import numpy as np

from cartpole_rl.benchmark import Plan
from cartpole_rl.perturbations import Perturbation, draw_physics, episode_generator
from cartpole_rl.runs import execute

#: (agent label, env label, seed) of the runs to look into
RUNS = (("sb3-ppo", "D", 1000), ("sb3-ppo", "R", 1000), ("lqr", "D", 1000))
#: each constant's nominal value: the E ranges lie below and above it
NOMINAL = {"force_mag": 10.0, "length": 0.5, "masspole": 0.1}


def split(agent: str, env: str, seed: int) -> dict[str, Any]:
    """The E success rate of one run of the plan, overall and by the sides of the draws."""
    plan = Plan.load("packer")
    item = next(r for r in plan.runs() if (r.agent, r.env, r.seed) == (agent, env, seed))
    result = execute(item.spec)
    test = item.spec.tests["E"]
    ranges = Perturbation.preset("packer-extreme").ranges
    draws = [
        draw_physics(episode_generator(test.seed + i, "physics"), ranges)
        for i in range(test.episodes)
    ]
    success = result.tests["E"].episode_lengths >= 195
    below = {key: np.array([d[key] < value for d in draws]) for key, value in NOMINAL.items()}
    out: dict[str, Any] = {
        "E success rate": float(success.mean()),
        "stored in the plan's record": result.metrics()["test/E/success_rate"],
    }
    for key, low in below.items():
        out[key] = {"below": float(success[low].mean()), "above": float(success[~low].mean())}
    weak, short = below["force_mag"], below["length"]
    for name, mask in (
        ("weak force, short pole", weak & short),
        ("weak force, long pole", weak & ~short),
        ("strong force, short pole", ~weak & short),
        ("strong force, long pole", ~weak & ~short),
    ):
        out[name] = float(success[mask].mean())
    return out


def main() -> None:
    warnings.filterwarnings("ignore")
    print(
        json.dumps({f"{a} trained on {e}, seed {s}": split(a, e, s) for a, e, s in RUNS}, indent=1)
    )


if __name__ == "__main__":
    main()
