"""lqg: the Kalman filter, the delay line, the state reset, and its validation."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

from cartpole_rl import Perturbation, evaluate, make_agent
from cartpole_rl.agents.control import LQR
from cartpole_rl.agents.lqg import LQG
from cartpole_rl.agents.registry import get_spec
from cartpole_rl.errors import InvalidParameterError, UsageError
from cartpole_rl.wrappers import Perturb

#: lqg with nothing to filter or wait for, and lqr's weights: it should act as lqr does
PLAIN = {"delay": 0, "obs_noise": 0.0, "sticky": 0.0, "hysteresis": 0.0} | {
    key: 1.0 for key in ("q_x", "q_x_dot", "q_angle_dot", "r")
}


def rollout(agent, env, seed: int, steps: int = 500):
    """One episode of ``agent`` on ``env``: (observations, actions, true states, agent states)."""
    obs, _ = env.reset(seed=seed)
    state, start = None, np.array([True])
    seen, actions, true, memory = [], [], [], []
    for _ in range(steps):
        action, state = agent.predict(obs, state, start)
        start = np.array([False])
        seen.append(obs)
        actions.append(int(action))
        obs, _, terminated, truncated, _ = env.step(int(action))
        true.append(np.array(env.unwrapped.state, dtype=float))
        memory.append(state[0].copy())
        if terminated or truncated:
            break
    return np.array(seen), np.array(actions), np.array(true), np.array(memory)


def test_without_noise_or_delay_it_acts_as_lqr():
    agent, lqr, env = make_agent("lqg", **PLAIN), LQR(), gym.make("CartPole-v1")
    agent.set_env(env)
    lqr.set_env(env)
    for seed in range(3):
        obs, actions, _, _ = rollout(agent, env, seed)
        assert len(actions) == 500
        # the filter trusts a noiseless reading all but fully (measured: every one of 1,500)
        assert (lqr.predict(obs)[0] == actions).mean() >= 0.99
    assert evaluate(agent, "CartPole-v1", n_episodes=20).mean_return == 500.0


def test_the_estimate_converges_to_the_true_state_under_noise():
    sigma = 0.05
    env = Perturb(gym.make("CartPole-v1"), Perturbation(obs_noise=sigma))
    agent = make_agent("lqg", **{**PLAIN, "obs_noise": sigma, "process_noise": 1.0})
    agent.set_env(env)
    errors, raw = [], []
    for seed in range(3):
        obs, _, true, memory = rollout(agent, env, seed, steps=300)
        # memory[t, :4] is the prior estimate of the state after step t; true[t] that state
        errors.append(memory[20:, :4] - true[20:])
        raw.append(obs[21:] - true[20:-1])
    rms = np.sqrt(np.mean(np.concatenate(errors) ** 2, axis=0))
    rms_raw = np.sqrt(np.mean(np.concatenate(raw) ** 2, axis=0))
    np.testing.assert_allclose(rms_raw, sigma, rtol=0.1)  # the readings are that noisy
    # the estimate is much closer than any reading (measured: 0.28, 0.46, 0.28, 0.56 sigma)
    assert (rms < np.array([0.4, 0.6, 0.4, 0.7]) * sigma).all(), rms / sigma


def test_the_delay_line_is_the_envs():
    delay = 3
    env = Perturb(gym.make("CartPole-v1"), Perturbation(action_delay=delay))
    agent = make_agent("lqg", delay=delay)
    agent.set_env(env)
    _, actions, _, memory = rollout(agent, env, seed=0, steps=20)
    force = agent.physics.force_mag
    chosen = np.where(actions == 1, force, -force)
    # applied at t: a_{t-k}, a_0 before that; after step t the line holds t+1 .. t+k
    applied = np.concatenate([[chosen[0]] * delay, chosen])
    for t in range(len(actions)):
        np.testing.assert_array_equal(memory[t, 5 : 5 + delay], applied[t + 1 : t + 1 + delay])


def test_with_the_envs_delay_it_beats_lqr():
    # 5 steps of delay: lqr (and lqg told delay=0) lose the pole within ~30 steps
    delayed = Perturbation(action_delay=5)
    told = evaluate(
        make_agent("lqg", **{**PLAIN, "delay": 5}), "CartPole-v1", 20, 0, perturbation=delayed
    )
    blind = evaluate(make_agent("lqg", **PLAIN), "CartPole-v1", 20, 0, perturbation=delayed)
    lqr = evaluate(make_agent("lqr"), "CartPole-v1", 20, 0, perturbation=delayed)
    assert lqr.mean_return < 100.0 and blind.mean_return < 100.0  # measured: 32.5 both
    assert told.mean_return >= lqr.mean_return + 250.0, told.mean_return  # measured: 353.6


def test_state_is_reset_at_episode_start():
    agent = make_agent("lqg")
    rng = np.random.default_rng(0)
    obs = rng.uniform(-0.05, 0.05, size=(3, 4))
    _, state = agent.predict(obs)
    for _ in range(5):
        _, state = agent.predict(obs + rng.normal(0.0, 0.01, size=obs.shape), state)
    fresh_actions, fresh_state = agent.predict(obs)
    actions, reset = agent.predict(obs, state, episode_start=np.array([True, False, True]))
    np.testing.assert_array_equal(reset[[0, 2]], fresh_state[[0, 2]])
    np.testing.assert_array_equal(actions[[0, 2]], fresh_actions[[0, 2]])
    _, carried = agent.predict(obs, state, episode_start=np.array([False, False, False]))
    np.testing.assert_array_equal(reset[1], carried[1])
    assert not np.array_equal(reset[1], fresh_state[1])


def test_the_model_comes_from_one_method():
    class LongPoleModel(LQG):
        def _model(self):
            return self.physics.replace(length=1.0).discretized()

    bound = LQG()
    bound.set_env(gym.make("cartpole_rl/CartPole-v1", length=1.0))
    np.testing.assert_allclose(LongPoleModel().gain, bound.gain)
    np.testing.assert_allclose(LongPoleModel().kalman_gain, bound.kalman_gain)
    assert not np.allclose(LQG().gain, bound.gain)


@pytest.mark.parametrize(
    "params, match",
    [
        ({"delay": -1}, r"parameter 'delay' must be in \[0, 50\], but got -1\.$"),
        ({"delay": 51}, r"parameter 'delay' must be in \[0, 50\], but got 51"),
        ({"obs_noise": -0.1}, r"parameter 'obs_noise' must be in \[0, 1000\]"),
        ({"sticky": 1.0}, r"parameter 'sticky' must be in \[0, 1\), but got 1\.0"),
        ({"sticky": -0.1}, r"parameter 'sticky' must be in \[0, 1\)"),
        ({"process_noise": 0.0}, r"parameter 'process_noise' must be in \(0, 1000000\]"),
        ({"hysteresis": -1.0}, r"parameter 'hysteresis' must be in \[0, 1000000\]"),
        ({"q_angle": 0.0}, r"parameter 'q_angle' must be in \(0, 1000000000\]"),
        ({"obs_noise": float("nan")}, "parameter 'obs_noise' expects a finite float"),
    ],
)
def test_bad_params_are_invalid_parameters(params, match):
    with pytest.raises(InvalidParameterError, match=f"lqg: {match}") as info:
        make_agent("lqg", **params)
    assert "\n" not in str(info.value)


def test_a_fractional_delay_is_refused_by_the_registry():
    with pytest.raises(InvalidParameterError, match="'delay' expects int"):
        make_agent("lqg", delay=1.5)


def test_a_non_cartpole_env_is_a_usage_error():
    with pytest.raises(UsageError, match="lqg controls a CartPole, but Acrobot-v1 is not one"):
        evaluate(make_agent("lqg"), "Acrobot-v1", n_episodes=1)


def test_registered_as_a_controller_whose_space_holds_its_defaults():
    spec = get_spec("lqg")
    assert spec.kind == "controller" and spec.load_class() is LQG
    assert set(spec.space) == set(spec.defaults)
    for key, entry in spec.space.items():
        assert entry.contains(spec.defaults[key]), key
