# Packer et al. (2018), "Assessing Generalization in Deep Reinforcement Learning"
# (arXiv 1810.12282), Table 4, CartPole: train on D (nominal) and on R (packer-random), test
# every trained agent on D, R and E (packer-extreme); Default = DD, Interpolation = RR,
# Extrapolation = the geometric mean of DR, DE and RE; beside the paper's figures, and our
# controllers as rows the paper does not have.
# The paper's budgets (sunblaze-ucb/rl-generalization, examples/experiments.yml): 15,000
# training episodes per run (up to 3M timesteps on 200-step episodes), the best of a grid of
# learning rates and rollout lengths, 1,000 evaluation episodes per test. 15,000 episodes x 30
# runs is about 12 hours of one core here, so the framework agents train for a fixed 150,000
# timesteps (RL Zoo's CartPole hyperparameters, no grid search): what our defaults solve
# CartPole with (the frameworks plan: greedy solved by 20,000 timesteps on v1).
# About 1.5 hours on one core; resumable: Ctrl-C and run the same command again.
#   cartpole-rl benchmark packer --workers 1 --results benchmarks/results/packer/results.sqlite \
#     --report benchmarks/results/packer
name: packer
description: >-
  Packer et al. (2018), Table 4 (CartPole-v0, 200-step episodes; success: >= 195 steps):
  sb3-ppo, sb3-a2c and torchrl-ppo with their default (RL Zoo) hyperparameters trained for
  150,000 timesteps on D (nominal physics) and on R (force_mag, length, masspole drawn per
  episode from packer-random), seeds 1000-1009, no early stop; the paper trained 15,000
  episodes (up to 3M timesteps) after a learning-rate / rollout-length grid search, which is
  out of our compute budget (about 12 hours of one core). Each trained agent, and the
  controllers lqr, lqg, mpc and pid (designed on the nominal physics, no training), is tested
  on 1,000 episodes of each of D, R and E (packer-extreme), as the paper's 1,000 trials. The
  paper's other rows (feed-forward unless RC, recurrent): A2C-RC 100 / 100 / 83.00, PPO-RC
  65.58 / 70.80 / 45.00, EPOpt-PPO-FF 99.98 / 99.46 / 73.58, RL2-PPO-RC 87.20 / 54.22 / 51.00.
  Known differences from the paper's setup (sunblaze-ucb/rl-generalization, examples/): its
  OpenAI Baselines (2018) PPO2/A2C with observations normalised (VecNormalize), the best of a
  hyperparameter grid, 15,000 training episodes, and actions sampled from the policy at test
  time; here SB3 2.x and torchrl with RL Zoo's CartPole hyperparameters, no normalisation,
  up to 20x fewer timesteps, greedy actions at test time; both test the last policy of training (no
  early stop, no best checkpoint). Where on E the runs fail: benchmarks/packer_failures.py
  (failures.json beside this report).
seeds: {start: 1000, count: 10}
envs:
  - {id: CartPole-v0, label: D}
  - {id: CartPole-v0, label: R, train_perturbation: packer-random}
eval: {episodes: 1000, seed: 0, success_length: 195}
stop_when_solved: false
tests: {D: nominal, R: packer-random, E: packer-extreme}
packer_table: true
reference: "Packer et al. (2018): DD / RR / Extrapolation"
agents:
  - {agent: sb3-ppo, budget: 150000, reference: "PPO-FF: 100.00 / 100.00 / 86.20 +- 12.60"}
  - {agent: sb3-a2c, budget: 150000, reference: "A2C-FF: 100.00 / 100.00 / 93.63 +- 9.30"}
  - {agent: torchrl-ppo, budget: 150000, reference: "PPO-FF: 100.00 / 100.00 / 86.20 +- 12.60"}
  - {agent: lqr, envs: [D], reference: "not in the paper"}
  - {agent: lqg, envs: [D], reference: "not in the paper"}
  - {agent: mpc, envs: [D], reference: "not in the paper"}
  - {agent: pid, envs: [D], reference: "not in the paper"}
