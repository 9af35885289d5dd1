"""CartPole physics variants and a swing-up task, registered under the ``cartpole_rl`` namespace.

``cartpole_rl/CartPole-v0`` and ``-v1`` are Gymnasium's CartPole (200/500 steps, thresholds
195/475) with its constants as keyword arguments: ``length`` (half the pole, 0.5),
``masspole`` (0.1), ``masscart`` (1.0), ``force_mag`` (10.0), ``gravity`` (9.8), ``tau``
(0.02 s), ``theta_threshold_degrees`` (12) and ``x_threshold`` (2.4). :class:`CartPoleVariantEnv`
only sets constants and keeps Gymnasium's ``step``, so :func:`cartpole_rl.evaluate` still steps
it as one exact batch and the controllers read its physics with
:meth:`~cartpole_rl.envs.physics.CartPolePhysics.from_env`.

``cartpole_rl/CartPoleSwingUp-v0`` starts hanging down (theta near pi), ends only when the cart
leaves the track or after 500 steps, and pays ``(1 + cos(theta)) / 2`` per step (1 upright, 0
hanging). It counts as solved at a mean return of :data:`SWING_UP_THRESHOLD` (400: the pole
near upright for roughly three quarters of the episode). Each step's ``info["upright"]`` says
whether ``cos(theta) > 0.95``; an episode's *time to upright* (:func:`upright_steps`) is the
first step of the first run of :data:`UPRIGHT_HOLD` (50) such steps.

Example:
    >>> import gymnasium as gym
    >>> import cartpole_rl
    >>> env = gym.make("cartpole_rl/CartPole-v1", length=1.0, masspole=0.3)
    >>> env.unwrapped.length, env.unwrapped.polemass_length, env.spec.max_episode_steps
    (1.0, 0.3, 500)
    >>> cartpole_rl.evaluate(cartpole_rl.make_agent("lqr"), env).mean_return
    500.0
    >>> swing = gym.make("cartpole_rl/CartPoleSwingUp-v0")
    >>> round(float(swing.reset(seed=0)[0][2]), 2), swing.spec.reward_threshold
    (3.1, 400.0)
"""

from __future__ import annotations

import math
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from gymnasium.envs.classic_control import utils
from gymnasium.envs.classic_control.cartpole import CartPoleEnv

from cartpole_rl.envs.physics import CartPolePhysics, RowPhysics
from cartpole_rl.errors import UsageError
from cartpole_rl.untrusted import shown

NAMESPACE = "cartpole_rl"
VARIANT_ENTRY_POINT = "cartpole_rl.envs.variants:CartPoleVariantEnv"
SWING_UP_ENTRY_POINT = "cartpole_rl.envs.variants:CartPoleSwingUpEnv"
#: the swing-up env's solved threshold (mean return over 100 episodes, of at most 500)
SWING_UP_THRESHOLD = 400.0
#: ``cos(theta)`` above which the pole counts as upright
UPRIGHT_COS = 0.95
#: the steps the pole must stay upright for the time to upright to count
UPRIGHT_HOLD = 50


