# The framework agents (RL Zoo's tuned CartPole-v1 hyperparameters) on CartPole-v1, 10 seeds.
# Long (about an hour on 2 cores); resumable: Ctrl-C and run the same command again.
#   cartpole-rl benchmark frameworks --workers 2 --report frameworks-report
name: frameworks
description: >-
  The SB3 and torchrl agents with their default (RL Zoo) hyperparameters on CartPole-v1, seeds
  1000-1009: the training-episode rule (mean >= 475 over 100 training episodes) and the greedy
  policy checked every 5,000 timesteps on 100 episodes.
seeds: {start: 1000, count: 10}
envs: [CartPole-v1]
eval: {episodes: 100, seed: 0, every: 5000}
agents:
  - {agent: sb3-ppo, budget: 100000}
  - {agent: torchrl-ppo, budget: 100000}
  - {agent: sb3-a2c, budget: 200000}
  - {agent: sb3-dqn, budget: 100000}
  - {agent: torchrl-dqn, budget: 150000}
compare:
  - [sb3-ppo, torchrl-ppo]
  - [sb3-dqn, torchrl-dqn]
