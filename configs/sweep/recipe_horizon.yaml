# The fixed horizon as the task's end: gamma = 1 with time_limit_terminal (no value bootstrap
# at the time limit), against configs/sweep/recipe.yaml's two points (the same base, seeds and
# length: together a 3-point comparison). Three seeds at the default's own length, scored on
# the validation plants (seeds 500000+, 200 of them) by each trial's final model.
name: recipe_horizon
base: default
seeds: 3
overrides:
  time_limit_terminal: true
  ppo.gae_lambda: 0.95  # the default's lambda when this sweep ran
space:
  ppo.gamma: {grid: [1.0]}
max_concurrent: 2
cpus_per_trial: 1
