"""``massprops train --trainer rllib``: RLlib's PPO on the same env, YAML and validation.

RLlib builds the env itself, unchanged, through its registered id
(``"massprops_env:MassProps/SaferInertia-v0"``) and the native vector env
(``gym_env_vectorize_mode="vector_entry_point"``) in NEXT_STEP autoreset, the convention of
RLlib's env runner. The training YAML means what it means for SB3 (`TRAINING_KEYS` maps
each PPO field to RLlib's); validation (`agents.validation.Validator`) scores the
deterministic policy on the same plants as an SB3 run, so the two trainers' curves and
run folders compare directly.

A run folder holds config.yaml, command.txt, evaluations.npz, training_curve.png,
summary.json, ``best_module/`` (the RLModule of the best validation; what
``massprops evaluate RUN`` loads) and ``final_checkpoint/`` (the whole algorithm, as
``Algorithm.from_checkpoint`` restores it).

``ray[rllib]`` pins gymnasium exactly (ray 2.61: gymnasium==1.2.2), so it lives in its own
extra and virtual environment; nothing here imports Ray before a run starts.
"""

from __future__ import annotations

import functools
import json
import time
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from agents.config import TrainConfig

RLLIB_HINT = (
    "the RLlib trainer needs the rllib extra, in a virtual environment of its own because "
    "ray[rllib] pins gymnasium: python -m pip install -c constraints.txt -e '.[rllib]'"
)
MODULE_PATH = Path("learner_group") / "learner" / "rl_module" / "default_policy"
TRAINING_KEYS = {
    # PPOParams field -> PPOConfig.training argument (SB3 meaning kept)
    "learning_rate": "lr",
    "n_epochs": "num_epochs",
    "batch_size": "minibatch_size",
    "gamma": "gamma",
    "gae_lambda": "lambda_",
    "clip_range": "clip_param",
    "ent_coef": "entropy_coeff",
    "vf_coef": "vf_loss_coeff",
    "max_grad_norm": "grad_clip",
}


def require_rllib() -> None:
    """A ValueError with the install command if RLlib cannot be imported here."""
    try:
        import ray.rllib  # noqa: F401
    except ImportError as error:
        raise ValueError(f"{RLLIB_HINT} ({error})") from None


@functools.cache
def sb3_initialized_module_class():
    """RLlib's default PPO module, initialised as SB3's MlpPolicy is (orthogonal weights:
    gain sqrt(2) in the hidden layers, 0.01 on the policy head so that the first policy is
    near uniform, 1 on the value head; zero biases). RLlib's catalog ignores the head
    initializer options, hence a subclass, defined on first use so that importing this
    module needs no Ray."""
    import torch
    from ray.rllib.algorithms.ppo.torch.default_ppo_torch_rl_module import (
        DefaultPPOTorchRLModule,
    )

    class SB3InitPPOTorchRLModule(DefaultPPOTorchRLModule):
        def setup(self):
            super().setup()
            for part, gain in ((self.encoder, 2**0.5), (self.pi, 0.01), (self.vf, 1.0)):
                for layer in part.modules():
                    if isinstance(layer, torch.nn.Linear):
                        torch.nn.init.orthogonal_(layer.weight, gain=gain)
                        torch.nn.init.zeros_(layer.bias)

    SB3InitPPOTorchRLModule.__qualname__ = "SB3InitPPOTorchRLModule"
    return SB3InitPPOTorchRLModule


def __getattr__(name: str):
    # Checkpoints name the module class agents.rllib_trainer.SB3InitPPOTorchRLModule; it
    # is defined on first use so that importing this module needs no Ray.
    if name == "SB3InitPPOTorchRLModule":
        return sb3_initialized_module_class()
    raise AttributeError(name)


def algorithm_config(config: TrainConfig, env_runners: int = 0):
    """RLlib's PPOConfig for ``config``: one learner in this process; ``env_runners`` remote
    samplers (0: sample in this process, which spares a small machine the remote workers'
    hand-offs)."""
    from ray.rllib.algorithms.ppo import PPOConfig
    from ray.rllib.core.rl_module.default_model_config import DefaultModelConfig
    from ray.rllib.core.rl_module.rl_module import RLModuleSpec

    if config.normalize_observations:
        raise ValueError("normalize_observations=True: not supported by the RLlib trainer")
    if config.time_limit_terminal:
        raise ValueError(
            "time_limit_terminal=True: RLlib's env runner bootstraps a truncated episode "
            "itself; set it to false for --trainer rllib"
        )
    if config.lagrangian is not None:
        raise ValueError(
            "lagrangian: PPO-Lagrangian is an SB3 callback; not supported by --trainer rllib"
        )
    if config.ppo.target_kl > 0:
        raise ValueError(
            f"ppo.target_kl={config.ppo.target_kl}: SB3's KL early stopping has no RLlib "
            "counterpart; set it to 0 for --trainer rllib"
        )
    ppo = config.ppo
    training = {rllib: getattr(ppo, ours) for ours, rllib in TRAINING_KEYS.items()}
    if ppo.learning_rate_schedule == "linear":  # [[timestep, value], ...], interpolated
        training["lr"] = [[0, ppo.learning_rate], [config.total_timesteps, 0.0]]
    samplers = max(env_runners, 1)
    return (
        PPOConfig()
        .environment(
            env=f"massprops_env:{config.env_id}",
            env_config={**config.env_kwargs, "autoreset_mode": "NextStep"},
        )
        .env_runners(
            num_env_runners=env_runners,
            num_envs_per_env_runner=config.n_envs,
            gym_env_vectorize_mode="vector_entry_point",
            rollout_fragment_length=ppo.n_steps,
        )
        .training(
            **training,
            train_batch_size_per_learner=ppo.n_steps * config.n_envs * samplers,
            grad_clip_by="global_norm",  # as SB3's clip_grad_norm_
            use_kl_loss=False,  # SB3's PPO has no KL penalty, only the clipped objective
            vf_clip_param=float("inf"),  # nor a clipped value loss (clip_range_vf=None)
        )
        .rl_module(
            rl_module_spec=RLModuleSpec(
                module_class=sb3_initialized_module_class(),
                model_config=DefaultModelConfig(
                    fcnet_hiddens=list(ppo.net_arch),
                    fcnet_activation=ppo.activation_fn,
                    vf_share_layers=False,  # SB3's MlpPolicy: separate actor and critic nets
                ),
            )
        )
        .learners(num_learners=0)
        .debugging(seed=config.seed)
    )