class CartPoleVariantEnv(CartPoleEnv):
    """Gymnasium's CartPole with its physical constants as constructor arguments.

    Args:
        sutton_barto_reward: Gymnasium's alternative reward (0 per step, -1 on failure).
        render_mode: ``None``, ``"human"`` or ``"rgb_array"``.
        length: half the pole's length (m).
        masspole: pole mass (kg).
        masscart: cart mass (kg).
        force_mag: push force (N).
        gravity: gravitational acceleration (m/s^2).
        tau: seconds per step.
        theta_threshold_degrees: pole angle at which the episode ends.
        x_threshold: cart position at which the episode ends.
        kinematics_integrator: ``"euler"`` or ``"semi-implicit euler"``.
    """

    def __init__(
        self,
        sutton_barto_reward: bool = False,
        render_mode: str | None = None,
        *,
        length: float = 0.5,
        masspole: float = 0.1,
        masscart: float = 1.0,
        force_mag: float = 10.0,
        gravity: float = 9.8,
        tau: float = 0.02,
        theta_threshold_degrees: float = 12.0,
        x_threshold: float = 2.4,
        kinematics_integrator: str = "euler",
    ) -> None:
        super().__init__(sutton_barto_reward=sutton_barto_reward, render_mode=render_mode)
        values = {
            "length": length,
            "masspole": masspole,
            "masscart": masscart,
            "force_mag": force_mag,
            "gravity": gravity,
            "tau": tau,
            "theta_threshold_degrees": theta_threshold_degrees,
            "x_threshold": x_threshold,
        }
        for name, value in values.items():
            if isinstance(value, bool) or not isinstance(value, int | float | np.floating):
                raise UsageError(f"{name} must be a number, but got {name}={shown(value)}.")
            if not (math.isfinite(value) and value > 0):
                raise UsageError(f"CartPole needs {name} > 0, but got {name}={shown(value)}.")
        # the same expression as Gymnasium, so the defaults are bit-identical
        theta_radians = float(theta_threshold_degrees) * 2 * math.pi / 360
        physics = CartPolePhysics(
            gravity=float(gravity),
            masscart=float(masscart),
            masspole=float(masspole),
            length=float(length),
            force_mag=float(force_mag),
            tau=float(tau),
            theta_threshold_radians=theta_radians,
            x_threshold=float(x_threshold),
            kinematics_integrator=kinematics_integrator,
            sutton_barto_reward=sutton_barto_reward,
        )
        self._apply(physics)

    def _apply(self, physics: CartPolePhysics) -> None:
        self.gravity = physics.gravity
        self.masscart = physics.masscart
        self.masspole = physics.masspole
        self.total_mass = self.masspole + self.masscart
        self.length = physics.length
        self.polemass_length = self.masspole * self.length
        self.force_mag = physics.force_mag
        self.tau = physics.tau
        self.kinematics_integrator = physics.kinematics_integrator
        self.theta_threshold_radians = physics.theta_threshold_radians
        self.x_threshold = physics.x_threshold
        high = np.array(
            [self.x_threshold * 2, np.inf, self.theta_threshold_radians * 2, np.inf],
            dtype=np.float32,
        )
        self.observation_space = spaces.Box(-high, high, dtype=np.float32)

    @property
    def physics(self) -> CartPolePhysics:
        """The constants this env steps with."""
        return CartPolePhysics.from_env(self)


class CartPoleSwingUpEnv(CartPoleVariantEnv):
    """CartPole starting hanging down: swing the pole up and keep it there.

    Takes :class:`CartPoleVariantEnv`'s physics arguments except ``theta_threshold_degrees``
    (the pole may turn freely). The observed angle is wrapped into ``[-pi, pi]`` (0 upright);
    an episode ends when ``|x| > x_threshold``; the reward is ``(1 + cos(theta)) / 2``; the
    physics are those set at reset, but ``force_mag``, read at every step as CartPole does;
    ``info["upright"]`` is ``cos(theta) > UPRIGHT_COS``. The batched evaluator steps it with
    the same functions (:func:`swing_up_observations`, :func:`swing_up_rewards`).
    """

    def __init__(
        self, sutton_barto_reward: bool = False, render_mode: str | None = None, **physics: Any
    ) -> None:
        if "theta_threshold_degrees" in physics:
            raise UsageError(
                "CartPoleSwingUp has no theta_threshold_degrees: the pole turns freely."
            )
        super().__init__(sutton_barto_reward, render_mode, theta_threshold_degrees=180.0, **physics)
        high = np.array([self.x_threshold * 2, np.inf, np.pi, np.inf], dtype=np.float32)
        self.observation_space = spaces.Box(-high, high, dtype=np.float32)
        self._model = CartPolePhysics.from_env(self)

    def _observe(self) -> np.ndarray:
        return swing_up_observations(np.asarray(self.state, dtype=np.float64)[None, :])[0]

    def reset(
        self, *, seed: int | None = None, options: dict | None = None
    ) -> tuple[np.ndarray, dict]:
        gym.Env.reset(self, seed=seed)
        self._model = CartPolePhysics.from_env(self)  # as set now (RandomizePhysics sets them)
        low, high = utils.maybe_parse_reset_bounds(options, -0.05, 0.05)
        self.state = self.np_random.uniform(low=low, high=high, size=(4,))
        self.state[2] += math.pi
        self.steps_beyond_terminated = None
        if self.render_mode == "human":
            self.render()
        return self._observe(), {}

    def step(self, action: Any) -> tuple[np.ndarray, float, bool, bool, dict]:
        if not self.action_space.contains(action):
            raise UsageError(f"CartPoleSwingUp actions are 0 or 1, but got {shown(action)}.")
        if self.state is None:
            raise UsageError("call reset() before step().")
        rows = None  # the push is read at every step, as CartPoleEnv.step reads it
        if self.force_mag != self._model.force_mag:  # (ActionNoise sets it for one step)
            rows = RowPhysics.of(self._model, [{"force_mag": self.force_mag}])
        state = np.asarray(self.state)[None, :]
        new_state = self._model.step(state, np.array([action]), rows)[0]
        self.state = new_state[0]
        x = float(self.state[0])
        terminated = bool(x < -self.x_threshold or x > self.x_threshold)
        costheta = np.cos(new_state[:, 2])
        reward = float(swing_up_rewards(costheta)[0])
        if self.render_mode == "human":
            self.render()
        return (
            self._observe(),
            reward,
            terminated,
            False,
            {"upright": bool(costheta[0] > UPRIGHT_COS)},
        )


