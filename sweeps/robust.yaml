# Which agent holds up off the nominal env? Every trial is evaluated twice: on the nominal
# CartPole (eval/...) and under the realworld-medium perturbation (sensor noise, two steps of
# latency, a sticky actuator, other poles: robust/...), and the study maximises the latter.
# sb3-ppo needs `pip install "cartpole-rl[sb3]"` (20k timesteps, ~10-25 s a trial); about a
# minute on 2 cores in all.
trials: 40
sampler: tpe
pruner: none
seed: 0
eval: {episodes: 100, seed: 0}
robust: {perturbation: realworld-medium, episodes: 100, seed: 0}
objectives:
  robust/mean_return: maximize
agents:
  bang-angle-velocity: {}
  pid: {}
  lqr: {}
  mpc:
    space:
      horizon: {int: [5, 25]}
    fixed: {iterations: 20}
  q-learning: {budget: 500}        # training episodes
  sb3-ppo: {budget: 20000}         # training timesteps
