"""Tabular Q-learning on the discretised CartPole through the Python API, with the figures.

Trains ``q-learning`` (bounded discretisation, decaying alpha/epsilon) on CartPole-v0 until
solved, evaluates the greedy policy on 100 seeded episodes, saves it and writes the notebook's
training figures (scores with a trend line, episode-length histogram), an evaluation figure
and the discretisation (continuous input vs bin, per dimension).

    python examples/q_learning.py [OUT_DIR] [--episodes N] [--seed S]
"""

from __future__ import annotations

import argparse
import tempfile
from pathlib import Path

import gymnasium as gym
import numpy as np

from cartpole_rl import evaluate, make_agent
from cartpole_rl.agents.tabular import QLearning
from cartpole_rl.plots import plot_evaluation, plot_training
from cartpole_rl.training import train


def plot_discretisation(discretizer, path: Path, seed: int = 0) -> Path:
    """The notebook's figure: continuous input vs bin index, one panel per dimension."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    rng = np.random.default_rng(seed)
    span = discretizer.high - discretizer.low
    obs = rng.uniform(discretizer.low - 0.1 * span, discretizer.high + 0.1 * span, (1000, 4))
    bins = discretizer.indices(obs)
    fig, axes = plt.subplots(2, 2, figsize=(9, 6))
    names = ("cart position", "cart velocity", "pole angle", "pole angular velocity")
    for i, ax in enumerate(axes.flat):
        ax.scatter(obs[:, i], bins[:, i], s=4)
        ax.set_title(f"Discretised dimension {i}: {names[i]}", fontsize=9)
        ax.set_xlabel("Continuous input")
        ax.set_ylabel("Bin")
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)
    return path


def main(argv: list[str] | None = None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("out", nargs="?", help="output directory (a temp dir if left out)")
    parser.add_argument("--episodes", type=int, default=None, help="training budget")
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args(argv)
    out = Path(args.out) if args.out else Path(tempfile.mkdtemp(prefix="q-learning-"))
    out.mkdir(parents=True, exist_ok=True)

    agent = make_agent("q-learning")  # defaults: bins (1, 1, 6, 12) on angle and its velocity
    print(f"discretisation: {agent.discretizer!r}, {agent.discretizer.n_states} states")
    result = train(agent, "CartPole-v0", args.episodes, seed=args.seed)
    solved = f"solved in {result.episodes_to_solve} episodes" if result.solved else "not solved"
    print(f"training: {solved} ({result.n_episodes} episodes, {result.wall_time_s:.1f} s)")

    evaluation = evaluate(agent, "CartPole-v0", n_episodes=100, seed=0)
    print(f"greedy policy: mean return {evaluation.mean_return:.1f} over 100 episodes")

    model = agent.save(out / "q_learning.npz")
    reloaded = QLearning.load(model)
    obs, _ = gym.make("CartPole-v0").reset(seed=123)
    assert reloaded.predict(obs)[0] == agent.predict(obs)[0]
    state = agent.discretizer.flat(obs)  # the bounded discretisation of one observation
    print(f"obs {obs.round(3)} -> state {state}, Q = {agent.q[state].round(1)}")

    figures = [
        plot_training(result, title="Q-learning on CartPole-v0", path=out / "training.png"),
        plot_evaluation(evaluation, title="Q-learning (greedy)", path=out / "evaluation.png"),
        plot_discretisation(agent.discretizer, out / "discretisation.png", seed=args.seed),
    ]
    print("wrote", ", ".join(str(p) for p in [model, *figures]))
    return {"result": result, "evaluation": evaluation, "files": [model, *figures]}


if __name__ == "__main__":
    main()
