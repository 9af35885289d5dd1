"""``reinforce``'s and ``sysid-lqr``'s compiled training episodes == the per-step Gymnasium loop.

On v0, v1, a long heavy pole and ``packer-random`` (physics drawn at every reset), 5 seeds
each: the compiled path (numba) gives the same training episodes, solve time, learned
parameters (REINFORCE's weights after every episode; sysid-lqr's gains, model and model
errors), agent generator and env generators as ``CARTPOLE_RL_KERNEL=python``; a mutated
sampling rule, return-to-go or input sign is caught; what the kernel cannot step runs the loop.
"""

from __future__ import annotations

import functools
import json
from typing import Any

import gymnasium as gym
import kernel_training as shared
import numpy as np
import pytest
from kernel_training import ENVS, SEEDS, make_training_env, train_on

from cartpole_rl import evaluate, make_agent
from cartpole_rl.envs import kernel
from cartpole_rl.training import compiled, train
from cartpole_rl.wrappers import ObservationNoise, Perturb

HAS_NUMBA = kernel.numba_available()
pytestmark = pytest.mark.skipif(not HAS_NUMBA, reason="numba not installed")
#: budgets: to REINFORCE's first full-length episodes; sysid-lqr identifies in its first
#: episode, so every later one is a compiled one
BUDGET = {"reinforce": 80, "sysid-lqr": 12}
LEARNERS = list(BUDGET)


def _train(name: str, env_key: str, seed: int, kernel_name: str, **kwargs: Any):
    return train_on(name, env_key, seed, kernel_name, kwargs.pop("budget", BUDGET[name]), **kwargs)


@functools.cache
def _reference(name: str, env_key: str, seed: int):
    return _train(name, env_key, seed, "python")


def _learned(name: str, agent: Any) -> dict[str, Any]:
    if name == "reinforce":
        return {"weights": agent.weights}
    model = agent.model
    return {
        "gain": agent.gain,
        "threshold": agent.threshold,
        "model": None if model is None else np.concatenate([model.a, model.b, model.c[:, None]], 1),
        "model_errors": np.array(agent.model_errors, dtype=float),
        "exploration_steps": agent.exploration_steps,
    }


def assert_same_training(name: str, ref: Any, got: Any) -> None:
    """Same episodes, solve time, parameters, agent and env generators (``(result, agent,
    env)``)."""
    shared.assert_same_training(
        ref, got, lambda agent: {**_learned(name, agent), "rng": agent.rng.bit_generator.state}
    )


@pytest.mark.parametrize("env_key", list(ENVS))
@pytest.mark.parametrize("name", LEARNERS)
def test_compiled_training_is_the_python_loop(name, env_key):
    for seed in SEEDS:
        ref = _reference(name, env_key, seed)
        assert ref[0].extras["kernel"] == "python"
        got = _train(name, env_key, seed, "numba")
        assert got[0].extras["kernel"] == "numba"
        assert_same_training(name, ref, got)


def test_reinforce_is_checked_where_it_has_learned():
    # the comparison above covers learning, not only the first clumsy episodes
    best = [_reference("reinforce", "v0", seed)[0].episode_returns.max() for seed in SEEDS]
    assert max(best) == 200.0, best


MUTANTS = {
    "sampling": (
        "a = 1 if e0 / (e0 + e1) <= _random(rng) else 0",
        "a = 1 if e0 / (e0 + e1) < 0.5 else 0",
    ),
    "return-to-go": (
        "running = go[i] + gamma * running",
        "running = go[i] + 0.999 * gamma * running",
    ),
    "input sign": ("inputs[t] = 2.0 * a - 1.0", "inputs[t] = 1.0 - 2.0 * a"),
}


@pytest.mark.parametrize("mutant", list(MUTANTS))
def test_a_mutated_compiled_episode_is_caught(monkeypatch, mutant):
    from cartpole_rl.training import _numba_rollouts

    old, new = MUTANTS[mutant]
    namespace = shared.mutated_kernel(_numba_rollouts, old, new)
    name = "sysid-lqr" if mutant == "input sign" else "reinforce"
    function = "linear_trajectory" if name == "sysid-lqr" else "softmax_episode"
    ref = _reference(name, "v1", 0)
    assert_same_training(name, ref, _train(name, "v1", 0, "numba"))  # unmutated: the same
    monkeypatch.setitem(compiled._loaded, function, namespace[function])
    with pytest.raises(AssertionError):
        assert_same_training(name, ref, _train(name, "v1", 0, "numba"))


@pytest.mark.parametrize("name", LEARNERS)
def test_what_the_kernel_cannot_step_runs_the_loop(name):
    results = []
    for kernel_name in ("numba", "python"):
        env = ObservationNoise(gym.make("CartPole-v1"), 0.01)
        with kernel.use(kernel_name):
            results.append(train(make_agent(name), env, 12, seed=3))
    assert [r.extras["kernel"] for r in results] == ["python", "python"]
    np.testing.assert_array_equal(results[0].episode_returns, results[1].episode_returns)
    noisy = Perturb(gym.make("CartPole-v0"), "realworld-easy")  # not physics only
    assert compiled.kernel_rollouts(noisy, np.random.default_rng(0), 10) is None
    assert compiled.kernel_rollouts(
        make_training_env("packer-random"), np.random.default_rng(0), 10
    )
    legacy = np.random.Generator(np.random.MT19937(0))
    assert compiled.kernel_rollouts(gym.make("CartPole-v1"), legacy, 10) is None


@pytest.mark.parametrize("name", LEARNERS)
def test_trained_compiled_saves_and_loads_as_before(name, tmp_path):
    result, agent, _ = _train(name, "v0", 2, "numba", budget=40)
    assert result.extras["kernel"] == "numba"
    loaded = type(agent).load(agent.save(tmp_path / f"{name}.npz"))
    obs = np.random.default_rng(0).normal(size=(50, 4))
    np.testing.assert_array_equal(
        loaded.predict(obs, deterministic=True)[0], agent.predict(obs, deterministic=True)[0]
    )
    assert evaluate(loaded, "CartPole-v0", 10).episode_returns.tolist() == (
        evaluate(agent, "CartPole-v0", 10).episode_returns.tolist()
    )


def test_cem_stopped_mid_generation_under_packer_random_leaves_the_env_as_the_loop():
    from test_compiled_learners import assert_same_training as assert_same_search

    def stop_at_7(progress):
        return progress.episode < 7

    ref = train_on("cem", "packer-random", 4, "python", 50, callbacks=stop_at_7)
    got = train_on("cem", "packer-random", 4, "numba", 50, callbacks=stop_at_7)
    assert got[0].n_episodes == ref[0].n_episodes == 7
    assert_same_search("cem", ref, got)
    assert got[2].layers[0].draw_state() == ref[2].layers[0].draw_state()
    assert got[2].unwrapped.length == ref[2].unwrapped.length  # the 7th episode's physics


@pytest.mark.parametrize("name", LEARNERS)
def test_train_json_says_numba(capsys, monkeypatch, name):
    from cartpole_rl.cli import main

    monkeypatch.setenv("CARTPOLE_RL_KERNEL", "numba")
    argv = ["train", name, "--env", "CartPole-v0", "--episodes", "20", "--eval-episodes", "2"]
    assert main([*argv, "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["kernel"] == "numba"
