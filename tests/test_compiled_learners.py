"""The search learners' training episodes in the kernel == the per-step Gymnasium loop.

For every search learner, on v0, v1 and a long heavy pole, 5 seeds each: the compiled path
(numba where installed, and numpy: 2 seeds for the learners it steps one episode at a time,
which auto runs on the loop) gives the same training episodes, solve time, learned
parameters and env generator as ``CARTPOLE_RL_KERNEL=python`` (the loop over Gymnasium's own
env); a mutated update rule in either kernel is caught; anything the kernel does not step
exactly falls back to the loop.
"""

from __future__ import annotations

import functools
import inspect
import json
import textwrap
from typing import Any

import gymnasium as gym
import kernel_training as shared
import numpy as np
import pytest
from gymnasium.envs.classic_control.cartpole import CartPoleEnv
from kernel_training import SEEDS, env_params, train_on

from cartpole_rl import evaluate, make_agent
from cartpole_rl.envs import kernel
from cartpole_rl.envs.physics import CartPolePhysics
from cartpole_rl.errors import MissingDependencyError, UsageError
from cartpole_rl.training import train
from cartpole_rl.training.compiled import kernel_episodes
from cartpole_rl.wrappers import ActionDelay, ObservationNoise, StickyActions

HAS_NUMBA = kernel.numba_available()
LEARNERS = ["random-search", "hill-climbing", "cem"]
BUDGET = 120  # past the 100-episode window: solved runs report their episodes_to_solve
KERNELS = [
    "numpy",
    pytest.param("numba", marks=pytest.mark.skipif(not HAS_NUMBA, reason="numba not installed")),
]
#: the learned state of each learner besides ``weights``
STATE = {"random-search": ["_bar"], "hill-climbing": ["_best", "_scale"], "cem": ["_mean", "_std"]}


def _train(name: str, env_key: str, seed: int, kernel_name: str, **kwargs: Any):
    return train_on(name, env_key, seed, kernel_name, kwargs.pop("budget", BUDGET), **kwargs)


@functools.cache
def _reference(name: str, env_key: str, seed: int):
    return _train(name, env_key, seed, "python")


def assert_same_training(name: str, ref: Any, got: Any) -> None:
    """Same episodes, solve time, weights, learned state and env generator."""
    shared.assert_same_training(ref, got, lambda agent: _learned(name, agent))


def _learned(name: str, agent: Any) -> dict[str, Any]:
    return {"weights": agent.weights, **{attr: getattr(agent, attr) for attr in STATE[name]}}


@pytest.mark.parametrize("kernel_name", KERNELS)
@pytest.mark.parametrize("env_key", env_params(slow=("long-heavy",)))  # 105 s of 350
@pytest.mark.parametrize("name", LEARNERS)
def test_compiled_training_is_the_python_loop(name, env_key, kernel_name):
    # numpy steps one episode at a time slower than Gymnasium: random-search and hill-climbing
    # run it only when asked for (auto without numba runs them on the loop), so fewer seeds
    one_at_a_time = kernel_name == "numpy" and name != "cem"
    for seed in SEEDS[:2] if one_at_a_time else SEEDS:
        ref = _reference(name, env_key, seed)
        assert ref[0].extras["kernel"] == "python"
        got = _train(name, env_key, seed, kernel_name)
        assert got[0].extras["kernel"] == kernel_name
        assert_same_training(name, ref, got)


def _mutated(source: str, old: str, new: str, count: int) -> str:
    """``source`` with ``old`` (found ``count`` times) replaced by ``new``."""
    assert source.count(old) == count, f"{old!r} not found {count} times"
    return source.replace(old, new)


THETA_DOT = "theta_dot = theta_dot + tau * thetaacc"
THETA_DOT_MUTANT = "theta_dot = theta_dot + tau * thetaacc * 1.000001"


def test_a_mutated_numpy_update_rule_is_caught(monkeypatch):
    source = textwrap.dedent(inspect.getsource(CartPolePhysics.step))
    namespace = dict(vars(inspect.getmodule(CartPolePhysics)))
    exec(_mutated(source, THETA_DOT, THETA_DOT_MUTANT, 2), namespace)
    ref = _reference("cem", "v1", 0)
    assert_same_training("cem", ref, _train("cem", "v1", 0, "numpy"))
    monkeypatch.setattr(CartPolePhysics, "step", namespace["step"])
    with pytest.raises(AssertionError):
        assert_same_training("cem", ref, _train("cem", "v1", 0, "numpy"))


