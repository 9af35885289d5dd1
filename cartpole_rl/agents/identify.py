"""CartPole's physics from its transitions: least squares on the equations' regressors.

Gymnasium's CartPole (and the swing-up env, which steps the same equations) moves the state
``(x, v, theta, w)`` under the signed action ``u = +1`` (action 1) or ``-1`` (action 0) by

    temp = (F u + m l w^2 sin) / M
    theta_acc = (g sin - cos temp) / (l (4/3 - m cos^2 / M))
    x_acc = temp - m l theta_acc cos / M

(``F`` the force, ``m`` the pole's mass, ``M`` the total mass, ``l`` half the pole, ``sin``
and ``cos`` of ``theta``), then one Euler step of ``tau`` (``"semi-implicit euler"``: the
velocities first, the positions from the new ones). The motion depends on the masses and the
force only through ``a = F / M`` and ``b = m l / M``: scaling ``F``, ``m`` and ``M`` together
moves nothing, so no data can tell the masses' scale. :func:`identify_cartpole` estimates
``tau``, ``a``, ``b``, ``l`` and ``g`` in two linear least-squares steps:

1. ``tau`` from the position changes, ``[dx, dtheta] = tau [v, w]`` (Euler: the velocities
   before the step; semi-implicit: after it); the integrator whose fit has the smaller
   residual is the one chosen (Euler on a tie).
2. With ``x_acc = dv / tau`` and ``theta_acc = dw / tau``, both equations are linear in
   ``(a, b, l, g)``, so one least squares over the two stacked does it:

       a u + b (w^2 sin - theta_acc cos) = x_acc
       a u cos + b (w^2 sin cos - theta_acc cos^2) + l (4/3) theta_acc - g sin = 0

   (the second is the ``theta_acc`` line times ``l (4/3 - m cos^2 / M)``, with the first
   line's ``temp = a u + b w^2 sin`` in it).

The observations are float32 roundings of the state, so on Gymnasium's own env the estimates
agree with the true constants to about 1e-6 (relative) after a few dozen random steps.

Example:
    >>> import gymnasium as gym
    >>> import cartpole_rl
    >>> env = gym.make("cartpole_rl/CartPoleSwingUp-v0", length=1.0, masspole=0.3)
    >>> rng = np.random.default_rng(0)
    >>> obs, _ = env.reset(seed=0)
    >>> before, after, inputs = [], [], []
    >>> for _ in range(40):
    ...     action = int(rng.integers(2))
    ...     new, *_ = env.step(action)
    ...     before.append(obs); after.append(new); inputs.append(2.0 * action - 1.0)
    ...     obs = new
    >>> model = identify_cartpole(np.array(before), np.array(after), np.array(inputs))
    >>> round(model.length, 5), round(model.gravity, 4), round(model.tau, 6), model.integrator
    (1.0, 9.8, 0.02, 'euler')
    >>> physics = model.physics(force_mag=10.0, x_threshold=2.4)
    >>> round(physics.masspole, 5), round(physics.masscart, 5)
    (0.3, 1.0)
"""

from __future__ import annotations

import math
from dataclasses import astuple, dataclass

import numpy as np

from cartpole_rl.agents.sysid import normalised_condition
from cartpole_rl.envs.physics import CartPolePhysics

INTEGRATORS = ("euler", "semi-implicit euler")


