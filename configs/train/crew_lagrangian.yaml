# The constrained recipe: PPO-Lagrangian (agents/lagrangian.py) on the crew world without its
# rate shield. configs/train/population_large_batch.yaml's recipe (128 envs x 64 steps, four
# epochs of 2048-sample minibatches, the learning rate 1e-3 annealed to zero, gamma = 1 with a
# terminal time limit) on MassProps/SaferInertiaCrew-v0 with rate_shield: false, so that the
# policy itself must keep the body rate under the limit. The reward's own rate-limit penalty is
# 0: the env's cost (info["cost"], 1 on the step that passes the limit, which ends the
# episode) replaces it, weighted by a Lagrange multiplier that dual ascent moves after every
# rollout so that at most cost_limit of the episodes pass the limit
# (docs/training.md#a-constrained-recipe-ppo-lagrangian-on-the-cost). 6M steps; best model by
# the validation plants' median Cramér-Rao bound (a violating episode scores as a 100 % error).
env_id: MassProps/SaferInertiaCrew-v0
env_kwargs:
  rate_shield: false
  rate_limit_penalty: 0.0
  observe_estimator: true
n_envs: 128
total_timesteps: 6000000
seed: 0
ppo:
  learning_rate: 0.001
  learning_rate_schedule: linear
  n_steps: 64
  batch_size: 2048
  n_epochs: 4
  gamma: 1.0
  gae_lambda: 0.95
  clip_range: 0.2
  ent_coef: 0.003
  vf_coef: 0.5
  max_grad_norm: 0.5
  net_arch: [128, 128]
  activation_fn: tanh
eval:
  freq: 250000
  n_episodes: 200
  seed: 500000
checkpoint_freq: 1000000
normalize_observations: false
time_limit_terminal: true
torch_threads: 1
env_threads: 1
# The multiplier is in reward units (log10 decreases of the bound, a few per episode) per
# violating episode. A step of 1 moves it by about 1 after a rollout in which every episode
# violates, and lets it decay by 0.01 per rollout once none do.
lagrangian:
  cost_limit: 0.01
  multiplier_lr: 1.0
  initial_multiplier: 1.0
