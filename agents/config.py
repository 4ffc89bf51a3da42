"""Training configuration: frozen, validated dataclasses filled from YAML.

A training YAML holds an env section (``env_id``, ``env_kwargs``, validated by
`massprops_env.config.env_section`) and the run's settings below. Unknown keys and invalid
values raise ValueError naming the file and the field.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Any

from massprops_env.config import (
    CONFIG_DIR,
    check_field_types,
    check_keys,
    config_path,
    env_section,
    read_yaml,
)

DEFAULT_TRAIN_CONFIG = CONFIG_DIR / "train" / "default.yaml"
ACTIVATIONS = ("tanh", "relu")
ENV_SEEDINGS = ("sequence", "consecutive")
"""How a run's seed seeds its training envs (`agents.train.training_env_seeds`)."""
SCHEDULES = ("constant", "linear")


@dataclass(frozen=True)
class PPOParams:
    """stable-baselines3 PPO hyperparameters (its argument names and meanings).

    ``learning_rate_schedule``: "constant", or "linear" (from ``learning_rate`` down to 0 at
    the end of training). ``target_kl``: stop an update's epochs once the approximate KL
    divergence from the rollout's policy passes 1.5 x this (SB3's early stopping; 0: never).
    """

    learning_rate: float = 3e-4
    learning_rate_schedule: str = "constant"
    n_steps: int = 256
    batch_size: int = 1024
    n_epochs: int = 10
    gamma: float = 0.99
    gae_lambda: float = 0.95
    clip_range: float = 0.2
    ent_coef: float = 0.01
    vf_coef: float = 0.5
    max_grad_norm: float = 0.5
    target_kl: float = 0.0
    net_arch: tuple[int, ...] = (128, 128)
    activation_fn: str = "tanh"

    def __post_init__(self) -> None:
        _check_numbers(self)
        for name in ("gamma", "gae_lambda"):
            _require(0 < getattr(self, name) <= 1, name, getattr(self, name), "must lie in (0, 1]")
        _require(self.learning_rate > 0, "learning_rate", self.learning_rate, "must be positive")
        _require(
            self.learning_rate_schedule in SCHEDULES,
            "learning_rate_schedule",
            self.learning_rate_schedule,
            f"must be one of {SCHEDULES}",
        )
        _require(self.clip_range > 0, "clip_range", self.clip_range, "must be positive")
        _require(self.target_kl >= 0, "target_kl", self.target_kl, "must be >= 0 (0: none)")
        arch = self.net_arch
        ok = isinstance(arch, (list, tuple)) and len(arch) > 0
        ok = ok and all(isinstance(w, int) and not isinstance(w, bool) and w > 0 for w in arch)
        _require(ok, "net_arch", arch, "must be a list of positive layer widths")
        object.__setattr__(self, "net_arch", tuple(arch))
        _require(
            self.activation_fn in ACTIVATIONS,
            "activation_fn",
            self.activation_fn,
            f"must be one of {ACTIVATIONS}",
        )

    def sb3_kwargs(self) -> dict[str, Any]:
        """PPO(...) keyword arguments (policy_kwargs included)."""
        import torch

        skip = ("net_arch", "activation_fn", "learning_rate_schedule")
        kwargs = {f.name: getattr(self, f.name) for f in fields(self) if f.name not in skip}
        if self.learning_rate_schedule == "linear":
            kwargs["learning_rate"] = LinearSchedule(self.learning_rate)
        kwargs["target_kl"] = self.target_kl if self.target_kl > 0 else None
        activation = {"tanh": torch.nn.Tanh, "relu": torch.nn.ReLU}[self.activation_fn]
        kwargs["policy_kwargs"] = {"net_arch": list(self.net_arch), "activation_fn": activation}
        return kwargs


@dataclass(frozen=True)
class LinearSchedule:
    """SB3 learning-rate schedule: ``initial`` x the fraction of training left (picklable)."""

    initial: float

    def __call__(self, progress_remaining: float) -> float:
        return self.initial * progress_remaining


@dataclass(frozen=True)
class EvalParams:
    """The evaluation callback that keeps the best model during training.

    Attributes:
        freq: evaluate every this many environment steps (all envs together).
        n_episodes: episodes per evaluation (one batch of that many envs).
        seed: first seed of the validation plants (disjoint from the held-out test seeds).
    """

    freq: int = 100_000
    n_episodes: int = 64
    seed: int = 500_000

    def __post_init__(self) -> None:
        _check_numbers(self)


