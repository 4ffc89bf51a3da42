# The entropy bonus on the default recipe (gamma = 1, terminal time limit): at 0.003 the two
# worst seeds of the seed study end with the most stochastic policies (scripts/policy_entropy.py),
# so that the deterministic policy evaluated is not the one trained. Five seeds per point (the
# seed study's seeds 0-4) at the default's own length, scored on the validation plants (seeds
# 500000+, 200 of them) by each trial's final model; the 0.003 point is the seed study itself.
name: recipe_entropy
base: default
seeds: 5
overrides:  # the default as it was when this sweep ran
  ppo.gae_lambda: 0.95
space:
  ppo.ent_coef: {grid: [0.0, 0.01]}
max_concurrent: 2
cpus_per_trial: 1
