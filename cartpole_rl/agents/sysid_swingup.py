"""System identification + swing-up: CartPole's physics from one episode, then energy-swingup.

``sysid-swingup`` reads nothing of the env but observations, actions, rewards and terminations
and its spaces: never its physics constants. Its first training episode starts with random
actions (from ``self.rng``); once it has ``explore_steps`` of them, it fits the CartPole
equations to them by least squares (:func:`~cartpole_rl.agents.identify.identify_cartpole`:
the step ``tau``, the integrator, ``force_mag / total_mass``, ``masspole * length /
total_mass``, ``length`` and ``gravity``), and if that fit is well-conditioned (the
column-normalised regressors' condition number at most ``max_condition``) and physical, it
builds ``energy-swingup`` on the identified physics and plays the rest of the episode, and
every later one, with it. Otherwise it explores on, refitting after each step, into the next
episode if this one ends. The model is fixed from then on: what it identified is what the
controller uses.

Two things the dynamics cannot tell are given rather than read: the masses' scale (only their
ratios to the force move anything) is fixed by the ``force_mag`` param, the push the agent is
told its actuator gives (it sets the units of the LQR catch's force weight); and the track's
half-length is half the observation space's bound on the cart position (Gymnasium's CartPole
and the swing-up env put ``2 * x_threshold`` there). Before it has a model, ``predict`` pushes
left (action 0), as an untrained ``sysid-lqr`` does.

The training episodes are played by the per-step Python loop (no compiled kernel: the policy
is neither linear nor tabular).

Example:
    >>> from cartpole_rl import evaluate, make_agent
    >>> from cartpole_rl.training import train
    >>> env = "cartpole_rl/CartPoleSwingUp-v0"
    >>> agent = SysIdSwingUp()
    >>> result = train(agent, env, 1, seed=0)
    >>> agent.exploration_steps, round(agent.model.length, 5), round(agent.model.gravity, 4)
    (50, 0.5, 9.8)
    >>> ours = evaluate(agent, env, n_episodes=5)
    >>> true = evaluate(make_agent("energy-swingup"), env, n_episodes=5)
    >>> bool(abs(ours.mean_return - true.mean_return) < 0.02 * true.mean_return)
    True
"""

from __future__ import annotations

from dataclasses import dataclass, fields
from typing import Any

import numpy as np

from cartpole_rl.agents.base import AgentState, Learner
from cartpole_rl.agents.identify import IdentifiedCartPole, identify_cartpole
from cartpole_rl.agents.params import Interval, param, with_default
from cartpole_rl.agents.registry import register_agent
from cartpole_rl.agents.search import policy_dims
from cartpole_rl.agents.swingup import POSITIVE_SCALE, EnergySwingUp, EnergySwingUpParams
from cartpole_rl.agents.sysid import SysIdLQRParams
from cartpole_rl.envs.physics import CartPolePhysics
from cartpole_rl.errors import UsageError
from cartpole_rl.spaces import IntRange
from cartpole_rl.training.log import TrainingLog

__all__ = ["SysIdSwingUp", "SysIdSwingUpParams"]


@dataclass(frozen=True, kw_only=True)
class SysIdSwingUpParams(EnergySwingUpParams):
    """``energy-swingup``'s params (its controller's), and the identification's."""

    explore_steps: int = param(
        50,
        "random-action steps before the first fit (it explores on while the fit is poor)",
        valid=Interval(4, 100_000),
        search=IntRange(8, 500, log=True),
    )
    max_condition: float = with_default(SysIdLQRParams, "max_condition", 1000.0)
    force_mag: float = param(
        10.0,
        "the push (N) the actuator is known to give: it fixes the scale of the masses",
        valid=POSITIVE_SCALE,
    )


