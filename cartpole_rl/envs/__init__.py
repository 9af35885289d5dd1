"""CartPole physics and the batched simulator the evaluator uses."""

from cartpole_rl.envs.physics import CartPolePhysics

__all__ = ["CartPolePhysics"]
