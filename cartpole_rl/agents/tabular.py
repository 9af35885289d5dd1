"""Tabular TD control on the bounded discretisation: Q-learning and SARSA.

Observations are mapped to a flat state index by
:class:`~cartpole_rl.wrappers.discretize.Discretizer` (equal-width bins between explicit
bounds, values outside clipped into the edge bins). Training acts epsilon-greedily; learning
rate and exploration decay per episode as in the notebook,
``max(minimum, min(1, 1 - log10((episode + 1) / decay_divisor)))``. The learned agent is
greedy on its Q-table (ties go to the lowest action), so it is deterministic.

Example:
    >>> from cartpole_rl import evaluate
    >>> from cartpole_rl.training import train
    >>> agent = QLearning()
    >>> result = train(agent, "CartPole-v0", seed=0)
    >>> result.solved
    True
    >>> evaluate(agent, "CartPole-v0").mean_return > 195
    True
"""

from __future__ import annotations

import math
import time
from typing import Any

import numpy as np

from cartpole_rl.agents.base import AgentState, Learner
from cartpole_rl.agents.registry import register_agent
from cartpole_rl.agents.search import policy_dims
from cartpole_rl.errors import InvalidParameterError, UsageError
from cartpole_rl.spaces import FloatRange
from cartpole_rl.training.log import TrainingLog, TrainResult
from cartpole_rl.wrappers.discretize import Discretizer

#: Default bounds: cart position/velocity are ignored by the default bins (1 bin each); the
#: pole angle spans the termination angle (+-12 degrees), its velocity +-50 degrees/s. The
#: default 6 x 6 bins on those two (the notebook used 6 x 12) learn faster.
DEFAULT_LOW = (-2.4, -3.0, -math.radians(12), -math.radians(50))
DEFAULT_HIGH = (2.4, 3.0, math.radians(12), math.radians(50))

_SPACE = {
    "gamma": FloatRange(0.9, 1.0),
    "alpha_min": FloatRange(0.01, 0.5, log=True),
    "epsilon_min": FloatRange(0.0, 0.2),
    "decay_divisor": FloatRange(1.0, 100.0, log=True),
}


def decayed(minimum: float, episode: int, divisor: float) -> float:
    """The notebook's schedule: 1 for the first episodes, then down a log10 ramp to ``minimum``.

    Example:
        >>> [round(decayed(0.1, e, 10.0), 2) for e in (0, 9, 20, 50, 99)]
        [1.0, 1.0, 0.68, 0.29, 0.1]
    """
    return max(minimum, min(1.0, 1.0 - math.log10((episode + 1) / divisor)))


