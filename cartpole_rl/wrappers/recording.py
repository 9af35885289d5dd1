"""``RecordEpisodes``: every episode to a JSON Lines file that replays exactly, no pickle.

File format (``cartpole_rl.episode`` version 1): UTF-8 JSON Lines, one episode per line, an
object with

- ``format`` (``"cartpole_rl.episode"``), ``version`` (1);
- ``env_id``, ``env_kwargs`` (the spec's keyword arguments) and ``env_spec`` (the wrapped env's
  ``EnvSpec.to_json()``, which also lists the wrappers under the recorder; ``null`` when not
  JSON-able); ``render_mode`` is never stored;
- ``seed`` and ``options`` given to ``reset``; when ``seed`` is ``null``, ``rng_state`` holds the
  env's ``np_random`` bit-generator state before that reset, so the episode still replays;
- ``actions`` (n), ``rewards`` (n), ``observations`` (n + 1, the reset observation first), all
  as JSON numbers (floats round-trip exactly);
- ``terminated``, ``truncated`` (both false for an episode cut short by ``reset``/``close``),
  ``steps`` and ``return``.

Reading a file checks every line: one that is not UTF-8 JSON, not an episode, or whose fields
have the wrong types raises :class:`RecordingError` naming ``path:line``; one whose ``steps``,
``return`` or env fields disagree with the rest of it was modified:
:class:`ReplayMismatchError`. An ``env_id`` naming a module (``"module:Env-v0"``) is refused
as it is read. Replaying rebuilds the env from its checked spec
(:mod:`~cartpole_rl.wrappers.recorded_env`): a registered CartPole, allow-listed wrappers and
plain keyword arguments only, so nothing a crafted file names is imported, called or written.
Writing a file replaces it whole (a symbolic link there is replaced, not written through);
appending refuses a symbolic link.

Example:
    >>> import gymnasium as gym, tempfile, os
    >>> path = os.path.join(tempfile.mkdtemp(), "episodes.jsonl")
    >>> env = RecordEpisodes(gym.make("CartPole-v1"), path)
    >>> _ = env.reset(seed=3)
    >>> for _ in range(5):
    ...     _ = env.step(1)
    >>> env.close()
    >>> [episode] = load_episodes(path)
    >>> episode.env_id, episode.seed, episode.steps, episode.actions
    ('CartPole-v1', 3, 5, [1, 1, 1, 1, 1])
    >>> len(episode.observations)
    6
"""

from __future__ import annotations

import contextlib
import dataclasses
import json
import math
import os
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

from cartpole_rl.atomic import atomic_write
from cartpole_rl.errors import CartpoleRLError, UsageError
from cartpole_rl.untrusted import check_regular_file

FORMAT = "cartpole_rl.episode"
VERSION = 1


class RecordingError(UsageError):
    """A recording file that cannot be read: missing, not JSON Lines, or not an episode."""


class ReplayMismatchError(CartpoleRLError, ValueError):
    """A recording that does not reproduce, or disagrees with itself: it was modified."""


def _short(value: Any, limit: int = 80) -> str:
    text = repr(value)
    return text if len(text) <= limit else f"{text[: limit - 3]}..."


def _is_number(value: Any) -> bool:
    return isinstance(value, int | float) and not isinstance(value, bool)


def _same_number(a: float, b: float) -> bool:
    return a == b or (math.isnan(a) and math.isnan(b))


#: field -> (accepted types, what the error says is expected)
_FIELD_TYPES: dict[str, tuple[tuple[type, ...], str]] = {
    "env_id": ((str, type(None)), "a string or null"),
    "env_kwargs": ((dict,), "an object"),
    "env_spec": ((str, type(None)), "a string (EnvSpec JSON) or null"),
    "options": ((dict, type(None)), "an object or null"),
    "rng_state": ((dict, type(None)), "an object or null"),
    "actions": ((list,), "a list"),
    "rewards": ((list,), "a list"),
    "observations": ((list,), "a list"),
    "terminated": ((bool,), "true or false"),
    "truncated": ((bool,), "true or false"),
}


