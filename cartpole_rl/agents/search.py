"""Derivative-free search over linear policies: random search, hill climbing and CEM.

All three act with a linear policy, push right when ``w . obs > 0`` (``argmax(obs @ W)`` for
more than two actions), which is deterministic and scale-free. Each candidate weight vector
is tried on whole training episodes; every episode they play counts for the solved rule (no
hidden evaluation episodes). After ``learn`` the agent acts with the best weights found, judged
by a moving average of their returns rather than by one lucky episode.

On CartPole (v0, v1, the ``cartpole_rl/CartPole-*`` variants) the training episodes run in the
episode kernel (:mod:`cartpole_rl.training.compiled`: numba, else numpy for ``cem``'s
generations), the very episodes the per-step loop plays; ``CARTPOLE_RL_KERNEL=python`` forces
the loop, and every other env runs it. ``TrainResult.extras["kernel"]`` says which ran.

Example:
    >>> from cartpole_rl import evaluate
    >>> from cartpole_rl.training import train
    >>> agent = RandomSearch()
    >>> result = train(agent, "CartPole-v0", seed=0)
    >>> result.solved, result.episodes_to_solve <= 20
    (True, True)
    >>> evaluate(agent, "CartPole-v0").mean_return > 195
    True
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from cartpole_rl.agents.base import AgentState, Learner, LinearPolicy, linear
from cartpole_rl.agents.params import GAIN, AgentParams, Interval, ParamError, param
from cartpole_rl.agents.registry import register_agent
from cartpole_rl.errors import UsageError
from cartpole_rl.spaces import Choice, FloatRange, IntRange
from cartpole_rl.training.log import TrainingLog
from cartpole_rl.training.loop import run_episode

if TYPE_CHECKING:
    from cartpole_rl.training.compiled import KernelEpisodes


def linear_actions(weights: np.ndarray, obs: np.ndarray) -> np.ndarray:
    """Actions of the linear policy ``weights`` on an ``(n, d)`` float64 batch."""
    if weights.ndim == 1:
        return (linear(obs, weights) > 0).astype(np.int64)
    scores = np.stack([linear(obs, weights[:, a]) for a in range(weights.shape[1])], axis=1)
    return np.argmax(scores, axis=1).astype(np.int64)


def policy_dims(env: Any, who: str) -> tuple[int, int]:
    """``(observation size, number of actions)`` of a flat-Box / Discrete env, or an error."""
    obs_space, act_space = env.observation_space, env.action_space
    shape = getattr(obs_space, "shape", None)
    n = getattr(act_space, "n", None)
    if shape is None or len(shape) != 1 or n is None:
        raise UsageError(
            f"{who} needs a flat Box observation and a Discrete action space, but the env has "
            f"{obs_space} and {act_space}."
        )
    return int(shape[0]), int(n)


class LinearPolicyLearner(Learner):
    """Base of the search learners: a linear policy, ask/tell search, npz persistence.

    Subclasses implement ``_start(dim_shape, threshold)``, ``_ask() -> weights`` and
    ``_tell(weights, episode_return)`` and keep the best weights in ``self.weights``.
    """

    default_budget = 1000

    def _setup(self) -> None:
        self.weights = np.zeros(4)

    def _weight_shape(self, env: Any) -> tuple[int, ...]:
        dim, n_actions = policy_dims(env, self.name or type(self).__name__)
        return (dim,) if n_actions == 2 else (dim, n_actions)

    def set_env(self, env: Any) -> None:
        super().set_env(env)
        shape = self._weight_shape(env)
        if self.weights.shape != shape:
            self.weights = np.zeros(shape)

    def linear_policy(self) -> LinearPolicy | None:
        return LinearPolicy(self.weights) if self.weights.ndim == 1 else None

    def _predict_batch(
        self, obs: np.ndarray, state: AgentState, episode_start: Any, deterministic: bool
    ) -> tuple[np.ndarray, AgentState]:
        return linear_actions(self.weights, obs), state

    def _learn(self, env: Any, budget: int, log: TrainingLog, seed: int | None) -> dict[str, Any]:
        """Search for ``budget`` episodes (or until solved); ``param_history`` holds the
        weights each episode played, ``extras["kernel"]`` what played them: ``"numba"`` or
        ``"numpy"`` (:mod:`cartpole_rl.training.compiled`, the same episodes), else
        ``"python"`` (the per-step loop on the env)."""
        from cartpole_rl.training.compiled import kernel_episodes

        self._start(self.weights.shape, log.criterion.threshold)
        episodes = kernel_episodes(env, self.weights.shape, self._batch(), budget)
        if episodes is None:
            history = self._learn_stepping(env, budget, log, seed)
        else:
            history = self._learn_kernel(episodes, budget, log, seed)
        kernel = "python" if episodes is None else episodes.kernel
        return {"param_history": np.array(history), "extras": {"kernel": kernel}}

    def _learn_stepping(
        self, env: Any, budget: int, log: TrainingLog, seed: int | None
    ) -> list[np.ndarray]:
        """The reference: each episode played on ``env`` a step at a time."""
        history: list[np.ndarray] = []
        for episode in range(budget):
            weights = self._ask()

            def act(obs: np.ndarray, w: np.ndarray = weights) -> int:
                return int(linear_actions(w, np.asarray(obs, dtype=np.float64)[None])[0])

            ret, length = run_episode(env, act, seed=seed if episode == 0 else None)
            self._tell(weights, ret)
            history.append(weights)
            if not log.record(ret, length):
                break
        return history

    def _learn_kernel(
        self, episodes: KernelEpisodes, budget: int, log: TrainingLog, seed: int | None
    ) -> list[np.ndarray]:
        """The same episodes as :meth:`_learn_stepping`, played ``_batch()`` at a time (asked
        for together, told in order) in the kernel."""
        history: list[np.ndarray] = []
        while len(history) < budget:
            batch = [self._ask() for _ in range(min(self._batch(), budget - len(history)))]
            returns, lengths = episodes.play(batch, seed, first=not history)
            for i, weights in enumerate(batch):
                self._tell(weights, float(returns[i]))
                history.append(weights)
                if not log.record(float(returns[i]), int(lengths[i])):
                    self._unask(batch[i + 1 :])
                    episodes.played(i + 1)
                    return history
        return history

    def _batch(self) -> int:
        """How many episodes may be asked for before the next is told (1: each candidate
        depends on the last return)."""
        return 1

    def _unask(self, unplayed: list[np.ndarray]) -> None:
        """Take back candidates asked for but not played (training stopped first)."""

    def _start(self, shape: tuple[int, ...], threshold: float) -> None:
        raise NotImplementedError

    def _ask(self) -> np.ndarray:
        raise NotImplementedError

    def _tell(self, weights: np.ndarray, episode_return: float) -> None:
        raise NotImplementedError

    def _learned_arrays(self) -> dict[str, np.ndarray]:
        return {"weights": self.weights}

    def _restore_arrays(self, arrays: dict[str, np.ndarray]) -> None:
        weights = np.asarray(arrays["weights"], dtype=np.float64)
        if weights.ndim not in (1, 2):
            raise ValueError(f"weights must be 1-D or 2-D, got shape {weights.shape}")
        self.weights = weights
        self.observation_shape = (weights.shape[0],)


#: the lower bound of a uniform initial weight (the upper bound is 1)
LOW = Interval(-1e3, 1, high_open=True)
#: a count of episodes or candidates
COUNT = Interval(1, 100_000)
#: a relative noise or spread
SPREAD = Interval(0, 1e3, low_open=True)


class _Candidate:
    """A weight vector and the moving average of its returns."""

    def __init__(self, weights: np.ndarray, window: int) -> None:
        self.weights = weights
        self.returns: deque[float] = deque(maxlen=window)
        self.n = 0

    def add(self, value: float) -> None:
        self.returns.append(value)
        self.n += 1

    @property
    def score(self) -> tuple[float, int]:
        return (float(np.mean(self.returns)) if self.returns else -np.inf, self.n)


@dataclass(frozen=True, kw_only=True)
class RandomSearchParams(AgentParams):
    """Random search's prior and acceptance rule."""

    low: float = param(
        0.0,
        "lower bound of every weight of a candidate (the upper bound is 1)",
        valid=LOW,
        search=FloatRange(-1.0, 0.0),
    )
    avg_window: int = param(
        10,
        "episodes of a candidate its moving average is taken over",
        valid=COUNT,
        search=IntRange(1, 50),
    )
    keep_fraction: float = param(
        1.0,
        "fraction of the solved threshold a candidate must keep up",
        valid=Interval(0, 10, low_open=True),
        search=FloatRange(0.5, 1.0),
    )
    mirrored: bool = param(
        True, "try -w after a fresh candidate w fails", search=Choice((True, False))
    )


