"""System identification + LQR: learn a linear model from transitions, control it optimally.

``sysid-lqr`` reads nothing of the env but observations, actions, rewards and terminations (and
the observation/action spaces): never its physics constants. It fits the affine model
``s' = A s + B u + c`` to every transition it has seen, with the action as a signed input
``u = +1`` (action 1) or ``-1`` (action 0), so the force's size is part of ``B``. The fit is
ridge-regularised least squares on the change ``s' - s``, so the ridge pulls towards "the state
does not change": ``A = I``, ``B = 0``, ``c = 0``. It acts with the LQR gain of that model
(the Riccati equation :func:`~cartpole_rl.agents.control._lqr_gain` solves for ``lqr``):
push right when ``gain . s + u_ff > 0``, where ``u_ff`` is the input that best cancels the
model's drift ``c`` at the target ``s = 0`` (zero on CartPole's true dynamics) — a
:class:`~cartpole_rl.agents.base.LinearPolicy` with threshold ``-u_ff``.

Exploration is random actions from ``self.rng``, and only until the fit is well-conditioned:
at least ``d + 2`` transitions (state, input and offset columns) and a column-normalised
regressor whose condition number is at most ``max_condition``. That is checked after every
step, so exploring can end within the first episode. The model is refitted with all the data
after every episode; if the Riccati equation has no solution for a model, the agent keeps
exploring (no gain yet) or keeps its previous gain.

On CartPole (v0, v1, the ``cartpole_rl/CartPole-*`` variants, a physics-only perturbation) with
numba installed, every episode that starts with a model (all but the exploring ones) is one
call of a compiled loop (:func:`~cartpole_rl.training.compiled.kernel_rollouts`): the same
transitions, fits and gains as the per-step loop, bit for bit.

Example:
    >>> from cartpole_rl import evaluate
    >>> from cartpole_rl.training import train
    >>> agent = SysIdLQR()
    >>> result = train(agent, "CartPole-v1", seed=0)
    >>> result.episodes_to_solve, agent.exploration_steps <= 50
    (0, True)
    >>> evaluate(agent, "CartPole-v1").mean_return
    500.0
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from cartpole_rl.agents.base import AgentState, Learner, LinearPolicy
from cartpole_rl.agents.control import LQRWeights, _lqr_gain
from cartpole_rl.agents.params import Interval, param
from cartpole_rl.agents.registry import register_agent
from cartpole_rl.agents.search import policy_dims
from cartpole_rl.errors import UsageError
from cartpole_rl.spaces import FloatRange
from cartpole_rl.training.log import TrainingLog
from cartpole_rl.tuning.threads import one_blas_thread

if TYPE_CHECKING:
    from cartpole_rl.training.compiled import KernelRollouts


@dataclass(frozen=True)
class LinearModel:
    """An identified discrete-time model ``s' = A s + B u + c`` (``u`` the signed action).

    Example:
        >>> model = LinearModel(np.eye(2), np.array([[0.0], [1.0]]), np.zeros(2))
        >>> model.predict(np.array([[1.0, 2.0]]), np.array([-1.0]))
        array([[1., 1.]])
    """

    a: np.ndarray
    b: np.ndarray
    c: np.ndarray

    def predict(self, states: np.ndarray, inputs: np.ndarray) -> np.ndarray:
        """The next states of ``(n, d)`` states under ``(n,)`` signed inputs."""
        return states @ self.a.T + np.outer(inputs, self.b[:, 0]) + self.c


def normalised_condition(gram: np.ndarray) -> float:
    """Condition number of a regressor matrix ``Z`` with its columns scaled to unit norm, from
    its Gram matrix ``Z'Z`` (``inf`` while a column is all zeros).

    Example:
        >>> normalised_condition(np.array([[4.0, 0.0], [0.0, 100.0]]))
        1.0
        >>> normalised_condition(np.array([[1.0, 0.0], [0.0, 0.0]]))
        inf
    """
    scale = np.sqrt(np.diag(gram))
    if not (scale > 0).all():
        return float("inf")
    eig = np.linalg.eigvalsh(gram / np.outer(scale, scale))
    return float(np.sqrt(eig[-1] / eig[0])) if eig[0] > 0 else float("inf")


class _Regression:
    """Running sums of ridge least squares of ``s' - s`` on ``z = [s, u, 1]``."""

    def __init__(self, dim: int) -> None:
        self.dim = dim
        self.gram = np.zeros((dim + 2, dim + 2))  # sum z z'
        self.cross = np.zeros((dim + 2, dim))  # sum z (s' - s)'
        self.n = 0

    def add(self, z: np.ndarray, delta: np.ndarray) -> None:
        """Add the ``(m, d + 2)`` regressors and ``(m, d)`` state changes of ``m`` steps."""
        self.gram += z.T @ z
        self.cross += z.T @ delta
        self.n += len(z)

    def condition(self) -> float:
        """:func:`normalised_condition` of the regressors so far."""
        return normalised_condition(self.gram)

    def fit(self, ridge: float) -> LinearModel:
        """The ridge solution, the ridge relative to each column's scale (unit-free)."""
        d = self.dim
        regulariser = ridge * np.diag(np.diag(self.gram)) + 1e-12 * np.eye(d + 2)
        theta = np.linalg.solve(self.gram + regulariser, self.cross)  # (d + 2, d)
        return LinearModel(np.eye(d) + theta[:d].T, theta[d : d + 1].T, theta[d + 1].copy())