@pytest.mark.skipif(not HAS_NUMBA, reason="numba not installed")
def test_a_mutated_numba_update_rule_is_caught(monkeypatch):
    from cartpole_rl.envs import _numba_episodes

    source = inspect.getsource(_numba_episodes).replace("cache=True", "cache=False")
    namespace: dict[str, Any] = {}
    exec(_mutated(source, THETA_DOT, THETA_DOT_MUTANT, 2), namespace)
    ref = _reference("hill-climbing", "v1", 0)
    monkeypatch.setattr(kernel, "_serial", namespace["serial_episodes"])
    with pytest.raises(AssertionError):
        assert_same_training("hill-climbing", ref, _train("hill-climbing", "v1", 0, "numba"))


class UsersOwnWrapper(gym.Wrapper):
    """A wrapper that changes nothing, but the kernel cannot know that."""


FALLBACKS = {
    "observation noise": lambda: ObservationNoise(gym.make("CartPole-v1"), 0.01),
    "action delay": lambda: ActionDelay(gym.make("CartPole-v1"), 1),
    "sticky actions": lambda: StickyActions(gym.make("CartPole-v1"), 0.1),
    "a user's wrapper": lambda: UsersOwnWrapper(gym.make("CartPole-v1")),
    "rendering": lambda: gym.make("CartPole-v1", render_mode="rgb_array"),
    "not CartPole": lambda: gym.make("MountainCar-v0"),
}


@pytest.mark.parametrize("case", list(FALLBACKS))
def test_what_the_kernel_cannot_step_falls_back_to_the_loop(case):
    for name in ("random-search", "cem"):
        results = []
        for kernel_name in ("auto", "numpy", "python"):
            env = FALLBACKS[case]()
            with kernel.use(kernel_name):
                results.append(train(make_agent(name), env, 15, seed=3))
        assert [r.extras["kernel"] for r in results] == ["python"] * 3
        for other in results[1:]:
            np.testing.assert_array_equal(other.episode_returns, results[0].episode_returns)
            np.testing.assert_array_equal(other.param_history, results[0].param_history)


def test_envs_without_a_time_limit_or_with_their_own_reset_run_the_loop():
    class OwnReset(CartPoleEnv):
        def reset(self, *, seed=None, options=None):
            return super().reset(seed=seed, options=options)

    with kernel.use("numpy"):
        assert kernel_episodes(CartPoleEnv(), (4,), 1, 10) is None  # an episode might never end
        limited = gym.wrappers.TimeLimit(OwnReset(), 500)
        assert kernel_episodes(limited, (4,), 1, 10) is None
        assert kernel_episodes(gym.make("CartPole-v1"), (4, 2), 1, 10) is None
        assert kernel_episodes(gym.make("CartPole-v1"), (4,), 1, 10) is not None


def test_the_environment_variable_chooses(monkeypatch):
    monkeypatch.setenv("CARTPOLE_RL_KERNEL", "python")
    assert train(make_agent("cem"), "CartPole-v0", 12, seed=0).extras["kernel"] == "python"
    monkeypatch.setenv("CARTPOLE_RL_KERNEL", "numpy")
    assert train(make_agent("cem"), "CartPole-v0", 12, seed=0).extras["kernel"] == "numpy"
    monkeypatch.setenv("CARTPOLE_RL_KERNEL", "fortran")
    with pytest.raises(UsageError, match="expected one of auto, numba, numpy, python"):
        train(make_agent("cem"), "CartPole-v0", 12, seed=0)


def test_without_numba_every_learner_trains_the_same(monkeypatch):
    monkeypatch.delenv("CARTPOLE_RL_KERNEL", raising=False)
    monkeypatch.setattr(kernel, "numba_available", lambda: False)
    for name, path in (("random-search", "python"), ("hill-climbing", "python"), ("cem", "numpy")):
        got = _train(name, "v0", 1, "auto")
        assert got[0].extras["kernel"] == path  # numpy steps one episode slower than gym
        assert_same_training(name, _reference(name, "v0", 1), got)
    with pytest.raises(MissingDependencyError, match="needs numba"):
        _train("cem", "v0", 1, "numba")


