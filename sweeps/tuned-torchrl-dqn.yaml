# The sweep for a reliable `torchrl-dqn`: fewest timesteps until the *training* episodes pass
# the solved rule (mean return >= 475 over 100 consecutive episodes) within 150,000 timesteps,
# as the median of 2 training seeds per trial, so a trial with a seed that never passes is the
# worst (the defaults' greedy policy is solved at a median of 41,084 on the held-out seeds
# 100-109, but seed 100's training episodes do not pass the rule within 150,000). The space is
# the defaults' neighbourhood; the rest of the registry's space is fixed at the defaults. A trial is about 8 minutes on this machine (two seeds of up to
# 150,000 frames); the study resumes where it stopped:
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
    fixed:
      buffer_size: 100000
      frames_per_batch: 256
      init_random_frames: 1000
      double_dqn: true
      schedule: linear
      net_arch: medium
      max_grad_norm: 10.0
      torch_threads: 1
