# The committed robust inertia policy (results/robust): the inertia run (configs/train/
# inertia.yaml) trained on the flight preset's world (configs/env/flight.yaml: jet, gyro and
# environment errors drawn per episode, domain randomization), stopped at 44 minutes.
env_id: MassProps/SaferInertia-v0
env_kwargs:
  observe_estimator: true
  # configs/env/flight.yaml's values (tests/test_config.py checks that they agree)
  thrust_error: 0.05
  jet_misalignment_deg: 1.0
  gyro_bias_range_deg_s: 0.05
  gyro_scale_error: 0.01
  gyro_misalignment_deg: 0.5
  gyro_quantization_deg_s: 0.025
  gravity_gradient_torque_nm: 7.6e-5
  aero_torque_nm: 7.0e-4
  solar_torque_nm: 5.0e-6
n_envs: 16
total_timesteps: 14000000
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
