"""The tabular learners' compiled TD loop == the per-step Gymnasium loop.

For ``q-learning`` and ``sarsa`` on v0, v1 and a long heavy pole, 5 seeds each: the compiled
loop (numba) gives the same training episodes, solve time, Q-table, agent generator and env
generator as ``CARTPOLE_RL_KERNEL=python``; its generator draws, discretisation and argmax are
numpy's and the Discretizer's bit for bit; a mutated TD update, epsilon draw or 32-bit buffer
is caught; anything the kernel does not step exactly, and no numba, run the loop.
"""

from __future__ import annotations

import functools
import math
from typing import Any

import gymnasium as gym
import kernel_training as shared
import numpy as np
import pytest
from kernel_training import SEEDS, env_params, train_on

from cartpole_rl import evaluate, make_agent
from cartpole_rl.agents.tabular import QLearning
from cartpole_rl.envs import kernel
from cartpole_rl.errors import MissingDependencyError
from cartpole_rl.training import compiled, train
from cartpole_rl.wrappers import ActionDelay, ObservationNoise, StickyActions
from cartpole_rl.wrappers.discretize import Discretizer

HAS_NUMBA = kernel.numba_available()
needs_numba = pytest.mark.skipif(not HAS_NUMBA, reason="numba not installed")
LEARNERS = ["q-learning", "sarsa"]
BUDGET = 300  # most runs solve (100 episodes after their episodes_to_solve) and stop


def _train(name: str, env_key: str, seed: int, kernel_name: str, **kwargs: Any):
    return train_on(name, env_key, seed, kernel_name, kwargs.pop("budget", BUDGET), **kwargs)


@functools.cache
def _reference(name: str, env_key: str, seed: int):
    return _train(name, env_key, seed, "python")


def assert_same_training(ref: Any, got: Any) -> None:
    """Same episodes, solve time, Q-table, agent and env generators (``(result, agent, env)``)."""
    shared.assert_same_training(
        ref, got, lambda agent: {"q": agent.q, "rng": agent.rng.bit_generator.state}
    )


@needs_numba
@pytest.mark.parametrize("env_key", env_params(slow=("long-heavy",)))  # 105 s of 350
@pytest.mark.parametrize("name", LEARNERS)
def test_compiled_training_is_the_python_loop(name, env_key):
    solved = 0
    for seed in SEEDS:
        ref = _reference(name, env_key, seed)
        assert ref[0].extras["kernel"] == "python"
        got = _train(name, env_key, seed, "numba")
        assert got[0].extras["kernel"] == "numba"
        assert_same_training(ref, got)
        solved += ref[0].solved
    assert solved >= 2  # the comparison covers episodes_to_solve of solved runs


OTHER_CASES = {
    "sutton-barto reward": ("CartPole-v1", {"sutton_barto_reward": True}, {}),
    "semi-implicit euler": (
        "cartpole_rl/CartPole-v1",
        {"kinematics_integrator": "semi-implicit euler"},
        {},
    ),
    "other params": (
        "CartPole-v1",
        {},
        {"gamma": 0.95, "epsilon_min": 0.0, "decay_divisor": 3.0, "bins": [3, 3, 6, 6]},
    ),
}


@needs_numba
@pytest.mark.parametrize("case", list(OTHER_CASES))
@pytest.mark.parametrize("name", LEARNERS)
def test_other_physics_rewards_and_params_train_the_same(name, case):
    env_id, env_kwargs, params = OTHER_CASES[case]
    runs = []
    for kernel_name in ("python", "numba"):
        env, agent = gym.make(env_id, **env_kwargs), make_agent(name, **params)
        with kernel.use(kernel_name):
            runs.append((train(agent, env, 120, seed=3), agent, env))
    assert runs[1][0].extras["kernel"] == "numba"
    assert_same_training(*runs)


# -- the pieces, against numpy and the Discretizer -----------------------------------------


def _words(generator: np.random.Generator) -> np.ndarray:
    state = generator.bit_generator.state
    inner, m64 = state["state"], (1 << 64) - 1
    return np.array(
        [inner["state"] >> 64, inner["state"] & m64, inner["inc"] >> 64, inner["inc"] & m64,
         state["has_uint32"], state["uinteger"]],
        dtype=np.uint64,
    )  # fmt: skip


