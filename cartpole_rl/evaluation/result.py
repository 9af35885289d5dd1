"""``EvalResult``: an evaluation's per-episode returns and lengths, and what follows from them."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from cartpole_rl.perturbations import Perturbation
from cartpole_rl.solved import SolvedCriterion
from cartpole_rl.success import success_rate


@dataclass
class EvalResult:
    """Per-episode returns and lengths of an evaluation, and what follows from them.

    ``solved`` applies :class:`~cartpole_rl.SolvedCriterion` to the episodes in order (so
    it needs at least ``window`` = 100 of them); it is ``False`` when the env has no threshold.
    ``perturbation`` is the one the episodes ran under (``None``: the env as it is).
    ``upright_steps`` (the swing-up env only, else ``None``) is each episode's time to
    upright in steps, ``inf`` where the pole never stayed up; ``time_to_upright`` their median.
    ``success_rate`` is the fraction of episodes that lasted ``success_length`` steps or more
    (:mod:`~cartpole_rl.success`; ``None`` without a length).

    Example:
        >>> result = EvalResult(np.array([200.0, 50.0]), np.array([200, 50]), 195.0, False,
        ...                     0.0, success_length=195)
        >>> result.success_rate, result.to_dict()["success_rate"]
        (0.5, 0.5)
    """

    episode_returns: np.ndarray
    episode_lengths: np.ndarray
    threshold: float | None
    solved: bool
    wall_time_s: float
    env_id: str | None = None
    seed: int = 0
    fast_path: bool = False
    perturbation: Perturbation | None = None
    upright_steps: np.ndarray | None = None
    success_length: int | None = None
    mean_return: float = field(init=False)
    std_return: float = field(init=False)

    def __post_init__(self) -> None:
        self.mean_return = float(np.mean(self.episode_returns))
        self.std_return = float(np.std(self.episode_returns))

    @property
    def n_episodes(self) -> int:
        return len(self.episode_returns)

    @property
    def success_rate(self) -> float | None:
        """The fraction of episodes of at least ``success_length`` steps (``None``: no length)."""
        if self.success_length is None:
            return None
        return success_rate(self.episode_lengths, self.success_length)

    @property
    def time_to_upright(self) -> float | None:
        """Median time to upright over the episodes (steps; ``inf`` if most never got up),
        ``None`` off the swing-up env."""
        if self.upright_steps is None:
            return None
        return float(np.median(self.upright_steps))

    def to_dict(self) -> dict[str, Any]:
        """Plain JSON-ready data (with ``perturbation`` when there was one)."""
        data: dict[str, Any] = {
            "env": self.env_id,
            "episodes": self.n_episodes,
            "seed": self.seed,
            "mean_return": self.mean_return,
            "std_return": self.std_return,
            "episode_returns": [float(r) for r in self.episode_returns],
            "episode_lengths": [int(n) for n in self.episode_lengths],
            "solved": self.solved,
            "threshold": self.threshold,
            "wall_time_s": self.wall_time_s,
        }
        if self.success_length is not None:
            data.update(success_length=self.success_length, success_rate=self.success_rate)
        if self.perturbation is not None:
            data["perturbation"] = self.perturbation.to_dict()
        if self.upright_steps is not None:
            data["time_to_upright"] = _finite_or_none(self.time_to_upright)
            data["upright_steps"] = [_finite_or_none(v) for v in self.upright_steps]
        return data


def _finite_or_none(value: Any) -> float | None:
    """JSON has no infinity: a never-reached step count is ``None``."""
    return float(value) if value is not None and np.isfinite(value) else None


def solved_by(returns: np.ndarray, threshold: float | None) -> bool:
    """Whether ``returns``, in order, meet :class:`~cartpole_rl.SolvedCriterion` with
    ``threshold`` (``False`` without one)."""
    if threshold is None:
        return False
    criterion = SolvedCriterion(threshold)
    criterion.extend(returns)
    return criterion.solved
