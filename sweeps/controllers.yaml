# Hand-made controllers in one joint study; no training, so each trial is one fast evaluation.
trials: 100
sampler: tpe
pruner: none
objectives:
  eval/mean_return: maximize
  eval/std_return: minimize
agents:
  bang-angle-velocity: {}
  pid: {}
  lqr: {}
  mpc:
    space:
      horizon: {int: [5, 25]}
    fixed: {iterations: 20}