def _check_fields(data: dict[str, Any], where: str) -> None:
    """Raise RecordingError for a field of the wrong type (the file is not an episode)."""
    for name, (types, expected) in _FIELD_TYPES.items():
        if not isinstance(data[name], types):
            raise RecordingError(
                f"{where}: {name} must be {expected}, but got {_short(data[name])}."
            )
    env_id = data["env_id"]
    if env_id is not None and (":" in env_id or not env_id or len(env_id) > 200):
        raise RecordingError(
            f"{where}: env_id {_short(env_id)} is not a registered env id (one naming a "
            "module, 'module:Env-v0', is refused: replay imports nothing a file names)."
        )
    seed = data["seed"]
    if seed is not None and (isinstance(seed, bool) or not isinstance(seed, int) or seed < 0):
        raise RecordingError(f"{where}: seed must be an integer >= 0 or null, but got {seed!r}.")
    if seed is not None and data["rng_state"] is not None:
        raise RecordingError(f"{where}: an episode has a seed or an rng_state, not both.")
    bad = [i for i, r in enumerate(data["rewards"]) if not _is_number(r)]
    if bad:
        raise RecordingError(
            f"{where}: rewards must be numbers, but reward {bad[0]} is "
            f"{_short(data['rewards'][bad[0]])}."
        )
    for name in ("steps", "return"):
        if name in data and not _is_number(data[name]):
            raise RecordingError(f"{where}: {name} must be a number, but got {_short(data[name])}.")


def _check_summaries(episode: Episode, data: dict[str, Any], where: str) -> None:
    """Raise ReplayMismatchError where the line's summaries or env fields disagree."""
    modified = "the file was modified"
    if "steps" in data and data["steps"] != episode.steps:
        raise ReplayMismatchError(
            f"{where}: steps {data['steps']!r} differs from its {episode.steps} actions; "
            f"{modified}."
        )
    if "return" in data and not _same_number(float(data["return"]), episode.total_return):
        raise ReplayMismatchError(
            f"{where}: return {data['return']!r} differs from the sum of its rewards, "
            f"{episode.total_return!r}; {modified}."
        )
    if episode.env_spec is None:
        return
    try:
        spec = json.loads(episode.env_spec)
    except (ValueError, RecursionError):
        raise RecordingError(
            f"{where}: env_spec is not JSON: {_short(episode.env_spec)}."
        ) from None
    if not isinstance(spec, dict) or not isinstance(spec.get("id"), str):
        raise RecordingError(f"{where}: env_spec is not an EnvSpec: {_short(episode.env_spec)}.")
    if episode.env_id is not None and spec["id"] != episode.env_id:
        raise ReplayMismatchError(
            f"{where}: env_id {episode.env_id!r} differs from env_spec's id {spec['id']!r}; "
            f"{modified}."
        )
    if spec.get("kwargs") != episode.env_kwargs:
        raise ReplayMismatchError(
            f"{where}: env_kwargs {_short(episode.env_kwargs)} differ from env_spec's kwargs "
            f"{_short(spec.get('kwargs'))}; {modified}."
        )