@register_agent(
    "sysid-swingup",
    kind="learner",
    summary="identifies CartPole's physics from its first episode (least squares), "
    "then energy-swingup on them",
)
class SysIdSwingUp(Learner):
    """Least-squares identification of CartPole's physics, then ``energy-swingup`` built on
    them (:class:`SysIdSwingUpParams`).

    Attributes:
        model: the :class:`~cartpole_rl.agents.identify.IdentifiedCartPole` (``None`` before).
        controller: the ``energy-swingup`` designed on :meth:`identified_physics`.
        track: the track's half-length it learned with (from the observation space;
            ``None`` before).
        exploration_steps: random-action steps the last ``learn`` took.
        model_errors: per training episode, the one-step prediction RMSE of the model on its
            transitions (the angle's error wrapped; ``None`` without a model yet).
    """

    default_budget = 200  # enough to pass the solved rule's 100 episodes with room to spare

    Params = SysIdSwingUpParams
    params: SysIdSwingUpParams

    def _setup(self) -> None:
        self.model: IdentifiedCartPole | None = None
        self.controller: EnergySwingUp | None = None
        self.track: float | None = None
        self.exploration_steps = 0
        self.model_errors: list[float | None] = []

    def set_env(self, env: Any) -> None:
        dim, n_actions = policy_dims(env, self.name or type(self).__name__)
        if n_actions != 2 or dim != 4:
            raise UsageError(
                f"sysid-swingup controls CartPole's 4-dimensional observations with 2 actions, "
                f"but the env has {dim}-dimensional observations and {n_actions} actions."
            )
        super().set_env(env)

    # -- acting -----------------------------------------------------------------------
    def initial_state(self, n_envs: int) -> np.ndarray:
        return np.zeros((n_envs, 1))  # the controller's caught flag (EnergySwingUp's state)

    def _predict_batch(
        self, obs: np.ndarray, state: AgentState, episode_start: Any, deterministic: bool
    ) -> tuple[np.ndarray, AgentState]:
        if self.controller is None:
            return np.zeros(len(obs), dtype=np.int64), state
        return self.controller._predict_batch(obs, state, episode_start, deterministic)

    def identified_physics(self) -> CartPolePhysics | None:
        """The physics the controller is designed on (``None`` before a model)."""
        if self.model is None or self.track is None:
            return None
        return self.model.physics(force_mag=self.params.force_mag, x_threshold=self.track)

    def _adopt(self, model: IdentifiedCartPole) -> None:
        """Take ``model`` and build the controller on it."""
        self.model = model
        physics = self.identified_physics()
        assert physics is not None
        names = {f.name for f in fields(EnergySwingUpParams)}
        controls = {k: v for k, v in self.params.to_dict().items() if k in names}
        controller = EnergySwingUp(EnergySwingUpParams(**controls))
        controller.design_on(physics)
        self.controller = controller

    # -- learning ---------------------------------------------------------------------
    def _learn(self, env: Any, budget: int, log: TrainingLog, seed: int | None) -> dict[str, Any]:
        """Explore, identify, swing up, for ``budget`` episodes.

        The result's ``extras`` hold ``exploration_steps``, the per-episode ``model_error``,
        the ``identified`` constants (``None`` if it never got a model) and ``kernel``.
        """
        self.track = _track_half_length(env)
        self.model, self.controller = None, None
        self.exploration_steps, self.model_errors = 0, []
        explored: list[np.ndarray] = []  # rows [obs before, obs after, signed input]
        for episode in range(budget):
            rows, total = self._episode(env, seed if episode == 0 else None, explored)
            self.model_errors.append(self._error(rows))
            if not log.record(total, len(rows)):
                break
        model = self.model
        identified = None if model is None else {
            f.name: getattr(model, f.name) for f in fields(model)
        }  # fmt: skip
        return {
            "extras": {
                "exploration_steps": self.exploration_steps,
                "model_error": self.model_errors,
                "identified": identified,
                "kernel": "python",
            }
        }

    def _episode(
        self, env: Any, seed: int | None, explored: list[np.ndarray]
    ) -> tuple[np.ndarray, float]:
        """Play one episode (exploring while there is no model, appending each exploring step
        to ``explored`` and fitting once there are enough); its ``(n, 9)`` rows
        ``[obs, next obs, u]`` and its return."""
        obs, _ = env.reset(seed=seed)
        obs = np.asarray(obs, dtype=np.float64)
        rows, total, done, state = [], 0.0, False, None
        while not done:
            exploring = self.controller is None
            if exploring:
                action = int(self.rng.integers(2))
            else:
                chosen, state = self.predict(obs, state)  # a fresh caught flag at first
                action = int(chosen)
            new, reward, terminated, truncated, _ = env.step(action)
            new = np.asarray(new, dtype=np.float64)
            rows.append(np.concatenate([obs, new, [2.0 * action - 1.0]]))
            total += float(reward)
            done = terminated or truncated
            if exploring:
                explored.append(rows[-1])
                self.exploration_steps += 1
                if self.exploration_steps >= self.params.explore_steps:
                    self._fit(np.array(explored))
            obs = new
        return np.array(rows).reshape(-1, 9), total

    def _fit(self, rows: np.ndarray) -> None:
        """Identify from the exploring ``rows``; adopt the model if it is well-conditioned."""
        model = identify_cartpole(rows[:, :4], rows[:, 4:8], rows[:, 8])
        if model is not None and model.condition <= self.params.max_condition:
            self._adopt(model)

    def _error(self, rows: np.ndarray) -> float | None:
        """One-step prediction RMSE of the identified physics on an episode's ``rows``."""
        physics = self.identified_physics()
        if physics is None or not len(rows):
            return None
        actions = (rows[:, 8] > 0).astype(np.int64)
        predicted, _ = physics.step(rows[:, :4], actions)
        error = predicted - rows[:, 4:8]
        error[:, 2] = (error[:, 2] + np.pi) % (2 * np.pi) - np.pi
        return float(np.sqrt(np.mean(np.square(error))))

    # -- persistence ------------------------------------------------------------------
    def _learned_arrays(self) -> dict[str, np.ndarray]:
        if self.model is None or self.track is None:
            return {}
        return {"model": self.model.to_array(), "track": np.array(self.track)}

    def _restore_arrays(self, arrays: dict[str, np.ndarray]) -> None:
        if "model" not in arrays:
            return
        track = np.asarray(arrays["track"], dtype=np.float64)
        if track.shape != () or not (np.isfinite(track) and track > 0):
            raise ValueError(f"a track half-length of {track.tolist()}")
        self.track = float(track)
        self._adopt(IdentifiedCartPole.from_array(arrays["model"]))


def _track_half_length(env: Any) -> float:
    """Half the observation space's bound on the cart position (``x_threshold`` on
    Gymnasium's CartPole and the swing-up env)."""
    high = getattr(getattr(env, "observation_space", None), "high", None)
    bound = float(high[0]) if high is not None and len(high) else float("inf")
    if not (np.isfinite(bound) and bound > 0):
        raise UsageError(
            "sysid-swingup takes the track's half-length from the observation space (half "
            f"its bound on the cart position, as on CartPole), but that bound is {bound}."
        )
    return bound / 2.0
