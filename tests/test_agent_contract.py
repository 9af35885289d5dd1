"""Every registered agent: SB3's predictor contract, and evaluate == the plain loop (also
under every perturbation preset, and every kind at once, == the plain loop over the Perturb
wrappers)."""

from __future__ import annotations

import contextlib

import gymnasium as gym
import numpy as np
import pytest
from conftest import reference_episodes, reference_episodes_with_cosines, reference_time_to_upright

from cartpole_rl import evaluate, list_agents, make_agent
from cartpole_rl.agents.framework_common import torch_threads
from cartpole_rl.errors import InvalidObservationError
from cartpole_rl.perturbations import PRESETS

AGENTS = [spec.name for spec in list_agents()]
OBS = np.array([0.01, -0.02, 0.03, 0.04], dtype=np.float32)
SEEDS = (0, 100, 12345)
SWING_UP = "cartpole_rl/CartPoleSwingUp-v0"
#: agents whose 100-episode reference loops take seconds: these episodes by default, all 100
#: under -m slow (balancing controllers play long episodes; mpc and the frameworks predict
#: slowly one observation at a time)
FRAMEWORKS = {spec.name for spec in list_agents("framework")}
FEWER_EPISODES = {
    "lqr": 10,
    "lqg": 10,
    "pid": 10,
    "bang-angle-velocity": 10,
    "energy-swingup": 10,
    "mpc": 2,
} | {name: 20 for name in FRAMEWORKS}
#: agents too slow for a 100-episode loop by default even on seed 0 (mpc: ~20 s)
SLOWEST = {"mpc"}
#: every kind of perturbation at once, mild enough that the balancing agents keep the pole up
#: for hundreds of steps (the rwrl presets end most episodes within 20): the batched draws
#: run past their 64-step blocks, and the episodes end far apart
EVERY_KIND = {
    "preset": "rwrl-medium", "obs_noise": 0.01, "obs_delay": 1, "action_delay": 1,
    "action_noise": 0.3, "dropped_steps": 2, "stuck_steps": 3, "sticky_actions": 0.05,
}  # fmt: skip
#: what the perturbed contract tests run under: every preset, and every kind at once
PERTURBATIONS = {**{name: name for name in PRESETS}, "every-kind": EVERY_KIND}


def _perturbed_cases() -> list:
    cases = []
    for name in AGENTS:
        for label, preset in PERTURBATIONS.items():
            few = FEWER_EPISODES.get(name)
            cases.append(pytest.param(name, preset, few or 100, id=f"{name}-{label}-{few or 100}"))
            if few:
                cases.append(
                    pytest.param(
                        name, preset, 100, id=f"{name}-{label}-100", marks=pytest.mark.slow
                    )
                )
    return cases


@pytest.mark.parametrize("name", AGENTS)
def test_single_and_batched_predictions_agree(name):
    agent = make_agent(name, seed=0)
    batch = np.random.default_rng(0).uniform(-0.05, 0.05, size=(16, 4)).astype(np.float32)
    actions, _ = agent.predict(batch, deterministic=True)
    assert np.asarray(actions).shape == (16,)
    if agent.is_deterministic(True):
        singles = [make_agent(name, seed=0).predict(o, deterministic=True)[0] for o in batch]
        assert np.array_equal(np.asarray(singles).reshape(-1), np.asarray(actions))
    action, _ = agent.predict(OBS, deterministic=True)
    assert np.ndim(action) == 0 and int(action) in (0, 1)


@pytest.mark.parametrize("name", AGENTS)
def test_reset_tuple_is_refused_with_a_hint(name):
    env = gym.make("CartPole-v1")
    with pytest.raises(InvalidObservationError, match=r"obs, info = env.reset\(\)"):
        make_agent(name).predict(env.reset(seed=0))


@pytest.mark.parametrize("name", AGENTS)
@pytest.mark.parametrize("bad", [np.nan, np.inf])
def test_non_finite_observation_is_refused(name, bad):
    obs = OBS.copy()
    obs[2] = bad
    with pytest.raises(InvalidObservationError, match=r"non-finite.*dimension\(s\) \[2\]"):
        make_agent(name).predict(obs)


@pytest.mark.parametrize("name", AGENTS)
def test_wrong_shape_is_refused(name):
    with pytest.raises(InvalidObservationError, match=r"shape \(4,\)"):
        make_agent(name).predict(np.zeros(3))


def _nominal_cases() -> list:
    """Every agent on seed 0 with 100 episodes (but the slowest, mpc, whose seed 0 is like its
    other seeds); seeds 100 and 12345 with the slow agents' fewer episodes by default, all 100
    under -m slow."""
    cases = []
    for name in AGENTS:
        few = FEWER_EPISODES.get(name)
        seeds = SEEDS[1:]
        if name in SLOWEST:
            seeds = SEEDS
        else:
            cases.append(pytest.param(name, 0, 100, id=f"{name}-0-100"))
        for seed in seeds:
            cases.append(pytest.param(name, seed, few or 100, id=f"{name}-{seed}-{few or 100}"))
            if few:
                slow = pytest.mark.slow
                cases.append(pytest.param(name, seed, 100, id=f"{name}-{seed}-100", marks=slow))
    return cases


