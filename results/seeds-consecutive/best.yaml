# The best point of sweep 'seeds' (lowest mean ratio to the triple spin-up over 5 seeds), as a training config for massprops train.
env_id: MassProps/SaferInertia-v0
env_kwargs:
  estimate_com: false
  episode_duration: 60.0
  decision_interval: 1.0
  action_mode: discrete
  jet_budget: 30.0
  rate_limit_deg_s: 60.0
  rate_limit_penalty: 10.0
  plant: randomized
  moment_spread: 0.1
  axis_tilt_deg: 10.0
  com_offset_m: 0.02
  estimator: lse
  observe_estimator: true
  reward_mode: lse
  track_information: false
  record_episode: false
  gyro_noise_deg_s: 0.1
  gyro_bias_deg_s:
  - 0.0
  - 0.0
  - 0.0
  gyro_rate_hz: 50.0
  n_substeps: 1
  cond_weight: 0.5
  error_weight: 1.0
  propellant_cost: 0.0
  log10_cond_cap: 8.0
  error_floor_percent: 0.001
  error_cap_percent: 100.0
n_envs: 16
total_timesteps: 5000000
seed: 0
env_seeding: consecutive
ppo:
  learning_rate: 0.0003
  learning_rate_schedule: constant
  n_steps: 256
  batch_size: 1024
  n_epochs: 10
  gamma: 0.995
  gae_lambda: 0.95
  clip_range: 0.2
  ent_coef: 0.01
  vf_coef: 0.5
  max_grad_norm: 0.5
  net_arch:
  - 128
  - 128
  activation_fn: tanh
eval:
  freq: 250000
  n_episodes: 64
  seed: 500000
checkpoint_freq: 1000000
normalize_observations: false
torch_threads: 1
env_threads: 1
time_limit_minutes: 0.0