@needs_numba
@pytest.mark.parametrize("ns", [(2,), (3,), (2, 3, 1, 5, 2**32, 2**31 + 1)])
def test_generator_draws_are_numpys(ns):
    from cartpole_rl.training._numba_tabular import draws

    pick = np.random.default_rng(99)
    for seed in range(300):
        generator = np.random.default_rng(seed)
        for _ in range(seed % 3):  # start with the 32-bit buffer full or empty
            generator.integers(2)
        kinds = pick.choice([0, *ns], size=40)
        words = _words(generator)
        got = draws(words, kinds.astype(np.int64))
        expected = [generator.random() if k == 0 else float(generator.integers(k)) for k in kinds]
        assert got.tolist() == expected
        np.testing.assert_array_equal(words, _words(generator))  # buffer included


def test_numpy_buffers_the_upper_half_for_integers_but_not_random():
    generator = np.random.default_rng(5)
    generator.random()
    assert generator.bit_generator.state["has_uint32"] == 0
    generator.integers(2)
    assert generator.bit_generator.state["has_uint32"] == 1  # the next integers() uses it
    generator.random()
    assert generator.bit_generator.state["has_uint32"] == 1
    generator.integers(2)
    assert generator.bit_generator.state["has_uint32"] == 0


DISCRETIZERS = [
    QLearning().discretizer,
    Discretizer.cartpole(),
    Discretizer.cartpole(bins=(3, 3, 6, 6)),
    Discretizer([-1.0, -0.3, -0.1, -7.0], [0.7, 0.3, 0.2, 1.0], (5, 7, 11, 3)),
]


def _observations(d: Discretizer, rng: np.random.Generator) -> np.ndarray:
    """Random observations in and beyond the bounds, every edge and its float neighbours."""
    span = d.high - d.low
    rows = [d.low - span + rng.random((400, 4)) * 3 * span]
    for i, edges in enumerate(d._edges):
        for e in edges:
            for v in (e, np.nextafter(e, -np.inf), np.nextafter(e, np.inf)):
                row = rng.random(4) * span + d.low
                row[i] = v
                rows.append(row[None])
    values = np.concatenate(rows)
    return np.concatenate([values, values.astype(np.float32).astype(np.float64)])


@needs_numba
@pytest.mark.parametrize("index", range(len(DISCRETIZERS)))
def test_compiled_discretisation_is_the_discretizers(index):
    from cartpole_rl.training._numba_tabular import flat

    d = DISCRETIZERS[index]
    arrays = (d.low, d.high, d._scale, d._last, d._lower, d._upper, d._strides)
    for obs in _observations(d, np.random.default_rng(index)):
        assert flat(obs, *arrays) == d.flat(obs)
    for bad in (math.nan, math.inf, -math.inf):
        assert flat(np.array([0.0, bad, 0.0, 0.0]), *arrays) == -1


# -- mutants ---------------------------------------------------------------------------------

TD_UPDATE = "q[s, a] += alpha * (target - q[s, a])"
MUTANTS = {
    "TD update": (TD_UPDATE, TD_UPDATE + " * 1.000001"),
    "epsilon draw": ("_random(rng) < epsilon", "_random(rng) < epsilon * 0.99"),
    "32-bit buffer": ("if rng[4] != _ZERO:", "if rng[4] == _M32:"),
}


@needs_numba
@pytest.mark.parametrize("mutant", list(MUTANTS))
def test_a_mutated_compiled_loop_is_caught(monkeypatch, mutant):
    from cartpole_rl.training import _numba_tabular

    old, new = MUTANTS[mutant]
    namespace = shared.mutated_kernel(_numba_tabular, old, new)
    ref = _reference("sarsa", "v1", 0)
    monkeypatch.setitem(compiled._loaded, "td_episode", namespace["td_episode"])
    got = _train("sarsa", "v1", 0, "numba")
    assert got[0].extras["kernel"] == "numba"
    with pytest.raises(AssertionError):
        assert_same_training(ref, got)


# -- what runs the loop ----------------------------------------------------------------------


class UsersOwnWrapper(gym.Wrapper):
    """A wrapper that changes nothing, but the kernel cannot know that."""


FALLBACKS = {
    "observation noise": lambda: ObservationNoise(gym.make("CartPole-v1"), 0.01),
    "action delay": lambda: ActionDelay(gym.make("CartPole-v1"), 1),
    "sticky actions": lambda: StickyActions(gym.make("CartPole-v1"), 0.1),
    "a user's wrapper": lambda: UsersOwnWrapper(gym.make("CartPole-v1")),
    "no time limit": lambda: gym.make("CartPole-v1").unwrapped,
}