def _plain(value: Any) -> Any:
    """``value`` as JSON-ready Python data (arrays to lists, numpy scalars to numbers)."""
    if isinstance(value, dict):
        return {str(k): _plain(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_plain(v) for v in value]
    if isinstance(value, np.ndarray | np.generic):
        return value.tolist()
    return value


@dataclass
class Episode:
    """One recorded episode (see the module docstring for the file format)."""

    env_id: str | None
    env_kwargs: dict[str, Any]
    env_spec: str | None
    seed: int | None
    options: dict[str, Any] | None
    rng_state: dict[str, Any] | None
    actions: list[Any] = field(default_factory=list)
    rewards: list[float] = field(default_factory=list)
    observations: list[Any] = field(default_factory=list)
    terminated: bool = False
    truncated: bool = False

    @property
    def steps(self) -> int:
        """Number of steps."""
        return len(self.actions)

    @property
    def total_return(self) -> float:
        """Sum of the rewards."""
        return float(sum(self.rewards))

    def to_dict(self) -> dict[str, Any]:
        """The JSON object of one line of a recording file."""
        data = {"format": FORMAT, "version": VERSION}
        data.update(dataclasses.asdict(self))
        data["steps"] = self.steps
        data["return"] = self.total_return
        return _plain(data)

    @classmethod
    def from_dict(cls, data: Any, where: str = "episode") -> Episode:
        """Parse (and check) one line's object."""
        if not isinstance(data, dict) or data.get("format") != FORMAT:
            raise RecordingError(f"{where}: not a {FORMAT} record.")
        if isinstance(data.get("version"), bool) or data.get("version") != VERSION:
            raise RecordingError(
                f"{where}: format version {data.get('version')!r}, but this cartpole_rl reads "
                f"version {VERSION}."
            )
        names = [f.name for f in dataclasses.fields(cls)]
        missing = [name for name in names if name not in data]
        if missing:
            raise RecordingError(f"{where}: missing field(s) {missing}.")
        _check_fields(data, where)
        episode = cls(**{name: data[name] for name in names})
        if len(episode.rewards) != episode.steps or len(episode.observations) != episode.steps + 1:
            raise RecordingError(
                f"{where}: {episode.steps} actions need {episode.steps} rewards and "
                f"{episode.steps + 1} observations, but got {len(episode.rewards)} and "
                f"{len(episode.observations)}."
            )
        if episode.env_spec is None and episode.env_id is None:
            raise RecordingError(f"{where}: needs env_spec or env_id.")
        _check_summaries(episode, data, where)
        return episode

    def make_env(self, render_mode: str | None = None) -> gym.Env:
        """A fresh env of the recorded kind (the whole recorded wrapper stack when known),
        rebuilt from the checked spec: nothing the file names is imported
        (:func:`~cartpole_rl.wrappers.recorded_env.rebuild_env`).

        Raises:
            RecordingError: the env cannot be rebuilt, or its id, entry point, a wrapper or a
                keyword argument is not one replay rebuilds.
        """
        from cartpole_rl.wrappers.recorded_env import rebuild_env

        name = self.env_id
        if self.env_spec is not None:
            with contextlib.suppress(ValueError, RecursionError, AttributeError):
                name = json.loads(self.env_spec).get("id", name)
        try:
            return rebuild_env(self.env_spec, self.env_id, self.env_kwargs, render_mode)
        except (
            gym.error.Error,
            TypeError,
            ValueError,
            AssertionError,
            OverflowError,
            ImportError,
            AttributeError,
            KeyError,
            RecursionError,
        ) as error:
            raise RecordingError(
                f"cannot rebuild the recorded env {_short(name)}: {error}"
            ) from None


def save_episodes(episodes: list[Episode], path: str | Path, *, append: bool = False) -> Path:
    """Write episodes as JSON Lines (appending if ``append``); return the path.

    Without ``append`` the file is replaced whole (:func:`~cartpole_rl.atomic.atomic_write`:
    a symbolic link at ``path`` is replaced by the file, its target untouched); appending
    refuses a symbolic link (:class:`RecordingError`) rather than write through it.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    text = "".join(json.dumps(episode.to_dict()) + "\n" for episode in episodes)
    if not append:
        with atomic_write(path) as tmp:
            tmp.write_text(text, encoding="utf-8")
        return path
    try:
        fd = os.open(path, os.O_WRONLY | os.O_APPEND | os.O_CREAT | os.O_NOFOLLOW, 0o666)
    except OSError as error:
        reason = "it is a symbolic link" if path.is_symlink() else error.strerror
        raise RecordingError(f"cannot append to {str(path)!r}: {reason}.") from None
    with os.fdopen(fd, "a", encoding="utf-8") as file:
        file.write(text)
    return path


def iter_episodes(path: str | Path) -> Iterator[tuple[int, Episode]]:
    """``(line number, episode)`` for every episode of a recording file, checking each line.

    Blank lines are skipped (and counted). Raises :class:`RecordingError` naming
    ``path:line`` for a line that is not UTF-8, not JSON or not an episode.
    """
    path = Path(path)
    if not path.exists():
        raise RecordingError(f"no such recording file: {str(path)!r}.")
    try:
        check_regular_file(path, "recording file")  # a directory, a FIFO: refused unopened
    except UsageError as error:
        raise RecordingError(str(error)) from None
    try:
        file = path.open("rb")
    except OSError as error:
        raise RecordingError(
            f"cannot read recording file {str(path)!r}: {error.strerror}."
        ) from None
    with file:
        for number, raw in enumerate(file, start=1):
            where = f"{path}:{number}"
            try:
                line = raw.decode("utf-8")
            except UnicodeDecodeError as error:
                raise RecordingError(
                    f"{where}: not UTF-8 text ({error.reason} at byte {error.start})."
                ) from None
            if not line.strip():
                continue
            try:
                data = json.loads(line)
            except json.JSONDecodeError as error:
                raise RecordingError(f"{where}: not JSON ({error}).") from None
            except (ValueError, RecursionError) as error:  # e.g. an int of 5000 digits
                raise RecordingError(f"{where}: not readable JSON ({error}).") from None
            yield number, Episode.from_dict(data, where)


def load_episodes(path: str | Path) -> list[Episode]:
    """Read every episode of a recording file (see :func:`iter_episodes`)."""
    episodes = [episode for _, episode in iter_episodes(path)]
    if not episodes:
        raise RecordingError(f"{path}: holds no episode.")
    return episodes


def _spec_json(spec: Any) -> str | None:
    if spec is None:
        return None
    kwargs = {k: v for k, v in spec.kwargs.items() if k != "render_mode"}
    try:
        return dataclasses.replace(spec, kwargs=kwargs).to_json()
    except (TypeError, ValueError, gym.error.Error):
        return None


class RecordEpisodes(gym.Wrapper[Any, Any, Any, Any], gym.utils.RecordConstructorArgs):
    """Records each episode of the wrapped env (seed, actions, rewards, observations).

    An episode is written when it ends, when ``reset`` cuts it short, or on ``close``; see the
    module docstring for the format, and :func:`cartpole_rl.wrappers.replay` to re-simulate
    it. Recorded observations are those of the wrapped env (array or integer observations).

    Args:
        env: the env to record.
        path: the JSON Lines file; ``None`` keeps episodes only in ``self.episodes``.
        append: add to an existing file instead of replacing it on the first write.
        keep: also keep every episode in ``self.episodes`` (always true without ``path``).

    Change logs:
        * v0.1.0 - added.
    """

    def __init__(
        self,
        env: gym.Env,
        path: str | Path | None = None,
        append: bool = False,
        keep: bool = False,
    ) -> None:
        gym.utils.RecordConstructorArgs.__init__(
            self, path=None if path is None else str(path), append=append, keep=keep
        )
        gym.Wrapper.__init__(self, env)
        self.path = None if path is None else Path(path)
        self._append = bool(append)
        self._keep = bool(keep) or path is None
        self.episodes: list[Episode] = []
        self.n_recorded = 0
        self._current: Episode | None = None
        spec = env.spec
        self._env_id = None if spec is None else spec.id
        self._env_kwargs = (
            {}
            if spec is None
            else _plain({k: v for k, v in spec.kwargs.items() if k != "render_mode"})
        )
        self._env_spec = _spec_json(spec)

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[Any, dict[str, Any]]:
        self._flush()
        rng_state = None
        if seed is None:
            rng_state = _plain(self.env.unwrapped.np_random.bit_generator.state)
        obs, info = self.env.reset(seed=seed, options=options)
        self._current = Episode(
            self._env_id,
            self._env_kwargs,
            self._env_spec,
            None if seed is None else int(seed),
            _plain(options),
            rng_state,
            observations=[_plain(obs)],
        )
        return obs, info

    def step(self, action: Any) -> tuple[Any, Any, bool, bool, dict[str, Any]]:
        obs, reward, terminated, truncated, info = self.env.step(action)
        episode = self._current
        if episode is not None:
            episode.actions.append(_plain(action))
            episode.rewards.append(float(reward))
            episode.observations.append(_plain(obs))
            if terminated or truncated:
                episode.terminated, episode.truncated = bool(terminated), bool(truncated)
                self._flush()
        return obs, reward, terminated, truncated, info

    def close(self) -> None:
        self._flush()
        super().close()

    @property
    def last_episode(self) -> Episode | None:
        """The episode written last (when kept)."""
        return self.episodes[-1] if self.episodes else None

    def _flush(self) -> None:
        episode, self._current = self._current, None
        if episode is None or episode.steps == 0:
            return
        if self._keep:
            self.episodes.append(episode)
        if self.path is not None:
            save_episodes([episode], self.path, append=self._append or self.n_recorded > 0)
        self.n_recorded += 1
