import numpy as np
import pytest

from cartpole_rl import SolvedCriterion
from cartpole_rl.errors import UsageError


def brute_force_episodes_to_solve(returns, threshold, window=100):
    for i in range(window, len(returns) + 1):
        if np.mean(returns[i - window : i]) >= threshold:
            return max(0, i - window)
    return None


@pytest.mark.parametrize("seed", range(5))
def test_matches_brute_force_rolling_mean(seed):
    rng = np.random.default_rng(seed)
    returns = np.clip(np.cumsum(rng.normal(2.0, 20.0, size=600)), 0, 200)
    criterion = SolvedCriterion(195.0)
    criterion.extend(returns)
    assert criterion.episodes_to_solve == brute_force_episodes_to_solve(returns, 195.0)
    assert criterion.solved == (criterion.episodes_to_solve is not None)


def test_perfect_controller_is_solved_in_zero_episodes():
    criterion = SolvedCriterion(195.0)
    for i in range(99):
        assert criterion.update(200.0) is False, i
    assert criterion.update(200.0) is True
    assert criterion.episodes_to_solve == 0


def test_threshold_is_inclusive_not_strict():
    criterion = SolvedCriterion(195.0)
    criterion.extend([195.0] * 100)
    assert criterion.solved


def test_fewer_than_window_episodes_never_solve():
    criterion = SolvedCriterion(195.0)
    criterion.extend([500.0] * 99)
    assert not criterion.solved and criterion.episodes_to_solve is None
    assert criterion.rolling_mean == 500.0


def test_stays_solved_after_a_bad_run():
    criterion = SolvedCriterion(10.0, window=2)
    criterion.extend([10, 10, 0, 0])
    assert criterion.solved and criterion.episodes_to_solve == 0


def test_threshold_from_env_spec():
    assert SolvedCriterion.from_env("CartPole-v0").threshold == 195.0
    assert SolvedCriterion.from_env("CartPole-v1").threshold == 475.0
    with pytest.raises(UsageError, match="reward_threshold"):
        SolvedCriterion.from_env("Pendulum-v1")


@pytest.mark.parametrize("kwargs", [{"threshold": float("nan")}, {"threshold": 1, "window": 0}])
def test_bad_arguments(kwargs):
    with pytest.raises(UsageError):
        SolvedCriterion(**kwargs)
