"""Training PPO (stable-baselines3) on the native vector env, from a YAML config: the library
behind ``massprops train`` (``massprops.commands.train``).

The whole wrapper stack, in one place (`build_training_env`):

    SaferVectorEnv(N)  ->  SaferSB3VecEnv  ->  VecMonitor  [->  LagrangianVecEnv]
        [->  VecNormalize(obs)]

(`agents.lagrangian.LagrangianVecEnv` only with a ``lagrangian`` config section: PPO-Lagrangian.)

A run folder holds the frozen config (config.yaml), the exact command (command.txt), the
manifest (massprops.json), the final and best models, periodic checkpoints, TensorBoard logs,
the validation curve (evaluations.npz, training_curve.png) and VecNormalize statistics if used.

Seeding: PPO (torch, its action sampling) takes the run's ``seed``; the training envs take
`training_env_seeds` (see there: independent streams per run and env, by default).
"""

from __future__ import annotations

import json
import shutil
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from agents.config import ENV_SEEDINGS, TrainConfig, set_threads
from agents.policy_files import save_observation_statistics
from agents.run_folder import check_folder_command, portable_path, write_manifest
from agents.validation import write_training_curve

TRAINING_SEED_OFFSET = 2**32
"""Training env seeds (``env_seeding: sequence``) lie in [2^32, 2^33): above every plant seed
the evaluation uses (held-out test plants 100000+, validation plants ``eval.seed`` = 500000+,
the open-loop optimizer's training plants 900000+), so a training stream is never one of
theirs."""


def training_env_seeds(
    seed: int, n_envs: int, env_seeding: str = "sequence", resumed_at: int = 0
) -> list[int]:
    """The reset seed of each training env of a run with seed ``seed``.

    ``"sequence"`` (the default): ``numpy.random.SeedSequence(seed)`` generates ``n_envs``
    32-bit words, offset by `TRAINING_SEED_OFFSET`. Runs with seeds s and s + 1 then share no
    env stream: SB3's own convention (env i gets s + i) would give them ``n_envs - 1`` streams
    in common, so five seeds of a 16-env run would train on largely the same plants and noise.
    A resumed run (``resumed_at`` > 0 steps already trained) draws new streams from
    ``SeedSequence(seed, spawn_key=(resumed_at,))`` instead of replaying the first plants.

    ``"consecutive"``: env i gets ``seed + i`` (SB3's convention, also what
    `massprops_env.sb3.SaferSB3VecEnv.seed` does for users who seed the adapter themselves);
    the committed results were trained this way, so their configs ask for it.
    """
    if env_seeding not in ENV_SEEDINGS:
        raise ValueError(f"env_seeding={env_seeding!r}: must be one of {ENV_SEEDINGS}")
    if env_seeding == "consecutive":
        return [seed + i for i in range(n_envs)]
    spawn_key = (resumed_at,) if resumed_at > 0 else ()
    sequence = np.random.SeedSequence(seed, spawn_key=spawn_key)
    words: list[int] = []
    drawn = 0
    while len(words) < n_envs:  # 32-bit words may repeat (about 1 in 10^7 for 16 envs)
        drawn = max(2 * n_envs, 2 * drawn)
        words = list(dict.fromkeys(int(w) for w in sequence.generate_state(drawn)))
    return [TRAINING_SEED_OFFSET + w for w in words[:n_envs]]


def seed_training_env(venv, config: TrainConfig, resumed_at: int = 0) -> list[int]:
    """Make the next reset of ``venv`` (the stack of `build_training_env`) seed its envs with
    `training_env_seeds`. PPO's constructor and ``PPO.load`` seed the env SB3's way (s + i),
    so this is called after them."""
    seeds = training_env_seeds(config.seed, venv.num_envs, config.env_seeding, resumed_at)
    venv.unwrapped.seed_each(seeds)
    return seeds


def build_training_env(config: TrainConfig, n_envs: int | None = None, seed: int | None = None):
    """The SB3 VecEnv a run trains on (see the module docstring for the stack), seeded as
    `seed_training_env` says (``seed`` in place of the config's, if given)."""
    from stable_baselines3.common.vec_env import VecMonitor

    from massprops_env.sb3 import make_sb3_vec_env

    # PPO reads no env info beyond terminal_observation and TimeLimit.truncated (always
    # there): copying the rest into 16 dicts a step would only cost time. PPO-Lagrangian
    # reads the step's cost too.
    venv = make_sb3_vec_env(
        config.env_id,
        n_envs or config.n_envs,
        info_keys=() if config.lagrangian is None else ("cost",),
        time_limit_terminal=config.time_limit_terminal,
        **config.env_kwargs,
    )
    venv = VecMonitor(venv)
    if config.lagrangian is not None:  # above VecMonitor: it logs the unpenalized returns
        from agents.lagrangian import LagrangianVecEnv

        venv = LagrangianVecEnv(venv, config.lagrangian.initial_multiplier)
    seed_training_env(venv, config if seed is None else _with_seed(config, seed))
    return venv


