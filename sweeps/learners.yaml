# Episodic learners: the Pareto front of evaluation return vs training timesteps.
# (Pruning needs a single objective; switch `objectives` to eval/mean_return alone to prune.)
trials: 60
sampler: tpe
pruner: none
objectives:
  eval/mean_return: maximize
  train/timesteps: minimize
agents:
  random-search: {budget: 500}
  hill-climbing: {budget: 500}
  cem: {budget: 300}
  q-learning: {budget: 1000}
  sysid-lqr: {budget: 200}
