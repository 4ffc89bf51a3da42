# The committed information-trained full-env policy (results/full_information): the full
# env (inertia and c.m.) with the "information" reward (the decrease of log10 of the
# Cramér-Rao bounds of the data so far, mean over the two groups), the recipe of
# configs/train/full.yaml otherwise; best model by the validation plants' median bound.
# Trained for 42 minutes of wall time beside the inertia run.
env_id: MassProps/SaferMassProps-v0
env_kwargs:
  observe_estimator: true
  reward_mode: crlb
n_envs: 16
total_timesteps: 20000000
seed: 0
ppo:
  learning_rate: 0.0003
  n_steps: 256
  batch_size: 1024
  n_epochs: 10
  gamma: 0.99
  gae_lambda: 0.95
  clip_range: 0.2
  ent_coef: 0.01
  vf_coef: 0.5
  max_grad_norm: 0.5
  net_arch: [128, 128]
  activation_fn: tanh
eval:
  freq: 250000
  n_episodes: 64
  seed: 500000
checkpoint_freq: 1000000
normalize_observations: false
torch_threads: 1
env_threads: 1
time_limit_minutes: 42
