"""RecordEpisodes, replay and render_video: exact replays, tampered files refused, GIF frames."""

from __future__ import annotations

import json
import os

import gymnasium as gym
import numpy as np
import pytest
from PIL import Image

import cartpole_rl
from cartpole_rl.errors import UsageError
from cartpole_rl.wrappers import (
    BoundedDiscretizeObservation,
    RecordEpisodes,
    RecordingError,
    ReplayMismatchError,
    load_episodes,
    record_agent,
    render_video,
    replay,
    save_episodes,
)

os.environ.setdefault("SDL_VIDEODRIVER", "dummy")


def play_random(env, episodes, seed=None, max_steps=60):
    env.action_space.seed(0)
    for i in range(episodes):
        env.reset(seed=None if seed is None else seed + i)
        for _ in range(max_steps):
            *_, terminated, truncated, _ = env.step(env.action_space.sample())
            if terminated or truncated:
                break
    env.close()


def test_recorded_episodes_replay_identically(tmp_path):
    path = tmp_path / "run.jsonl"
    env = RecordEpisodes(gym.make("cartpole_rl/CartPole-v1", length=0.7), path)
    play_random(env, 3, seed=10)
    episodes = load_episodes(path)
    assert [e.seed for e in episodes] == [10, 11, 12]
    assert episodes[0].env_id == "cartpole_rl/CartPole-v1"
    assert episodes[0].env_kwargs == {"length": 0.7}
    replayed = replay(path)
    assert [e.steps for e in replayed] == [e.steps for e in episodes]
    line = json.loads(path.read_text().splitlines()[0])
    assert line["format"] == "cartpole_rl.episode" and line["version"] == 1
    assert len(line["observations"]) == line["steps"] + 1 == len(line["actions"]) + 1


def test_seedless_resets_replay_from_the_generator_state(tmp_path):
    path = tmp_path / "seedless.jsonl"
    env = RecordEpisodes(gym.make("CartPole-v1"), path)
    env.reset(seed=5)
    play_random(env, 3, seed=None)  # resets without a seed continue the env's generator
    episodes = load_episodes(path)
    assert episodes[0].seed is None and episodes[0].rng_state is not None
    assert len(replay(path)) == len(episodes) >= 3
    assert len(replay(path, episode=-1)) == 1


def test_interrupted_episode_and_wrapper_stack_replay(tmp_path):
    path = tmp_path / "stack.jsonl"
    inner = BoundedDiscretizeObservation(gym.make("CartPole-v1"), bins=(1, 1, 6, 12))
    env = RecordEpisodes(inner, path)
    env.reset(seed=1)
    env.step(0)
    env.step(1)
    env.reset(seed=2)  # cuts the first episode short: still written
    env.step(1)
    env.close()
    first, second = load_episodes(path)
    assert first.steps == 2 and not (first.terminated or first.truncated)
    assert isinstance(first.observations[0], int)  # discretised observations recorded
    assert second.steps == 1
    replay(path)


@pytest.mark.parametrize(
    ("field", "change"),
    [
        ("observations", lambda v: [v[0], [x + 1e-6 for x in v[1]], *v[2:]]),
        ("rewards", lambda v: [2.0, *v[1:]]),
        ("actions", lambda v: [1 - v[0], *v[1:]]),
        ("seed", lambda v: v + 1),
        ("env_kwargs", lambda v: {"length": 0.9}),
    ],
)
def test_a_tampered_file_is_refused(tmp_path, field, change):
    path = tmp_path / "run.jsonl"
    episode = record_agent(
        cartpole_rl.make_agent("pid"), "cartpole_rl/CartPole-v1", seed=3, max_steps=30
    )
    data = episode.to_dict()
    data[field] = change(data[field])
    if field == "env_kwargs":
        data["env_spec"] = None  # replay from id and kwargs
    path.write_text(json.dumps(data) + "\n")
    with pytest.raises(ReplayMismatchError, match=r"differs|on replay but|ended"):
        replay(path)