@register_agent(
    "random-search",
    kind="learner",
    summary="random linear policies; keeps one while its moving average clears the bar",
)
class RandomSearch(LinearPolicyLearner):
    """Random search over linear policies, judged by a moving average.

    Each new candidate is drawn uniformly from ``[low, 1]^d`` (the policy ignores the scale of
    its weights, so only the lower bound matters: ``low=0`` is the prior "push the way the
    pole and the cart are heading", ``low=-1`` knows nothing). A candidate is played again
    and again while the mean of its last ``avg_window`` returns stays at or above
    ``keep_fraction`` times the solved threshold; otherwise the next candidate is its mirror
    image ``-w`` (if ``mirrored``, ``low < 0`` and ``w`` was a fresh draw: a policy that
    pushes the wrong way fails at once, and its mirror is often good) or a fresh draw. The
    learned policy is the candidate with the best moving average (ties: the longer record).
    Params: :class:`RandomSearchParams`.
    """

    Params = RandomSearchParams
    params: RandomSearchParams

    def _draw(self) -> _Candidate:
        w = self.rng.uniform(self.params.low, 1.0, size=self._shape)
        return _Candidate(w, self.params.avg_window)

    def _next(self, failed: _Candidate) -> _Candidate:
        p = self.params
        if p.mirrored and p.low < 0 and not getattr(failed, "mirror", False):
            mirror = _Candidate(-failed.weights, p.avg_window)
            mirror.mirror = True  # type: ignore[attr-defined]
            return mirror
        return self._draw()

    def _start(self, shape: tuple[int, ...], threshold: float) -> None:
        self._shape, self._bar = shape, self.params.keep_fraction * threshold
        self._current = self._draw()
        self._best: _Candidate | None = None

    def _ask(self) -> np.ndarray:
        return self._current.weights

    def _tell(self, weights: np.ndarray, episode_return: float) -> None:
        current = self._current
        current.add(episode_return)
        best = self._best
        if best is None or best is current or current.score >= best.score:
            self._best = best = current
        self.weights = best.weights
        if current.score[0] < self._bar:
            self._current = self._next(current)


