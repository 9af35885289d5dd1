# The sweep behind `sb3-ppo --preset tuned`: fewest timesteps until the greedy policy is solved
# (mean return >= 475 over the 100 evaluation episodes, checked every 1,000 timesteps).
# A constant learning rate, so the preset does not depend on the training budget. Trials stop at
# their first solved check; one that never solves scores as the worst. ~30 min on 2 cores.
env: CartPole-v1
trials: 30
sampler: tpe
pruner: none
seed: 0
eval: {episodes: 100, seed: 0, every: 1000}
objectives:
  eval/timesteps_to_solve: minimize
agents:
  sb3-ppo:
    budget: 25000
    space:
      n_envs: {choice: [1, 2, 4, 8]}
    fixed: {schedule: constant, torch_threads: 1}
