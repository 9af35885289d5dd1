# Every approach of the seed notebook, on CartPole-v0 as the notebook ran them (1,000
# episodes at most), beside the notebook's own single-run figures.
#   cartpole-rl benchmark notebook --workers 2 --report notebook-report
name: notebook
description: >-
  Every approach of the seed notebook on CartPole-v0 (solved: mean >= 195 over 100
  consecutive episodes), 20 seeds (1000-1019), learners given the notebook's 1,000 episodes;
  the notebook's Keras DQN is SB3's DQN here (50,000 timesteps, greedy checks every 2,500;
  10 seeds, 1000-1009: each run takes minutes).
  The last column is the notebook's own figure, from one run.
seeds: {start: 1000, count: 20}
envs: [CartPole-v0]
eval: {episodes: 100, seed: 0}
reference: the notebook (one run)
agents:
  - {agent: always-left, reference: "mean 9.34, never solved"}
  - {agent: random, reference: "mean 9.37, never solved"}
  - {agent: bang-angle, reference: "mean ~42, never solved"}
  - {agent: bang-angle-velocity, reference: "200, solved at once"}
  - {agent: pid, reference: "9.39, never solved (its dt was wall-clock time)"}
  - {agent: mpc, reference: "200, solved at once"}
  - {agent: random-search, budget: 1000, reference: "never solved (mean 47.5)"}
  - {agent: hill-climbing, budget: 1000, reference: "solved in 68"}
  - {agent: q-learning, budget: 1000, reference: "solved in 315"}
  - agent: sb3-dqn
    budget: 50000
    seeds: {start: 1000, count: 10}
    eval: {every: 2500}
    reference: "Keras DQN: solved in 1741 episodes"
compare:
  - [hill-climbing, random-search]
  - [hill-climbing, q-learning]
