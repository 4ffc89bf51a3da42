# The posterior-trained policy of the flight world (results/flight_information): the inertia
# env in the flight preset's world (configs/env/flight.yaml: jet, gyro and environment errors
# drawn afresh every episode) with the "posterior" reward: the decrease of log10 of the
# posterior (Van Trees) bound of the data so far, the mean over posterior_I and
# posterior_shape, with the flight preset's error bounds as Gaussian priors on the
# calibration (priors left unset: the world's own bounds). That is the bound no estimator
# beats when the jets and the gyro are uncertain, so the policy learns the maneuver that
# leaves the least to it rather than the one that flatters the clean Cramér-Rao bound. The
# recipe of configs/train/inertia_information.yaml otherwise; best model by the validation
# plants' median posterior bound. Stopped at 44 minutes of wall time (the step count is what
# that allows: following the posterior as well nearly halves the env's speed again, 9 400
# against 16 800 steps/s for the single env with the information alone here).
env_id: MassProps/SaferInertia-v0
env_kwargs:
  observe_estimator: true
  reward_mode: posterior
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
total_timesteps: 20000000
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
