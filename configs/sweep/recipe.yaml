# The default recipe's sweep: the discount over the large-batch base (configs/train/default.yaml:
# 128 envs x 64 steps, four epochs of 2048-sample minibatches, the learning rate annealed to
# zero), three seeds per point at the default's own length, so that each point's trials are
# the seed study's first three seeds. Scored on the validation plants (seeds 500000+, 200 of
# them) by each trial's final model: a recipe that degrades or collapses loses here.
name: recipe
base: default
seeds: 3
overrides:  # the default as it was when this sweep chose it
  time_limit_terminal: false
  ppo.gae_lambda: 0.95
space:
  ppo.gamma: {grid: [0.995, 1.0]}
max_concurrent: 2
cpus_per_trial: 1
