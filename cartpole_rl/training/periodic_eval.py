"""Greedy evaluations during training: when did the *policy* solve CartPole?

The solved rule over training episodes (:class:`~cartpole_rl.training.TrainingLog`) measures
the episodes the agent played while learning, exploration included. An off-policy learner like
DQN can hold a policy that solves CartPole long before 100 of its exploring training episodes
average 475 (they alone take 47,500 steps). :class:`PeriodicEvaluation` is the other measure,
SB3's ``EvalCallback`` in this package's terms: an episode callback that, every ``every``
timesteps, runs :func:`~cartpole_rl.evaluate` (deterministic, fixed seeds) on the agent being
trained and notes the first such checkpoint that is solved. It leaves training as it would have
been: :func:`~cartpole_rl.evaluate` leaves the agent as it found it.

Example:
    >>> from cartpole_rl import make_agent, train
    >>> agent = make_agent("random-search", seed=0)
    >>> checks = PeriodicEvaluation(agent, "CartPole-v1", every=1000, stop_when_solved=True)
    >>> result = train(agent, "CartPole-v1", 100, seed=0, callbacks=[checks])
    >>> checks.timesteps_to_solve is not None, checks.checkpoints[-1].solved
    (True, True)
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

from cartpole_rl.errors import UsageError
from cartpole_rl.perturbations import Perturbation
from cartpole_rl.training.log import EpisodeProgress


@dataclass(frozen=True)
class Checkpoint:
    """One evaluation during training."""

    timesteps: int  # training timesteps when it ran (at the end of episode `episode`)
    episode: int
    mean_return: float
    solved: bool

    def to_dict(self) -> dict[str, Any]:
        return {
            "timesteps": self.timesteps,
            "episode": self.episode,
            "mean_return": self.mean_return,
            "solved": self.solved,
        }


class PeriodicEvaluation:
    """Episode callback: evaluate ``agent`` every ``every`` training timesteps.

    Args:
        agent: the agent being trained (evaluated through its own ``predict``).
        env: env id or env for :func:`~cartpole_rl.evaluate` (a separate env from training's).
        every: timesteps between evaluations; one runs at the end of the first episode that
            reaches each multiple of ``every``.
        n_episodes: evaluation episodes (the solved rule needs 100).
        seed: first evaluation seed (episode ``i`` resets with ``seed + i``).
        perturbation: evaluate under this :class:`~cartpole_rl.Perturbation` (or preset).
        stop_when_solved: stop training at the first solved evaluation.
        writer: an :class:`~cartpole_rl.tensorboard.EventWriter` for
            ``eval/checkpoint_mean_return`` (and ``eval/timesteps_to_solve`` once solved),
            stepped by training episode like the ``train/...`` curves.
    """

    def __init__(
        self,
        agent: Any,
        env: Any,
        every: int,
        *,
        n_episodes: int = 100,
        seed: int = 0,
        perturbation: Perturbation | str | Mapping[str, Any] | None = None,
        stop_when_solved: bool = False,
        writer: Any = None,
    ) -> None:
        if isinstance(every, bool) or not isinstance(every, int) or every < 1:
            raise UsageError(f"every must be a positive number of timesteps, but got {every=}.")
        self.agent, self.env, self.every = agent, env, every
        self.n_episodes, self.seed = n_episodes, seed
        self.perturbation = Perturbation.coerce(perturbation)
        self.stop_when_solved, self.writer = stop_when_solved, writer
        self.checkpoints: list[Checkpoint] = []
        self.timesteps_to_solve: int | None = None
        self._next = every

    def __call__(self, progress: EpisodeProgress) -> bool:
        if progress.timesteps < self._next:
            return True
        self._next = (progress.timesteps // self.every + 1) * self.every
        checkpoint = self.evaluate_now(progress)
        return not (self.stop_when_solved and checkpoint.solved)

    def evaluate_now(self, progress: EpisodeProgress) -> Checkpoint:
        """Evaluate the agent as it is now and record the checkpoint."""
        from cartpole_rl.evaluation import evaluate

        # evaluate leaves the agent as it found it: training goes on as it would have
        result = evaluate(
            self.agent, self.env, self.n_episodes, self.seed, perturbation=self.perturbation
        )
        checkpoint = Checkpoint(
            progress.timesteps, progress.episode, result.mean_return, result.solved
        )
        self.checkpoints.append(checkpoint)
        if checkpoint.solved and self.timesteps_to_solve is None:
            self.timesteps_to_solve = checkpoint.timesteps
            if self.writer is not None:
                self.writer.add_scalar(
                    "eval/timesteps_to_solve", checkpoint.timesteps, progress.episode
                )
        if self.writer is not None:
            self.writer.add_scalar(
                "eval/checkpoint_mean_return", checkpoint.mean_return, progress.episode
            )
        return checkpoint

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready: ``every``, ``timesteps_to_solve`` and the checkpoints (and the
        ``perturbation`` they ran under, if any)."""
        data: dict[str, Any] = {
            "every": self.every,
            "episodes": self.n_episodes,
            "seed": self.seed,
            "timesteps_to_solve": self.timesteps_to_solve,
            "checkpoints": [c.to_dict() for c in self.checkpoints],
        }
        if self.perturbation is not None:
            data["perturbation"] = self.perturbation.to_dict()
        return data
