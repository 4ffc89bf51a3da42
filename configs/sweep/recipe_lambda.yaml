# Longer credit assignment for the default recipe: with gamma = 1 the episode's return is its
# final figure, and GAE's lambda = 0.95 leans on the critic beyond about 20 decisions of the
# 60; lambda = 0.99 leans on the sampled returns. Five seeds (the seed study's seeds 0-4) at
# the default's own length, scored on the validation plants (seeds 500000+, 200 of them) by
# each trial's final model; the 0.95 point is the seed study itself.
name: recipe_lambda
base: default
seeds: 5
space:
  ppo.gae_lambda: {grid: [0.99]}
max_concurrent: 2
cpus_per_trial: 1
