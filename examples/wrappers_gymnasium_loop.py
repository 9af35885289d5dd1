"""The wrappers in a plain Gymnasium loop: a longer pole, a Q-table, a solved check, a replay.

Builds ``cartpole_rl/CartPole-v0`` with a 1.0 m half-pole, discretises it into the notebook's
``(1, 1, 6, 12)`` bins, trains a small Q-table with an ordinary loop while ``SolvedCheck``
reports the rolling mean, records the last episodes, replays them and writes a GIF.

    python examples/wrappers_gymnasium_loop.py [OUT_DIR] [--episodes N]
"""

from __future__ import annotations

import argparse
import math
import tempfile
from pathlib import Path

import gymnasium as gym
import numpy as np

import cartpole_rl  # noqa: F401  (registers cartpole_rl/... env ids)
from cartpole_rl.wrappers import (
    BoundedDiscretizeObservation,
    RecordEpisodes,
    SolvedCheck,
    render_video,
    replay,
)


def main(argv: list[str] | None = None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("out", nargs="?", help="output directory (a temp dir if left out)")
    parser.add_argument("--episodes", type=int, default=300, help="training episodes (300)")
    args = parser.parse_args(argv)
    out = Path(args.out) if args.out else Path(tempfile.mkdtemp(prefix="wrappers-"))

    env = gym.make("cartpole_rl/CartPole-v0", length=1.0)
    env = RecordEpisodes(env, out / "episodes.jsonl")  # raw observations, replayable
    env = BoundedDiscretizeObservation(env, bins=(1, 1, 6, 12))
    env = SolvedCheck(env)  # threshold 195 from the spec
    q = np.zeros((env.observation_space.n, env.action_space.n))
    rng = np.random.default_rng(0)
    info: dict = {}
    for episode in range(args.episodes):
        state, _ = env.reset(seed=episode)
        epsilon = alpha = max(0.1, min(1.0, 1.0 - math.log10((episode + 1) / 25)))
        done = False
        while not done:
            explore = rng.random() < epsilon
            action = int(rng.integers(2)) if explore else int(np.argmax(q[state]))
            next_state, reward, terminated, truncated, info = env.step(action)
            target = reward + (0.0 if terminated else np.max(q[next_state]))
            q[state, action] += alpha * (target - q[state, action])
            state, done = next_state, terminated or truncated
    print(
        f"{env.n_episodes} episodes: rolling mean {info['rolling_mean']:.1f}, "
        f"solved={info['solved']}, episodes_to_solve={info['episodes_to_solve']}"
    )
    env.close()
    episodes = replay(out / "episodes.jsonl", episode=-1)
    gif = render_video(episodes, out / "last_episode.gif")
    print(f"last episode replayed identically ({episodes[0].steps} steps); video: {gif}")
    return {"rolling_mean": info["rolling_mean"], "solved": info["solved"], "gif": gif}


if __name__ == "__main__":
    main()
