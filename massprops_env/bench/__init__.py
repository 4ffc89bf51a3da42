"""The env package's speed measurements, one module per thing measured.

- `envs`: the single env, the native vector env (several sizes, serial kernel, sleeping
  OpenMP workers), the memory of a large vector env and the compiled floor;
- `estimator`: one decision interval's estimator update, compiled and through the API;
- `reference`: the plain scipy/numpy reference step, its speed and agreement with the core;
- `timing`: what they share (work sizes, best-of-N timing, per-layer timers, the machine).

``massprops bench`` (`massprops.bench`) runs them all beside the PPO measurement
(`agents.bench_ppo`), checks the targets and prints the report.
"""
