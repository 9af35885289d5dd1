"""Physics variants: registered ids, kwargs, the exact fast path, controllers on them."""

from __future__ import annotations

import math

import gymnasium as gym
import numpy as np
import pytest

import cartpole_rl
from cartpole_rl.envs.physics import CartPolePhysics
from cartpole_rl.envs.variants import CartPoleSwingUpEnv, CartPoleVariantEnv
from cartpole_rl.errors import UsageError
from cartpole_rl.evaluation import batched_physics, evaluate, run_sequential

pytestmark = pytest.mark.filterwarnings("ignore:.*is out of date.*")


def test_ids_are_registered_on_import():
    for env_id, steps, threshold in (
        ("cartpole_rl/CartPole-v0", 200, 195.0),
        ("cartpole_rl/CartPole-v1", 500, 475.0),
        ("cartpole_rl/CartPoleSwingUp-v0", 500, 400.0),
    ):
        spec = gym.spec(env_id)
        assert spec.max_episode_steps == steps and spec.reward_threshold == threshold


def test_physics_kwargs_reach_the_env():
    env = gym.make(
        "cartpole_rl/CartPole-v1",
        length=1.0,
        masspole=0.3,
        masscart=2.0,
        force_mag=15.0,
        gravity=9.0,
        tau=0.01,
        theta_threshold_degrees=20,
        x_threshold=3.0,
    )
    physics = CartPolePhysics.from_env(env)
    assert physics == CartPolePhysics(
        gravity=9.0,
        masscart=2.0,
        masspole=0.3,
        length=1.0,
        force_mag=15.0,
        tau=0.01,
        theta_threshold_radians=20 * 2 * math.pi / 360,
        x_threshold=3.0,
    )
    assert env.unwrapped.total_mass == 2.3
    assert env.observation_space.high[0] == np.float32(6.0)
    assert type(env.unwrapped).step is gym.envs.classic_control.cartpole.CartPoleEnv.step


def test_default_variant_is_bit_identical_to_gymnasium():
    ours, theirs = gym.make("cartpole_rl/CartPole-v1"), gym.make("CartPole-v1")
    assert CartPolePhysics.from_env(ours) == CartPolePhysics.from_env(theirs)
    for env in (ours, theirs):
        env.action_space.seed(0)
    obs_a, _ = ours.reset(seed=4)
    obs_b, _ = theirs.reset(seed=4)
    assert (obs_a == obs_b).all()
    for t in range(300):
        action = t % 3 == 0
        a, b = ours.step(int(action)), theirs.step(int(action))
        assert (a[0] == b[0]).all() and a[1:4] == b[1:4]
        if a[2] or a[3]:
            break


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"length": -1.0}, "length > 0"),
        ({"tau": 0}, "tau > 0"),
        ({"masspole": "heavy"}, "masspole must be a number"),
        ({"theta_threshold_degrees": float("nan")}, "theta_threshold_degrees > 0"),
    ],
)
def test_bad_physics_raise_usage_errors(kwargs, match):
    with pytest.raises(UsageError, match=match):
        CartPoleVariantEnv(**kwargs)


def test_lqr_balances_a_long_heavy_pole_and_fast_path_matches_sequential():
    env_kwargs = {"length": 1.0, "masspole": 0.3}
    env = gym.make("cartpole_rl/CartPole-v1", **env_kwargs)
    assert batched_physics(env) is not None
    agent = cartpole_rl.make_agent("lqr")
    result = evaluate(agent, env, n_episodes=100, seed=0)
    assert result.fast_path and result.solved and result.mean_return == 500.0
    agent.set_env(env)
    returns, lengths = run_sequential(
        agent, gym.make("cartpole_rl/CartPole-v1", **env_kwargs), 100, 0
    )
    np.testing.assert_array_equal(result.episode_returns, returns)
    np.testing.assert_array_equal(result.episode_lengths, lengths)