def _with_seed(config: TrainConfig, seed: int) -> TrainConfig:
    import dataclasses

    return dataclasses.replace(config, seed=seed)


def make_validation_callback(
    config: TrainConfig, run_dir: Path, vecnormalize=None, on_evaluation=None, validator=None
):
    """Every ``eval.freq`` steps, score the deterministic policy on the validation plants
    (`agents.validation.Validator`) and keep the best as best_model.zip.

    ``on_evaluation``, if given, is called after every evaluation with a dict of its results
    (timesteps, eps_I_median, eps_R_median, crlb medians, score, best_score, improved, the
    mean return of the last training episodes and the best model's path) and the model: a
    sweep's trial reports them to Ray Tune and checkpoints the model.
    """
    from stable_baselines3.common.callbacks import BaseCallback

    from agents.rollout import SB3Policy
    from agents.validation import Validator

    class _Validation(BaseCallback):
        def __init__(self):
            super().__init__()
            self.validator = validator or Validator(config, run_dir)
            self.every = max(config.eval.freq // config.n_envs, 1)

        @property
        def best(self) -> float:
            return self.validator.best

        def _on_step(self) -> bool:
            if self.n_calls % self.every == 0:
                self.evaluate()
            return True

        def evaluate(self, final: bool = False) -> float:
            obs_rms = vecnormalize.obs_rms if vecnormalize is not None else None
            record, improved = self.validator.evaluate(
                SB3Policy(self.model, obs_rms=obs_rms), self.num_timesteps
            )
            self.logger.record("eval/eps_I_median", record["eps_I_median"])
            if not np.isnan(record["eps_R_median"]):
                self.logger.record("eval/eps_R_median", record["eps_R_median"])
            self.logger.record("eval/rate_violations", self.validator.rate_violations)
            if improved:
                self.model.save(run_dir / "best_model.zip")
                if vecnormalize is not None:
                    vecnormalize.save(str(run_dir / "best_vecnormalize.pkl"))
                    save_observation_statistics(vecnormalize, run_dir / "best_vecnormalize.npz")
            if on_evaluation is not None:
                returns = [e["r"] for e in self.model.ep_info_buffer or []]
                on_evaluation(
                    {
                        **record,
                        "best_score": self.best,
                        "improved": improved,
                        "final": final,
                        "episode_return_mean": float(np.mean(returns)) if returns else 0.0,
                        "best_model": str(run_dir / "best_model.zip"),
                    },
                    self.model,
                )
            return record["score"]

    return _Validation()


def make_progress_callback(progress: Callable[[int, int, str], None], total: int):
    """A callback that reports the steps trained to ``progress(done, total, label)`` after
    every rollout (the label: the last validation's median eps(I))."""
    from stable_baselines3.common.callbacks import BaseCallback

    class _Progress(BaseCallback):
        label = ""

        def _on_training_start(self) -> None:
            progress(self.num_timesteps, total, self.label)

        def _on_rollout_end(self) -> None:
            progress(min(self.num_timesteps, total), total, self.label)

        def _on_step(self) -> bool:
            return True

    return _Progress()


def train(
    config: TrainConfig,
    run_dir: Path,
    command: str | None = None,
    resume: Path | None = None,
    progress_bar: bool = False,
    on_evaluation=None,
    progress: Callable[[int, int, str], None] | None = None,
) -> dict[str, Any]:
    """Train PPO as ``config`` says into ``run_dir``; returns the run's summary (also in
    summary.json): timesteps, wall_seconds, steps_per_second, stopped_by_time_limit,
    best_validation_score, resumed_from_timesteps (0 for a fresh run), the training envs'
    seeds (env_seeding, training_env_seeds) and the final model's path; with a
    ``lagrangian`` section also the final Lagrange multiplier (lagrange_multiplier).

    ``resume``: a model .zip or a run folder (its final model, else its newest checkpoint) to
    continue from; the validation history and best model of that folder carry over, and the
    envs draw new streams (`training_env_seeds`). ``progress``: called as
    ``progress(steps, total_timesteps, label)`` after every rollout. ``progress_bar``: SB3's
    own bar instead. ``on_evaluation``: see `make_validation_callback`."""
    from stable_baselines3.common.callbacks import CallbackList

    from agents.validation import Validator

    if resume is not None:
        check_folder_command(resume_dir(resume), "train")
        resume_model(resume)  # a clear error before any work
    set_threads(config)
    _start_run_folder(config, run_dir, command)
    venv, vecnormalize = _training_env(config, resume)
    validator = Validator(config, run_dir)
    model, done_before, remaining = _model(config, venv, run_dir, resume, validator)
    env_seeds = seed_training_env(venv, config, resumed_at=done_before)  # PPO seeded s + i
    reporter = None
    if progress is not None:
        reporter = make_progress_callback(progress, config.total_timesteps)

    def evaluated(record: dict[str, Any], model) -> None:
        if reporter is not None:  # the progress line names the last validation
            reporter.label = f"validation median ε(I) {record['eps_I_median']:.3g} %"
        if on_evaluation is not None:
            on_evaluation(record, model)

    validation = make_validation_callback(config, run_dir, vecnormalize, evaluated, validator)
    callbacks = [validation] if reporter is None else [validation, reporter]
    callbacks += _stopping_and_checkpoint_callbacks(config, run_dir)
    lagrangian = _lagrangian_callback(config)  # None for plain PPO
    if lagrangian is not None:
        callbacks.append(lagrangian)
    start = time.perf_counter()
    model.learn(
        total_timesteps=remaining,
        callback=CallbackList(callbacks),
        progress_bar=progress_bar,
        reset_num_timesteps=resume is None,
        tb_log_name="ppo",
    )
    validation.evaluate(final=True)  # the final model is a candidate for best too
    seconds = time.perf_counter() - start
    model.save(run_dir / "final_model.zip")
    if vecnormalize is not None:
        vecnormalize.save(str(run_dir / "vecnormalize.pkl"))
        save_observation_statistics(vecnormalize, run_dir / "vecnormalize.npz")  # no pickle
    write_training_curve(run_dir, config)
    summary = {
        "timesteps": int(model.num_timesteps),
        "wall_seconds": round(seconds, 1),
        "steps_per_second": round((model.num_timesteps - done_before) / seconds, 1),
        "stopped_by_time_limit": bool(model.num_timesteps - done_before < remaining),
        "best_validation_score": validation.best,
        "resumed_from_timesteps": int(done_before),
        "env_seeding": config.env_seeding,
        "training_env_seeds": env_seeds,
    }
    if lagrangian is not None:
        summary["lagrange_multiplier"] = lagrangian.multiplier
    (run_dir / "summary.json").write_text(json.dumps(summary, indent=2) + "\n")
    venv.close()
    return {**summary, "final_model": str(run_dir / "final_model.zip")}


def _start_run_folder(config: TrainConfig, run_dir: Path, command: str | None) -> None:
    """The run folder with the config, the command line and the manifest, before training."""
    run_dir.mkdir(parents=True, exist_ok=True)
    (run_dir / "config.yaml").write_text(yaml.safe_dump(config.as_dict(), sort_keys=False))
    (run_dir / "command.txt").write_text((command or "") + "\n")
    write_manifest(run_dir, "train", {"config": config.as_dict()})


def _training_env(config: TrainConfig, resume: Path | None):
    """The training envs and their VecNormalize (None unless observations are normalized;
    a resumed run's statistics carry over)."""
    from stable_baselines3.common.vec_env import VecNormalize

    venv = build_training_env(config)
    if not config.normalize_observations:
        return venv, None
    if resume is not None and (resume_dir(resume) / "vecnormalize.pkl").exists():
        venv = VecNormalize.load(str(resume_dir(resume) / "vecnormalize.pkl"), venv)
    else:
        venv = VecNormalize(venv, norm_obs=True, norm_reward=False)
    return venv, venv


def _model(config: TrainConfig, venv, run_dir: Path, resume: Path | None, validator):
    """A new PPO model, or the resumed one with its run's validations carried over; with the
    steps done before this run and the steps left."""
    from stable_baselines3 import PPO

    if resume is None:
        model = PPO(
            "MlpPolicy",
            venv,
            seed=config.seed,
            device="cpu",
            verbose=0,
            tensorboard_log=portable_path(run_dir / "tb"),
            **config.ppo.sb3_kwargs(),
        )
        return model, 0, config.total_timesteps
    model = PPO.load(
        resume_model(resume),
        env=venv,
        device="cpu",
        tensorboard_log=portable_path(run_dir / "tb"),
    )
    done_before = model.num_timesteps
    remaining = config.total_timesteps - done_before
    if remaining <= 0:
        raise ValueError(
            f"--resume: the model has trained {model.num_timesteps} steps already; "
            f"raise --total-timesteps above that to continue"
        )
    _carry_over_validation(validator, resume_dir(resume), run_dir, done_before)
    return model, done_before, remaining


def _stopping_and_checkpoint_callbacks(config: TrainConfig, run_dir: Path) -> list:
    """The time limit's and the checkpoints' callbacks, where the config asks for them."""
    from stable_baselines3.common.callbacks import CheckpointCallback

    callbacks = []
    if config.time_limit_minutes > 0:
        callbacks.append(make_time_limit_callback(60.0 * config.time_limit_minutes))
    if config.checkpoint_freq > 0:
        callbacks.append(
            CheckpointCallback(
                save_freq=max(config.checkpoint_freq // config.n_envs, 1),
                save_path=str(run_dir / "checkpoints"),
                name_prefix="ppo",
                save_vecnormalize=config.normalize_observations,
            )
        )
    return callbacks


def _lagrangian_callback(config: TrainConfig):
    """PPO-Lagrangian's dual ascent (`agents.lagrangian.LagrangianCallback`) if the config
    has a ``lagrangian`` section, else None."""
    if config.lagrangian is None:
        return None
    from agents.lagrangian import LagrangianCallback

    return LagrangianCallback(config.lagrangian)


def _carry_over_validation(validator, source: Path, run_dir: Path, timesteps: int) -> None:
    """A resumed run keeps the validations of the run it continues (those up to its model's
    ``timesteps``) and, in a new folder, that run's best model, so that the best is still
    the best of the whole run."""
    from agents.validation import HISTORY_KEYS

    path = source / "evaluations.npz"
    if not path.exists():
        return
    history = np.load(path)
    keep = np.asarray(history["timesteps"]) <= timesteps
    if not keep.any():
        return
    count = int(keep.sum())
    validator.history = {
        key: (np.asarray(history[key])[keep].tolist() if key in history else [np.nan] * count)
        for key in HISTORY_KEYS
    }
    scores = np.asarray(history["score"], dtype=float)
    validator.best = float(np.min(scores[keep]))
    last_wall = validator.history["wall_seconds"][-1]
    if np.isfinite(last_wall):  # the clock goes on from the resumed run's last validation
        validator.started -= float(last_wall)
    # The source's best model is this score's only if no later validation beat it.
    best_is_kept = np.min(scores[keep]) <= np.min(scores)
    if source.resolve() != run_dir.resolve() and best_is_kept:
        for name in ("best_model.zip", "best_vecnormalize.pkl", "best_vecnormalize.npz"):
            if (source / name).exists():
                shutil.copyfile(source / name, run_dir / name)


def make_time_limit_callback(seconds: float):
    """A callback that stops ``learn`` once ``seconds`` of wall time have passed since
    training began (the run then ends as usual)."""
    from stable_baselines3.common.callbacks import BaseCallback

    class _TimeLimit(BaseCallback):
        def _on_training_start(self) -> None:
            self.start = time.perf_counter()

        def _on_step(self) -> bool:
            return time.perf_counter() - self.start < seconds

    return _TimeLimit()


def resume_dir(path: Path) -> Path:
    return path if path.is_dir() else path.parent


def resume_model(path: Path) -> Path:
    """The model to resume: a .zip, or a run folder's final (else newest checkpoint) model."""
    if path.is_file() and path.suffix == ".zip":
        return path
    if path.is_dir():
        if (path / "final_model.zip").exists():
            return path / "final_model.zip"
        checkpoints = sorted((path / "checkpoints").glob("*.zip"), key=_checkpoint_steps)
        if checkpoints:
            return checkpoints[-1]
    raise ValueError(f"--resume {str(path)!r}: no model zip there (a .zip or a run folder)")


def _checkpoint_steps(path: Path) -> int:
    """The steps in a checkpoint's name (ppo_<steps>_steps.zip), for the newest first."""
    parts = path.stem.split("_")
    return int(parts[-2]) if len(parts) >= 2 and parts[-2].isdigit() else -1
