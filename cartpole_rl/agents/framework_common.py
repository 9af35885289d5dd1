"""What the SB3 and torchrl adapters share: net and schedule names, PPO's zoo params, threads.

Example:
    >>> NET_ARCHS["small"], ZooPPOParams.search_space()["net_arch"].options
    ([64, 64], ('tiny', 'small', 'medium'))
"""

from __future__ import annotations

from dataclasses import dataclass

from cartpole_rl.agents.params import AgentParams, Interval, param
from cartpole_rl.spaces import Choice, FloatRange

#: ``net_arch`` names, as in the zoo's samplers (actor-critic nets get ``pi``/``vf`` copies)
NET_ARCHS: dict[str, list[int]] = {"tiny": [64], "small": [64, 64], "medium": [256, 256]}
ACTIVATIONS = ("tanh", "relu")
SCHEDULES = ("constant", "linear")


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


#: a count of envs run side by side
N_ENVS = Interval(1, 64)
#: a count of frames, steps or samples
FRAMES = Interval(1, 10_000_000)
#: a discount or GAE lambda
DISCOUNT = Interval(0, 1, low_open=True)
#: an optimiser's step size
LEARNING_RATE = Interval(0, 1, low_open=True)
#: a gradient-norm clip
GRAD_NORM = Interval(0, 1e6, low_open=True)
#: ``torch.set_num_threads`` during training (0 leaves it)
THREADS = Interval(0, 256)

# -- what a loaded model file may declare, checked before any net or buffer is built --------
#: the width of one hidden layer (the named ``net_arch`` use 64 and 256)
LAYER_WIDTH = Interval(1, 1024)
#: the hidden layers of one net
LAYER_COUNT = Interval(0, 8)
#: the numbers in one observation (CartPole's 4, the swing-up's 5)
OBSERVATION_SIZE = Interval(1, 1024)
#: the actions of a discrete action space (CartPole's 2)
ACTION_COUNT = Interval(1, 1024)
#: the numbers a rollout or replay buffer holds: frames x observation size (lazily
#: allocated by SB3; the valid ranges' largest CartPole buffer, 10M frames x 4, fits)
BUFFER_VALUES = Interval(1, 1 << 27)


@dataclass(frozen=True, kw_only=True)
class ZooPPOParams(AgentParams):
    """PPO's params as the RL Zoo tunes them for CartPole-v1, with its Optuna sampler's ranges:
    ``sb3-ppo``'s and ``torchrl-ppo``'s (each adds what it alone has)."""

    n_envs: int = param(
        8, "env copies stepped together; 1 trains on the given env itself", valid=N_ENVS
    )
    n_steps: int = param(
        32,
        "steps per env per round (a round is n_envs * n_steps frames)",
        valid=Interval(1, 100_000),
        search=Choice((32, 64, 128, 256, 512, 1024, 2048)),
    )
    batch_size: int = param(
        256,
        "frames per minibatch",
        valid=Interval(1, 1_000_000),
        search=Choice((32, 64, 128, 256, 512)),
    )
    gamma: float = param(0.98, "discount", valid=DISCOUNT, search=FloatRange(0.97, 0.9999))
    gae_lambda: float = param(
        0.8, "GAE's lambda", valid=Interval(0, 1), search=FloatRange(0.8, 0.9999)
    )
    learning_rate: float = param(
        1e-3,
        "Adam step size (eps=1e-5, as SB3)",
        valid=LEARNING_RATE,
        search=FloatRange(1e-5, 2e-3, log=True),
    )
    ent_coef: float = param(
        0.0, "entropy bonus weight", valid=Interval(0, 10), search=FloatRange(1e-8, 0.1, log=True)
    )
    clip_range: float = param(
        0.2,
        "PPO's ratio clip epsilon",
        valid=Interval(0, 10, low_open=True),
        search=Choice((0.1, 0.2, 0.3, 0.4)),
    )
    n_epochs: int = param(
        20,
        "passes over each round's frames",
        valid=Interval(1, 1000),
        search=Choice((1, 5, 10, 20)),
    )
    max_grad_norm: float = param(
        0.5, "gradient-norm clip", valid=GRAD_NORM, search=FloatRange(0.3, 2.0)
    )
    net_arch: str = param(
        "small",
        "hidden layers of each net: tiny [64], small [64, 64] or medium [256, 256]",
        valid=Choice(tuple(NET_ARCHS)),
        search=Choice(tuple(NET_ARCHS)),
    )
    activation: str = param(
        "tanh", "the nets' activation", valid=Choice(ACTIVATIONS), search=Choice(ACTIVATIONS)
    )
    schedule: str = param(
        "linear",
        "linear decays learning rate and clip range to 0 over the budget, constant keeps them",
        valid=Choice(SCHEDULES),
    )
    vf_coef: float = param(0.5, "weight of the value (MSE) loss", valid=Interval(0, 1e3))
    torch_threads: int = param(
        1, "torch.set_num_threads during training (0 leaves it)", valid=THREADS
    )
