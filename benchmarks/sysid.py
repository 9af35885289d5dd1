"""``sysid-lqr`` on three CartPoles over seeds: episodes to solve and exploration, as JSON.

For each env (CartPole-v0, CartPole-v1, and ``cartpole_rl/CartPole-v1`` with ``length=1.0,
masspole=0.3``) and each seed, ``sysid-lqr`` with its default params trains from that seed
until solved (the training-episode rule: mean return >= the env's threshold over 100
consecutive training episodes, every episode counted). Per env: median and max
``episodes_to_solve`` (unsolved runs make ``max`` null), whether every seed is 0, and the
median and max exploration timesteps (random-action steps before the identified model took
over). The defaults were tuned on seeds 0-4; the report uses 100-119.

    python benchmarks/sysid.py [--first-seed 100] [--seeds 20] > sysid.json
"""

from __future__ import annotations

import os

# one BLAS thread: the Riccati solve after every episode is many times slower with a thread
# pool on a loaded machine; set before numpy is imported
for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import argparse  # noqa: E402
import json  # noqa: E402
import statistics  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
import warnings  # noqa: E402
from typing import Any  # noqa: E402

from cartpole_rl import make_agent  # noqa: E402
from cartpole_rl.evaluation import make_env  # noqa: E402
from cartpole_rl.training import train  # noqa: E402

#: (label, env id, env kwargs)
ENVS = (
    ("CartPole-v0", "CartPole-v0", {}),
    ("CartPole-v1", "CartPole-v1", {}),
    (
        "cartpole_rl/CartPole-v1 length=1.0 masspole=0.3",
        "cartpole_rl/CartPole-v1",
        {"length": 1.0, "masspole": 0.3},
    ),
)
#: the issue's budget of random-action timesteps, in all
EXPLORATION_TARGET = 50


def measure(env_id: str, kwargs: dict[str, Any], seeds: range) -> dict[str, Any]:
    """Train one ``sysid-lqr`` per seed on a fresh env; the figures over seeds."""
    runs = []
    for seed in seeds:
        agent = make_agent("sysid-lqr", seed=seed)
        env = make_env(env_id, **kwargs)
        try:
            result = train(agent, env, seed=seed)
        finally:
            env.close()
        runs.append({
            "seed": seed,
            "episodes_to_solve": result.episodes_to_solve,
            "exploration_steps": result.extras["exploration_steps"],
            "train_episodes": result.n_episodes,
            "episodes_below_threshold": int((result.episode_returns < result.threshold).sum()),
            "wall_time_s": round(result.wall_time_s, 3),
        })  # fmt: skip
        print(f"{env_id} {kwargs or ''} {runs[-1]}", file=sys.stderr)
    solved = [r["episodes_to_solve"] for r in runs if r["episodes_to_solve"] is not None]
    exploration = [r["exploration_steps"] for r in runs]
    return {
        "seeds": [seeds.start, seeds.stop - 1],
        "seeds_solved": len(solved),
        "median_episodes_to_solve": statistics.median(solved) if solved else None,
        "max_episodes_to_solve": max(solved) if len(solved) == len(runs) else None,
        "all_zero": len(solved) == len(runs) and not any(solved),
        "median_exploration_steps": statistics.median(exploration),
        "max_exploration_steps": max(exploration),
        "exploration_within_target": max(exploration) <= EXPLORATION_TARGET,
        "runs": runs,
    }


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--first-seed", type=int, default=100)
    parser.add_argument("--seeds", type=int, default=20)
    args = parser.parse_args(argv)
    warnings.filterwarnings("ignore", message=r".*CartPole-v0 is out of date")
    seeds = range(args.first_seed, args.first_seed + args.seeds)
    start = time.perf_counter()
    report = {label: measure(env_id, kwargs, seeds) for label, env_id, kwargs in ENVS}
    for label, row in report.items():
        print(
            f"{label}: episodes to solve median {row['median_episodes_to_solve']}, max "
            f"{row['max_episodes_to_solve']}, all zero: {row['all_zero']}; exploration "
            f"timesteps median {row['median_exploration_steps']}, max "
            f"{row['max_exploration_steps']}",
            file=sys.stderr,
        )
    print(json.dumps({"agent": "sysid-lqr", "wall_time_s": round(time.perf_counter() - start, 1),
                      "envs": report}, indent=2))  # fmt: skip
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