@dataclass(frozen=True, kw_only=True)
class HillClimbingParams(AgentParams):
    """Hill climbing's start, noise schedule and bar."""

    low: float = param(
        0.0,
        "lower bound of the initial weights (the upper bound is 1)",
        valid=LOW,
        search=FloatRange(-1.0, 0.0),
    )
    noise: float = param(
        0.5, "initial relative noise", valid=SPREAD, search=FloatRange(0.05, 2.0, log=True)
    )
    min_noise: float = param(
        1e-3, "smallest relative noise", valid=SPREAD, search=FloatRange(1e-4, 0.05, log=True)
    )
    max_noise: float = param(
        1.0, "largest relative noise", valid=SPREAD, search=FloatRange(0.2, 4.0, log=True)
    )
    avg_window: int = param(
        5, "returns of the best the bar is the mean of", valid=COUNT, search=IntRange(1, 20)
    )
    replay: bool = param(
        True, "replay the best after a failed candidate", search=Choice((True, False))
    )
    adaptive_floor: bool = param(
        True,
        "tie the noise floor to the shortfall from the threshold",
        search=Choice((True, False)),
    )

    def check(self) -> None:
        if not self.min_noise <= self.max_noise:
            raise ParamError(
                "parameters 'min_noise' and 'max_noise' need min_noise <= max_noise, but got "
                f"min_noise={self.min_noise!r}, max_noise={self.max_noise!r}"
            )


