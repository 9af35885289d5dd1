"""The energy-swingup controller swings the pole up, holds it, and keeps the cart on the track."""

from __future__ import annotations

import json

import gymnasium as gym
import numpy as np
import pytest

from cartpole_rl import evaluate, make_agent
from cartpole_rl.agents import get_spec
from cartpole_rl.agents.swingup import EnergySwingUp
from cartpole_rl.cli import main
from cartpole_rl.errors import InvalidParameterError, UsageError
from cartpole_rl.spaces import FloatRange

SWING_UP = "cartpole_rl/CartPoleSwingUp-v0"


def cosines(agent, env, seed):
    """cos(theta) after each action of one episode, and whether it left the track."""
    agent.set_env(env)
    obs, _ = env.reset(seed=seed)
    state, out = None, []
    for t in range(500):
        action, state = agent.predict(obs, state, np.array([t == 0]), deterministic=True)
        obs, _, terminated, truncated, _ = env.step(int(action))
        out.append(float(np.cos(obs[2])))
        if terminated:
            return np.array(out), True
        if truncated:
            break
    return np.array(out), False


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_swings_up_and_holds_on_the_nominal_pole(seed):
    cos, left_track = cosines(EnergySwingUp(), gym.make(SWING_UP), seed)
    assert not left_track and len(cos) == 500
    assert cos[0] < -0.9  # it starts hanging
    assert (cos[150:] > 0.95).all()  # up within 150 steps, and it stays up


def test_keeps_a_long_heavy_pole_on_the_track():
    env = gym.make(SWING_UP, length=1.0, masspole=0.3)
    result = evaluate(EnergySwingUp(), env, n_episodes=3, seed=0)
    assert (np.asarray(result.episode_lengths) == 500).all()
    assert result.mean_return > 250


def test_designs_on_the_envs_physics():
    agent = EnergySwingUp()
    agent.set_env(gym.make(SWING_UP, length=1.0, masspole=0.3))
    lqr = make_agent("lqr")
    lqr.set_env(gym.make("cartpole_rl/CartPole-v1", length=1.0, masspole=0.3))
    assert agent.physics.length == 1.0
    np.testing.assert_allclose(agent.gain, lqr.gain)


def test_on_the_upright_cartpole_it_acts_as_lqr():
    agent, lqr, env = EnergySwingUp(), make_agent("lqr"), gym.make("CartPole-v1")
    agent.set_env(env)
    lqr.set_env(env)
    for seed in range(3):
        obs, _ = env.reset(seed=seed)
        state, done, steps = None, False, 0
        while not done:
            action, state = agent.predict(obs, state, np.array([steps == 0]))
            assert action == lqr.predict(obs)[0]
            obs, _, terminated, truncated, _ = env.step(int(action))
            done, steps = terminated or truncated, steps + 1
        assert steps == 500


def test_is_deterministic_on_a_batch():
    agent = EnergySwingUp()
    obs = np.random.default_rng(0).normal(size=(8, 4))
    first, _ = agent.predict(obs, deterministic=False)
    again, _ = agent.predict(obs, deterministic=False)
    assert agent.is_deterministic(False) and (first == again).all()
    assert [int(agent.predict(row)[0]) for row in obs] == first.tolist()


@pytest.mark.parametrize(
    "params, name",
    [
        ({"pump_gain": 0.0}, "pump_gain"),
        ({"cart_velocity": -1.0}, "cart_velocity"),
        ({"track_fraction": 1.5}, "track_fraction"),
    ],
)
def test_a_bad_gain_is_an_invalid_parameter(params, name):
    with pytest.raises(
        InvalidParameterError, match=f"energy-swingup: parameter {name!r} must be in"
    ) as info:
        make_agent("energy-swingup", **params)
    assert "\n" not in str(info.value)


def test_a_non_cartpole_env_is_a_usage_error():
    message = "energy-swingup controls a CartPole, but Acrobot-v1 is not one"
    with pytest.raises(UsageError, match=message):
        evaluate(EnergySwingUp(), "Acrobot-v1", n_episodes=1)


def test_registered_as_a_controller_with_its_space():
    spec = get_spec("energy-swingup")
    assert spec.kind == "controller" and spec.load_class() is EnergySwingUp
    assert set(spec.space) == set(spec.defaults)
    for key, entry in spec.space.items():
        assert isinstance(entry, FloatRange) and entry.contains(spec.defaults[key]), key


def test_cli_evaluate_json(capsys):
    argv = ["evaluate", "energy-swingup", "--env", SWING_UP, "--episodes", "5", "--json"]
    code = main(argv)
    data = json.loads(capsys.readouterr().out)
    assert code == 0 and data["agent"] == "energy-swingup" and data["mean_return"] > 440


def test_cli_non_cartpole_exits_2_with_one_line(capsys):
    code = main(["evaluate", "energy-swingup", "--env", "Acrobot-v1"])
    out, err = capsys.readouterr()
    assert code == 2 and out == "" and "is not one" in err
    assert len(err.strip().splitlines()) == 1
