# The README's first command: `cartpole-rl sweep sweeps/quickstart.yaml` (about 20 s on 2 cores).
# One joint study: `agent` is sampled first, then that agent's own search space (lqr.q_angle, ...).
# Re-running it resumes the study and stops at `trials` complete trials in total.
trials: 100
sampler: tpe
pruner: none         # every q-learning trial runs its budget (the median pruner would stop most)
seed: 0
env: CartPole-v1
eval: {episodes: 100, seed: 0}
objectives:
  eval/mean_return: maximize
agents:
  bang-angle-velocity: {}
  pid: {}
  lqr: {}
  q-learning:
    budget: 500        # training episodes per trial (tabular Q-learning on a discretisation)