@pytest.mark.parametrize("name", ["pid", "bang-angle-velocity", "always-left"])
def test_fast_path_equals_sequential_loop_on_variants(name):
    env_kwargs = {"length": 0.8, "force_mag": 7.0, "tau": 0.025, "x_threshold": 2.0}
    agent = cartpole_rl.make_agent(name)
    result = evaluate(agent, gym.make("cartpole_rl/CartPole-v0", **env_kwargs), 30, seed=7)
    assert result.fast_path
    env = gym.make("cartpole_rl/CartPole-v0", **env_kwargs)
    agent.set_env(env)
    returns, lengths = run_sequential(agent, env, 30, 7)
    np.testing.assert_array_equal(result.episode_returns, returns)
    np.testing.assert_array_equal(result.episode_lengths, lengths)


def test_swing_up_starts_hanging_down_and_is_batched_with_its_own_threshold():
    env = gym.make("cartpole_rl/CartPoleSwingUp-v0")
    assert isinstance(env.unwrapped, CartPoleSwingUpEnv)
    obs, _ = env.reset(seed=0)
    assert abs(abs(obs[2]) - math.pi) < 0.06
    assert batched_physics(env) == (env.unwrapped.physics, 500, True)
    assert (
        batched_physics(gym.make("cartpole_rl/CartPoleSwingUp-v0", render_mode="rgb_array")) is None
    )
    obs, reward, terminated, _, info = env.step(1)
    assert 0.0 <= reward < 0.01 and not terminated and env.observation_space.contains(obs)
    assert info == {"upright": False}
    result = evaluate(cartpole_rl.make_agent("always-left"), env, n_episodes=3, seed=0)
    assert result.fast_path and not result.solved and result.threshold == 400.0
    assert result.time_to_upright == math.inf and result.to_dict()["time_to_upright"] is None
    returns, lengths = run_sequential(
        cartpole_rl.make_agent("always-left"), gym.make("cartpole_rl/CartPoleSwingUp-v0"), 3, 0
    )
    np.testing.assert_array_equal(result.episode_returns, returns)
    np.testing.assert_array_equal(result.episode_lengths, lengths)


def test_swing_up_observation_and_reward_are_the_formulas():
    env = gym.make("cartpole_rl/CartPoleSwingUp-v0")
    env.reset(seed=2)
    for t in range(300):
        obs, reward, terminated, truncated, info = env.step(t // 25 % 2)
        theta = env.unwrapped.state[2]
        wrapped = math.atan2(math.sin(theta), math.cos(theta))
        assert obs[2] == pytest.approx(wrapped, abs=1e-6)
        assert reward == pytest.approx((1 + math.cos(theta)) / 2, abs=1e-15)
        assert info["upright"] == (math.cos(theta) > 0.95)
        if terminated or truncated:
            break


def test_upright_steps_counts_only_a_full_hold():
    from cartpole_rl.envs.variants import upright_steps

    up = np.zeros((4, 200), dtype=bool)
    up[0, 10:60] = True  # exactly 50 steps, from step 11
    up[1, 10:59] = True  # 49: not held
    up[1, 100:160] = True  # then 60 from step 101
    up[3, :] = True  # but the episode is 30 steps long (padding)
    np.testing.assert_array_equal(
        upright_steps(up, lengths=np.array([200, 200, 200, 30])), [11, 101, np.inf, np.inf]
    )
    assert upright_steps(np.ones((2, 10), dtype=bool)).tolist() == [math.inf, math.inf]


def test_swing_up_pole_turns_freely_and_ends_off_track():
    env = gym.make("cartpole_rl/CartPoleSwingUp-v0")
    env.reset(seed=1)
    for t in range(500):
        obs, reward, terminated, truncated, _ = env.step(t // 20 % 2)
        assert -math.pi <= obs[2] <= math.pi and 0.0 <= reward <= 1.0
        if terminated or truncated:
            break
    with pytest.raises(UsageError, match="theta_threshold_degrees"):
        CartPoleSwingUpEnv(theta_threshold_degrees=30)
    with pytest.raises(UsageError, match="actions are 0 or 1"):
        CartPoleSwingUpEnv().step(3)
