"""Wrapper speed, as ratios against anchors measured in the same run; prints one JSON object.

1. Discretisation per observation: ours (``BoundedDiscretizeObservation.observation`` one at a
   time, and ``Discretizer.flat`` on a batch) vs Gymnasium's ``DiscretizeObservation``, on
   envs both accept (MountainCar, and CartPole with its observation space clipped to our
   default bounds). Goal: ours >= 10x faster.
2. Steps per second of a wrapped CartPole (discretisation + solved check, and with recording
   too) vs the raw env, same actions. Goal: within 25% of raw.

    python benchmarks/wrappers.py [--observations N] [--steps N] [--repeats R]
"""

from __future__ import annotations

import argparse
import json
from collections.abc import Callable

import gymnasium as gym
import numpy as np
from _timing import best_time
from gymnasium import spaces
from gymnasium.wrappers import DiscretizeObservation

from cartpole_rl import make_agent
from cartpole_rl.wrappers import (
    BoundedDiscretizeObservation,
    RecordEpisodes,
    SolvedCheck,
    record_agent,
)
from cartpole_rl.wrappers.discretize import Discretizer


def clipped_cartpole() -> gym.Env:
    env = gym.make("CartPole-v1")
    d = Discretizer.cartpole()
    env.unwrapped.observation_space = spaces.Box(
        d.low.astype(np.float32), d.high.astype(np.float32), dtype=np.float32
    )
    return env


def discretisation(name: str, make: Callable[[], gym.Env], bins, n: int, repeats: int) -> dict:
    theirs = DiscretizeObservation(make(), bins=bins)
    ours = BoundedDiscretizeObservation(make(), bins=bins)
    rng = np.random.default_rng(0)
    low, high = theirs.low, theirs.high
    batch = rng.uniform(low, high, size=(n, len(low))).astype(np.float32)
    rows = list(batch)
    t_theirs = best_time(lambda: [theirs.observation(o) for o in rows], repeats)[0] / n
    t_ours = best_time(lambda: [ours.observation(o) for o in rows], repeats)[0] / n
    t_batch = best_time(lambda: ours.discretizer.flat(batch), repeats)[0] / n
    agree = np.mean([theirs.observation(o) == ours.observation(o) for o in rows[:2000]])
    return {
        "env": name,
        "bins": list(bins) if not isinstance(bins, int) else bins,
        "gymnasium_us_per_obs": t_theirs * 1e6,
        "ours_us_per_obs": t_ours * 1e6,
        "ours_batch_us_per_obs": t_batch * 1e6,
        "speedup_single": t_theirs / t_ours,
        "speedup_batch": t_theirs / t_batch,
        "same_index_fraction": float(agree),
    }


def steps_per_second(
    makers: dict[str, Callable[[], gym.Env]], actions: list[int], repeats: int
) -> dict[str, float]:
    """Steps/s of each env on the same actions, runs interleaved so load hits all alike."""
    envs = {name: make() for name, make in makers.items()}

    def run(env: gym.Env) -> None:
        env.reset(seed=0)
        for action in actions:
            *_, terminated, truncated, _ = env.step(action)
            if terminated or truncated:
                env.reset()

    best = dict.fromkeys(envs, float("inf"))
    for _ in range(repeats):
        for name, env in envs.items():
            best[name] = min(best[name], best_time(lambda env=env: run(env), 1)[0])
    for env in envs.values():
        env.close()
    return {name: len(actions) / seconds for name, seconds in best.items()}


def main(argv: list[str] | None = None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--observations", type=int, default=20_000)
    parser.add_argument("--steps", type=int, default=20_000)
    parser.add_argument("--repeats", type=int, default=5)
    args = parser.parse_args(argv)
    results = {
        "discretisation": [
            discretisation(
                "MountainCar-v0",
                lambda: gym.make("MountainCar-v0"),
                20,
                args.observations,
                args.repeats,
            ),
            discretisation(
                "CartPole-v1 (clipped Box)",
                clipped_cartpole,
                (1, 1, 6, 12),
                args.observations,
                args.repeats,
            ),
        ]
    }
    random_actions = np.random.default_rng(0).integers(0, 2, size=args.steps).tolist()
    # long episodes: the actions of LQR's 500-step episode from reset(seed=0), repeated
    lqr = record_agent(make_agent("lqr"), "CartPole-v1", seed=0).actions
    long_actions = (lqr * (args.steps // len(lqr) + 1))[: args.steps]
    bins = (1, 1, 6, 12)
    makers = {
        "raw": lambda: gym.make("CartPole-v1"),
        "discretize": lambda: BoundedDiscretizeObservation(gym.make("CartPole-v1"), bins),
        "solved": lambda: SolvedCheck(gym.make("CartPole-v1")),
        "discretize+solved": lambda: SolvedCheck(
            BoundedDiscretizeObservation(gym.make("CartPole-v1"), bins)
        ),
        "discretize+solved+record(memory)": lambda: SolvedCheck(
            BoundedDiscretizeObservation(RecordEpisodes(gym.make("CartPole-v1")), bins)
        ),
    }
    for label, actions in (("random_actions", random_actions), ("lqr_episodes", long_actions)):
        speeds = steps_per_second(makers, actions, args.repeats)
        results[f"steps_per_second_{label}"] = speeds
        results[f"vs_raw_{label}"] = {
            name: value / speeds["raw"] for name, value in speeds.items() if name != "raw"
        }
    wrapped = min(
        results[f"vs_raw_{k}"]["discretize+solved"] for k in ("random_actions", "lqr_episodes")
    )
    worst = min(r["speedup_single"] for r in results["discretisation"])
    results["goals"] = {
        "discretisation_10x_single": worst >= 10,
        "discretisation_10x_batch": min(r["speedup_batch"] for r in results["discretisation"])
        >= 10,
        "wrapped_within_25pct": wrapped >= 0.75,
    }
    print(json.dumps(results, indent=2))
    return results


if __name__ == "__main__":
    main()
