# The README's first command: `cartpole-rl sweep sweeps/quickstart.yaml` (20-30 s on 2 cores).
# One joint study: `agent` is sampled first, then that agent's own search space (lqr.q_angle, ...).
# Every trial is evaluated twice: on the nominal CartPole (eval/..., where most reach 500) and
# under the realworld-medium perturbation (sensor noise, two steps of latency, a sticky
# actuator, other poles: robust/...), which ranks them: the table shows who holds up best.
# Re-running it resumes the study and stops at `trials` complete trials in total.
trials: 100
sampler: tpe
pruner: none         # every q-learning trial runs its budget (the median pruner would stop most)
seed: 0
env: CartPole-v1
eval: {episodes: 100, seed: 0}
robust: {perturbation: realworld-medium, episodes: 100, seed: 0}
objectives:
  robust/mean_return: maximize
agents:
  bang-angle-velocity: {}
  pid: {}
  lqr: {}
  q-learning:
    budget: 500        # training episodes per trial (tabular Q-learning on a discretisation)
