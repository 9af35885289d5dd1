"""What the SB3 and torchrl adapters share: net and schedule names, the PPO space, torch threads.

Example:
    >>> NET_ARCHS["small"], PPO_SPACE["net_arch"].options
    ([64, 64], ('tiny', 'small', 'medium'))
"""

from __future__ import annotations

from typing import Any

from cartpole_rl.errors import UsageError
from cartpole_rl.spaces import Choice, FloatRange, SpaceEntry

#: ``net_arch`` names, as in the zoo's samplers (actor-critic nets get ``pi``/``vf`` copies)
NET_ARCHS: dict[str, list[int]] = {"tiny": [64], "small": [64, 64], "medium": [256, 256]}
ACTIVATIONS = ("tanh", "relu")
SCHEDULES = ("constant", "linear")


def check_choice(name: str, value: Any, allowed: Any) -> None:
    """Refuse a ``value`` of parameter ``name`` that is not one of ``allowed``.

    Example:
        >>> check_choice("net_arch", "huge", NET_ARCHS)
        Traceback (most recent call last):
        ...
        cartpole_rl.errors.UsageError: net_arch must be one of ['medium', 'small', 'tiny'], but got net_arch='huge'.
    """  # noqa: E501
    if value not in allowed:
        raise UsageError(f"{name} must be one of {sorted(allowed)}, but got {name}={value!r}.")


class torch_threads:
    """``with torch_threads(n):`` — ``torch.set_num_threads(n)`` for a block, then restore."""

    def __init__(self, n: int) -> None:
        self.n = n

    def __enter__(self) -> None:
        import torch

        self._old = torch.get_num_threads()
        if self.n > 0:
            torch.set_num_threads(self.n)

    def __exit__(self, *exc: object) -> None:
        import torch

        torch.set_num_threads(self._old)


#: The search space of both PPOs (``sb3-ppo``, ``torchrl-ppo``), after the zoo's PPO sampler.
PPO_SPACE: dict[str, SpaceEntry] = {
    "n_steps": Choice((32, 64, 128, 256, 512, 1024, 2048)),
    "batch_size": Choice((32, 64, 128, 256, 512)),
    "gamma": FloatRange(0.97, 0.9999),
    "gae_lambda": FloatRange(0.8, 0.9999),
    "learning_rate": FloatRange(1e-5, 2e-3, log=True),
    "ent_coef": FloatRange(1e-8, 0.1, log=True),
    "clip_range": Choice((0.1, 0.2, 0.3, 0.4)),
    "n_epochs": Choice((1, 5, 10, 20)),
    "max_grad_norm": FloatRange(0.3, 2.0),
    "net_arch": Choice(tuple(NET_ARCHS)),
    "activation": Choice(ACTIVATIONS),
}
