"""The wrappers inside torchrl: a ``GymWrapper`` rollout of a discretised, solved-checked env.

python examples/wrappers_torchrl.py [--steps N]
"""

from __future__ import annotations

import argparse

import gymnasium as gym
import torch
from torchrl.envs import GymWrapper

import cartpole_rl  # noqa: F401  (registers cartpole_rl/... env ids)
from cartpole_rl.wrappers import BoundedDiscretizeObservation, SolvedCheck


def main(argv: list[str] | None = None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=200, help="rollout length (200)")
    args = parser.parse_args(argv)
    gym_env = SolvedCheck(
        BoundedDiscretizeObservation(
            gym.make("cartpole_rl/CartPole-v1", length=0.75), bins=(1, 1, 6, 12)
        ),
        window=5,
    )
    env = GymWrapper(gym_env)
    env.set_seed(0)
    torch.manual_seed(0)
    rollout = env.rollout(args.steps, break_when_any_done=False)  # random actions
    rewards = rollout["next", "reward"]
    ends = rollout["next", "done"].sum().item()
    print(
        f"rollout {tuple(rollout.batch_size)}: {ends} episode ends, reward sum {rewards.sum():.0f}"
    )
    print(f"SolvedCheck: {gym_env.n_episodes} episodes, rolling mean {gym_env.rolling_mean:.1f}")
    env.close()
    return {"steps": rollout.batch_size[0], "episodes": gym_env.n_episodes}


if __name__ == "__main__":
    main()