@dataclass(frozen=True, kw_only=True)
class SysIdLQRParams(LQRWeights):
    """The LQR weights (as ``lqr``'s, ``r`` on the signed input) and the identification."""

    ridge: float = param(
        1e-6,
        "ridge regulariser, relative to each regressor column's sum of squares",
        valid=Interval(0, 1e6),
        search=FloatRange(1e-9, 1e-1, log=True),
    )
    max_condition: float = param(
        1000.0,
        "explore until the column-normalised regressor's condition number is at most this",
        valid=Interval(1, 1e12),
        search=FloatRange(10.0, 1e5, log=True),
    )


@register_agent(
    "sysid-lqr",
    kind="learner",
    summary="identifies a linear model from its transitions (least squares), then LQR on it",
)
class SysIdLQR(Learner):
    """Least-squares system identification, then LQR on the identified model
    (:class:`SysIdLQRParams`).

    Attributes:
        model: the identified :class:`LinearModel` (``None`` before any fit).
        gain, threshold: the policy: action 1 where ``gain . obs > threshold``.
        exploration_steps: random-action steps the last ``learn`` took.
        model_errors: per training episode, the one-step prediction RMSE on its transitions
            of the model it ended with (before the refit; ``None`` without a model).
    """

    default_budget = 200

    Params = SysIdLQRParams
    params: SysIdLQRParams

    def _setup(self) -> None:
        p = self.params
        self.q_weights = np.array([p.q_x, p.q_x_dot, p.q_angle, p.q_angle_dot], dtype=float)
        self.model: LinearModel | None = None
        self.gain = np.zeros(4)
        self.threshold = 0.0
        self.exploration_steps = 0
        self.model_errors: list[float | None] = []

    def set_env(self, env: Any) -> None:
        dim, n_actions = policy_dims(env, self.name or type(self).__name__)
        if n_actions != 2 or dim != len(self.q_weights):
            raise UsageError(
                f"sysid-lqr controls {len(self.q_weights)}-dimensional observations with 2 "
                f"actions (CartPole's), but the env has {dim}-dimensional observations and "
                f"{n_actions} actions."
            )
        super().set_env(env)

    # -- acting -----------------------------------------------------------------------
    def linear_policy(self) -> LinearPolicy:
        return LinearPolicy(self.gain, self.threshold)

    def _predict_batch(
        self, obs: np.ndarray, state: AgentState, episode_start: Any, deterministic: bool
    ) -> tuple[np.ndarray, AgentState]:
        return self.linear_policy().actions(obs), state

    # -- learning ---------------------------------------------------------------------
    def _design(self, model: LinearModel) -> bool:
        """Adopt the LQR policy of ``model``; ``False`` (nothing changed) if it has none."""
        try:
            k, _ = _lqr_gain(model.a, model.b, np.diag(self.q_weights), self.params.r)
        except UsageError:
            return False
        b = model.b[:, 0]
        feedforward = -float(b @ model.c) / float(b @ b) if b @ b > 0 else 0.0
        self.model, self.gain = model, -k
        self.threshold = -feedforward if np.isfinite(feedforward) else 0.0
        return True

    def _well_conditioned(self, data: _Regression) -> bool:
        return data.n >= data.dim + 2 and data.condition() <= self.params.max_condition

    def _learn(self, env: Any, budget: int, log: TrainingLog, seed: int | None) -> dict[str, Any]:
        """Explore, identify, control, refit after each episode, for ``budget`` episodes.

        The result's ``extras`` hold ``exploration_steps`` and the per-episode
        ``model_error``; its ``param_history`` the gain each episode ended with.
        """
        from cartpole_rl.training.compiled import kernel_rollouts

        dim = len(self.q_weights)
        data = _Regression(dim)
        self.model, self.gain, self.threshold = None, np.zeros(dim), 0.0
        self.exploration_steps, self.model_errors = 0, []
        compiled = kernel_rollouts(env, self.rng, budget)
        history: list[np.ndarray] = []
        with one_blas_thread():  # the 4x4 Riccati solve each episode: ~6x faster on one
            self._identify(env, budget, log, seed, data, compiled, history)
        return {
            "param_history": np.array(history),
            "extras": {
                "exploration_steps": self.exploration_steps,
                "model_error": self.model_errors,
                "kernel": "python" if compiled is None else compiled.kernel,
            },
        }

    def _identify(
        self,
        env: Any,
        budget: int,
        log: TrainingLog,
        seed: int | None,
        data: _Regression,
        compiled: KernelRollouts | None,
        history: list[np.ndarray],
    ) -> None:
        """The episodes of :meth:`_learn`, appending each episode's gain to ``history``."""
        for episode in range(budget):
            episode_seed = seed if episode == 0 else None
            if compiled is None or self.model is None:
                z, delta, ret = self._episode(env, data, episode_seed)
            else:
                z, delta, ret = self._controlled_episode(compiled, data, episode_seed)
            self.model_errors.append(self._error(z, delta))
            if self.model is not None:
                self._design(data.fit(self.params.ridge))
            history.append(self.gain.copy())
            if not log.record(ret, len(z)):
                break

    def _controlled_episode(
        self, compiled: KernelRollouts, data: _Regression, seed: int | None
    ) -> tuple[np.ndarray, np.ndarray, float]:
        """:meth:`_episode` once there is a model (no exploring): played in compiled code."""
        states, inputs, total = compiled.linear(self.gain, self.threshold, seed)
        z = np.column_stack([states[:-1], inputs, np.ones(len(inputs))])
        delta = states[1:] - states[:-1]
        data.add(z, delta)
        return z, delta, total

    def _episode(
        self, env: Any, data: _Regression, seed: int | None
    ) -> tuple[np.ndarray, np.ndarray, float]:
        """Play one episode, exploring until the fit is well-conditioned (each exploring step
        goes into ``data`` at once, the rest of the episode at its end); return the episode's
        regressors ``[s, u, 1]``, state changes ``s' - s`` and return."""
        obs, _ = env.reset(seed=seed)
        states, inputs = [np.asarray(obs, dtype=np.float64)], []
        explored, total, done = 0, 0.0, False
        while not done:
            if self.model is None:
                action = int(self.rng.integers(2))
                explored += 1
            else:  # LinearPolicy.actions on one observation, in Python floats (same sums)
                gain, s = self.gain, states[-1]
                force = s[0] * gain[0]
                for i in range(1, len(gain)):
                    force = force + s[i] * gain[i]
                action = int(force > self.threshold)
            obs, reward, terminated, truncated, _ = env.step(action)
            states.append(np.asarray(obs, dtype=np.float64))
            inputs.append(2.0 * action - 1.0)
            total += float(reward)
            done = terminated or truncated
            if explored == len(inputs):  # every step so far explored: fit as we go
                z = np.concatenate([states[-2], [inputs[-1], 1.0]])
                data.add(z[None], (states[-1] - states[-2])[None])
                if self._well_conditioned(data):
                    self._design(data.fit(self.params.ridge))
        self.exploration_steps += explored
        s_all = np.array(states)
        z = np.column_stack([s_all[:-1], inputs, np.ones(len(inputs))])
        delta = s_all[1:] - s_all[:-1]
        data.add(z[explored:], delta[explored:])
        return z, delta, total

    def _error(self, z: np.ndarray, delta: np.ndarray) -> float | None:
        """One-step prediction RMSE of the current model on an episode's transitions."""
        if self.model is None:
            return None
        dim = len(self.q_weights)
        states = z[:, :dim]
        predicted = self.model.predict(states, z[:, dim])
        return float(np.sqrt(np.mean((predicted - (states + delta)) ** 2)))

    # -- persistence ------------------------------------------------------------------
    def _learned_arrays(self) -> dict[str, np.ndarray]:
        arrays = {"gain": self.gain, "threshold": np.array(self.threshold)}
        if self.model is not None:
            arrays.update(a=self.model.a, b=self.model.b, c=self.model.c)
        return arrays

    def _restore_arrays(self, arrays: dict[str, np.ndarray]) -> None:
        gain = np.asarray(arrays["gain"], dtype=np.float64)
        if gain.shape != self.q_weights.shape:
            raise ValueError(f"a gain of shape {gain.shape} does not fit {self.q_weights.shape}")
        self.gain, self.threshold = gain, float(arrays["threshold"])
        if "a" in arrays:
            a, b, c = (np.asarray(arrays[k], dtype=np.float64) for k in "abc")
            d = len(gain)
            if a.shape != (d, d) or b.shape != (d, 1) or c.shape != (d,):
                raise ValueError(f"a model of shapes {a.shape}, {b.shape}, {c.shape} for d={d}")
            self.model = LinearModel(a, b, c)
