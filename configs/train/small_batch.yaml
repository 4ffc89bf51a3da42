# The default recipe before the sweeps of configs/sweep/recipe*.yaml chose the current one (docs/training.md): 16
# envs x 256 steps per rollout, ten epochs of 1024-sample minibatches at a constant learning
# rate, gamma 0.995 and an entropy bonus of 0.01. Kept to measure against (its speed in
# `massprops bench --train-config small_batch`, its drift in the seed study of
# results/seeds/); configs/train/inertia.yaml is the same recipe, longer.
env_id: MassProps/SaferInertia-v0
env_kwargs:
  observe_estimator: true
n_envs: 16
total_timesteps: 5000000
seed: 0
ppo:
  learning_rate: 0.0003
  n_steps: 256
  batch_size: 1024
  n_epochs: 10
  gamma: 0.995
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
