# Default PPO run (the README's main command): learn an excitation policy for the inertia env
# (c.m. known) on randomized plants with gyro noise, the estimator's state in the observation.
# The recipe (docs/training.md says what each knob fixes and how it was chosen): 128 envs x 64
# steps per rollout, four epochs of 2048-sample minibatches, the learning rate annealed
# linearly to zero over the run, gamma = 1 with the time limit as the episode's terminal end
# (time_limit_terminal: the horizon is fixed and the observation carries the time; chosen
# against gamma 0.995 and a bootstrapped gamma = 1 by configs/sweep/recipe.yaml and
# recipe_horizon.yaml), GAE's lambda 0.99 (against 0.95, configs/sweep/recipe_lambda.yaml) and
# a small entropy bonus (against 0 and 0.01, recipe_entropy.yaml).
# configs/train/small_batch.yaml is the recipe it replaced.
env_id: MassProps/SaferInertia-v0
env_kwargs:
  observe_estimator: true
n_envs: 128
total_timesteps: 3000000
seed: 0
ppo:
  learning_rate: 0.001
  learning_rate_schedule: linear
  n_steps: 64
  batch_size: 2048
  n_epochs: 4
  gamma: 1.0
  gae_lambda: 0.99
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
checkpoint_freq: 500000
normalize_observations: false
time_limit_terminal: true
torch_threads: 1
env_threads: 1
