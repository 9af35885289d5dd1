# Every controller and every learner of the registry with its default params, on the two
# Gymnasium CartPoles; 20 seeds that no default was tuned on.
#   cartpole-rl benchmark quick --workers 2 --report quick-report
name: quick
description: >-
  Every controller and every learner of the registry with its default params and default
  budget, on CartPole-v0 and CartPole-v1, seeds 1000-1019 (no default was tuned on them).
seeds: {start: 1000, count: 20}
envs: [CartPole-v0, CartPole-v1]
eval: {episodes: 100, seed: 0}
agents:
  - always-left
  - always-right
  - random
  - bang-angle
  - bang-angle-velocity
  - pid
  - lqr
  - lqg
  - mpc
  - random-search
  - hill-climbing
  - cem
  - q-learning
  - sarsa
  - reinforce
  - sysid-lqr
compare:
  - [hill-climbing, random-search]
  - [cem, hill-climbing]
  - [q-learning, sarsa]
  - [reinforce, q-learning]
