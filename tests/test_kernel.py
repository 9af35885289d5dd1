"""The episode kernel (numba and numpy) == Gymnasium's own CartPole, step for step: lengths,
termination and the final state, bit for bit, on weights that end episodes at every step."""

from __future__ import annotations

import math

import gymnasium as gym
import numpy as np
import pytest

from cartpole_rl import evaluate, make_agent
from cartpole_rl.agents.control import LQR
from cartpole_rl.envs import kernel
from cartpole_rl.envs.physics import CartPolePhysics, RowPhysics
from cartpole_rl.errors import MissingDependencyError, UsageError
from cartpole_rl.evaluation import linear_policy
from cartpole_rl.perturbations import Perturbation, apply_physics, draw_physics, episode_generator

HAS_NUMBA = kernel.numba_available()
KERNELS = [
    "numpy",
    pytest.param("numba", marks=pytest.mark.skipif(not HAS_NUMBA, reason="numba not installed")),
]


def _weights(n: int, seed: int) -> np.ndarray:
    """Linear policies from hopeless to balancing: episodes end anywhere in 8-500 steps."""
    rng = np.random.default_rng(seed)
    w = rng.normal(size=(n, 4)) * np.array([1.0, 2.0, 30.0, 8.0])
    w[: n // 2] = np.abs(w[: n // 2])  # about half push towards the lean: long episodes
    return w


def _gym_episode(env: gym.Env, seed: int, weights: np.ndarray, threshold: float = 0.0):
    """Gymnasium's loop with the policy on the observation as ``Agent.predict`` sees it."""
    obs, _ = env.reset(seed=seed)
    steps, terminated, truncated = 0, False, False
    while not (terminated or truncated):
        u = np.asarray(obs, dtype=np.float64)
        total = u[0] * weights[0] + u[1] * weights[1] + u[2] * weights[2] + u[3] * weights[3]
        obs, _, terminated, truncated, _ = env.step(int(total > threshold))
        steps += 1
    return steps, terminated, np.array(env.unwrapped.state, dtype=np.float64)


def _initial(env: gym.Env, seeds) -> np.ndarray:
    rows = []
    for s in seeds:
        env.reset(seed=s)
        rows.append(np.array(env.unwrapped.state, dtype=np.float64))
    return np.stack(rows)


@pytest.mark.parametrize("name", KERNELS)
@pytest.mark.parametrize(
    ("env_id", "kwargs"),
    [
        ("CartPole-v1", {}),
        ("CartPole-v0", {}),
        ("cartpole_rl/CartPole-v1", {"length": 1.0, "masspole": 0.3}),
        ("CartPole-v1", {"kinematics_integrator": "semi-implicit euler"}),
    ],
)
def test_kernel_equals_gymnasium_step_for_step(name, env_id, kwargs):
    kwargs = dict(kwargs)  # parametrize shares the dict between kernels
    integrator = kwargs.pop("kinematics_integrator", None)
    env = gym.make(env_id, **kwargs)
    if integrator is not None:
        env.unwrapped.kinematics_integrator = integrator
    physics = CartPolePhysics.from_env(env)
    n = 120
    seeds = range(40, 40 + n)
    weights = _weights(n, seed=len(env_id))
    with kernel.use(name):
        lengths, terminated, final = kernel.simulate_linear(
            _initial(env, seeds), weights, 0.0, physics, max_steps=env.spec.max_episode_steps
        )
    for i, s in enumerate(seeds):
        steps, ended, state = _gym_episode(env, s, weights[i])
        assert (lengths[i], bool(terminated[i])) == (steps, ended), i
        np.testing.assert_array_equal(final[i], state)
    assert len(set(lengths.tolist())) > 15 and terminated.any() and not terminated.all()


@pytest.mark.parametrize("name", KERNELS)
def test_kernel_rows_equal_gymnasium_with_each_episodes_physics(name):
    """Per-episode physics (packer-random's draws) == a Gymnasium env set to them."""
    ranges = Perturbation.preset("packer-random").ranges
    seeds = list(range(60))
    draws = [draw_physics(episode_generator(s, "physics"), ranges) for s in seeds]
    env = gym.make("CartPole-v1")
    nominal = CartPolePhysics.from_env(env)
    weights = _weights(len(seeds), seed=3)
    with kernel.use(name):
        lengths, terminated, final = kernel.simulate_linear(
            _initial(env, seeds), weights, 0.0, nominal, RowPhysics.of(nominal, draws), 500
        )
    for i, s in enumerate(seeds):
        apply_physics(env.unwrapped, draws[i])
        steps, ended, state = _gym_episode(env, s, weights[i])
        apply_physics(env.unwrapped, {k: getattr(nominal, k) for k in draws[i]})
        assert (lengths[i], bool(terminated[i])) == (steps, ended)
        np.testing.assert_array_equal(final[i], state)


@pytest.mark.parametrize("name", KERNELS)
def test_threshold_and_constant_policies(name):
    physics = CartPolePhysics()
    start = np.zeros((3, 4))
    with kernel.use(name):
        right, _, end_right = kernel.simulate_linear(start, np.zeros(4), -1.0, physics, None, 500)
        left, _, end_left = kernel.simulate_linear(start, np.zeros(4), 0.0, physics, None, 500)
    assert (end_right[:, 1] > 0).all() and (end_left[:, 1] < 0).all()  # always 1 / always 0
    env = gym.make("CartPole-v1")
    env.reset(seed=0)
    env.unwrapped.state = np.zeros(4)
    steps = 0
    while not env.step(1)[2]:
        steps += 1
    assert right.tolist() == [steps + 1] * 3 == left.tolist()


@pytest.mark.skipif(not HAS_NUMBA, reason="numba not installed")
def test_numba_sin_and_cos_give_the_bits_of_math_and_numpy():
    """The kernel's premise on this machine: compiled math.sin/cos == math == numpy."""
    import numba

    @numba.njit
    def sin_cos(values):
        out = np.empty((2, values.size))
        for i in range(values.size):
            out[0, i] = math.sin(values[i])
            out[1, i] = math.cos(values[i])
        return out

    rng = np.random.default_rng(0)
    values = np.concatenate([rng.uniform(-0.3, 0.3, 500_000), rng.uniform(-50, 50, 500_000)])
    compiled = sin_cos(values)
    np.testing.assert_array_equal(compiled[0], np.sin(values))
    np.testing.assert_array_equal(compiled[1], np.cos(values))
    sample = values[::997]
    assert compiled[0, ::997].tolist() == [math.sin(v) for v in sample]
    assert compiled[1, ::997].tolist() == [math.cos(v) for v in sample]


LINEAR_AGENTS = ["lqr", "bang-angle", "bang-angle-velocity", "always-left", "always-right"]


@pytest.mark.parametrize("name", KERNELS)
@pytest.mark.parametrize("agent", LINEAR_AGENTS)
def test_evaluate_on_every_kernel_equals_the_predict_path(name, agent):
    """evaluate through the kernel == evaluate stepping the agent's predict (the numpy path
    the contract test checks against the plain loop), nominal, under packer-extreme and under
    rwrl-hard's poles (their mass following their length)."""
    poles = {"ranges": {"length": (0.25, 1.15)}, "masspole_with_length": True}
    for perturbation in (None, "packer-extreme", poles):
        with kernel.use(name):
            fast = evaluate(make_agent(agent), "CartPole-v1", 100, 7, perturbation=perturbation)
        slow = evaluate(_PredictOnly(make_agent(agent)), "CartPole-v1", 100, 7,
                        perturbation=perturbation)  # fmt: skip
        np.testing.assert_array_equal(fast.episode_returns, slow.episode_returns)
        np.testing.assert_array_equal(fast.episode_lengths, slow.episode_lengths)


class _PredictOnly:
    """An agent seen only through ``predict`` (no ``linear_policy``): the predict path."""

    def __init__(self, agent):
        self.agent = agent

    def set_env(self, env):
        self.agent.set_env(env)

    def is_deterministic(self, deterministic):
        return True

    def predict(self, obs, state=None, episode_start=None, deterministic=False):
        return self.agent.predict(obs, state, episode_start, deterministic)


def test_a_subclass_that_acts_otherwise_is_not_taken_for_its_gain():
    class Contrary(LQR):
        def _predict_batch(self, obs, state, episode_start, deterministic):
            actions, state = super()._predict_batch(obs, state, episode_start, deterministic)
            return 1 - actions, state

    agent = Contrary()
    agent.set_env(gym.make("CartPole-v1"))
    assert linear_policy(agent) is None
    assert linear_policy(make_agent("lqr")) is not None
    assert evaluate(Contrary(), "CartPole-v1", 5).mean_return < 20


def test_auto_turns_to_numba_after_a_million_steps(monkeypatch):
    monkeypatch.delenv("CARTPOLE_RL_KERNEL", raising=False)
    monkeypatch.setattr(kernel, "_compiled", None)
    monkeypatch.setattr(kernel, "_asked", 0)
    monkeypatch.setattr(kernel, "numba_available", lambda: True)
    assert kernel.backend(50_000) == "numpy"
    assert kernel.backend(999_000) == "numba"  # 1.049M asked in all
    monkeypatch.setattr(kernel, "_asked", 0)
    kernel.expect(200 * 100 * 500)  # a sweep's trials x episodes x time limit
    assert kernel.backend(50_000) == "numba"
    monkeypatch.setattr(kernel, "numba_available", lambda: False)
    assert kernel.backend(10**7) == "numpy"  # not installed: numpy, silently


def test_bad_kernel_choices_are_one_line_errors(monkeypatch):
    monkeypatch.setenv("CARTPOLE_RL_KERNEL", "fortran")
    with pytest.raises(UsageError, match="CARTPOLE_RL_KERNEL='fortran': expected one of auto"):
        kernel.backend()
    with pytest.raises(UsageError, match="unknown kernel 'gpu'"):
        kernel.use("gpu").__enter__()
    monkeypatch.setenv("CARTPOLE_RL_KERNEL", "numba")
    monkeypatch.setattr(kernel, "numba_available", lambda: False)
    with pytest.raises(MissingDependencyError, match=r"pip install 'cartpole-rl\[fast\]'"):
        kernel.backend()


SEEDS_TO_CHECK = [*range(3000), 2**31, 2**32 - 1, 2**32, 2**32 + 7, 2**40 + 5, 10**15, 2**63 + 11]


@pytest.mark.skipif(not HAS_NUMBA, reason="numba not installed")
def test_compiled_seeding_gives_numpys_doubles():
    from cartpole_rl.envs.kernel import seeded_uniforms
    from cartpole_rl.perturbations import SALTS

    plain = seeded_uniforms(SEEDS_TO_CHECK, 5)
    salted = seeded_uniforms(SEEDS_TO_CHECK, 6, salt=SALTS["physics"])
    for i, s in enumerate(SEEDS_TO_CHECK):
        assert plain[i].tolist() == np.random.Generator(np.random.PCG64(s)).random(5).tolist()
        ref = episode_generator(s, "physics").random(6)
        assert salted[i].tolist() == ref.tolist(), s


@pytest.mark.skipif(not HAS_NUMBA, reason="numba not installed")
def test_compiled_start_states_and_physics_draws_equal_gymnasium_and_the_wrappers(monkeypatch):
    from cartpole_rl.envs import perturbed_batch
    from cartpole_rl.envs.kernel import seeded_uniforms as seeded
    from cartpole_rl.envs.perturbed_batch import episode_physics
    from cartpole_rl.evaluation import envs as evaluation_envs
    from cartpole_rl.wrappers import RandomizePhysics

    monkeypatch.setattr(perturbed_batch, "_DRAWS", {})
    for module in (perturbed_batch, evaluation_envs):  # compiled however few the seeds
        monkeypatch.setattr(module, "COMPILED_SEEDING_MIN", 0)
    calls = []
    monkeypatch.setattr(
        evaluation_envs, "seeded_uniforms", lambda *a, **k: calls.append(a) or seeded(*a, **k)
    )
    evaluation_envs.START_STATES.clear()
    env = gym.make("CartPole-v1")
    seeds = SEEDS_TO_CHECK[::7]
    compiled = evaluation_envs.initial_states(env, seeds, compiled=True)
    for row, s in zip(compiled, seeds, strict=True):
        env.reset(seed=s)
        assert row.tolist() == env.unwrapped.state.tolist(), s
    evaluation_envs.START_STATES.clear()
    ranges = Perturbation.preset("packer-extreme").ranges  # unions of intervals
    draws = episode_physics(seeds, ranges, compiled=True)
    wrapped = RandomizePhysics(gym.make("CartPole-v1"), ranges)
    for drawn, s in zip(draws, seeds, strict=True):
        wrapped.reset(seed=s)
        assert drawn == wrapped.physics == draw_physics(episode_generator(s, "physics"), ranges)
    assert len(calls) == 1  # the start states were made by the compiled path
