"""``sysid-swingup`` after one episode against ``energy-swingup`` on the true physics, as JSON.

For each swing-up env (``cartpole_rl/CartPoleSwingUp-v0`` nominal, and with ``length=1.0,
masspole=0.3``) and each seed, ``sysid-swingup`` with its default params trains for exactly one
episode from that seed (its random exploration steps, the fit, then the swing-up for the rest of
the episode), and is evaluated on the same held-out episodes as ``energy-swingup`` designed on
the env's true physics (the anchor, in the same run). Per seed: the mean return and its
difference from the anchor's (percent), the exploration steps and the interaction they took
(seconds of simulated time), the largest relative error of the identified constants, the median
time to upright, and in how many episodes its return equals the anchor's exactly. Per env: how
many seeds came within 2% of the anchor, the worst difference, and the medians of both agents'
times to upright.

Nothing was tuned for this: ``sysid-swingup`` runs ``energy-swingup``'s defaults (tuned on
episodes 1000-1099, benchmarks/swingup_tuning.py); its ``explore_steps`` and ``max_condition``
were chosen from the fits' condition numbers on exploration seeds 0-4 and checked on seeds
100-109 against evaluation episodes 0-99; the tests use seeds 0-5. The report uses seeds
2000-2019 and evaluation episodes 5000-5099.

    python benchmarks/sysid_swingup.py [--first-seed 2000] [--seeds 20] [--eval-seed 5000] \\
        > benchmarks/results/sysid/swingup.json
"""

from __future__ import annotations

import os

# one BLAS thread: the tiny least-squares and Riccati solves are slower with a thread pool
for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import argparse  # noqa: E402
import json  # noqa: E402
import statistics  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
from typing import Any  # noqa: E402

import numpy as np  # noqa: E402

from cartpole_rl import evaluate, make_agent  # noqa: E402
from cartpole_rl.envs.physics import CartPolePhysics  # noqa: E402
from cartpole_rl.evaluation import make_env  # noqa: E402
from cartpole_rl.training import train  # noqa: E402

ENV_ID = "cartpole_rl/CartPoleSwingUp-v0"
#: (label, env kwargs)
ENVS = (("swing-up", {}), ("swing-up-long-heavy", {"length": 1.0, "masspole": 0.3}))
#: the constants the agent identifies (force_mag is given to it)
CONSTANTS = ("gravity", "masscart", "masspole", "length", "tau")
#: the issue's target: mean return within this fraction of energy-swingup's
TOLERANCE = 0.02


def _median(values: list[float]) -> float | None:
    finite = [v for v in values if np.isfinite(v)]
    return statistics.median(values) if len(finite) > len(values) / 2 else None


def one_seed(kwargs: dict[str, Any], seed: int, episodes: int, eval_seed: int) -> dict[str, Any]:
    """Train ``sysid-swingup`` for one episode from ``seed``; evaluate it."""
    agent = make_agent("sysid-swingup", seed=seed)
    env = make_env(ENV_ID, **kwargs)
    try:
        training = train(agent, env, 1, seed=seed, stop_when_solved=False)
        true = CartPolePhysics.from_env(env)  # read here, for the comparison only
    finally:
        env.close()
    found = agent.identified_physics()
    result = evaluate(agent, make_env(ENV_ID, **kwargs), episodes, eval_seed)
    assert result.upright_steps is not None
    errors = (
        {name: abs(getattr(found, name) / getattr(true, name) - 1) for name in CONSTANTS}
        if found is not None
        else None
    )
    return {
        "seed": seed,
        "mean_return": result.mean_return,
        "exploration_steps": agent.exploration_steps,
        "exploration_s": round(agent.exploration_steps * true.tau, 3),
        "first_episode_return": float(training.episode_returns[0]),
        "first_episode_length": int(training.episode_lengths[0]),
        "max_relative_error": None if errors is None else max(errors.values()),
        "worst_constant": None if errors is None else max(errors, key=errors.__getitem__),
        "time_to_upright_steps": result.time_to_upright,
        "episodes_never_upright": int(np.isinf(result.upright_steps).sum()),
        "episodes_off_track": int((result.episode_lengths < 500).sum()),
        "returns": result.episode_returns,
    }


def measure(kwargs: dict[str, Any], seeds: range, episodes: int, eval_seed: int) -> dict[str, Any]:
    """The anchor (energy-swingup on the true physics) and one sysid-swingup run per seed."""
    env = make_env(ENV_ID, **kwargs)
    anchor = evaluate(make_agent("energy-swingup"), env, episodes, eval_seed)
    tau = CartPolePhysics.from_env(env).tau  # seconds per step, to report times in seconds
    runs = []
    for seed in seeds:
        run = one_seed(kwargs, seed, episodes, eval_seed)
        run["difference_pct"] = 100 * (run["mean_return"] / anchor.mean_return - 1)
        run["episodes_equal_to_anchor"] = int(np.sum(run.pop("returns") == anchor.episode_returns))
        runs.append(run)
        print(f"{kwargs or 'nominal'} {run}", file=sys.stderr)
    within = [abs(r["difference_pct"]) <= 100 * TOLERANCE for r in runs]
    ours = _median([r["time_to_upright_steps"] for r in runs])
    theirs = anchor.time_to_upright
    return {
        "seeds": [seeds.start, seeds.stop - 1],
        "eval_episodes": [eval_seed, eval_seed + episodes - 1],
        "energy_swingup_mean_return": anchor.mean_return,
        "energy_swingup_time_to_upright_s": None if theirs is None else theirs * tau,
        "seeds_within_2pct": sum(within),
        "all_within_2pct": all(within),
        "worst_difference_pct": max((r["difference_pct"] for r in runs), key=abs),
        "median_mean_return": statistics.median(r["mean_return"] for r in runs),
        "median_time_to_upright_s": None if ours is None else ours * tau,
        "max_exploration_steps": max(r["exploration_steps"] for r in runs),
        "max_exploration_s": max(r["exploration_s"] for r in runs),
        "max_relative_error": max(r["max_relative_error"] or np.inf for r in runs),
        "runs": runs,
    }


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--first-seed", type=int, default=2000)
    parser.add_argument("--seeds", type=int, default=20)
    parser.add_argument("--episodes", type=int, default=100)
    parser.add_argument("--eval-seed", type=int, default=5000)
    args = parser.parse_args(argv)
    seeds = range(args.first_seed, args.first_seed + args.seeds)
    start = time.perf_counter()
    report = {
        label: measure(kwargs, seeds, args.episodes, args.eval_seed) for label, kwargs in ENVS
    }
    for label, row in report.items():
        print(
            f"{label}: {row['seeds_within_2pct']}/{args.seeds} seeds within 2% of "
            f"energy-swingup ({row['energy_swingup_mean_return']:.2f}), worst "
            f"{row['worst_difference_pct']:+.3f}%; exploration <= {row['max_exploration_s']} s; "
            f"time to upright {row['median_time_to_upright_s']} s (energy-swingup "
            f"{row['energy_swingup_time_to_upright_s']} s)",
            file=sys.stderr,
        )
    print(json.dumps({"agent": "sysid-swingup", "training_episodes": 1,
                      "wall_time_s": round(time.perf_counter() - start, 1),
                      "envs": report}, indent=2))  # fmt: skip
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
