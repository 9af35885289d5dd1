# RL Baselines3 Zoo hyperparameters for PPO on cartpole_rl/CartPole-v1: rl_zoo3's own
# CartPole-v1 entry (rl_zoo3/hyperparams/ppo.yml), with each env wrapped in SolvedCheck.
#
#   python -m rl_zoo3.train --algo ppo --env cartpole_rl/CartPole-v1 --gym-packages cartpole_rl \
#     -conf examples/zoo/ppo.yml
#
# SolvedCheck adds solved / rolling_mean / episodes_to_solve to info at each episode end.
# cartpole-rl evaluate sb3-ppo --load logs/ppo/cartpole_rl-CartPole-v1_1/cartpole_rl-CartPole-v1.zip
cartpole_rl/CartPole-v1:
  env_wrapper:
    - cartpole_rl.wrappers.SolvedCheck
  n_envs: 8
  n_timesteps: !!float 1e5
  policy: 'MlpPolicy'
  n_steps: 32
  batch_size: 256
  gae_lambda: 0.8
  gamma: 0.98
  n_epochs: 20
  ent_coef: 0.0
  learning_rate: lin_0.001
  clip_range: lin_0.2