LAGRANGIAN_KEYS = ("cost_limit", "multiplier_lr", "initial_multiplier")
"""The keys of a training config's ``lagrangian`` section, all required."""


@dataclass(frozen=True)
class LagrangianSettings:
    """The ``lagrangian`` section: PPO-Lagrangian on the env's ``info["cost"]``
    (`agents.lagrangian`).

    Attributes:
        cost_limit: the largest mean episode cost allowed, in [0, 1]: an episode's cost is 0,
            or 1 if the rate limit ended it, so this is the rate of violating episodes.
        multiplier_lr: the dual ascent's step: the multiplier moves by this times (a
            rollout's mean episode cost - ``cost_limit``) after every rollout (> 0; in reward
            units per unit of cost).
        initial_multiplier: the multiplier of the first rollout (>= 0; in reward units per
            unit of cost).
    """

    cost_limit: float
    multiplier_lr: float
    initial_multiplier: float

    def __post_init__(self) -> None:
        _check_numbers(self)
        _require(
            0 <= self.cost_limit <= 1,
            "cost_limit",
            self.cost_limit,
            "must lie in [0, 1] (an episode's cost is 0 or 1)",
        )
        _require(self.multiplier_lr > 0, "multiplier_lr", self.multiplier_lr, "must be positive")
        _require(
            self.initial_multiplier >= 0,
            "initial_multiplier",
            self.initial_multiplier,
            "must be non-negative",
        )


@dataclass(frozen=True)
class TrainConfig:
    """A PPO training run.

    Attributes:
        env_id: registered env id.
        env_kwargs: the env's kwargs (every field, after validation).
        n_envs: parallel envs in the native vector env.
        total_timesteps: environment steps to train for.
        seed: seeds PPO, torch and the training envs (as ``env_seeding`` says).
        env_seeding: "sequence" (default): the training envs' seeds derive from ``seed``
            through ``numpy.random.SeedSequence``, so that runs of nearby seeds share no env
            stream; "consecutive": env i gets ``seed + i`` (SB3's convention; the committed
            results were trained so). See `agents.train.training_env_seeds`. RLlib's trainer
            seeds its env runners itself.
        ppo: PPO hyperparameters.
        eval: the evaluation callback.
        checkpoint_freq: save a checkpoint every this many steps (0: never).
        normalize_observations: wrap in VecNormalize (observations only; the statistics are
            saved in the run folder).
        time_limit_terminal: the episode's time limit ends it as a terminal state, not a
            truncation (no value bootstrap at the last observation; see
            `massprops_env.sb3.SaferSB3VecEnv`): the env's horizon is fixed and its
            observation carries the time, so the time limit is part of the task.
        torch_threads: torch intra-op threads (default 1: the update alternates with the env
            stepping on the same cores; docs/performance.md gives the measurement).
        env_threads: numba threads for stepping the envs (1: they alternate with PPO's update).
        time_limit_minutes: stop training after this much wall time even if fewer than
            ``total_timesteps`` steps were taken (0: no limit); the run is then finished as
            usual (final validation, final model, summary).
        lagrangian: PPO-Lagrangian on the env's cost (`LagrangianSettings`,
            `agents.lagrangian`); None (the section left out): plain PPO on the reward.
    """

    env_id: str
    env_kwargs: dict[str, Any]
    n_envs: int = 16
    total_timesteps: int = 2_000_000
    seed: int = 0
    env_seeding: str = "sequence"
    ppo: PPOParams = field(default_factory=PPOParams)
    eval: EvalParams = field(default_factory=EvalParams)
    checkpoint_freq: int = 500_000
    normalize_observations: bool = False
    time_limit_terminal: bool = False
    torch_threads: int = 1
    env_threads: int = 1
    time_limit_minutes: float = 0.0
    lagrangian: LagrangianSettings | None = None

    def __post_init__(self) -> None:
        _check_numbers(self)
        _require(
            self.lagrangian is None or isinstance(self.lagrangian, LagrangianSettings),
            "lagrangian",
            self.lagrangian,
            "must be a LagrangianSettings or None",
        )
        _require(self.n_envs >= 1, "n_envs", self.n_envs, "must be at least 1")
        _require(
            self.env_seeding in ENV_SEEDINGS,
            "env_seeding",
            self.env_seeding,
            f"must be one of {ENV_SEEDINGS}",
        )
        _require(
            self.total_timesteps >= 1, "total_timesteps", self.total_timesteps, "must be positive"
        )
        _require(self.torch_threads >= 1, "torch_threads", self.torch_threads, "must be at least 1")
        _require(self.env_threads >= 1, "env_threads", self.env_threads, "must be at least 1")
        _require(
            self.time_limit_minutes >= 0,
            "time_limit_minutes",
            self.time_limit_minutes,
            "must be non-negative (0: none)",
        )

    def as_dict(self) -> dict[str, Any]:
        """YAML-friendly form (what the run folder freezes)."""
        out = dataclasses.asdict(self)
        out["ppo"]["net_arch"] = list(self.ppo.net_arch)
        if self.lagrangian is None:  # a plain run's frozen config has no such section
            del out["lagrangian"]
        return out


