"""How stochastic a trained policy still is: for each run folder's model (final_model.zip, or
best_model.zip with --best), the mean entropy of its action distribution (nats) and the mean
probability of its most likely action, over the states its own deterministic policy visits in
64 validation episodes (seeds 500000-500063). The deterministic policy is what evaluation
flies; a high entropy means training flew a different one (docs/training.md).

    python scripts/policy_entropy.py results/default_seeds/seed*/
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

from massprops_env.vector_env import SaferVectorEnv

EPISODES, FIRST_SEED = 64, 500_000


def policy_entropy(run: Path, model_name: str = "final_model.zip") -> dict[str, float]:
    """Mean entropy (nats) and mean top-action probability along the deterministic policy's
    own validation episodes."""
    config = yaml.safe_load((run / "config.yaml").read_text())
    model = PPO.load(run / model_name, device="cpu")
    env = SaferVectorEnv(num_envs=EPISODES, **config["env_kwargs"], autoreset_mode="SameStep")
    obs, _ = env.reset(seed=FIRST_SEED)
    alive = np.ones(EPISODES, dtype=bool)
    entropy, top = [], []
    for _ in range(env.config.max_episode_steps):
        with torch.no_grad():
            dist = model.policy.get_distribution(torch.as_tensor(obs, dtype=torch.float32))
            probs = dist.distribution.probs.numpy()
        entropy.append(-(probs * np.log(np.clip(probs, 1e-12, None))).sum(axis=1)[alive])
        top.append(probs.max(axis=1)[alive])
        obs, _, terminated, truncated, _ = env.step(probs.argmax(axis=1))
        alive &= ~(terminated | truncated)
        if not alive.any():
            break
    return {
        "entropy": float(np.concatenate(entropy).mean()),
        "top prob": float(np.concatenate(top).mean()),
    }


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("runs", nargs="+", type=Path, help="run folders with config.yaml")
    parser.add_argument("--best", action="store_true", help="best_model.zip, not final_model.zip")
    args = parser.parse_args(argv)
    model_name = "best_model.zip" if args.best else "final_model.zip"
    require_files(parser, args.runs, model_name, "config.yaml")
    torch.set_num_threads(1)
    for run in args.runs:
        row = policy_entropy(run, model_name)
        print(f"{run}: entropy {row['entropy']:.3f} nats, top prob {row['top prob']:.3f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
