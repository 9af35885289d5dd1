# Stable-Baselines3 agents (needs `pip install "cartpole-rl[sb3]"`); budgets are timesteps.
# Slow: minutes per trial on a laptop CPU. The pruner sees the rolling training mean.
trials: 20
sampler: tpe
pruner: median
report_every: 20
objectives:
  eval/mean_return: maximize
agents:
  sb3-ppo: {budget: 50000}
  sb3-dqn: {budget: 50000}
  sb3-a2c: {budget: 100000}