def _require(ok: bool, name: str, value: Any, why: str) -> None:
    if not ok:
        raise ValueError(f"{name}={value!r}: {why}")


def _check_numbers(obj: Any) -> None:
    check_field_types(obj, int_minimum=0)


def _section(cls, data: Any, name: str):
    if data is None:
        return cls()
    if not isinstance(data, dict):
        raise ValueError(f"{name} must be a mapping, got {data!r}")
    check_keys(data, {f.name for f in fields(cls)}, f"key in {name}")
    return cls(**data)


def _lagrangian_section(data: Any) -> LagrangianSettings | None:
    """The ``lagrangian`` section (None when left out or null); every key is required."""
    if data is None:
        return None
    if not isinstance(data, dict):
        raise ValueError(f"lagrangian must be a mapping, got {data!r}")
    check_keys(data, set(LAGRANGIAN_KEYS), "key in lagrangian")
    missing = [key for key in LAGRANGIAN_KEYS if key not in data]
    if missing:
        raise ValueError(
            f"lagrangian: missing key {missing[0]!r} (it needs {', '.join(LAGRANGIAN_KEYS)})"
        )
    try:
        return LagrangianSettings(**data)
    except ValueError as error:
        raise ValueError(f"lagrangian: {error}") from None


def parse_train_config(data: dict[str, Any], source: str = "config") -> TrainConfig:
    """Validate a training mapping (as read from YAML)."""
    top = {f.name for f in fields(TrainConfig)}
    try:
        check_keys(data, top, "key")
        env_id, env_kwargs = env_section(
            {k: data[k] for k in ("env_id", "env_kwargs") if k in data}, source
        )
        sections = ("env_id", "env_kwargs", "ppo", "eval", "lagrangian")
        rest = {k: v for k, v in data.items() if k not in sections}
        return TrainConfig(
            env_id=env_id,
            env_kwargs=env_kwargs,
            ppo=_section(PPOParams, data.get("ppo"), "ppo"),
            eval=_section(EvalParams, data.get("eval"), "eval"),
            lagrangian=_lagrangian_section(data.get("lagrangian")),
            **rest,
        )
    except ValueError as error:
        message = str(error)
        raise ValueError(
            message if message.startswith(source) else f"{source}: {message}"
        ) from None


def load_train_config(
    path: str | Path | None = None, overrides: dict[str, Any] | None = None
) -> TrainConfig:
    """Load a training YAML (the default config if None), then apply ``overrides``.

    ``overrides`` maps top-level keys (``total_timesteps``, ``seed``, ``n_envs``, ``env_id``)
    to values and ``env_kwargs`` to a mapping merged over the file's.
    """
    path = config_path(path, "train") if path is not None else DEFAULT_TRAIN_CONFIG
    data = read_yaml(path)
    for key, value in (overrides or {}).items():
        if key == "env_kwargs":
            data["env_kwargs"] = {**(data.get("env_kwargs") or {}), **value}
        else:
            data[key] = value
    return parse_train_config(data, str(path))


def set_threads(config: TrainConfig) -> None:
    """One torch and one numba thread by default: PPO's update and the env's step alternate,
    and on two cores a second thread each only adds contention (spinning OpenMP workers)."""
    import numba
    import torch

    torch.set_num_threads(config.torch_threads)
    numba.set_num_threads(min(config.env_threads, numba.config.NUMBA_NUM_THREADS))
