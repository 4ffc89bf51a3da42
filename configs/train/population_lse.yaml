# The population policy with the onboard estimator's reward: as
# configs/train/population_information.yaml (the crew population, the rate shield, the
# rates and the running estimate observed, 44 minutes of wall time) with the "lse" reward
# (the onboard LSE's progress) of configs/train/inertia.yaml. Best model by the validation
# plants' median eps(I).
env_id: MassProps/SaferInertia-v0
env_kwargs:
  plant: population
  rate_shield: true
  observe_estimator: true
n_envs: 16
total_timesteps: 50000000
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
time_limit_minutes: 44