@pytest.mark.parametrize("case", list(FALLBACKS))
def test_what_the_kernel_cannot_step_falls_back_to_the_loop(case):
    for name in LEARNERS:
        results = []
        for kernel_name in ("auto", "python"):
            with kernel.use(kernel_name):
                results.append(train(make_agent(name), FALLBACKS[case](), 15, seed=3))
        assert [r.extras["kernel"] for r in results] == ["python"] * 2
        np.testing.assert_array_equal(results[1].episode_returns, results[0].episode_returns)


def test_not_cartpole_and_changed_rules_run_the_loop():
    class DoubleQ(QLearning):
        def _target(self, s_next: int, a_next: int) -> float:
            return 2 * super()._target(s_next, a_next)

    env = gym.make("MountainCar-v0")
    agent = make_agent("q-learning", bins=[6, 6], low=[-1.2, -0.07], high=[0.6, 0.07])
    assert train(agent, env, 3, seed=0).extras["kernel"] == "python"
    assert train(DoubleQ(), "CartPole-v1", 3, seed=0).extras["kernel"] == "python"
    other = make_agent("sarsa")
    other.rng = np.random.Generator(np.random.PCG64DXSM(0))
    assert compiled.kernel_td(gym.make("CartPole-v1"), other.discretizer, other.rng, 10) is None
    legacy: Any = np.random.RandomState(0)
    assert compiled.kernel_td(gym.make("CartPole-v1"), other.discretizer, legacy, 10) is None


def test_numpy_and_python_run_the_loop_and_auto_numba(monkeypatch):
    for name, expected in (("python", "python"), ("numpy", "python")):
        monkeypatch.setenv("CARTPOLE_RL_KERNEL", name)
        assert train(make_agent("sarsa"), "CartPole-v0", 3, seed=0).extras["kernel"] == expected
    monkeypatch.delenv("CARTPOLE_RL_KERNEL")
    monkeypatch.setattr(kernel, "_asked", kernel._TRAIN_NUMBA_AFTER_STEPS)  # enough asked for
    expected = "numba" if HAS_NUMBA else "python"
    assert train(make_agent("q-learning"), "CartPole-v0", 3, seed=0).extras["kernel"] == expected


def test_without_numba_the_loop_trains_the_same(monkeypatch):
    monkeypatch.delenv("CARTPOLE_RL_KERNEL", raising=False)
    monkeypatch.setattr(kernel, "numba_available", lambda: False)
    for name in LEARNERS:
        got = _train(name, "v0", 1, "auto")
        assert got[0].extras["kernel"] == "python"
        assert_same_training(_reference(name, "v0", 1), got)
    with pytest.raises(MissingDependencyError, match="needs numba"):
        _train("sarsa", "v0", 1, "numba")


@needs_numba
@pytest.mark.parametrize("name", LEARNERS)
def test_stopping_early_leaves_agent_and_env_as_the_loop(name):
    def stop_at_7(progress):
        return progress.episode < 7

    ref = _train(name, "v1", 4, "python", budget=50, callbacks=stop_at_7)
    got = _train(name, "v1", 4, "numba", budget=50, callbacks=stop_at_7)
    assert got[0].n_episodes == ref[0].n_episodes == 7
    assert_same_training(ref, got)


@needs_numba
@pytest.mark.parametrize("name", LEARNERS)
def test_trained_compiled_saves_and_loads_as_before(name, tmp_path):
    result, agent, _ = _train(name, "v0", 2, "numba", budget=60)
    assert result.extras["kernel"] == "numba"
    loaded = type(agent).load(agent.save(tmp_path / f"{name}.npz"))
    np.testing.assert_array_equal(loaded.q, agent.q)
    obs = np.random.default_rng(0).normal(size=(50, 4)) * 0.1
    np.testing.assert_array_equal(loaded.predict(obs)[0], agent.predict(obs)[0])
    assert evaluate(loaded, "CartPole-v0", 10).episode_returns.tolist() == (
        evaluate(agent, "CartPole-v0", 10).episode_returns.tolist()
    )


@needs_numba
def test_a_non_finite_observation_raises_the_loops_error(monkeypatch):
    from cartpole_rl.errors import InvalidObservationError

    monkeypatch.setitem(compiled._loaded, "td_episode", lambda *args: (0.0, 0, False))
    with pytest.raises(InvalidObservationError, match="non-finite observation"):
        _train("q-learning", "v1", 0, "numba", budget=3)