@register_agent(
    "hill-climbing",
    kind="learner",
    summary="hill climbing on a linear policy with adaptive noise",
)
class HillClimbing(LinearPolicyLearner):
    """Hill climbing with adaptive noise on a linear policy.

    It starts from weights drawn uniformly from ``[low, 1]^d`` (see :class:`RandomSearch`)
    and plays ``best + noise * |best| * N(0, I) / sqrt(d)`` (relative noise: the policy
    ignores the scale of its weights). A candidate whose return matches the bar, the moving
    average of the best's last ``avg_window`` returns, becomes the best and halves the noise;
    otherwise the noise doubles, as in the notebook, and (with ``replay``) the next episode
    replays the best itself: if it holds up the doubling is undone, if not the noise doubles
    again, and either way its record, so the bar, follows how it really does rather than
    one lucky episode. With ``adaptive_floor`` the noise never falls below ``max_noise`` times the
    bar's shortfall from the solved threshold (wide search while far from solved, down to
    ``min_noise`` once there). The learned policy is the best weights. Params:
    :class:`HillClimbingParams`.
    """

    Params = HillClimbingParams
    params: HillClimbingParams

    def _start(self, shape: tuple[int, ...], threshold: float) -> None:
        self._best = self.rng.uniform(self.params.low, 1.0, size=shape)
        self._scale = self.params.noise
        self._threshold = threshold
        self._accepted: deque[float] = deque(maxlen=self.params.avg_window)
        self._replay = True  # play the best itself next

    def _ask(self) -> np.ndarray:
        if self._replay:
            return self._best
        best = self._best
        step = self.rng.standard_normal(best.shape) / np.sqrt(best.size)
        return best + self._scale * np.linalg.norm(best) * step

    def _floor(self, bar: float) -> float:
        p = self.params
        if not (p.adaptive_floor and np.isfinite(bar)) or self._threshold <= 0:
            return p.min_noise
        gap = min(1.0, max(0.0, 1.0 - bar / self._threshold))
        return max(p.min_noise, p.max_noise * gap)

    def _tell(self, weights: np.ndarray, episode_return: float) -> None:
        bar = float(np.mean(self._accepted)) if self._accepted else -np.inf
        replayed, self._replay = self._replay, False
        if replayed:
            self._accepted.append(episode_return)  # the best's own record
            if episode_return < bar:
                self._scale *= 2  # the best itself is weaker than its record: search wider
            else:
                self._scale /= 2  # the best holds up: undo the failed candidate's doubling
        elif episode_return >= bar:
            self._best = weights
            self._accepted.append(episode_return)
            self._scale /= 2
        else:
            self._scale *= 2
            self._replay = self.params.replay
        bar = float(np.mean(self._accepted))
        self._scale = min(self.params.max_noise, max(self._floor(bar), self._scale))
        self.weights = self._best


