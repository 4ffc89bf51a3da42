# A larger step for the default recipe: in the seed study's runs (learning rate 1e-3, annealed
# to zero) PPO's trust region never binds (approx. KL 0.002-0.009, clip fraction 1-6 %), and the
# two worst seeds stop lowering their entropy at about 0.8 nats halfway through. Twice the
# learning rate, the same annealing. Five seeds (the seed study's seeds 0-4) at the default's
# own length, scored on the validation plants (seeds 500000+, 200 of them) by each trial's
# final model; the 1e-3 point is the seed study itself.
name: recipe_step
base: default
seeds: 5
overrides:  # the default as it was when this sweep ran
  ppo.gae_lambda: 0.95
space:
  ppo.learning_rate: {grid: [0.002]}
max_concurrent: 2
cpus_per_trial: 1
