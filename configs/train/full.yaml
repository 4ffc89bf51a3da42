# The committed full-env policy (results/full): inertia and c.m. on randomized plants with
# gyro noise, the estimator's state in the observation; 12M steps (within 45 minutes here).
env_id: MassProps/SaferMassProps-v0
env_kwargs:
  observe_estimator: true
n_envs: 16
total_timesteps: 12000000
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
