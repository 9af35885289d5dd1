# torchrl agents (needs `pip install "cartpole-rl[torchrl]"`); budgets are timesteps.
# Slow: a torchrl-dqn trial is minutes on a laptop CPU. The pruner sees the rolling training mean.
trials: 20
sampler: tpe
pruner: median
report_every: 20
objectives:
  eval/mean_return: maximize
agents:
  torchrl-ppo: {budget: 50000}
  torchrl-dqn: {budget: 50000}
