"""What holds ``lqg`` below 500 under ``realworld-hard``: each part of the preset taken out, and
the episodes that no sequence of actions survives.

Prints one JSON object: ``lqg`` (default params) and ``lqr`` on ``--episodes`` (100)
CartPole-v1 episodes from ``--seed`` (1000, held out from ``lqg``'s tuning) under the preset,
under the preset without each part (sticky actions, noise, delay, physics ranges); ``lqg``
told each episode's physics (``told_the_physics``: its model built on the episode's draw of
pole, mass and motor instead of the nominal ones, the most a model ``lqg`` learns could give
it; the plain loop over the ``Perturb`` wrappers, which with the nominal model reproduces
``evaluate``'s figure, checked); and then,
for every episode ``lqg`` loses within ``--early`` (30) steps, the longest any of the
``2**--actions`` (2**13) sequences of first actions lasts on it (the plain loop over the
``Perturb`` wrappers: the sticky draws do not depend on the actions). An episode no sequence
gets past its ``--actions`` steps is lost to every agent; with them the best any agent can
reach is ``cap``.

    python benchmarks/lqg_limits.py [--episodes 100] [--seed 1000] [--actions 13]
"""

from __future__ import annotations

import argparse
import itertools
import json
from typing import Any

import gymnasium as gym
import numpy as np

from cartpole_rl import Perturbation, evaluate, make_agent
from cartpole_rl.agents.lqg import LQG
from cartpole_rl.envs.physics import CartPolePhysics
from cartpole_rl.wrappers import Perturb

PRESET = "realworld-hard"


def parts(hard: Perturbation) -> dict[str, Perturbation]:
    """The preset, and the preset without each of its parts."""
    return {
        "preset": hard,
        "no sticky actions": hard.replace(sticky_actions=0.0),
        "no noise": hard.replace(obs_noise=0.0),
        "no delay": hard.replace(action_delay=0),
        "no physics ranges": Perturbation(
            obs_noise=hard.obs_noise,
            action_delay=hard.action_delay,
            sticky_actions=hard.sticky_actions,
        ),
    }


def longest(seed: int, n_actions: int) -> int:
    """The most steps any sequence of ``n_actions`` first actions lasts on episode ``seed``
    (``n_actions + 1``: one gets past them)."""
    env = Perturb(gym.make("CartPole-v1"), PRESET)
    best = 0
    for actions in itertools.product((0, 1), repeat=n_actions):
        env.reset(seed=seed)
        steps = n_actions + 1
        for t, action in enumerate(actions):
            if env.step(action)[2]:
                steps = t + 1
                break
        best = max(best, steps)
        if best > n_actions:
            break
    return best


def told_the_physics(seed: int, n_episodes: int, told: bool) -> np.ndarray:
    """``lqg``'s returns on the preset's episodes ``seed, seed + 1, ...``, its model built on
    each episode's drawn physics (``told``) or on the nominal ones."""
    env = Perturb(gym.make("CartPole-v1"), PRESET)
    returns = np.zeros(n_episodes)
    for i in range(n_episodes):
        obs, info = env.reset(seed=seed + i)
        agent = LQG()
        if told:
            agent.physics = CartPolePhysics(**info["physics"])
            agent._build()
        state, done = None, False
        while not done:
            action, state = agent.predict(obs, state)
            obs, reward, terminated, truncated, _ = env.step(int(action))
            returns[i] += float(reward)
            done = terminated or truncated
    return returns


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", type=int, default=100)
    parser.add_argument("--seed", type=int, default=1000)
    parser.add_argument("--early", type=int, default=30)
    parser.add_argument("--actions", type=int, default=13)
    args = parser.parse_args()
    out: dict[str, Any] = {"preset": PRESET, "episodes": args.episodes, "seed": args.seed}
    lengths = None
    for name in ("lqg", "lqr"):
        returns = {}
        for label, perturbation in parts(Perturbation.preset(PRESET)).items():
            result = evaluate(make_agent(name), "CartPole-v1", args.episodes, args.seed,
                              perturbation=perturbation)  # fmt: skip
            returns[label] = round(float(result.mean_return), 1)
            if name == "lqg" and label == "preset":
                lengths = np.asarray(result.episode_lengths)
        out[name] = returns
    assert lengths is not None
    nominal = told_the_physics(args.seed, args.episodes, told=False)
    if round(float(nominal.mean()), 1) != out["lqg"]["preset"]:
        raise SystemExit(f"the plain loop gave {nominal.mean()}, evaluate {out['lqg']['preset']}")
    told = told_the_physics(args.seed, args.episodes, told=True)
    out["lqg"]["told_the_physics"] = round(float(told.mean()), 1)
    early = {int(args.seed + i): int(lengths[i]) for i in np.flatnonzero(lengths < args.early)}
    lost = {s: n for s, n in early.items() if longest(s, args.actions) <= args.actions}
    out["lqg_early_losses"] = early
    out["lost_to_every_agent"] = lost
    out["cap"] = round(
        (500.0 * (args.episodes - len(lost)) + sum(lost.values())) / args.episodes, 1
    )
    print(json.dumps(out, indent=2))


if __name__ == "__main__":
    main()
