# The sweep for a reliable `torchrl-dqn`: fewest timesteps until the *training* episodes pass
# the solved rule (mean return >= 475 over 100 consecutive episodes) within 150,000 timesteps,
# as the median of 2 training seeds per trial, so a trial with a seed that never passes is the
# worst (the defaults' greedy policy is solved at a median of 41,084 on the held-out seeds
# 100-109, but seed 100's training episodes do not pass the rule within 150,000). The space is
# the defaults' neighbourhood; the rest of the registry's space is fixed at the defaults.
# `buffer_size` joined the space after trial 7: a replay buffer of 100,000 starts dropping the
# first, most varied transitions (the early failures) at 100,000 frames, about where the
# defaults' training episodes fell back from 500 to ~115 steps on held-out seed 100 (its
# failure, looked at; no candidate was run on it).
# Trials 8-13 were queued by hand (`study.enqueue_trial`: the defaults with one or two changes,
# user attribute `enqueued`); trials 2-7, queued before, were withdrawn (2 and 3 interrupted).
# `n_steps` (n-step returns, new in torchrl-dqn) joined the space after trial 16; the trials
# before it ran one-step returns (n_steps 1).
# Its best, trial 14 (a 1M buffer, eps_end 0), passed the rule on 2 of 6 held-out seeds; the
# defaults are now trial 14 with 3-step returns, found by a screen by hand on the tuning seeds
# 2-9 (README, benchmarks/results/presets/torchrl-dqn-screen.json), not by this sweep. The space
# below is around the defaults before them; it searches or fixes every param, so the change of
# defaults does not change its trials.
# A trial is 8-20 minutes on this machine (two seeds of up to 150,000 frames); the study
# resumes where it stopped:
#   cartpole-rl sweep sweeps/tuned-torchrl-dqn.yaml \
#     --storage benchmarks/results/sweeps/tuned-torchrl-dqn.journal
env: CartPole-v1
trials: 40
trial_seeds: 2
sampler: tpe
pruner: none
seed: 0
objectives:
  train/timesteps_to_solve: minimize
agents:
  torchrl-dqn:
    budget: 150000
    space:
      learning_rate: {float: [0.0003, 0.003], log: true}
      batch_size: {choice: [64, 128]}
      gradient_steps: {choice: [32, 64, 128]}
      target_update_interval: {choice: [64, 128, 256, 512]}
      exploration_frames: {choice: [5000, 10000, 20000]}
      eps_end: {float: [0.0, 0.05]}
      gamma: {choice: [0.98, 0.99]}
      tau: {choice: [0.0, 0.005]}
      buffer_size: {choice: [100000, 1000000]}
      n_steps: {choice: [1, 3, 5]}
    fixed:
      frames_per_batch: 256
      init_random_frames: 1000
      double_dqn: true
      schedule: linear
      net_arch: medium
      max_grad_norm: 10.0
      torch_threads: 1
