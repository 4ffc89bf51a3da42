"""A short PPO run of a training config's recipe (the default config unless told), on its own
wrapper stack: training steps per second and where the wall time goes (the env, the rollout
collection around it, the PPO update)."""

from __future__ import annotations

import time
from typing import Any

import numba

from massprops.bench.timing import Sizes, timing
from massprops_env.core.engine import kernel


def _timed_vec_env(venv):
    """``venv`` (an SB3 VecEnv) wrapped so that its ``seconds`` add up the wall time of its
    reset/step_async/step_wait."""
    from stable_baselines3.common.vec_env import VecEnvWrapper

    class TimedVecEnv(VecEnvWrapper):
        """Adds up the wall time of reset/step_async/step_wait of the wrapped VecEnv."""

        def __init__(self, venv):
            super().__init__(venv)
            self.seconds = 0.0

        def reset(self):
            start = time.perf_counter()
            try:
                return self.venv.reset()
            finally:
                self.seconds += time.perf_counter() - start

        def step_async(self, actions):
            start = time.perf_counter()
            self.venv.step_async(actions)
            self.seconds += time.perf_counter() - start

        def step_wait(self):
            start = time.perf_counter()
            try:
                return self.venv.step_wait()
            finally:
                self.seconds += time.perf_counter() - start

    return TimedVecEnv(venv)


def _ppo_kwargs(config, sizes: Sizes) -> dict[str, Any]:
    """The training config's PPO arguments, with ``sizes``' rollout length if it sets one."""
    kwargs = config.ppo.sb3_kwargs()
    if sizes.ppo_n_steps is not None:
        kwargs["n_steps"] = sizes.ppo_n_steps
        kwargs["batch_size"] = min(kwargs["batch_size"], sizes.ppo_n_steps * config.n_envs)
    return kwargs


def _profile_share(totals: dict[str, float], env_seconds: float, wall: float) -> dict[str, float]:
    """The share of the run's ``wall`` time (s) in each layer, from the timed ``totals`` and
    the env's ``env_seconds``."""
    return {
        "env: compiled kernel": totals["kernel"] / wall,
        "env: SaferVectorEnv/EpisodeBatch Python": (totals["vector_step"] - totals["kernel"])
        / wall,
        "env: SB3 adapter (per-env info dicts), VecMonitor, resets": (
            env_seconds - totals["vector_step"]
        )
        / wall,
        "PPO updates (train)": totals["train"] / wall,
        "rollout collection outside the env (policy forward, buffer)": (
            wall - env_seconds - totals["train"]
        )
        / wall,
    }


def bench_ppo(sizes: Sizes, train_config: str | None = None) -> dict[str, Any]:
    """A short PPO run with ``train_config`` (a name of configs/train/ or a path; None: the
    default): its steps per second and the split of its wall time."""
    import torch
    from stable_baselines3 import PPO

    from agents.config import load_train_config
    from agents.train import build_training_env

    config = load_train_config(train_config)
    saved_threads = torch.get_num_threads(), numba.get_num_threads()
    torch.set_num_threads(config.torch_threads)
    numba.set_num_threads(config.env_threads)
    try:
        kwargs = _ppo_kwargs(config, sizes)
        venv = _timed_vec_env(build_training_env(config))  # the training's own wrapper stack
        model = PPO("MlpPolicy", venv, seed=config.seed, device="cpu", verbose=0, **kwargs)
        totals: dict[str, float] = {}
        timesteps = sizes.ppo_rollouts * config.n_envs * kwargs["n_steps"]
        with (
            timing(model, "train", totals, "train"),
            timing(venv.unwrapped.vector_env, "step", totals, "vector_step"),
            timing(kernel, "step_serial", totals, "kernel"),
            timing(kernel, "step_parallel", totals, "kernel"),
        ):
            start = time.perf_counter()
            model.learn(total_timesteps=timesteps)
            wall = time.perf_counter() - start
        venv.close()
    finally:
        torch.set_num_threads(saved_threads[0])
        numba.set_num_threads(saved_threads[1])
    return {
        "env_time_fraction": venv.seconds / wall,
        "steps_per_s": model.num_timesteps / wall,
        "timesteps": int(model.num_timesteps),
        "wall_s": wall,
        "train_config": train_config or "default",
        "n_envs": config.n_envs,
        "batch_size": kwargs["batch_size"],
        "n_epochs": kwargs["n_epochs"],
        "n_steps": kwargs["n_steps"],
        "torch_threads": config.torch_threads,
        "env_threads": config.env_threads,
        "profile_share": _profile_share(totals, venv.seconds, wall),
    }