def test_an_env_that_cannot_be_rebuilt_is_a_recording_error(tmp_path):
    data = record_agent(cartpole_rl.make_agent("lqr"), "CartPole-v1", max_steps=3).to_dict()
    data.update(env_spec=None, env_kwargs={"length": 0.9})
    path = tmp_path / "run.jsonl"
    path.write_text(json.dumps(data) + "\n")
    with pytest.raises(RecordingError, match="cannot rebuild"):
        replay(path)


@pytest.mark.parametrize(
    ("text", "match"),
    [
        ("not json\n", "not JSON"),
        ('{"format": "other"}\n', "not a cartpole_rl.episode"),
        ('{"format": "cartpole_rl.episode", "version": 9}\n', "version 9"),
        ('{"format": "cartpole_rl.episode", "version": 1}\n', "missing field"),
        ("\n", "no episode"),
    ],
)
def test_unreadable_files_raise_recording_errors(tmp_path, text, match):
    path = tmp_path / "bad.jsonl"
    path.write_text(text)
    with pytest.raises(RecordingError, match=match):
        replay(path)
    with pytest.raises(RecordingError, match="no such recording"):
        load_episodes(tmp_path / "missing.jsonl")


def test_gif_has_one_frame_per_step_plus_the_first(tmp_path):
    episode = record_agent(cartpole_rl.make_agent("lqr"), "CartPole-v1", seed=3, max_steps=25)
    path = save_episodes([episode], tmp_path / "lqr.jsonl")
    gif = render_video(path, tmp_path / "lqr.gif", fps=25)
    with Image.open(gif) as image:
        assert image.n_frames == episode.steps + 1 == 26
        assert image.size == (600, 400)
        assert image.info["duration"] == 40


def test_mp4_and_bad_suffix(tmp_path):
    import imageio_ffmpeg  # noqa: F401

    episode = record_agent(cartpole_rl.make_agent("lqr"), "CartPole-v1", seed=0, max_steps=10)
    mp4 = render_video(episode, tmp_path / "lqr.mp4")
    import imageio.v2 as imageio

    with imageio.get_reader(mp4) as reader:
        assert reader.count_frames() == 11
    with pytest.raises(UsageError, match=r"\.gif or \.mp4"):
        render_video(episode, tmp_path / "lqr.avi")


def test_record_agent_in_memory_and_observations_match_env():
    episode = record_agent(cartpole_rl.make_agent("lqr"), "cartpole_rl/CartPole-v1", seed=2)
    assert episode.steps == 500 and episode.truncated and episode.total_return == 500.0
    env = gym.make("cartpole_rl/CartPole-v1")
    obs, _ = env.reset(seed=2)
    assert np.asarray(episode.observations[0], dtype=np.float32).tolist() == obs.tolist()


def test_vector_recording_replays_every_sub_env_episode(tmp_path):
    from cartpole_rl.wrappers import vector

    path = tmp_path / "vec.jsonl"
    envs = gym.make_vec("cartpole_rl/CartPole-v1", num_envs=3, vectorization_mode="sync")
    envs = vector.SolvedCheck(vector.RecordEpisodes(envs, path, keep=True), threshold=50.0)
    envs.reset(seed=7)
    rng = np.random.default_rng(0)
    ends = 0
    for _ in range(80):
        _, _, term, trunc, _ = envs.step(rng.integers(0, 2, size=3))
        ends += int((term | trunc).sum())
    envs.close()  # also writes the three unfinished episodes
    episodes = load_episodes(path)
    assert len(episodes) == ends + 3 == envs.n_episodes + 3
    assert sorted(e.seed for e in episodes if e.seed is not None) == [7, 8, 9]
    assert all(e.rng_state is not None for e in episodes if e.seed is None)
    replay(path)
    with pytest.raises(UsageError, match="needs a SyncVectorEnv"):
        vector.RecordEpisodes(
            gym.make_vec("CartPole-v1", 2, vectorization_mode="vector_entry_point")
        )