@dataclass(frozen=True)
class IdentifiedCartPole:
    """What transitions tell of a CartPole's physics (see the module's docstring).

    Refused (``ValueError``) unless every constant is finite and positive and ``b < l`` (a
    pole lighter than pole and cart together).

    Attributes:
        tau: seconds per step.
        force_per_mass: ``a = force_mag / total_mass``.
        polemass_length_per_mass: ``b = masspole * length / total_mass``.
        length: half the pole's length.
        gravity: the gravitational acceleration.
        integrator: ``"euler"`` or ``"semi-implicit euler"``.
        condition: the condition number of the column-normalised regressors of step 2.
        transitions: how many transitions it was fitted on.
    """

    tau: float
    force_per_mass: float
    polemass_length_per_mass: float
    length: float
    gravity: float
    integrator: str = "euler"
    condition: float = 1.0
    transitions: int = 0

    def __post_init__(self) -> None:
        constants = astuple(self)[:5]
        if not all(math.isfinite(v) and v > 0 for v in constants):
            raise ValueError(f"not a CartPole: constants {constants} must be finite and > 0")
        if not self.polemass_length_per_mass < self.length:
            raise ValueError(
                f"not a CartPole: masspole * length / total_mass "
                f"({self.polemass_length_per_mass}) must be below length ({self.length})"
            )
        if self.integrator not in INTEGRATORS:
            raise ValueError(f"integrator {self.integrator!r} is not one of {INTEGRATORS}")

    def physics(self, *, force_mag: float, x_threshold: float) -> CartPolePhysics:
        """The :class:`~cartpole_rl.envs.physics.CartPolePhysics` with these constants, its
        masses in the units ``force_mag`` fixes (``total_mass = force_mag / a``) and the pole
        free to turn (``theta_threshold_radians = pi``)."""
        total = force_mag / self.force_per_mass
        masspole = self.polemass_length_per_mass / self.length * total
        return CartPolePhysics(
            gravity=self.gravity,
            masscart=total - masspole,
            masspole=masspole,
            length=self.length,
            force_mag=force_mag,
            tau=self.tau,
            theta_threshold_radians=math.pi,
            x_threshold=x_threshold,
            kinematics_integrator=self.integrator,
        )

    def to_array(self) -> np.ndarray:
        """The fields as one float array (the integrator as its index in ``INTEGRATORS``)."""
        values = astuple(self)
        return np.array([*values[:5], INTEGRATORS.index(self.integrator), *values[6:]])

    @classmethod
    def from_array(cls, values: np.ndarray) -> IdentifiedCartPole:
        """The inverse of :meth:`to_array` (``ValueError`` if ``values`` is not one)."""
        values = np.asarray(values, dtype=np.float64)
        if values.shape != (8,) or not np.isfinite(values).all() or values[5] not in (0, 1):
            raise ValueError(f"an identified CartPole is 8 numbers, not {values.tolist()}")
        tau, a, b, length, gravity, integrator, condition, transitions = values.tolist()
        return cls(
            tau, a, b, length, gravity, INTEGRATORS[int(integrator)], condition, int(transitions)
        )


def identify_cartpole(
    before: np.ndarray, after: np.ndarray, inputs: np.ndarray
) -> IdentifiedCartPole | None:
    """Least-squares physics of ``n`` transitions: ``(n, 4)`` observations before and after
    each step and the ``(n,)`` signed inputs (``+1`` for action 1, ``-1`` for action 0).

    The observed angle may be wrapped (as the swing-up env's is): its changes are taken modulo
    ``2 pi``. ``None`` when the data cannot fit a CartPole (too few transitions, velocities
    all zero, or estimates that are not physical).
    """
    before = np.asarray(before, dtype=np.float64)
    after = np.asarray(after, dtype=np.float64)
    u = np.asarray(inputs, dtype=np.float64)
    if len(u) < 4:
        return None
    moved = after - before
    moved[:, 2] = (moved[:, 2] + np.pi) % (2 * np.pi) - np.pi
    tau, integrator = _step_length(moved, before, after)
    if tau is None:
        return None
    x_acc, theta_acc = moved[:, 1] / tau, moved[:, 3] / tau
    theta, w = before[:, 2], before[:, 3]
    sin, cos = np.sin(theta), np.cos(theta)
    zeros = np.zeros_like(u)
    design = np.concatenate([
        np.column_stack([u, w * w * sin - theta_acc * cos, zeros, zeros]),
        np.column_stack([u * cos, (w * w * sin - theta_acc * cos) * cos, 4 / 3 * theta_acc, -sin]),
    ])  # fmt: skip
    target = np.concatenate([x_acc, zeros])
    (a, b, length, gravity), *_ = np.linalg.lstsq(design, target, rcond=None)
    try:
        return IdentifiedCartPole(
            tau, float(a), float(b), float(length), float(gravity), integrator,
            normalised_condition(design.T @ design), len(u),
        )  # fmt: skip
    except ValueError:
        return None


def _step_length(
    moved: np.ndarray, before: np.ndarray, after: np.ndarray
) -> tuple[float | None, str]:
    """``tau`` and the integrator from ``[dx, dtheta] = tau [v, w]``: the velocities before
    the step (Euler) or after it (semi-implicit), whichever fits better."""
    positions = moved[:, [0, 2]].ravel()
    best: tuple[float, float | None, str] = (math.inf, None, INTEGRATORS[0])
    for velocities, integrator in zip((before, after), INTEGRATORS, strict=True):
        rates = velocities[:, [1, 3]].ravel()
        scale = float(rates @ rates)
        if scale == 0:
            continue
        tau = float(rates @ positions) / scale
        residual = float(np.sum(np.square(positions - tau * rates)))
        if residual < best[0]:
            best = (residual, tau, integrator)
    _, found, integrator = best
    return (found if found is not None and found > 0 else None), integrator