class TabularLearner(Learner):
    """Shared machinery of Q-learning and SARSA (subclasses define the TD target)."""

    default_budget = 1000

    def __init__(
        self,
        bins: tuple[int, ...],
        low: tuple[float, ...],
        high: tuple[float, ...],
        gamma: float,
        alpha_min: float,
        epsilon_min: float,
        decay_divisor: float,
        seed: int | None,
    ) -> None:
        who = self.name or type(self).__name__
        if not (0 < gamma <= 1 and 0 < alpha_min <= 1 and 0 <= epsilon_min <= 1):
            raise InvalidParameterError(
                f"{who}: need 0 < gamma <= 1, 0 < alpha_min <= 1 and 0 <= epsilon_min <= 1, "
                f"but got {gamma=}, {alpha_min=}, {epsilon_min=}."
            )
        if not decay_divisor > 0:
            raise InvalidParameterError(f"{who}: decay_divisor must be > 0, got {decay_divisor=}.")
        try:
            self.discretizer = Discretizer(low, high, bins)
        except UsageError as error:
            raise InvalidParameterError(f"{who}: {error}") from None
        super().__init__(seed=seed)
        self.observation_shape = (self.discretizer.n_dims,)
        self.bins, self.low, self.high = self.discretizer.bins, tuple(low), tuple(high)
        self.gamma, self.alpha_min, self.epsilon_min = gamma, alpha_min, epsilon_min
        self.decay_divisor = decay_divisor
        self.q = np.zeros((self.discretizer.n_states, 2))

    def set_env(self, env: Any) -> None:
        who = self.name or type(self).__name__
        dim, n_actions = policy_dims(env, who)
        if dim != self.discretizer.n_dims:
            env_id = getattr(getattr(env, "spec", None), "id", None) or type(env).__name__
            raise UsageError(
                f"{who}: bins={self.discretizer.bins} has {self.discretizer.n_dims} entries but "
                f"the observations of {env_id} have {dim} dimensions; give bins, low and high "
                f"with {dim} entries each (e.g. --set bins=[{', '.join(['3'] * dim)}])."
            )
        super().set_env(env)
        if self.q.shape[1] != n_actions:
            self.q = np.zeros((self.discretizer.n_states, n_actions))

    def _predict_batch(
        self, obs: np.ndarray, state: AgentState, episode_start: Any, deterministic: bool
    ) -> tuple[np.ndarray, AgentState]:
        states = np.asarray(self.discretizer.flat(obs)).reshape(-1)
        return np.argmax(self.q[states], axis=1).astype(np.int64), state

    def _choose(self, s: int, epsilon: float) -> int:
        if epsilon > 0 and self.rng.random() < epsilon:
            return int(self.rng.integers(self.q.shape[1]))
        return int(np.argmax(self.q[s]))

    def _target(self, s_next: int, a_next: int) -> float:
        raise NotImplementedError

    def learn(
        self,
        env: Any,
        budget: int | None = None,
        *,
        seed: int | None = None,
        callback: Any = None,
        stop_when_solved: bool = True,
    ) -> TrainResult:
        """TD control for ``budget`` episodes (or until solved), from a zero Q-table.

        ``seed`` seeds the agent's generator (exploration) and the env's first reset.
        """
        budget = self.check_budget(budget)
        log = TrainingLog.for_env(env, callback, stop_when_solved=stop_when_solved)
        self.set_env(env)
        self.seed(seed)
        self.q = np.zeros_like(self.q)
        flat, q, gamma = self.discretizer.flat, self.q, self.gamma
        start = time.perf_counter()
        for episode in range(budget):
            alpha = decayed(self.alpha_min, episode, self.decay_divisor)
            epsilon = decayed(self.epsilon_min, episode, self.decay_divisor)
            obs, _ = env.reset(seed=seed if episode == 0 else None)
            s = flat(obs)
            a = self._choose(s, epsilon)
            total, steps, done = 0.0, 0, False
            while not done:
                obs, reward, terminated, truncated, _ = env.step(a)
                total += float(reward)
                steps += 1
                done = terminated or truncated
                s_next = flat(obs)
                a_next = self._choose(s_next, epsilon)
                target = float(reward)
                if not terminated:
                    target += gamma * self._target(s_next, a_next)
                q[s, a] += alpha * (target - q[s, a])
                s, a = s_next, a_next
            if not log.record(total, steps):
                break
        return log.result(time.perf_counter() - start)

    def _learned_arrays(self) -> dict[str, np.ndarray]:
        return {"q": self.q}

    def _restore_arrays(self, arrays: dict[str, np.ndarray]) -> None:
        q = np.asarray(arrays["q"], dtype=np.float64)
        if q.ndim != 2 or q.shape[0] != self.discretizer.n_states:
            raise ValueError(
                f"a Q-table of shape {q.shape} does not fit {self.discretizer.n_states} states"
            )
        self.q = q


@register_agent(
    "q-learning",
    kind="learner",
    summary="tabular Q-learning on the bounded discretisation (decaying alpha/epsilon)",
    space=_SPACE,
)
class QLearning(TabularLearner):
    """Off-policy TD control: the target bootstraps from ``max_a Q(s', a)``.

    Args:
        bins: bins per observation dimension (1 ignores a dimension).
        low: lower bounds of the bins.
        high: upper bounds of the bins.
        gamma: discount factor.
        alpha_min: learning rate the schedule decays to.
        epsilon_min: exploration rate the schedule decays to.
        decay_divisor: episodes (about) before the decay starts.
    """

    def __init__(
        self,
        bins: tuple[int, ...] = (1, 1, 6, 6),
        low: tuple[float, ...] = DEFAULT_LOW,
        high: tuple[float, ...] = DEFAULT_HIGH,
        gamma: float = 1.0,
        alpha_min: float = 0.1,
        epsilon_min: float = 0.05,
        decay_divisor: float = 10.0,
        *,
        seed: int | None = None,
    ) -> None:
        super().__init__(bins, low, high, gamma, alpha_min, epsilon_min, decay_divisor, seed)

    def _target(self, s_next: int, a_next: int) -> float:
        return float(self.q[s_next].max())


@register_agent(
    "sarsa",
    kind="learner",
    summary="tabular SARSA on the bounded discretisation (decaying alpha/epsilon)",
    space=_SPACE,
)
class Sarsa(TabularLearner):
    """On-policy TD control: the target bootstraps from ``Q(s', a')`` of the next action taken.

    Args:
        bins: bins per observation dimension (1 ignores a dimension).
        low: lower bounds of the bins.
        high: upper bounds of the bins.
        gamma: discount factor.
        alpha_min: learning rate the schedule decays to.
        epsilon_min: exploration rate the schedule decays to.
        decay_divisor: episodes (about) before the decay starts.
    """

    def __init__(
        self,
        bins: tuple[int, ...] = (1, 1, 6, 6),
        low: tuple[float, ...] = DEFAULT_LOW,
        high: tuple[float, ...] = DEFAULT_HIGH,
        gamma: float = 1.0,
        alpha_min: float = 0.2,
        epsilon_min: float = 0.01,
        decay_divisor: float = 18.0,
        *,
        seed: int | None = None,
    ) -> None:
        super().__init__(bins, low, high, gamma, alpha_min, epsilon_min, decay_divisor, seed)

    def _target(self, s_next: int, a_next: int) -> float:
        return float(self.q[s_next, a_next])