@dataclass(frozen=True, kw_only=True)
class CEMParams(AgentParams):
    """The cross-entropy method's population, Gaussian and its noise."""

    population: int = param(
        10, "candidates per generation (one episode each)", valid=COUNT, search=IntRange(4, 50)
    )
    elite_fraction: float = param(
        0.2,
        "share of a generation the Gaussian is refitted to",
        valid=Interval(0, 1, low_open=True),
        search=FloatRange(0.05, 0.5),
    )
    init_mean: float = param(
        0.5,
        "initial mean of every weight (0 knows nothing; 0.5 is random-search's low=0 prior)",
        valid=GAIN,
        search=FloatRange(0.0, 1.0),
    )
    init_std: float = param(
        0.3, "initial std of every weight", valid=SPREAD, search=FloatRange(0.1, 5.0, log=True)
    )
    extra_std: float = param(
        0.2,
        "noise added to the refitted std",
        valid=Interval(0, 1e3),
        search=FloatRange(1e-3, 1.0, log=True),
    )
    extra_decay: float = param(
        0.7,
        "per-generation factor of the extra noise",
        valid=Interval(0, 1, low_open=True),
        search=FloatRange(0.1, 1.0),
    )
    min_std: float = param(
        0.1,
        "floor of the std, relative to the norm of the mean",
        valid=Interval(0, 1e3),
        search=FloatRange(1e-3, 0.5, log=True),
    )
    tied_elites: bool = param(
        True,
        "refit the mean to every candidate whose return ties the worst elite's",
        search=Choice((True, False)),
    )


@register_agent(
    "cem",
    kind="learner",
    summary="cross-entropy method over linear policies",
)
class CEM(LinearPolicyLearner):
    """The cross-entropy method over linear policies.

    Each generation draws ``population`` weight vectors from a diagonal Gaussian, plays one
    episode with each, and refits mean and std to the best ``elite_fraction`` of them (the mean
    to every candidate that ties the worst elite's return, with ``tied_elites``); the std
    gets ``extra_std`` added, shrinking by ``extra_decay`` per generation, against premature
    collapse, and never falls below ``min_std`` times the mean's norm (a generation of lucky
    single episodes must not freeze the search on a fragile policy). The learned policy is the
    current mean. Params: :class:`CEMParams`.

    With ``tied_elites`` the mean is refitted to every candidate whose return ties the worst
    elite's. Once many candidates reach the episode cap (200 on v0), which of them are "the
            best" is otherwise the order they were drawn in, and the mean wanders among
            capped policies instead of moving to their centre (seed 106 of v0 never solved).
    """

    Params = CEMParams
    params: CEMParams

    def _start(self, shape: tuple[int, ...], threshold: float) -> None:
        self._mean: np.ndarray = np.full(shape, self.params.init_mean)
        self._std: np.ndarray = np.full(shape, self.params.init_std)
        self._extra = self.params.extra_std
        self._generation: list[tuple[float, np.ndarray]] = []
        self._queue: list[np.ndarray] = []
        self.weights = self._mean

    def _batch(self) -> int:
        return self.params.population - len(self._generation)  # the rest of the generation

    def _unask(self, unplayed: list[np.ndarray]) -> None:
        self._queue[:0] = unplayed

    def _ask(self) -> np.ndarray:
        if not self._queue:
            draws = self.rng.standard_normal((self.params.population, *self._mean.shape))
            self._queue = list(self._mean + self._std * draws)
        return self._queue.pop(0)

    def _tell(self, weights: np.ndarray, episode_return: float) -> None:
        p = self.params
        self._generation.append((episode_return, weights))
        if len(self._generation) < p.population:
            return
        n_elite = max(1, round(p.elite_fraction * p.population))
        order = sorted(range(len(self._generation)), key=lambda i: -self._generation[i][0])
        elite = np.array([self._generation[i][1] for i in order[:n_elite]])
        cut = self._generation[order[n_elite - 1]][0]
        tied = np.array([w for r, w in self._generation if r >= cut]) if p.tied_elites else elite
        self._mean = tied.mean(axis=0)
        floor = p.min_std * np.linalg.norm(self._mean) / np.sqrt(self._mean.size)
        self._std = np.maximum(elite.std(axis=0) + self._extra, floor)
        self._extra *= p.extra_decay
        self._generation = []
        self.weights = self._mean
