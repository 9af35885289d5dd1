"""The Real-World RL suite's combined challenges as perturbation presets (``rwrl-easy``,
``rwrl-medium``, ``rwrl-hard``).

Source: google-research/realworldrl_suite (Dulac-Arnold et al. 2020, "An empirical
investigation of the challenges of real-world reinforcement learning"), commit 495d77c:

- ``realworldrl_suite/environments/realworld_env.py``, ``get_combined_challenge``: easy at
  lines 92-129, medium 130-167, hard 168-205 — the delays, the Gaussian, dropped, stuck and
  repetition noise and the extra observation dimensions (:data:`CHALLENGES` holds them as
  given there);
- ``realworldrl_suite/environments/cartpole.py``, ``realworld_balance``, lines 110-118 — the
  pole-length range of each level (``min``/``max``, redrawn every episode: ``period`` 1,
  scheduler ``uniform``), and ``RealWorldBalance.update_physics``, which sets the pole's mass
  to ``length / 10``: the pole keeps its mass per length.

How they become Gymnasium CartPole perturbations (:func:`preset_fields`). dm_control's
cart-pole (``dm_control/suite/cartpole.xml``) has Gymnasium's masses and push: a 1 kg cart, a
1 m pole of 0.1 kg, a motor of gear 10 on actions in ``[-1, 1]`` (10 N). So:

- **pole length**: RWRL's range is relative to its 1 m pole; Gymnasium's ``length`` is half
  the pole (0.5), so the range is ``0.5 * [min, max]`` with ``masspole_with_length`` (the
  pole's mass follows its length, 0.1 kg per 0.5).
- **action noise**: RWRL's sigma is in action units, whose range ``[-1, 1]`` is the full
  force; here it is a fraction of ``force_mag`` (the same number), clipped to the force range
  as RWRL clips to the action range.
- **observation noise**: RWRL adds the same sigma to every observation (cart position,
  ``cos`` and ``sin`` of the pole angle, both velocities). Each sigma here keeps its size
  relative to the range the value has while the task goes on: the cart's ``2.4`` m
  termination bound against dm_control's ``1.8`` m slider (x 4/3) for the cart position and
  velocity; the pole angle's 12-degree (0.2094 rad) termination bound against the ``[-1, 1]``
  of ``sin``/``cos`` (x 0.2094) for the angle and angular velocity (each velocity scaled as
  its position). Rounded to 4 significant digits.
- **delays, dropped and stuck durations, action repetition**: in steps, as RWRL defines them.
  A Gymnasium step is 0.02 s, dm_control's 0.01 s: in seconds they are twice RWRL's.

Left out, or different:

- **Extra random observation dimensions** (10 / 20 / 50 standard normals appended): every
  agent here reads CartPole's four observations (``predict`` refuses another shape, a trained
  network has four inputs), so they would not test robustness but break every agent; an agent
  that takes them would have to be built for the wider observation.
- **Reward delay** (10 / 20 / 40 steps) is in the presets, but only training sees it: an
  evaluation reports the rewards the env pays (:mod:`cartpole_rl.perturbations`). On
  CartPole, which pays 1 every step, it changes no reward a learner is told either; on the
  swing-up env, whose reward varies, it does.
- **Action repetition** is RWRL's with ``actions_prob`` 1.0, which all three levels use: the
  action is held for ``action_repeat`` steps. The held action is the chosen (delayed) one and
  the action noise is drawn at every step; RWRL holds the noisy action.
- Every fault and delay line starts afresh each episode and draws from the episode's own
  generators (RWRL's carry over from one episode to the next and use numpy's global one).

Example:
    >>> fields = preset_fields(CHALLENGES["medium"])
    >>> fields["obs_noise"], fields["action_noise"], fields["ranges"]
    ((0.4, 0.4, 0.06283, 0.06283), 0.3, {'length': (0.35, 0.85)})
    >>> fields["obs_delay"], fields["dropped_obs"], fields["dropped_steps"], fields["action_repeat"]
    (6, 0.05, 5, 2)
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

from cartpole_rl.errors import UsageError

#: dm_control's cart range (``slider`` joint, m) and Gymnasium's termination bound (m)
DM_CONTROL_SLIDER = 1.8
GYMNASIUM_X_THRESHOLD = 2.4
#: the pole angle's termination bound in Gymnasium (rad); dm_control observes cos and sin
GYMNASIUM_THETA_THRESHOLD = 12 * 2 * math.pi / 360
#: Gymnasium's ``length`` (half the pole) per metre of dm_control's pole
HALF_POLE = 0.5


@dataclass(frozen=True)
class CombinedChallenge:
    """One level of RWRL's combined challenge, in RWRL's own terms and units."""

    action_delay: int
    observation_delay: int
    reward_delay: int
    action_sigma: float
    observation_sigma: float
    dropped: tuple[float, int]  # (observations_prob, observations_steps)
    stuck: tuple[float, int]
    repetition: tuple[float, int]  # (actions_prob, actions_steps)
    pole_length: tuple[float, float]  # (min, max), relative to the 1 m pole
    random_observations: int  # num_random_state_observations


#: RWRL's three levels (``get_combined_challenge``, ``realworld_balance``)
CHALLENGES: dict[str, CombinedChallenge] = {
    "easy": CombinedChallenge(3, 3, 10, 0.1, 0.1, (0.01, 1), (0.01, 1), (1.0, 1), (0.9, 1.1), 10),
    "medium": CombinedChallenge(6, 6, 20, 0.3, 0.3, (0.05, 5), (0.05, 5), (1.0, 2), (0.7, 1.7), 20),
    "hard": CombinedChallenge(9, 9, 40, 1.0, 1.0, (0.1, 10), (0.1, 10), (1.0, 3), (0.5, 2.3), 50),
}

#: where each level is defined (``cartpole-rl robustness --list``)
NOTES: dict[str, str] = {
    level: f"Real-World RL suite, combined challenge {level!r} (realworldrl_suite/environments/"
    f"realworld_env.py:{lines}, cartpole.py:{pole}), scaled to Gymnasium: cartpole_rl.rwrl"
    for level, lines, pole in (
        ("easy", "92-129", "110-112"),
        ("medium", "130-167", "113-115"),
        ("hard", "168-205", "116-118"),
    )
}


def _significant(value: float) -> float:
    return float(f"{value:.4g}")


def preset_fields(challenge: CombinedChallenge) -> dict[str, Any]:
    """The :class:`~cartpole_rl.Perturbation` fields of ``challenge`` on Gymnasium's CartPole
    (the module docstring says how each is scaled)."""
    if challenge.repetition[0] != 1.0:
        raise UsageError(
            "action repetition is held every step (RWRL's actions_prob 1.0); a probability "
            f"of {challenge.repetition[0]} is not implemented."
        )
    position = GYMNASIUM_X_THRESHOLD / DM_CONTROL_SLIDER
    angle = GYMNASIUM_THETA_THRESHOLD / 1.0  # sin and cos span [-1, 1]
    sigma = challenge.observation_sigma
    lo, hi = challenge.pole_length
    return {
        "ranges": {"length": (HALF_POLE * lo, HALF_POLE * hi)},
        "masspole_with_length": True,
        "obs_noise": tuple(_significant(sigma * f) for f in (position, position, angle, angle)),
        "dropped_obs": challenge.dropped[0],
        "dropped_steps": challenge.dropped[1],
        "stuck_obs": challenge.stuck[0],
        "stuck_steps": challenge.stuck[1],
        "obs_delay": challenge.observation_delay,
        "action_delay": challenge.action_delay,
        "action_repeat": challenge.repetition[1],
        "action_noise": challenge.action_sigma,
        "reward_delay": challenge.reward_delay,
    }
