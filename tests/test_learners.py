"""The episodic learners: seeding, budgets, the solved rule, persistence and bad input."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

from cartpole_rl import evaluate, list_agents, make_agent
from cartpole_rl.errors import InvalidParameterError, UsageError
from cartpole_rl.training import TrainResult, train

LEARNERS = [
    "random-search", "hill-climbing", "cem", "q-learning", "sarsa", "reinforce", "sysid-lqr",
    "sysid-swingup",
]  # fmt: skip
ENV = "CartPole-v0"


def same_run(a: TrainResult, b: TrainResult) -> bool:
    """Equal in everything but wall time."""
    history_equal = (a.param_history is None and b.param_history is None) or (
        a.param_history is not None
        and b.param_history is not None
        and np.array_equal(a.param_history, b.param_history)
    )
    return (
        np.array_equal(a.episode_returns, b.episode_returns)
        and np.array_equal(a.episode_lengths, b.episode_lengths)
        and (a.solved, a.episodes_to_solve, a.timesteps, a.timesteps_to_solve)
        == (b.solved, b.episodes_to_solve, b.timesteps, b.timesteps_to_solve)
        and history_equal
    )


def test_all_learners_are_registered_as_learners():
    names = {s.name for s in list_agents("learner")}
    assert set(LEARNERS) <= names
    for name in LEARNERS:
        spec = next(s for s in list_agents("learner") if s.name == name)
        assert spec.space and set(spec.space) <= set(spec.defaults)


@pytest.mark.parametrize("name", LEARNERS)
def test_same_seed_same_run_and_different_seeds_differ(name):
    first = train(make_agent(name), ENV, 15, seed=3)
    again = train(make_agent(name), ENV, 15, seed=3)
    other = train(make_agent(name), ENV, 15, seed=4)
    assert same_run(first, again)
    assert not np.array_equal(first.episode_returns, other.episode_returns)


@pytest.mark.parametrize("name", LEARNERS)
def test_tiny_budget_then_an_ordinary_predictor(name):
    agent = make_agent(name)
    result = train(agent, ENV, 3, seed=0)
    assert result.n_episodes == 3 and not result.solved and result.episodes_to_solve is None
    assert result.timesteps == int(result.episode_lengths.sum()) > 0
    if result.param_history is not None:
        assert len(result.param_history) == 3
    assert agent.is_deterministic(True)
    evaluation = evaluate(agent, ENV, n_episodes=5, seed=0)
    assert evaluation.fast_path and evaluation.n_episodes == 5
    actions, _ = agent.predict(np.zeros((3, 4)), deterministic=True)
    assert actions.shape == (3,)


@pytest.mark.parametrize("name", LEARNERS)
def test_nothing_reads_the_global_rngs(name):
    np.random.seed(0)
    first = train(make_agent(name), ENV, 5, seed=1)
    np.random.seed(99)
    again = train(make_agent(name), ENV, 5, seed=1)
    assert same_run(first, again)


@pytest.mark.parametrize("budget", [0, -3, 2.5, True])
def test_bad_budget_is_a_clear_error(budget):
    with pytest.raises(UsageError, match="budget"):
        train(make_agent("cem"), ENV, budget, seed=0)
    with pytest.raises(UsageError, match="budget"):
        make_agent("q-learning").learn(gym.make(ENV), budget, seed=0)


def test_stops_when_solved_unless_asked_to_go_on():
    solved = train(make_agent("random-search"), ENV, 300, seed=0)
    assert solved.solved and solved.n_episodes == 100 + solved.episodes_to_solve
    go_on = train(make_agent("random-search"), ENV, 150, seed=0, stop_when_solved=False)
    assert go_on.n_episodes == 150 and go_on.episodes_to_solve == solved.episodes_to_solve


def test_callbacks_see_every_episode_and_can_stop():
    seen = []

    def callback(progress):
        seen.append(progress.episode)
        return progress.episode < 4

    result = train(make_agent("hill-climbing"), ENV, 50, seed=0, callbacks=callback)
    assert seen == [1, 2, 3, 4] and result.n_episodes == 4


@pytest.mark.parametrize("name", LEARNERS)
def test_save_load_predicts_the_same(name, tmp_path):
    agent = make_agent(name)
    train(agent, ENV, 20, seed=0)
    path = agent.save(tmp_path / "agent.npz")
    loaded = type(agent).load(path)
    assert loaded.params == agent.params
    obs = np.random.default_rng(0).uniform(-0.2, 0.2, size=(64, 4))
    expected, _ = agent.predict(obs, deterministic=True)
    got, _ = loaded.predict(obs, deterministic=True)
    np.testing.assert_array_equal(got, expected)
    a = evaluate(agent, ENV, n_episodes=10, seed=5)
    b = evaluate(loaded, ENV, n_episodes=10, seed=5)
    np.testing.assert_array_equal(a.episode_returns, b.episode_returns)


def test_save_path_without_name_suffix_is_written_as_given(tmp_path):
    path = make_agent("cem").save(tmp_path / "model")
    assert path == tmp_path / "model" and path.is_file()


def test_save_into_a_missing_directory_is_a_clear_error(tmp_path):
    with pytest.raises(UsageError, match="does not exist"):
        make_agent("cem").save(tmp_path / "missing" / "agent.npz")


def test_loading_another_agents_file_is_a_clear_error(tmp_path):
    path = make_agent("cem").save(tmp_path / "cem.npz")
    q_learning = type(make_agent("q-learning"))
    with pytest.raises(UsageError, match="holds a 'cem' agent"):
        q_learning.load(path)


@pytest.mark.parametrize(
    "content", [b"", b"not a zip file at all", b"PK\x03\x04 truncated zip"], ids=str
)
def test_loading_a_corrupted_file_is_a_clear_error(tmp_path, content):
    path = tmp_path / "broken.npz"
    path.write_bytes(content)
    with pytest.raises(UsageError, match="is not a saved q-learning agent"):
        type(make_agent("q-learning")).load(path)


def test_loading_a_foreign_npz_or_a_missing_file_is_a_clear_error(tmp_path):
    foreign = tmp_path / "foreign.npz"
    np.savez(foreign, x=np.arange(3))
    with pytest.raises(UsageError, match="not a saved"):
        type(make_agent("sarsa")).load(foreign)
    with pytest.raises(UsageError, match="No such file"):
        type(make_agent("sarsa")).load(tmp_path / "nothing.npz")


def test_a_q_table_that_does_not_fit_is_a_clear_error(tmp_path):
    small = make_agent("q-learning", bins=(1, 1, 3, 3))
    path = small.save(tmp_path / "q.npz")
    data = dict(np.load(path))
    data["array/q"] = np.zeros((5, 2))
    with open(path, "wb") as handle:
        np.savez(handle, **data)
    with pytest.raises(UsageError, match="do not fit"):
        type(small).load(path)


@pytest.mark.parametrize("name", ["q-learning", "sarsa"])
def test_bins_that_do_not_match_are_clear_errors(name):
    with pytest.raises(InvalidParameterError, match="bins"):
        make_agent(name, bins=(1, 6, 12))
    with pytest.raises(InvalidParameterError, match="bins"):
        make_agent(name, bins=(1, 1, 0, 12))
    with pytest.raises(UsageError, match=r"bins=\(.*\) has 4 entries.*6 dimensions"):
        train(make_agent(name), "Acrobot-v1", 2, seed=0)


def test_tabular_learners_work_on_other_discrete_envs():
    agent = make_agent("q-learning", bins=(3,) * 6, low=(-1.0,) * 6, high=(1.0,) * 6)
    result = train(agent, "Acrobot-v1", 1, seed=0, stop_when_solved=False)
    assert result.n_episodes == 1 and agent.q.shape == (3**6, 3)


def test_reinforce_samples_unless_deterministic():
    agent = make_agent("reinforce", seed=0)
    agent.weights = np.array([[0.0, 0.0], [0.0, 0.0], [0.0, 0.0], [0.0, 0.0]])
    actions, _ = agent.predict(np.zeros((200, 4)), deterministic=False)
    assert 50 < actions.sum() < 150  # uniform policy
    greedy, _ = agent.predict(np.zeros((200, 4)), deterministic=True)
    assert not greedy.any()
    assert not agent.is_deterministic(False)


@pytest.mark.slow
@pytest.mark.parametrize("name", ["q-learning", "hill-climbing"])
def test_defaults_solve_cartpole_v0(name):
    agent = make_agent(name)
    result = train(agent, ENV, seed=0)
    assert result.solved
    assert evaluate(agent, ENV, n_episodes=100, seed=0).mean_return >= 195


def test_an_agent_built_without_the_registry_saves_its_params(tmp_path):
    from cartpole_rl.agents.tabular import Sarsa

    agent = Sarsa(bins=(1, 1, 3, 4), gamma=0.9)
    loaded = Sarsa.load(agent.save(tmp_path / "s.npz"))
    assert loaded.discretizer.bins == (1, 1, 3, 4) and loaded.params.gamma == 0.9


def test_cem_refits_its_mean_to_every_candidate_tied_with_the_worst_elite():
    def refit(**params):  # one generation of 5 (2 elites), three of them capped at 200
        cem = make_agent("cem", population=5, elite_fraction=0.4, **params)
        cem._start((4,), 195.0)
        returns = [200.0, 50.0, 200.0, 200.0, 10.0]
        for k, episode_return in enumerate(returns):
            cem._tell(np.full(4, float(k)), episode_return)
        return cem.weights.tolist()

    assert refit() == [5 / 3] * 4  # candidates 0, 2 and 3
    assert refit(tied_elites=False) == [1.0] * 4  # the first two drawn of the three


def test_cem_solves_the_seed_whose_mean_wandered_among_capped_policies():
    # CartPole-v0 seed 106: with the mean refitted to the first 2 of the capped candidates
    # drawn, cem played its 1000 episodes at ~150 and never solved
    result = train(make_agent("cem"), "CartPole-v0", seed=106)
    assert result.solved
    assert not train(make_agent("cem", tied_elites=False), "CartPole-v0", seed=106).solved
