# Swing-up: the hand-made controllers and the framework agents on cartpole_rl/CartPoleSwingUp-v0
# (solved at a mean return of 400), nominal and with a long heavy pole.
# Long (hours on 2 cores: the framework agents train up to 1M timesteps); resumable: Ctrl-C and
# run the same command again.
#   cartpole-rl benchmark swingup --results swingup.results.sqlite --report swingup-report
name: swingup
description: >-
  Swing-up from hanging: controllers designed on the env's nominal physics, and sysid-swingup
  identifying the physics from its own first episode (50 random steps, then energy-swingup on
  the fit; its default 200 training episodes, stopped once solved), seeds 1000-1019
  (100 evaluation episodes each), nominal and with a pole twice as long and three times as
  heavy; the framework agents with their default (RL Zoo CartPole) hyperparameters, seeds
  1000-1004, up to 1M timesteps on the nominal env, the greedy policy checked every 10,000
  timesteps and stopped at the first check with a mean return >= 400.
seeds: {start: 1000, count: 20}
envs:
  - {id: cartpole_rl/CartPoleSwingUp-v0, label: swing-up}
  - {id: cartpole_rl/CartPoleSwingUp-v0, kwargs: {length: 1.0, masspole: 0.3}, label: swing-up-long-heavy}
eval: {episodes: 100, seed: 0}
agents:
  - energy-swingup
  - sysid-swingup
  - lqr
  - mpc
  - pid
  - bang-angle-velocity
  - random
  - &framework
    agent: sb3-ppo
    budget: 1000000
    seeds: {start: 1000, count: 5}
    envs: [swing-up]
    eval: {every: 10000, stop: true}
  - {<<: *framework, agent: torchrl-ppo}
  - {<<: *framework, agent: sb3-dqn}
