"""Headless replay of recorded episodes, and their rendering to GIF (Pillow) or MP4 (ffmpeg).

:func:`replay` re-simulates each episode from its seed (or generator state) and actions on a
fresh env and raises :class:`ReplayMismatchError` if an observation, reward or end flag differs
from the recording: a tampered file, or one recorded with other physics or library versions.
Errors about an episode of a file name its line (``runs/x.jsonl:3``).
:func:`render_video` replays with ``render_mode="rgb_array"`` (set ``SDL_VIDEODRIVER=dummy``
where there is no display) and writes one frame for the reset plus one per step.

Example:
    >>> import gymnasium as gym, tempfile, os
    >>> from cartpole_rl import make_agent
    >>> from cartpole_rl.wrappers.recording import save_episodes
    >>> folder = tempfile.mkdtemp()
    >>> episode = record_agent(make_agent("lqr"), "CartPole-v1", seed=3, max_steps=20)
    >>> path = save_episodes([episode], os.path.join(folder, "lqr.jsonl"))
    >>> [replayed] = replay(path)
    >>> replayed.steps, replayed.total_return
    (20, 20.0)
    >>> gif = render_video(path, os.path.join(folder, "lqr.gif"))
    >>> from PIL import Image
    >>> Image.open(gif).n_frames
    21
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

from cartpole_rl.atomic import atomic_write
from cartpole_rl.env_ids import make_registered_env
from cartpole_rl.errors import UsageError, missing_extra
from cartpole_rl.sdl import init_display
from cartpole_rl.wrappers.recording import (
    Episode,
    RecordEpisodes,
    RecordingError,
    ReplayMismatchError,
    iter_episodes,
)


def _episodes(source: Any, episode: int | None) -> tuple[list[tuple[str, Episode]], str]:
    """``[(where, episode)]``: ``where`` names a file's line, or an episode's index."""
    if isinstance(source, Episode):
        labelled, name = [("episode 0", source)], "episode"
    elif isinstance(source, list | tuple) and all(isinstance(e, Episode) for e in source):
        labelled, name = [(f"episode {i}", e) for i, e in enumerate(source)], "episodes"
    else:
        name = str(source)
        labelled = [
            (f"{source}:{line} (episode {i})", e)
            for i, (line, e) in enumerate(iter_episodes(source))
        ]
        if not labelled:
            raise RecordingError(f"{source}: holds no episode.")
    if episode is not None:
        if not -len(labelled) <= episode < len(labelled):
            raise UsageError(f"{name} holds {len(labelled)} episode(s); no episode {episode}.")
        labelled = [labelled[episode]]
    return labelled, name


def _action(space: gym.Space, action: Any, where: str) -> Any:
    """The recorded action as the env takes it, or RecordingError if it cannot be one."""
    problem = f"{where}: the recorded action {_short(action)} is not an action of {space}"
    if isinstance(space, gym.spaces.Discrete):
        if isinstance(action, bool) or not isinstance(action, int) or not space.contains(action):
            raise RecordingError(f"{problem}.")
        return action
    try:
        value = np.asarray(action, dtype=space.dtype)
    except (TypeError, ValueError, OverflowError):
        raise RecordingError(f"{problem}.") from None
    exact = np.issubdtype(value.dtype, np.integer) or value.dtype == bool
    try:
        changed = exact and np.asarray(action).tolist() != value.tolist()  # 1.5 is no int
    except (TypeError, ValueError):
        changed = True
    if (space.shape is not None and value.shape != space.shape) or changed:
        raise RecordingError(f"{problem}.")
    return value


def _short(value: Any, limit: int = 80) -> str:
    text = repr(value)
    return text if len(text) <= limit else f"{text[: limit - 3]}..."


def _same(recorded: Any, replayed: Any) -> bool:
    """Whether a recorded JSON value (a number or nested lists) is exactly the replayed one."""
    return bool(recorded == np.asarray(replayed).tolist())


def _start(env: gym.Env, episode: Episode, where: str) -> Any:
    if episode.seed is None and episode.rng_state is not None:
        state = episode.rng_state
        try:
            kind = getattr(np.random, state["bit_generator"])
            if not (isinstance(kind, type) and issubclass(kind, np.random.BitGenerator)):
                raise TypeError(f"{kind!r} is not a BitGenerator")
            bit_generator = kind()
            bit_generator.state = state
        except (KeyError, TypeError, ValueError, AttributeError, OverflowError):
            raise RecordingError(
                f"{where}: rng_state is not a numpy bit generator's state: {_short(state)}."
            ) from None
        env.unwrapped.np_random = np.random.Generator(bit_generator)
    try:
        obs, _ = env.reset(seed=episode.seed, options=episode.options)
    except (gym.error.Error, TypeError, ValueError, KeyError, AttributeError) as error:
        raise RecordingError(
            f"{where}: the env cannot be reset with seed={episode.seed!r}, "
            f"options={_short(episode.options)}: {error}"
        ) from None
    return obs


def replay(
    source: Any,
    *,
    episode: int | None = None,
    render_mode: str | None = None,
    on_frame: Callable[[np.ndarray, int, float], None] | None = None,
) -> list[Episode]:
    """Re-simulate recorded episodes and check they reproduce the recording exactly.

    Args:
        source: a recording file, an :class:`Episode` or a list of them.
        episode: replay only this episode (an index into the file).
        render_mode: render mode of the replay env (``"rgb_array"`` to get frames).
        on_frame: called as ``on_frame(frame, step, return_so_far)`` after the reset and
            after every step (needs ``render_mode="rgb_array"``).

    Returns:
        The episodes replayed (each verified).

    Raises:
        ReplayMismatchError: an observation, reward or end flag differs from the recording
            (or the recording from itself: its ``steps``, ``return`` or env fields).
        RecordingError: the file cannot be read as episodes, or an episode cannot be
            replayed (its env, generator state, options or actions are not usable).
        Both name the file's line.
    """
    if on_frame is not None and render_mode is None:
        render_mode = "rgb_array"
    return _replay(_episodes(source, episode)[0], render_mode, on_frame)


def _replay(
    labelled: list[tuple[str, Episode]],
    render_mode: str | None,
    on_frame: Callable[[np.ndarray, int, float], None] | None,
) -> list[Episode]:
    for where, ep in labelled:
        try:
            env = ep.make_env(render_mode=render_mode)
        except RecordingError as error:
            raise RecordingError(f"{where}: {error}") from None
        try:
            obs = _start(env, ep, where)
            if not _same(ep.observations[0], obs):
                raise ReplayMismatchError(
                    f"{where}: the reset observation {np.asarray(obs).tolist()} differs from "
                    f"the recorded {_short(ep.observations[0])}; the file was modified or "
                    "recorded with other physics or library versions."
                )
            total, terminated, truncated = 0.0, False, False
            if on_frame is not None:
                init_display()  # before the env's own: without SDL's XDG_RUNTIME_DIR line
                on_frame(np.asarray(env.render()), 0, total)
            for t, action in enumerate(ep.actions, start=1):
                act = _action(env.action_space, action, f"{where}: step {t}")
                try:
                    obs, reward, terminated, truncated, _ = env.step(act)
                except (AssertionError, TypeError, ValueError, IndexError) as error:
                    raise RecordingError(
                        f"{where}: step {t}: the env refused the recorded action {act!r}: {error}"
                    ) from None
                total += float(reward)
                for what, recorded, got in (
                    ("observation", ep.observations[t], obs),
                    ("reward", ep.rewards[t - 1], reward),
                ):
                    if not _same(recorded, got):
                        raise ReplayMismatchError(
                            f"{where}: the {what} after step {t} is {np.asarray(got).tolist()} "
                            f"on replay but {_short(recorded)} in the recording; the file was "
                            "modified or recorded with other physics or library versions."
                        )
                ended = terminated or truncated
                if ended and t < ep.steps:
                    raise ReplayMismatchError(
                        f"{where}: the replay ended after step {t}, but the recording has "
                        f"{ep.steps} steps."
                    )
                if on_frame is not None:
                    on_frame(np.asarray(env.render()), t, total)
            # an episode cut short by reset/close records (false, false): so must the replay
            if bool(terminated) != ep.terminated or bool(truncated) != ep.truncated:
                raise ReplayMismatchError(
                    f"{where}: the replay ended with terminated={bool(terminated)}, "
                    f"truncated={bool(truncated)}, but the recording says "
                    f"terminated={ep.terminated}, truncated={ep.truncated}."
                )
        finally:
            env.close()
    return [ep for _, ep in labelled]


def record_agent(
    agent: Any,
    env: str = "CartPole-v1",
    *,
    seed: int = 0,
    env_kwargs: dict[str, Any] | None = None,
    max_steps: int | None = None,
    deterministic: bool = True,
) -> Episode:
    """Run one seeded episode of ``agent`` (SB3 ``predict``) on the registered env ``env``
    (:func:`~cartpole_rl.env_ids.resolve_env_id`) and return its recording."""
    made = make_registered_env(env, **(env_kwargs or {}))  # never an id naming a module
    recorder = RecordEpisodes(made)
    if hasattr(agent, "set_env") and hasattr(agent, "_predict_batch"):
        agent.set_env(made)
    obs, _ = recorder.reset(seed=seed)
    state, start, done, steps = None, np.ones(1, dtype=bool), False, 0
    while not done and (max_steps is None or steps < max_steps):
        action, state = agent.predict(
            obs, state=state, episode_start=start, deterministic=deterministic
        )
        obs, _, terminated, truncated, _ = recorder.step(action)
        done, start, steps = terminated or truncated, np.zeros(1, dtype=bool), steps + 1
    recorder.close()
    assert recorder.last_episode is not None  # at least one step was taken
    return recorder.last_episode


def _overlay(frame: np.ndarray, step: int, total: float) -> Any:
    from PIL import Image, ImageDraw

    image = Image.fromarray(np.asarray(frame, dtype=np.uint8))
    ImageDraw.Draw(image).text((8, 6), f"step {step}  return {total:g}", fill=(0, 0, 0))
    return image


def render_video(
    source: Any,
    path: str | Path,
    *,
    episode: int | None = None,
    fps: float | None = None,
    overlay: bool = True,
) -> Path:
    """Replay ``source`` headless and write the frames to ``path`` (``.gif`` or ``.mp4``).

    Args:
        source: a recording file, an :class:`Episode` or a list of them (all are rendered,
            one after another, unless ``episode`` picks one).
        path: output file; ``.gif`` needs only Pillow, ``.mp4`` the ``video`` extra. It is
            written to a temporary file and renamed onto ``path`` when complete (a symbolic
            link there is replaced, its target untouched).
        episode: render only this episode.
        fps: frames per second; the env's ``render_fps`` (50 for CartPole) by default.
        overlay: draw the step and return in the corner. Pillow merges identical consecutive
            GIF frames (adding their durations), so without it a still scene may give fewer
            frames than steps + 1.

    Returns:
        ``path``.
    """
    path = Path(path)
    suffix = path.suffix.lower()
    if suffix not in (".gif", ".mp4"):
        raise UsageError(f"video files end in .gif or .mp4, but got {str(path)!r}.")
    labelled, _ = _episodes(source, episode)
    if fps is None:
        probe = labelled[0][1].make_env()
        fps = float(probe.metadata.get("render_fps") or 50)
        probe.close()
    if not fps > 0:
        raise UsageError(f"fps must be > 0, but got {fps=}.")
    path.parent.mkdir(parents=True, exist_ok=True)
    with atomic_write(path, keep_suffix=True) as tmp:  # a link at path replaced, not followed
        if suffix == ".mp4":
            _write_mp4(labelled, tmp, fps, overlay)
        else:
            _write_gif(labelled, tmp, fps, overlay)
    return path


def _write_mp4(labelled: Any, path: Path, fps: float, overlay: bool) -> None:
    """The replayed frames as an MP4 (imageio with its ffmpeg: the ``video`` extra)."""
    try:
        import imageio.v2 as imageio
        import imageio_ffmpeg  # noqa: F401
    except ImportError:
        raise missing_extra("imageio-ffmpeg", "video") from None
    with imageio.get_writer(path, fps=fps, macro_block_size=8) as writer:

        def write(frame: np.ndarray, step: int, total: float) -> None:
            image = _overlay(frame, step, total) if overlay else frame
            writer.append_data(np.asarray(image))  # type: ignore[attr-defined]

        _replay(labelled, "rgb_array", write)


def _write_gif(labelled: Any, path: Path, fps: float, overlay: bool) -> None:
    """The replayed frames as a GIF (Pillow alone)."""
    images: list[Any] = []

    def collect(frame: np.ndarray, step: int, total: float) -> None:
        from PIL import Image

        image = _overlay(frame, step, total) if overlay else Image.fromarray(frame)
        images.append(image.quantize(colors=64))  # palette frames: ~1 byte per pixel

    _replay(labelled, "rgb_array", collect)
    duration = max(10, round(1000.0 / fps / 10) * 10)  # GIF delays are in 10 ms units
    images[0].save(
        path,
        format="GIF",
        save_all=True,
        append_images=images[1:],
        duration=duration,
        loop=0,
        optimize=False,
    )
