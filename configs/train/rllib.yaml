# RLlib's PPO (massprops train configs/train/rllib.yaml --trainer rllib) on the default run's
# env and hyperparameters, with the same 4096-step batch cut differently: 64 envs x 64 steps
# instead of 16 x 256. RLlib's env runner does Python bookkeeping per env and step, which a
# wider batch of envs amortizes (about 1.7x the steps/s of 16 envs here); episodes are 60
# steps, so 64-step fragments still hold whole episodes. Stopped at 20 minutes here.
env_id: MassProps/SaferInertia-v0
env_kwargs:
  observe_estimator: true
n_envs: 64
total_timesteps: 5000000
time_limit_minutes: 20
seed: 0
ppo:
  learning_rate: 0.0003
  n_steps: 64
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
checkpoint_freq: 0
normalize_observations: false
torch_threads: 1
env_threads: 1