@pytest.mark.parametrize(("name", "seed", "episodes"), _nominal_cases())
def test_evaluate_equals_the_sequential_loop(name, seed, episodes):
    result = evaluate(make_agent(name, seed=1), "CartPole-v1", n_episodes=episodes, seed=seed)
    returns, lengths = reference_episodes(make_agent(name, seed=1), "CartPole-v1", episodes, seed)
    np.testing.assert_array_equal(result.episode_returns, returns)
    np.testing.assert_array_equal(result.episode_lengths, lengths)


@pytest.mark.parametrize(("name", "preset", "episodes"), _perturbed_cases())
def test_perturbed_evaluate_equals_the_loop_over_the_wrappers(name, preset, episodes):
    # one agent throughout: evaluate leaves it untouched (its episodes run a bound copy), and
    # the reference loop binds and seeds the agent itself as evaluate binds the copy
    agent = make_agent(name, seed=1)
    batched = agent.is_deterministic(True)
    # torch's two threads on one observation are slower than one on a busy 2-core machine
    with torch_threads(1) if name in FRAMEWORKS else contextlib.nullcontext():
        for seed in SEEDS:
            result = evaluate(agent, "CartPole-v1", episodes, seed, perturbation=preset)
            returns, lengths = reference_episodes(
                agent, "CartPole-v1", episodes, seed, perturbation=preset
            )
            assert result.fast_path == batched
            np.testing.assert_array_equal(result.episode_returns, returns)
            np.testing.assert_array_equal(result.episode_lengths, lengths)


@pytest.mark.parametrize("name", AGENTS)
def test_swing_up_evaluate_equals_the_sequential_loop(name):
    # swing-up episodes run their 500 steps unless the cart leaves the track
    episodes = 4 if name in FEWER_EPISODES else 20
    agent = make_agent(name, seed=1)
    with torch_threads(1) if name in FRAMEWORKS else contextlib.nullcontext():
        result = evaluate(agent, SWING_UP, episodes, seed=7)
        returns, lengths, cosines = reference_episodes_with_cosines(agent, SWING_UP, episodes, 7)
    assert result.fast_path == agent.is_deterministic(True)
    np.testing.assert_array_equal(result.episode_returns, returns)
    np.testing.assert_array_equal(result.episode_lengths, lengths)
    np.testing.assert_array_equal(
        result.upright_steps, [reference_time_to_upright(c) for c in cosines]
    )


@pytest.mark.parametrize("preset", PERTURBATIONS.values(), ids=PERTURBATIONS)
@pytest.mark.parametrize("name", ["energy-swingup", "lqr", "random", "q-learning", "pid"])
def test_perturbed_swing_up_equals_the_loop_over_the_wrappers(name, preset):
    agent = make_agent(name, seed=1)
    result = evaluate(agent, SWING_UP, 6, 3, perturbation=preset)
    returns, lengths, cosines = reference_episodes_with_cosines(
        agent, SWING_UP, 6, 3, perturbation=preset
    )
    np.testing.assert_array_equal(result.episode_returns, returns)
    np.testing.assert_array_equal(result.episode_lengths, lengths)
    np.testing.assert_array_equal(
        result.upright_steps, [reference_time_to_upright(c) for c in cosines]
    )


@pytest.mark.parametrize("name", AGENTS)
@pytest.mark.parametrize("n_envs", [1, 4])
def test_works_inside_sb3_evaluate_policy(name, n_envs):
    from stable_baselines3.common.env_util import make_vec_env
    from stable_baselines3.common.evaluation import evaluate_policy
    from stable_baselines3.common.monitor import Monitor

    agent = make_agent(name, seed=0)
    if n_envs == 1:
        env = Monitor(gym.make("CartPole-v1"))
    else:
        env = make_vec_env("CartPole-v1", n_envs=n_envs, seed=0)
    rewards, lengths = evaluate_policy(agent, env, n_eval_episodes=8, return_episode_rewards=True)
    assert len(rewards) == 8 and all(r == n for r, n in zip(rewards, lengths, strict=True))
    if name in ("lqr", "pid", "mpc", "bang-angle-velocity"):
        assert min(rewards) == 500.0


def test_stateful_pid_keeps_one_state_row_per_env_and_resets_it():
    agent = make_agent("pid")
    batch = np.tile(OBS, (3, 1))
    _, state = agent.predict(batch)
    assert state.shape == (3, 4) and (state[:, 3] == 1).all()
    _, again = agent.predict(batch, state=state, episode_start=np.array([True, False, False]))
    assert again[0, 0] == pytest.approx(OBS[2] * 0.02)  # fresh integral: one step of angle*dt
    assert again[1, 0] == pytest.approx(2 * OBS[2] * 0.02)


def test_random_agent_is_seeded_not_global():
    np.random.seed(0)
    a = make_agent("random", seed=7).predict(np.zeros((50, 4)))[0]
    np.random.seed(1)
    b = make_agent("random", seed=7).predict(np.zeros((50, 4)))[0]
    c = make_agent("random", seed=8).predict(np.zeros((50, 4)))[0]
    assert np.array_equal(a, b) and not np.array_equal(a, c)
