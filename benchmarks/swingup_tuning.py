"""Tune energy-swingup's defaults: one Optuna study over both swing-up poles at once.

Each trial evaluates the agent (its registry space) on episodes 1000.. of the nominal
``cartpole_rl/CartPoleSwingUp-v0`` and of ``length=1.0, masspole=0.3``, never on the
episodes 0-99 the figures are reported on, and scores the worse of the two margins over the
targets (mean return 440 and 300, in percent), minus 5 per episode that left the track.

    python benchmarks/swingup_tuning.py --trials 120 --episodes 50
"""

from __future__ import annotations

import argparse

import gymnasium as gym
import numpy as np
import optuna

import cartpole_rl
from cartpole_rl.agents import get_spec

CASES = (({}, 440.0), ({"length": 1.0, "masspole": 0.3}, 300.0))


def margins(params: dict, episodes: int, seed: int = 1000) -> list[float]:
    out = []
    for physics, target in CASES:
        env = gym.make("cartpole_rl/CartPoleSwingUp-v0", **physics)
        agent = cartpole_rl.make_agent("energy-swingup", **params)
        result = cartpole_rl.evaluate(agent, env, n_episodes=episodes, seed=seed)
        exits = int((np.asarray(result.episode_lengths) < 500).sum())
        out.append(100.0 * (result.mean_return - target) / target - 5.0 * exits)
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--trials", type=int, default=120)
    parser.add_argument("--episodes", type=int, default=50)
    args = parser.parse_args()
    spec = get_spec("energy-swingup")

    def objective(trial: optuna.Trial) -> float:
        params = {key: entry.suggest(trial, key) for key, entry in spec.space.items()}
        return min(margins(params, args.episodes))

    study = optuna.create_study(direction="maximize", sampler=optuna.samplers.TPESampler(seed=0))
    study.enqueue_trial(dict(spec.defaults))
    study.optimize(objective, n_trials=args.trials)
    print(f"best {study.best_value:.2f}: {study.best_params}")
    print("margins (%) on episodes 1000-1099:", margins(study.best_params, 100))


if __name__ == "__main__":
    main()