def test_auto_trains_on_numba_where_installed(monkeypatch):
    monkeypatch.delenv("CARTPOLE_RL_KERNEL", raising=False)
    monkeypatch.setattr(kernel, "_asked", kernel._TRAIN_NUMBA_AFTER_STEPS)  # enough asked for
    expected = "numba" if HAS_NUMBA else "python"
    assert train(make_agent("hill-climbing"), "CartPole-v0", 5, seed=0).extras["kernel"] == (
        expected
    )


def test_auto_trains_a_short_run_on_the_loop_without_loading_numba(monkeypatch):
    monkeypatch.delenv("CARTPOLE_RL_KERNEL", raising=False)
    monkeypatch.setattr(kernel, "_asked", 0)
    short = train(make_agent("hill-climbing"), "CartPole-v0", 5, seed=0)  # at most 1,000 steps
    assert short.extras["kernel"] == "python"
    long = train(make_agent("hill-climbing"), "CartPole-v1", 200, seed=0)  # up to 100,000
    assert long.extras["kernel"] == ("numba" if HAS_NUMBA else "python")


def test_python_leaves_evaluation_as_it_was():
    lqr = make_agent("lqr")
    with kernel.use("python"):
        assert kernel.backend(10**9) == "numpy"  # the evaluator's exact batched reference
        under_python = evaluate(lqr, "CartPole-v1", 20, seed=0, perturbation="realworld-easy")
    plain = evaluate(lqr, "CartPole-v1", 20, seed=0, perturbation="realworld-easy")
    np.testing.assert_array_equal(under_python.episode_returns, plain.episode_returns)
    assert under_python.fast_path


@pytest.mark.parametrize("kernel_name", KERNELS)
@pytest.mark.parametrize("name", LEARNERS)
def test_stopping_mid_batch_leaves_env_and_agent_as_the_loop(name, kernel_name):
    def stop_at_7(progress):
        return progress.episode < 7

    ref = _train(name, "v1", 4, "python", budget=50, callbacks=stop_at_7)
    got = _train(name, "v1", 4, kernel_name, budget=50, callbacks=stop_at_7)
    assert got[0].n_episodes == ref[0].n_episodes == 7
    assert_same_training(name, ref, got)
    fresh = gym.make("CartPole-v1")  # the env stands at the last episode's start state
    fresh.reset(seed=4)
    for _ in range(6):
        fresh.reset()
    np.testing.assert_array_equal(got[2].unwrapped.state, fresh.unwrapped.state)
    if name == "cem":  # the unplayed candidates are still to be asked for
        assert len(got[1]._queue) == len(ref[1]._queue) == 3
        np.testing.assert_array_equal(np.stack(got[1]._queue), np.stack(ref[1]._queue))


@pytest.mark.parametrize("name", LEARNERS)
def test_trained_in_the_kernel_saves_and_loads_as_before(name, tmp_path):
    with kernel.use("numpy"):
        agent = make_agent(name)
        result = train(agent, "CartPole-v0", 30, seed=2)
    assert result.extras["kernel"] == "numpy"
    loaded = type(agent).load(agent.save(tmp_path / f"{name}.npz"))
    np.testing.assert_array_equal(loaded.weights, agent.weights)
    obs = np.random.default_rng(0).normal(size=(50, 4))
    np.testing.assert_array_equal(loaded.predict(obs)[0], agent.predict(obs)[0])
    assert evaluate(loaded, "CartPole-v0", 10).episode_returns.tolist() == (
        evaluate(agent, "CartPole-v0", 10).episode_returns.tolist()
    )


@pytest.mark.parametrize(
    ("agent", "kernel_name", "expected"),
    [
        ("cem", "numpy", "numpy"),
        ("cem", "python", "python"),
        ("q-learning", "numpy", "python"),
        pytest.param("hill-climbing", "auto", "numba", marks=KERNELS[1].marks),
    ],
)
def test_train_json_says_which_kernel_ran(capsys, monkeypatch, agent, kernel_name, expected):
    from cartpole_rl.cli import main

    monkeypatch.setenv("CARTPOLE_RL_KERNEL", kernel_name)
    monkeypatch.setattr(kernel, "_asked", kernel._TRAIN_NUMBA_AFTER_STEPS)  # auto: numba
    argv = ["train", agent, "--env", "CartPole-v0", "--episodes", "20", "--eval-episodes", "2"]
    assert main([*argv, "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["kernel"] == expected
