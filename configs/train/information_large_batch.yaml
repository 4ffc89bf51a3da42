# The default recipe (configs/train/default.yaml: 128 envs x 64 steps, four epochs of 2048-sample
# minibatches, the learning rate 1e-3 annealed to zero, gamma = 1 with a terminal time limit)
# on the information reward of configs/train/inertia_information.yaml, to see whether the
# default's recipe carries over (docs/training.md#the-information-and-population-recipes).
# 4M steps; best model by the validation plants' median Cramér-Rao bound.
env_id: MassProps/SaferInertia-v0
env_kwargs:
  observe_estimator: true
  reward_mode: crlb
n_envs: 128
total_timesteps: 4000000
seed: 0
ppo:
  learning_rate: 0.001
  learning_rate_schedule: linear
  n_steps: 64
  batch_size: 2048
  n_epochs: 4
  gamma: 1.0
  gae_lambda: 0.95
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
checkpoint_freq: 1000000
normalize_observations: false
time_limit_terminal: true
torch_threads: 1
env_threads: 1
