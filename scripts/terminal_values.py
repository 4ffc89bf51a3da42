"""The critic at the episode's end: for each run folder's final model, the mean value its
critic gives the states of 64 validation episodes (seeds 500000-500063) flown with the
triple spin-up (every one a full 60 s episode) at decisions 0, 30 and 59 and at the last
observation (elapsed fraction 1, where the true value is 0), and the mean reward of the last
ten decisions of the run's own deterministic policy over its episodes that reach the time
limit (nan if none does). A time-limit bootstrap lets the last values drift
(docs/training.md).

    python scripts/terminal_values.py runs/sweeps/recipe/point1_seed0_*/run ...
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np
import torch
import yaml
from run_folders import require_files
from stable_baselines3 import PPO

from agents.rollout import ScriptedPolicy
from massprops_env.vector_env import SaferVectorEnv

EPISODES, FIRST_SEED = 64, 500_000


def _fly(env: SaferVectorEnv, act) -> tuple[list[np.ndarray], np.ndarray, np.ndarray]:
    """The states (each episode's own last observation at its end), rewards (T, N) and which
    episodes reached the time limit, of one episode per env."""
    obs, _ = env.reset(seed=FIRST_SEED)
    states, rewards = [obs.astype(np.float32)], []
    alive = np.ones(env.num_envs, dtype=bool)
    for _ in range(env.config.max_episode_steps):
        obs, reward, terminated, truncated, info = env.step(act(obs))
        state = obs.astype(np.float32)
        for i in np.flatnonzero(terminated | truncated):
            state[i] = info["final_obs"][i]
        states.append(state)
        rewards.append(np.where(alive, reward, np.nan))
        alive &= ~terminated  # a rate-limit end; the time limit keeps an episode counted
        alive &= ~(truncated & (len(rewards) < env.config.max_episode_steps))
    return states, np.array(rewards), alive


def terminal_values(run: Path) -> dict[str, float]:
    """The critic's mean values along the triple spin-up's episodes and the run's own late
    rewards."""
    config = yaml.safe_load((run / "config.yaml").read_text())
    model = PPO.load(run / "final_model.zip", device="cpu")
    env = SaferVectorEnv(num_envs=EPISODES, **config["env_kwargs"], autoreset_mode="SameStep")
    triple = ScriptedPolicy("triple")
    triple.reset(env)
    states, _, _ = _fly(env, lambda obs: triple.act(obs, env))
    with torch.no_grad():
        values = [
            float(model.policy.predict_values(torch.as_tensor(states[t])).mean())
            for t in (0, 30, 59, len(states) - 1)
        ]
    _, rewards, full = _fly(env, lambda obs: model.predict(obs, deterministic=True)[0])
    late = float(np.mean(rewards[-10:, full])) if full.any() else float("nan")
    names = ("V(0)", "V(30)", "V(59)", "V(last obs)")
    return {**dict(zip(names, values, strict=True)), "own late reward": late}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("runs", nargs="+", type=Path, help="run folders with final_model.zip")
    args = parser.parse_args(argv)
    require_files(parser, args.runs, "final_model.zip", "config.yaml")
    torch.set_num_threads(1)
    for run in args.runs:
        row = terminal_values(run)
        print(f"{run}: " + ", ".join(f"{k} {v:.3f}" for k, v in row.items()))
    return 0


if __name__ == "__main__":
    sys.exit(main())
