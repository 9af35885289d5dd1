# The sweep behind `sb3-dqn --preset tuned`: fewest timesteps until the greedy policy is solved
# (mean return >= 475 over the 100 evaluation episodes, checked every 1,000 timesteps), as the
# median of 2 training seeds per trial: a single seed's figure did not reproduce (a first sweep
# of 24 one-seed trials found 11,115 timesteps; re-run on 3 other seeds it never solved). The
# space is the zoo's neighbourhood; the budget is sb3-dqn's default (50,000), since
# exploration_fraction is a share of it. 11 trials (the study was stopped there for time). Trials
# stop at their first solved check; a seed that never solves makes the trial the worst. At most
# two gradient steps per timestep.
env: CartPole-v1
trials: 11
trial_seeds: 2
sampler: tpe
pruner: none
seed: 0
eval: {episodes: 100, seed: 0, every: 1000}
objectives:
  eval/timesteps_to_solve: minimize
agents:
  sb3-dqn:
    budget: 50000
    space:
      learning_rate: {float: [0.0005, 0.01], log: true}
      batch_size: {choice: [32, 64, 128]}
      learning_starts: {choice: [0, 500, 1000, 2000]}
      exploration_fraction: {float: [0.02, 0.2]}
      exploration_final_eps: {float: [0.0, 0.1]}
      target_update_interval: {choice: [1, 10, 100]}
      train_freq: {choice: [64, 256]}
      gradient_steps: {choice: [32, 64, 128]}
      gamma: {choice: [0.98, 0.99, 0.995]}
      net_arch: {choice: [small, medium]}
    fixed: {buffer_size: 100000, torch_threads: 1}
