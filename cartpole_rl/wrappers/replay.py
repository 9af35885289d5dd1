"""Headless replay of recorded episodes, and their rendering to GIF (Pillow) or MP4 (ffmpeg).

:func:`replay` re-simulates each episode from its seed (or generator state) and actions on a
fresh env and raises :class:`ReplayMismatchError` if an observation, reward or end flag differs
from the recording: a tampered file, or one recorded with other physics or library versions.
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

from cartpole_rl.errors import CartpoleRLError, UsageError, missing_extra
from cartpole_rl.wrappers.recording import Episode, RecordEpisodes, load_episodes


class ReplayMismatchError(CartpoleRLError, ValueError):
    """A replayed episode that does not reproduce its recording."""


def _episodes(source: Any, episode: int | None) -> tuple[list[Episode], str]:
    if isinstance(source, Episode):
        episodes, name = [source], "episode"
    elif isinstance(source, list | tuple) and all(isinstance(e, Episode) for e in source):
        episodes, name = list(source), "episodes"
    else:
        episodes, name = load_episodes(source), str(source)
    if episode is not None:
        if not -len(episodes) <= episode < len(episodes):
            raise UsageError(f"{name} holds {len(episodes)} episode(s); no episode {episode}.")
        episodes = [episodes[episode]]
    return episodes, name


def _action(space: gym.Space, action: Any) -> Any:
    if isinstance(space, gym.spaces.Discrete):
        return int(action)
    return np.asarray(action, dtype=space.dtype)


def _same(recorded: Any, replayed: Any) -> bool:
    return np.asarray(recorded).tolist() == np.asarray(replayed).tolist()


def _start(env: gym.Env, episode: Episode) -> Any:
    if episode.seed is None and episode.rng_state is not None:
        state = episode.rng_state
        bit_generator = getattr(np.random, state["bit_generator"])()
        bit_generator.state = state
        env.unwrapped.np_random = np.random.Generator(bit_generator)
    obs, _ = env.reset(seed=episode.seed, options=episode.options)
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
        ReplayMismatchError: an observation, reward or end flag differs from the recording.
    """
    episodes, name = _episodes(source, episode)
    if on_frame is not None and render_mode is None:
        render_mode = "rgb_array"
    for number, ep in enumerate(episodes):
        where = f"{name}: episode {number}"
        env = ep.make_env(render_mode=render_mode)
        try:
            obs = _start(env, ep)
            if not _same(ep.observations[0], obs):
                raise ReplayMismatchError(
                    f"{where}: the reset observation {np.asarray(obs).tolist()} differs from "
                    f"the recorded {ep.observations[0]}; the file was modified or recorded "
                    "with other physics or library versions."
                )
            total = 0.0
            if on_frame is not None:
                on_frame(np.asarray(env.render()), 0, total)
            for t, action in enumerate(ep.actions, start=1):
                obs, reward, terminated, truncated, _ = env.step(_action(env.action_space, action))
                total += float(reward)
                for what, recorded, got in (
                    ("observation", ep.observations[t], obs),
                    ("reward", ep.rewards[t - 1], reward),
                ):
                    if not _same(recorded, got):
                        raise ReplayMismatchError(
                            f"{where}: the {what} after step {t} is {np.asarray(got).tolist()} "
                            f"on replay but {recorded} in the recording; the file was modified "
                            "or recorded with other physics or library versions."
                        )
                ended = terminated or truncated
                if ended and t < ep.steps:
                    raise ReplayMismatchError(
                        f"{where}: the replay ended after step {t}, but the recording has "
                        f"{ep.steps} steps."
                    )
                if on_frame is not None:
                    on_frame(np.asarray(env.render()), t, total)
            if (ep.terminated or ep.truncated) and (
                bool(terminated) != ep.terminated or bool(truncated) != ep.truncated
            ):
                raise ReplayMismatchError(
                    f"{where}: the replay ended with terminated={bool(terminated)}, "
                    f"truncated={bool(truncated)}, but the recording says "
                    f"terminated={ep.terminated}, truncated={ep.truncated}."
                )
        finally:
            env.close()
    return episodes


def record_agent(
    agent: Any,
    env: str = "CartPole-v1",
    *,
    seed: int = 0,
    env_kwargs: dict[str, Any] | None = None,
    max_steps: int | None = None,
    deterministic: bool = True,
) -> Episode:
    """Run one seeded episode of ``agent`` (SB3 ``predict``) and return its recording."""
    try:
        made = gym.make(env, **(env_kwargs or {}))
    except gym.error.Error as error:
        raise UsageError(f"cannot make env {env!r}: {error}") from None
    except TypeError as error:
        raise UsageError(f"bad env arguments for {env!r}: {error}") from None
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
        path: output file; ``.gif`` needs only Pillow, ``.mp4`` the ``video`` extra.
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
    episodes, _ = _episodes(source, episode)
    if fps is None:
        probe = episodes[0].make_env()
        fps = float(probe.metadata.get("render_fps") or 50)
        probe.close()
    if not fps > 0:
        raise UsageError(f"fps must be > 0, but got {fps=}.")
    path.parent.mkdir(parents=True, exist_ok=True)
    if suffix == ".mp4":
        try:
            import imageio.v2 as imageio
            import imageio_ffmpeg  # noqa: F401
        except ImportError:
            raise missing_extra("imageio-ffmpeg", "video") from None
        with imageio.get_writer(path, fps=fps, macro_block_size=8) as writer:

            def write(frame: np.ndarray, step: int, total: float) -> None:
                image = _overlay(frame, step, total) if overlay else frame
                writer.append_data(np.asarray(image))  # type: ignore[attr-defined]

            replay(episodes, on_frame=write)
        return path
    images: list[Any] = []

    def collect(frame: np.ndarray, step: int, total: float) -> None:
        from PIL import Image

        image = _overlay(frame, step, total) if overlay else Image.fromarray(frame)
        images.append(image.quantize(colors=64))  # palette frames: ~1 byte per pixel

    replay(episodes, on_frame=collect)
    duration = max(10, round(1000.0 / fps / 10) * 10)  # GIF delays are in 10 ms units
    images[0].save(
        path, save_all=True, append_images=images[1:], duration=duration, loop=0, optimize=False
    )
    return path
