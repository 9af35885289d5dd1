"""Every wrapper (and env variant): check_env, the env.spec round trip, seeded determinism,
torchrl's GymWrapper and SB3's DummyVecEnv."""

from __future__ import annotations

import os
import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import cartpole_rl  # noqa: F401  (registers the env ids)
from cartpole_rl import Perturbation
from cartpole_rl.wrappers import (
    WRAPPERS,
    ActionDelay,
    ActionNoise,
    ActionRepetition,
    BoundedDiscretizeObservation,
    DroppedObservations,
    ObservationDelay,
    ObservationNoise,
    Perturb,
    RandomizePhysics,
    RecordEpisodes,
    RewardDelay,
    SolvedCheck,
    StickyActions,
    StuckObservations,
)

os.environ.setdefault("SDL_VIDEODRIVER", "dummy")


def _factories(tmp_path):
    return {
        "discretize-flat": lambda: BoundedDiscretizeObservation(
            gym.make("CartPole-v1"), bins=(1, 1, 6, 12)
        ),
        "discretize-multi": lambda: BoundedDiscretizeObservation(
            gym.make("cartpole_rl/CartPole-v1", length=1.0), bins=3, flatten=False
        ),
        "discretize-mountaincar": lambda: BoundedDiscretizeObservation(
            gym.make("MountainCar-v0"), bins=(10, 5)
        ),
        "solved": lambda: SolvedCheck(gym.make("CartPole-v1"), window=3),
        "solved-variant": lambda: SolvedCheck(gym.make("cartpole_rl/CartPole-v0", masspole=0.3)),
        "record": lambda: RecordEpisodes(gym.make("CartPole-v1"), tmp_path / "a.jsonl"),
        "record-swingup": lambda: RecordEpisodes(
            gym.make("cartpole_rl/CartPoleSwingUp-v0"), tmp_path / "b.jsonl"
        ),
        "stack": lambda: SolvedCheck(
            BoundedDiscretizeObservation(
                RecordEpisodes(gym.make("cartpole_rl/CartPole-v1"), tmp_path / "c.jsonl"), bins=4
            ),
            threshold=100.0,
        ),
        "randomize-physics": lambda: RandomizePhysics(
            gym.make("CartPole-v1"), {"force_mag": "1:5,15:20", "masscart": (0.5, 2.0)}
        ),
        "observation-noise": lambda: ObservationNoise(gym.make("CartPole-v1"), 0.05),
        "observation-noise-mountaincar": lambda: ObservationNoise(
            gym.make("MountainCar-v0"), [0.01, 0.001]
        ),
        "action-delay": lambda: ActionDelay(gym.make("CartPole-v1"), 2),
        "sticky-actions": lambda: StickyActions(gym.make("Acrobot-v1"), 0.25),
        "perturb-hard": lambda: Perturb(gym.make("cartpole_rl/CartPole-v1"), "realworld-hard"),
        "perturb-swingup": lambda: Perturb(
            gym.make("cartpole_rl/CartPoleSwingUp-v0"), "packer-random"
        ),
        "perturb-recorded": lambda: SolvedCheck(
            RecordEpisodes(Perturb(gym.make("CartPole-v1"), "realworld-easy"), tmp_path / "d.jsonl")
        ),
        "randomize-pole-mass": lambda: RandomizePhysics(
            gym.make("CartPole-v1"), {"length": (0.3, 0.9)}, masspole_with_length=True
        ),
        "dropped-observations": lambda: DroppedObservations(gym.make("CartPole-v1"), 0.2, 3),
        "stuck-observations": lambda: StuckObservations(gym.make("MountainCar-v0"), 0.2, 3),
        "observation-delay": lambda: ObservationDelay(gym.make("CartPole-v1"), 3),
        "action-repetition": lambda: ActionRepetition(gym.make("Acrobot-v1"), 2),
        "action-noise": lambda: ActionNoise(gym.make("CartPole-v1"), 0.3),
        "reward-delay": lambda: RewardDelay(gym.make("cartpole_rl/CartPoleSwingUp-v0"), 4),
        # rwrl-medium's and -hard's noise carries observations out of CartPole's bounds (as
        # ObservationNoise says), which check_env refuses; every other layer is there
        "perturb-rwrl-easy": lambda: Perturb(gym.make("cartpole_rl/CartPole-v1"), "rwrl-easy"),
        "perturb-rwrl-swingup": lambda: Perturb(
            gym.make("cartpole_rl/CartPoleSwingUp-v0"),
            Perturbation.preset("rwrl-hard").replace(obs_noise=0.0),
        ),
        "variant-v1": lambda: gym.make("cartpole_rl/CartPole-v1", gravity=5.0, tau=0.01),
        "swingup": lambda: gym.make("cartpole_rl/CartPoleSwingUp-v0", masscart=2.0),
    }


NAMES = list(_factories(None))


@pytest.fixture(params=NAMES)
def make(request, tmp_path):
    return _factories(tmp_path)[request.param]


def test_every_wrapper_class_is_covered(tmp_path):
    covered = set()
    for factory in _factories(tmp_path).values():
        layer = factory()
        while isinstance(layer, gym.Wrapper):
            covered.add(type(layer))
            layer = layer.env
    assert set(WRAPPERS) <= covered
    for cls in WRAPPERS:
        assert issubclass(cls, gym.utils.RecordConstructorArgs), cls


def rollout(env, seed, n_steps=120):
    env.action_space.seed(seed)
    obs, _ = env.reset(seed=seed)
    trace = [np.asarray(obs).tolist()]
    for _ in range(n_steps):
        obs, reward, terminated, truncated, _ = env.step(env.action_space.sample())
        trace.append((np.asarray(obs).tolist(), float(reward), terminated, truncated))
        if terminated or truncated:
            obs, _ = env.reset()
            trace.append(np.asarray(obs).tolist())
    return trace


def test_check_env(make):
    env = make()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        check_env(env, skip_render_check=True)
    env.close()


def test_rebuilds_from_spec(make):
    env = make()
    rebuilt = gym.make(env.spec)

    def stack(e):
        types = []
        while isinstance(e, gym.Wrapper):
            types.append(type(e).__name__)
            e = e.env
        return [*types, type(e).__name__]

    assert stack(rebuilt) == stack(env)
    assert rebuilt.observation_space == env.observation_space
    assert rollout(rebuilt, 5) == rollout(env, 5)
    env.close()
    rebuilt.close()


def test_deterministic_under_a_seed(make):
    first, second = make(), make()
    assert rollout(first, 11) == rollout(second, 11)
    first.close()
    second.close()


def test_inside_torchrl_gymwrapper(make):
    import torchrl  # noqa: F401
    from torchrl.envs import GymWrapper

    env = GymWrapper(make())
    td = env.rollout(20, break_when_any_done=False)
    assert td.batch_size[0] == 20
    assert "observation" in td
    env.close()


def test_under_sb3_dummyvecenv(make):
    import stable_baselines3  # noqa: F401
    from stable_baselines3.common.vec_env import DummyVecEnv

    vec = DummyVecEnv([make, make])
    vec.seed(0)
    obs = vec.reset()
    assert len(obs) == 2
    for _ in range(30):
        obs, rewards, _, infos = vec.step(np.array([vec.action_space.sample()] * 2))
    assert rewards.shape == (2,) and len(infos) == 2
    vec.close()