class RLlibPolicy:
    """An RLlib RLModule as an `agents.rollout.Policy`: deterministic (the most likely
    action of each categorical), on the env's raw observations."""

    def __init__(self, module: Any, name: str = "rllib"):
        self.module = module
        self.name = name
        space = module.action_space
        self.splits = list(np.cumsum(space.nvec))[:-1] if hasattr(space, "nvec") else None

    def reset(self, env) -> None:
        pass

    def act(self, obs: np.ndarray, env) -> np.ndarray:
        import torch

        with torch.no_grad():
            logits = self.module.forward_inference({"obs": torch.as_tensor(obs)})
        logits = logits["action_dist_inputs"].numpy()
        if self.splits is None:
            return logits.argmax(axis=-1)
        return np.stack([part.argmax(axis=-1) for part in np.split(logits, self.splits, -1)], -1)


def rllib_module_path(path: Path) -> Path | None:
    """The RLModule folder of an RLlib run folder (its best module, else the final
    checkpoint's), of an algorithm checkpoint, or of a module checkpoint; None if ``path``
    is none of these."""
    for candidate in (
        path / "best_module",
        path / "final_checkpoint" / MODULE_PATH,
        path / MODULE_PATH,
        path,
    ):
        if (candidate / "module_state.pkl").exists():
            return candidate
    return None


def load_rllib_policy(path: Path, name: str) -> RLlibPolicy:
    """The policy of an RLlib run folder or checkpoint (see `rllib_module_path`)."""
    require_rllib()
    from ray.rllib.core.rl_module.rl_module import RLModule

    folder = rllib_module_path(path)
    if folder is None:
        raise ValueError(f"{str(path)!r} holds no RLlib module checkpoint")
    # RLlib reads checkpoints through pyarrow, which takes absolute paths only.
    return RLlibPolicy(RLModule.from_checkpoint(str(folder.resolve())), name=name)


def train_rllib(
    config: TrainConfig,
    run_dir: Path,
    command: str | None = None,
    env_runners: int = 0,
    address: str | None = None,
) -> Path:
    """Train RLlib's PPO as ``config`` says into ``run_dir``; returns the final checkpoint."""
    require_rllib()
    from agents.config import set_threads
    from agents.ray_cluster import connect
    from agents.validation import Validator, write_training_curve

    set_threads(config)
    connect(address)
    run_dir.mkdir(parents=True, exist_ok=True)
    (run_dir / "config.yaml").write_text(yaml.safe_dump(config.as_dict(), sort_keys=False))
    (run_dir / "command.txt").write_text((command or "") + "\n")
    algo = algorithm_config(config, env_runners).build_algo()
    validator = Validator(config, run_dir)
    started = time.perf_counter()
    limit = 60.0 * config.time_limit_minutes if config.time_limit_minutes > 0 else np.inf
    steps, next_validation, returns = 0, config.eval.freq, []

    def validate() -> None:
        module = algo.get_module()
        _, improved = validator.evaluate(RLlibPolicy(module), steps)
        if improved:
            module.save_to_path(str((run_dir / "best_module").resolve()))

    while steps < config.total_timesteps and time.perf_counter() - started < limit:
        result = algo.train()
        steps = int(result["num_env_steps_sampled_lifetime"])
        episode_return = result.get("env_runners", {}).get("episode_return_mean")
        if episode_return is not None and np.isfinite(episode_return):
            returns.append((steps, float(episode_return)))
        while steps >= next_validation:
            next_validation += config.eval.freq
            if steps < config.total_timesteps:  # the final one follows the loop
                validate()
    validate()
    seconds = time.perf_counter() - started
    final = algo.save_to_path(str((run_dir / "final_checkpoint").resolve()))
    algo.stop()
    write_training_curve(run_dir, config)
    summary = {
        "trainer": "rllib",
        "timesteps": steps,
        "wall_seconds": round(seconds, 1),
        "steps_per_second": round(steps / seconds, 1),
        "stopped_by_time_limit": bool(steps < config.total_timesteps),
        "best_validation_score": validator.best,
        "episode_return_mean": returns,
    }
    (run_dir / "summary.json").write_text(json.dumps(summary, indent=2) + "\n")
    return Path(final)