def swing_up_observations(states: np.ndarray) -> np.ndarray:
    """The swing-up env's float32 observations of ``(n, 4)`` float64 states (angle wrapped)."""
    obs = states.copy()
    obs[:, 2] = (states[:, 2] + np.pi) % (2 * np.pi) - np.pi
    return obs.astype(np.float32)


def swing_up_rewards(costheta: np.ndarray) -> np.ndarray:
    """The swing-up env's rewards, ``(1 + cos(theta)) / 2``, from the new states' cosines."""
    return (1.0 + costheta) / 2.0


def upright_steps(upright: np.ndarray, lengths: np.ndarray | None = None) -> np.ndarray:
    """Each episode's time to upright: the 1-based first step of a run of :data:`UPRIGHT_HOLD`
    upright steps, or ``inf`` if there is none (a hold cut short by the episode's end does
    not count).

    Args:
        upright: ``(n, T)`` bools, ``info["upright"]`` of each episode's steps (padded with
            False past an episode's end).
        lengths: the episodes' lengths, if padded entries might be True.

    Example:
        >>> up = np.zeros((2, 120), dtype=bool)
        >>> up[0, 9:70] = True  # steps 10-70
        >>> up[1, 90:] = True  # steps 91-120, then the episode ends
        >>> upright_steps(up).tolist()
        [10.0, inf]
    """
    up = np.asarray(upright, dtype=bool)
    if lengths is not None:
        up = up & (np.arange(up.shape[1]) < np.asarray(lengths)[:, None])
    n, steps = up.shape
    out = np.full(n, np.inf)
    if steps < UPRIGHT_HOLD:
        return out
    counts = np.concatenate([np.zeros((n, 1), dtype=np.int64), np.cumsum(up, axis=1)], axis=1)
    held = (counts[:, UPRIGHT_HOLD:] - counts[:, :-UPRIGHT_HOLD]) == UPRIGHT_HOLD
    found = held.any(axis=1)
    out[found] = held[found].argmax(axis=1) + 1
    return out


def register_envs() -> None:
    """Register the ``cartpole_rl/...`` ids (idempotent); ``import cartpole_rl`` calls it."""
    ids = {
        f"{NAMESPACE}/CartPole-v0": (VARIANT_ENTRY_POINT, 200, 195.0),
        f"{NAMESPACE}/CartPole-v1": (VARIANT_ENTRY_POINT, 500, 475.0),
        f"{NAMESPACE}/CartPoleSwingUp-v0": (SWING_UP_ENTRY_POINT, 500, SWING_UP_THRESHOLD),
    }
    for env_id, (entry_point, steps, threshold) in ids.items():
        if env_id not in gym.registry:
            gym.register(
                id=env_id,
                entry_point=entry_point,
                max_episode_steps=steps,
                reward_threshold=threshold,
            )
