"""Vector-env ``RecordEpisodes``: each sub-env of a ``SyncVectorEnv`` recorded to one file."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import gymnasium as gym
from gymnasium.vector import VectorEnv, VectorWrapper

from cartpole_rl.wrappers.recording import Episode, save_episodes
from cartpole_rl.wrappers.recording import RecordEpisodes as _RecordEpisodes
from cartpole_rl.wrappers.vector._sub_envs import sub_envs, wrap_sub_envs


class RecordEpisodes(VectorWrapper, gym.utils.RecordConstructorArgs):
    """The vector-env version of :class:`cartpole_rl.wrappers.RecordEpisodes`.

    Wraps every sub-env of a ``SyncVectorEnv`` in the single-env recorder, all writing to one
    JSON Lines file in the order episodes end. Sub-env ``i`` of ``reset(seed=s)`` records
    seed ``s + i``; autoreset episodes record their generator state, so every episode replays
    with :func:`cartpole_rl.wrappers.replay`. (An ``AsyncVectorEnv``'s sub-envs live in other
    processes: give each its own file with ``gym.make_vec(..., wrappers=[...])``.)

    Example:
        >>> import gymnasium as gym, numpy as np, tempfile, os
        >>> from cartpole_rl.wrappers import replay
        >>> path = os.path.join(tempfile.mkdtemp(), "vec.jsonl")
        >>> envs = gym.make_vec("CartPole-v1", num_envs=2, vectorization_mode="sync")
        >>> envs = RecordEpisodes(envs, path)
        >>> _ = envs.reset(seed=0)
        >>> for _ in range(30):
        ...     _ = envs.step(np.zeros(2, dtype=np.int64))
        >>> envs.close()
        >>> [(e.seed, e.steps) for e in replay(path)][:2]
        [(1, 10), (0, 11)]

    Change logs:
        * v0.1.0 - added.
    """

    def __init__(
        self,
        env: VectorEnv,
        path: str | Path | None = None,
        append: bool = False,
        keep: bool = False,
    ) -> None:
        gym.utils.RecordConstructorArgs.__init__(
            self, path=None if path is None else str(path), append=append, keep=keep
        )
        VectorWrapper.__init__(self, env)
        sub_envs(env, "RecordEpisodes")  # refused before the file is touched
        if path is not None and not append:
            save_episodes([], path)  # an empty file in place (a link replaced, not followed)
        self.recorders = wrap_sub_envs(
            env, lambda sub: _RecordEpisodes(sub, path, append=True, keep=keep), "RecordEpisodes"
        )

    @property
    def episodes(self) -> list[Episode]:
        """Episodes kept in memory (``keep=True`` or no ``path``), sub-env by sub-env."""
        return [episode for recorder in self.recorders for episode in recorder.episodes]

    def step(self, actions: Any) -> tuple[Any, Any, Any, Any, dict[str, Any]]:
        return self.env.step(actions)
