# Swing-up, hand-made against learned: a joint study of the energy-swingup controller (its gains
# and switching thresholds) and PPO (50k timesteps a trial) on cartpole_rl/CartPoleSwingUp-v0,
# a Pareto front of mean return (solved at 400) and the median steps until the pole is up for
# good. sb3-ppo needs `pip install "cartpole-rl[sb3]"`; the PPO trials take ~30 s each, the
# controller's ~0.2 s: about 10 minutes on 2 cores.
env: cartpole_rl/CartPoleSwingUp-v0
trials: 60
sampler: tpe
pruner: none
seed: 0
eval: {episodes: 100, seed: 0}
objectives:
  eval/mean_return: maximize
  eval/time_to_upright: minimize
agents:
  energy-swingup: {}
  sb3-ppo: {budget: 50000}         # training timesteps
