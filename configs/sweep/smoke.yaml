# Two tiny trials (seconds of training each): the sweep machinery end to end, not a result.
name: smoke
base: default
seeds: 1
overrides:
  total_timesteps: 2048
  n_envs: 4
  checkpoint_freq: 0
  ppo: {n_steps: 256, batch_size: 256, n_epochs: 2}
  eval: {freq: 1024, n_episodes: 4}
space:
  ppo.learning_rate: {grid: [0.0003, 0.001]}
num_samples: 1
sample_seed: 1
max_concurrent: 2
cpus_per_trial: 1
