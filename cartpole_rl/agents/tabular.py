"""Tabular TD control on the bounded discretisation: Q-learning and SARSA.

Observations are mapped to a flat state index by
:class:`~cartpole_rl.wrappers.discretize.Discretizer` (equal-width bins between explicit
bounds, values outside clipped into the edge bins). Training acts epsilon-greedily; learning
rate and exploration decay per episode as in the notebook,
``max(minimum, min(1, 1 - log10((episode + 1) / decay_divisor)))``. The learned agent is
greedy on its Q-table (ties go to the lowest action), so it is deterministic.

On CartPole (v0, v1, the ``cartpole_rl/CartPole-*`` variants, as the search learners) with numba
installed, training runs in a compiled TD loop (:func:`~cartpole_rl.training.compiled.kernel_td`,
one call per episode): the same episodes, Q-table and agent generator as the per-step loop, bit
for bit. ``CARTPOLE_RL_KERNEL=python`` (or ``numpy``, which has no TD loop), no numba, and every
other env run the loop; ``TrainResult.extras["kernel"]`` says which ran.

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
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from cartpole_rl.agents.base import AgentState, Learner
from cartpole_rl.agents.params import (
    GAIN,
    UNIT,
    AgentParams,
    Interval,
    ParamError,
    param,
    with_default,
)
from cartpole_rl.agents.registry import register_agent
from cartpole_rl.agents.search import policy_dims
from cartpole_rl.errors import UsageError
from cartpole_rl.spaces import FloatRange
from cartpole_rl.training.log import TrainingLog
from cartpole_rl.wrappers.discretize import Discretizer

if TYPE_CHECKING:
    from cartpole_rl.training.compiled import KernelTD

#: Default bounds: cart position/velocity are ignored by the default bins (1 bin each); the
#: pole angle spans the termination angle (+-12 degrees), its velocity +-50 degrees/s. The
#: default 6 x 6 bins on those two (the notebook used 6 x 12) learn faster.
DEFAULT_LOW = (-2.4, -3.0, -math.radians(12), -math.radians(50))
DEFAULT_HIGH = (2.4, 3.0, math.radians(12), math.radians(50))


def decayed(minimum: float, episode: int, divisor: float) -> float:
    """The notebook's schedule: 1 for the first episodes, then down a log10 ramp to ``minimum``.

    Example:
        >>> [round(decayed(0.1, e, 10.0), 2) for e in (0, 9, 20, 50, 99)]
        [1.0, 1.0, 0.68, 0.29, 0.1]
    """
    return max(minimum, min(1.0, 1.0 - math.log10((episode + 1) / divisor)))


#: the states of a Q-table at most: 64 bins in each of CartPole's 4 dimensions (268 MB of
#: float64 for 2 actions, allocated lazily by ``np.zeros``)
MAX_STATES = 64**4


@dataclass(frozen=True, kw_only=True)
class TabularParams(AgentParams):
    """The discretisation and the TD schedules of ``q-learning`` (its defaults) and ``sarsa``."""

    bins: tuple[int, ...] = param(
        (1, 1, 6, 6),
        "bins per observation dimension (1 ignores a dimension)",
        valid=Interval(1, 64),
    )
    low: tuple[float, ...] = param(DEFAULT_LOW, "lower bounds of the bins", valid=GAIN)
    high: tuple[float, ...] = param(DEFAULT_HIGH, "upper bounds of the bins", valid=GAIN)
    gamma: float = param(
        1.0, "discount factor", valid=Interval(0, 1, low_open=True), search=FloatRange(0.9, 1.0)
    )
    alpha_min: float = param(
        0.1,
        "learning rate the schedule decays to",
        valid=Interval(0, 1, low_open=True),
        search=FloatRange(0.01, 0.5, log=True),
    )
    epsilon_min: float = param(
        0.05, "exploration rate the schedule decays to", valid=UNIT, search=FloatRange(0.0, 0.2)
    )
    decay_divisor: float = param(
        10.0,
        "episodes (about) before the decay starts",
        valid=Interval(0, 1e9, low_open=True),
        search=FloatRange(1.0, 100.0, log=True),
    )

    def check(self) -> None:
        try:
            states = Discretizer(self.low, self.high, self.bins).n_states
        except UsageError as error:  # the discretiser's own words on the three together
            raise ParamError(
                f"parameters 'bins', 'low' and 'high' need to fit: {str(error).rstrip('.')}"
            ) from None
        if states > MAX_STATES:  # the Q-table is states x actions float64, made up front
            raise ParamError(
                f"parameter 'bins' makes {states} states (their product), more than the "
                f"{MAX_STATES} (64 bins in each of 4 dimensions) a Q-table may have"
            )


class TabularLearner(Learner):
    """Shared machinery of Q-learning and SARSA (subclasses define the TD target)."""

    default_budget = 1000
    params: TabularParams

    def _setup(self) -> None:
        p = self.params
        self.discretizer = Discretizer(p.low, p.high, p.bins)
        self.observation_shape = (self.discretizer.n_dims,)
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

    def _learn(self, env: Any, budget: int, log: TrainingLog, seed: int | None) -> dict[str, Any]:
        """TD control for ``budget`` episodes (or until solved), from a zero Q-table;
        ``extras["kernel"]`` says what played them: ``"numba"`` (the compiled loop of
        :mod:`cartpole_rl.training._numba_tabular`, the same episodes, Q-table and generator)
        or ``"python"`` (the per-step loop on the env)."""
        from cartpole_rl.training.compiled import kernel_td

        self.q = np.zeros_like(self.q)
        td = kernel_td(env, self.discretizer, self.rng, budget) if self._kernel_rule() else None
        if td is None:
            self._learn_stepping(env, budget, log, seed)
        else:
            self._learn_kernel(td, budget, log, seed)
        return {"extras": {"kernel": "python" if td is None else td.kernel}}

    def _kernel_rule(self) -> bool:
        """Whether the compiled loop knows this learner's rule: Q-learning's or SARSA's
        target, the epsilon-greedy choice, two actions (a subclass changing either runs the
        per-step loop)."""
        cls = type(self)
        return (
            cls._target in (QLearning._target, Sarsa._target)
            and cls._choose is TabularLearner._choose
            and self.q.shape[1] == 2
        )

    def _learn_kernel(self, td: KernelTD, budget: int, log: TrainingLog, seed: int | None) -> None:
        """The episodes of :meth:`_learn_stepping`, each one call of the compiled loop."""
        p, sarsa = self.params, type(self)._target is Sarsa._target
        for episode in range(budget):
            alpha = decayed(p.alpha_min, episode, p.decay_divisor)
            epsilon = decayed(p.epsilon_min, episode, p.decay_divisor)
            total, steps = td.play(
                self.q, sarsa, (alpha, epsilon, p.gamma), self.rng, seed if episode == 0 else None
            )
            if not log.record(total, steps):
                break

    def _learn_stepping(self, env: Any, budget: int, log: TrainingLog, seed: int | None) -> None:
        """The reference: each episode stepped on ``env``."""
        p = self.params
        flat, q, gamma = self.discretizer.flat, self.q, p.gamma
        for episode in range(budget):
            alpha = decayed(p.alpha_min, episode, p.decay_divisor)
            epsilon = decayed(p.epsilon_min, episode, p.decay_divisor)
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
)
class QLearning(TabularLearner):
    """Off-policy TD control: the target bootstraps from ``max_a Q(s', a)``
    (:class:`TabularParams`)."""

    Params = TabularParams

    def _target(self, s_next: int, a_next: int) -> float:
        return float(self.q[s_next].max())


@dataclass(frozen=True, kw_only=True)
class SarsaParams(TabularParams):
    """SARSA's schedules (tuned for the on-policy target), over :class:`TabularParams`."""

    alpha_min: float = with_default(TabularParams, "alpha_min", 0.2)
    epsilon_min: float = with_default(TabularParams, "epsilon_min", 0.01)
    decay_divisor: float = with_default(TabularParams, "decay_divisor", 18.0)


@register_agent(
    "sarsa",
    kind="learner",
    summary="tabular SARSA on the bounded discretisation (decaying alpha/epsilon)",
)
class Sarsa(TabularLearner):
    """On-policy TD control: the target bootstraps from ``Q(s', a')`` of the next action taken
    (:class:`SarsaParams`)."""

    Params = SarsaParams

    def _target(self, s_next: int, a_next: int) -> float:
        return float(self.q[s_next, a_next])
