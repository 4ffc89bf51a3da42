# The population policy: the inertia env on the crew population (plant: population, every
# episode a new crew member of any size, posture and load; core.population), flown under the
# rate shield (every command that could take any member past 60 deg/s is flown as a coast),
# with the "information" reward (the decrease of log10 of the Cramér-Rao bound of the data so
# far) and the recipe of configs/train/inertia_information.yaml otherwise. The observation
# keeps what a closed loop needs to adapt to the body it flies: the rates and the running
# estimate with its SDs (observe_estimator). Best model by the validation plants' median
# bound (population plants, seeds 500000+). Stopped by the 44-minute wall-time limit: the
# step count is only an upper bound.
env_id: MassProps/SaferInertia-v0
env_kwargs:
  plant: population
  rate_shield: true
  observe_estimator: true
  reward_mode: crlb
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
