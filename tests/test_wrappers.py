"""BoundedDiscretizeObservation and SolvedCheck behaviour, single and vector versions."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import cartpole_rl
from cartpole_rl.errors import InvalidObservationError, UsageError
from cartpole_rl.wrappers import BoundedDiscretizeObservation, SolvedCheck, vector
from cartpole_rl.wrappers.discretize import Discretizer


def test_cartpole_bounds_default_and_follow_the_variant_thresholds():
    env = BoundedDiscretizeObservation(gym.make("CartPole-v1"), bins=(1, 1, 6, 12))
    assert env.discretizer == Discretizer.cartpole()
    variant = gym.make("cartpole_rl/CartPole-v1", x_threshold=3.0, theta_threshold_degrees=20)
    d = BoundedDiscretizeObservation(variant, bins=4).discretizer
    assert d.high[0] == 3.0 and d.high[2] == pytest.approx(np.radians(20))
    assert d.high[1] == 3.0 and d.high[3] == 3.5
    given = BoundedDiscretizeObservation(gym.make("CartPole-v1"), 2, low=[-1] * 4, high=[1] * 4)
    assert given.discretizer.high.tolist() == [1.0] * 4


def test_observations_match_the_discretizer_and_the_space():
    env = BoundedDiscretizeObservation(gym.make("MountainCar-v0"), bins=(7, 3))
    raw = gym.make("MountainCar-v0")
    obs, _ = env.reset(seed=2)
    raw_obs, _ = raw.reset(seed=2)
    assert obs == env.discretizer.flat(raw_obs) and env.observation_space.contains(obs)
    multi = BoundedDiscretizeObservation(gym.make("MountainCar-v0"), bins=(7, 3), flatten=False)
    m_obs, _ = multi.reset(seed=2)
    assert np.ravel_multi_index(tuple(m_obs), (7, 3)) == obs
    assert multi.observation_space.contains(m_obs)


def test_errors_name_the_problem():
    with pytest.raises(UsageError, match="unbounded in dimension"):
        BoundedDiscretizeObservation(gym.make("Acrobot-v1"), bins=3, low=[np.inf] * 6)
    with pytest.raises(UsageError, match="needs a Box observation space"):
        BoundedDiscretizeObservation(gym.make("FrozenLake-v1"), bins=3)
    with pytest.raises(UsageError, match=r"low has 3 values .* 4 dimensions"):
        BoundedDiscretizeObservation(gym.make("CartPole-v1"), bins=3, low=[0, 0, 0])
    with pytest.raises(UsageError, match="bins has 2 entries"):
        BoundedDiscretizeObservation(gym.make("CartPole-v1"), bins=(2, 2))
    env = BoundedDiscretizeObservation(gym.make("CartPole-v1"), bins=3)
    with pytest.raises(InvalidObservationError, match=r"dimension\(s\) \[3\]"):
        env.observation(np.array([0.0, 0.0, 0.0, np.nan], dtype=np.float32))


def test_solved_check_reports_at_episode_ends():
    env = SolvedCheck(gym.make("CartPole-v1"), threshold=30.0, window=3)
    agent = cartpole_rl.make_agent("lqr")
    infos = []
    for seed in range(4):
        obs, _ = env.reset(seed=seed)
        done = False
        while not done:
            obs, _, terminated, truncated, info = env.step(int(agent.predict(obs)[0]))
            done = terminated or truncated
            assert ("solved" in info) == done
        infos.append(info)
    assert [i["solved"] for i in infos] == [False, False, True, True]
    assert infos[2]["episodes_to_solve"] == 0 and env.episodes_to_solve == 0
    assert env.rolling_mean == 500.0 and env.n_episodes == 4 and env.solved
    env.reset(seed=9)
    env.step(0)
    env.reset(seed=10)  # a cut-short episode is not counted
    assert env.n_episodes == 4


def test_solved_check_threshold_from_spec_or_error():
    assert SolvedCheck(gym.make("cartpole_rl/CartPole-v0")).threshold == 195.0
    assert SolvedCheck(gym.make("cartpole_rl/CartPoleSwingUp-v0")).threshold == 400.0
    with pytest.raises(UsageError, match="no reward_threshold"):
        SolvedCheck(gym.make("Pendulum-v1"))
    assert SolvedCheck(gym.make("Pendulum-v1"), threshold=-200).threshold == -200


def test_vector_discretize_equals_the_single_env_version():
    envs = vector.BoundedDiscretizeObservation(
        gym.make_vec("CartPole-v1", num_envs=4, vectorization_mode="sync"), bins=(1, 1, 6, 12)
    )
    singles = [BoundedDiscretizeObservation(gym.make("CartPole-v1"), (1, 1, 6, 12)) for _ in "1234"]
    obs, _ = envs.reset(seed=0)
    assert obs.tolist() == [env.reset(seed=i)[0] for i, env in enumerate(singles)]
    assert envs.observation_space.contains(obs)
    for _ in range(5):
        obs, *_ = envs.step(np.ones(4, dtype=np.int64))
        assert obs.tolist() == [env.step(1)[0] for env in singles]
    multi = vector.BoundedDiscretizeObservation(
        gym.make_vec("CartPole-v1", 2, vectorization_mode="sync"), bins=3, flatten=False
    )
    assert multi.reset(seed=0)[0].shape == (2, 4)


@pytest.mark.parametrize("mode", ["next", "same", "disabled"])
def test_vector_solved_check_counts_the_same_episodes_as_single_envs(mode):
    from gymnasium.vector import AutoresetMode, SyncVectorEnv

    autoreset = {
        "next": AutoresetMode.NEXT_STEP,
        "same": AutoresetMode.SAME_STEP,
        "disabled": AutoresetMode.DISABLED,
    }[mode]
    envs = SyncVectorEnv([lambda: gym.make("CartPole-v1")] * 3, autoreset_mode=autoreset)
    envs = vector.SolvedCheck(envs, threshold=20.0, window=5)
    envs.reset(seed=0)
    rng = np.random.default_rng(0)
    lengths, steps = [], np.zeros(3, dtype=int)
    prev_done = np.zeros(3, dtype=bool)
    for _ in range(150):
        actions = rng.integers(0, 2, size=3)
        _, _, term, trunc, infos = envs.step(actions)
        done = term | trunc
        counted = ~prev_done if mode == "next" else np.ones(3, dtype=bool)
        steps[counted] += 1
        if done.any():
            assert (infos["_rolling_mean"] == done).all()
            lengths.extend(steps[done].tolist())
            steps[done] = 0
        if mode == "disabled" and done.any():
            envs.reset(options={"reset_mask": done})
        prev_done = done
    assert envs.n_episodes == len(lengths) > 5
    assert envs.rolling_mean == pytest.approx(np.mean(lengths[-5:]))
