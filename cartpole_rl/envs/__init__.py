"""CartPole physics, the batched simulator the evaluator uses, and the ``cartpole_rl/`` env ids.

Importing this package registers ``cartpole_rl/CartPole-v0``, ``cartpole_rl/CartPole-v1``
(physics as keyword arguments) and ``cartpole_rl/CartPoleSwingUp-v0``.
"""

from cartpole_rl.envs.physics import CartPolePhysics
from cartpole_rl.envs.variants import CartPoleSwingUpEnv, CartPoleVariantEnv, register_envs

register_envs()

__all__ = ["CartPolePhysics", "CartPoleSwingUpEnv", "CartPoleVariantEnv", "register_envs"]
