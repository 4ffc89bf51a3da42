"""``massprops train``: PPO (stable-baselines3) on the native vector env, from a YAML config.

``--trainer rllib`` trains RLlib's PPO from the same YAML instead (`agents.rllib_trainer`).

The whole wrapper stack, in one place (`build_training_env`):

    SaferVectorEnv(N)  ->  SaferSB3VecEnv  ->  VecMonitor  [->  VecNormalize(obs)]

A run folder holds the frozen config (config.yaml), the exact command (command.txt), the final
and best models, periodic checkpoints, TensorBoard logs, the validation curve
(evaluations.npz, training_curve.png) and VecNormalize statistics if used.
"""

from __future__ import annotations

import argparse
import datetime as dt
import json
import shlex
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from agents.config import DEFAULT_TRAIN_CONFIG, TrainConfig, load_train_config, set_threads
from agents.validation import write_training_curve
from massprops_env.arguments import non_negative_int, parse_env_kwarg, positive_int
from massprops_env.config import ENV_DEFAULTS

RUNS_DIR = Path("runs")


def build_training_env(config: TrainConfig, n_envs: int | None = None, seed: int | None = None):
    """The SB3 VecEnv a run trains on (see the module docstring for the stack)."""
    from stable_baselines3.common.vec_env import VecMonitor

    from massprops_env.sb3 import make_sb3_vec_env

    # PPO reads no env info beyond terminal_observation and TimeLimit.truncated (always
    # there): copying the rest into 16 dicts a step would only cost time.
    venv = make_sb3_vec_env(
        config.env_id, n_envs or config.n_envs, info_keys=(), **config.env_kwargs
    )
    venv.seed(config.seed if seed is None else seed)
    return VecMonitor(venv)


def make_validation_callback(
    config: TrainConfig, run_dir: Path, vecnormalize=None, on_evaluation=None
):
    """Every ``eval.freq`` steps, score the deterministic policy on the validation plants
    (`agents.validation.Validator`) and keep the best as best_model.zip.

    ``on_evaluation``, if given, is called after every evaluation with a dict of its results
    (timesteps, eps_I_median, eps_R_median, crlb medians, score, best_score, improved, the
    mean return of the last training episodes and the best model's path): a sweep's trial
    reports them to Ray Tune.
    """
    from stable_baselines3.common.callbacks import BaseCallback

    from agents.rollout import SB3Policy
    from agents.validation import Validator

    class _Validation(BaseCallback):
        def __init__(self):
            super().__init__()
            self.validator = Validator(config, run_dir)
            self.every = max(config.eval.freq // config.n_envs, 1)

        @property
        def best(self) -> float:
            return self.validator.best

        def _on_step(self) -> bool:
            if self.n_calls % self.every == 0:
                self.evaluate()
            return True

        def evaluate(self) -> float:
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
            if on_evaluation is not None:
                returns = [e["r"] for e in self.model.ep_info_buffer or []]
                on_evaluation(
                    {
                        **record,
                        "best_score": self.best,
                        "improved": improved,
                        "episode_return_mean": float(np.mean(returns)) if returns else 0.0,
                        "best_model": str(run_dir / "best_model.zip"),
                    }
                )
            return record["score"]

    return _Validation()


def train(
    config: TrainConfig,
    run_dir: Path,
    command: str | None = None,
    resume: Path | None = None,
    progress_bar: bool = True,
    on_evaluation=None,
) -> Path:
    """Train PPO as ``config`` says into ``run_dir``; returns the final model's path.

    ``on_evaluation``: see `make_validation_callback`."""
    from stable_baselines3 import PPO
    from stable_baselines3.common.callbacks import CallbackList, CheckpointCallback
    from stable_baselines3.common.vec_env import VecNormalize

    set_threads(config)
    run_dir.mkdir(parents=True, exist_ok=True)
    (run_dir / "config.yaml").write_text(yaml.safe_dump(config.as_dict(), sort_keys=False))
    (run_dir / "command.txt").write_text((command or "") + "\n")
    venv = build_training_env(config)
    vecnormalize = None
    if config.normalize_observations:
        if resume is not None and (resume_dir(resume) / "vecnormalize.pkl").exists():
            venv = VecNormalize.load(str(resume_dir(resume) / "vecnormalize.pkl"), venv)
        else:
            venv = VecNormalize(venv, norm_obs=True, norm_reward=False)
        vecnormalize = venv
    if resume is not None:
        model = PPO.load(
            resume_model(resume), env=venv, device="cpu", tensorboard_log=str(run_dir / "tb")
        )
        done_before = model.num_timesteps
        remaining = config.total_timesteps - done_before
        if remaining <= 0:
            raise ValueError(
                f"--resume: the model has trained {model.num_timesteps} steps already; "
                f"raise --total-timesteps above that to continue"
            )
    else:
        model = PPO(
            "MlpPolicy", venv, seed=config.seed, device="cpu", verbose=0,
            tensorboard_log=str(run_dir / "tb"), **config.ppo.sb3_kwargs(),
        )  # fmt: skip
        done_before, remaining = 0, config.total_timesteps
    callbacks = [make_validation_callback(config, run_dir, vecnormalize, on_evaluation)]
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
    start = time.perf_counter()
    model.learn(
        total_timesteps=remaining,
        callback=CallbackList(callbacks),
        progress_bar=progress_bar,
        reset_num_timesteps=resume is None,
        tb_log_name="ppo",
    )
    callbacks[0].evaluate()  # the final model is a candidate for best too
    seconds = time.perf_counter() - start
    model.save(run_dir / "final_model.zip")
    if vecnormalize is not None:
        vecnormalize.save(str(run_dir / "vecnormalize.pkl"))
    write_training_curve(run_dir, config)
    summary = {
        "timesteps": int(model.num_timesteps),
        "wall_seconds": round(seconds, 1),
        "steps_per_second": round((model.num_timesteps - done_before) / seconds, 1),
        "stopped_by_time_limit": bool(model.num_timesteps - done_before < remaining),
        "best_validation_score": callbacks[0].best,
    }
    (run_dir / "summary.json").write_text(json.dumps(summary, indent=2) + "\n")
    venv.close()
    return run_dir / "final_model.zip"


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
    if path.is_file():
        return path
    if path.is_dir():
        if (path / "final_model.zip").exists():
            return path / "final_model.zip"
        checkpoints = sorted((path / "checkpoints").glob("*.zip"), key=lambda p: p.stat().st_mtime)
        if checkpoints:
            return checkpoints[-1]
    raise ValueError(f"--resume {str(path)!r}: no model zip there (a .zip or a run folder)")


def build_parser(prog: str) -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog=prog,
        description="Train a PPO excitation policy on a SAFER env from a YAML config, then "
        "compare it with the paper's triple spin-up and the other baselines on held-out plants.",
    )
    parser.add_argument(
        "config", nargs="?", default=str(DEFAULT_TRAIN_CONFIG),
        help="training YAML (default: configs/train/default.yaml; a bare name looks in "
        "configs/train/)",
    )  # fmt: skip
    parser.add_argument("--total-timesteps", type=positive_int, help="override total_timesteps")
    parser.add_argument("--seed", type=non_negative_int, help="override seed")
    parser.add_argument("--n-envs", type=positive_int, help="override n_envs")
    parser.add_argument("--env-id", choices=sorted(ENV_DEFAULTS), help="override env_id")
    parser.add_argument(
        "--env-kwarg", action="append", type=parse_env_kwarg, default=[], metavar="KEY=VALUE",
        help="override one env kwarg (repeatable), e.g. --env-kwarg estimator=bias_compensated",
    )  # fmt: skip
    parser.add_argument("--output", type=Path, help="run folder (default: runs/<config>-<time>)")
    parser.add_argument("--resume", type=Path, help="continue from a model zip or run folder")
    parser.add_argument(
        "--trainer", choices=("sb3", "rllib"), default="sb3",
        help="stable-baselines3's PPO (default) or RLlib's (needs the rllib extra, in its own "
        "virtual environment)",
    )  # fmt: skip
    parser.add_argument(
        "--env-runners", type=non_negative_int, default=0, metavar="N",
        help="RLlib only: remote env runners sampling in parallel (default 0: sample in this "
        "process)",
    )  # fmt: skip
    parser.add_argument(
        "--address", metavar="ADDRESS",
        help="RLlib only: the Ray cluster to train on (default: RAY_ADDRESS, else local Ray)",
    )  # fmt: skip
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")
    parser.add_argument(
        "--evaluate", default="triple,single,thrusting,random,coast,openloop,greedy",
        metavar="POLICIES",
        help="after training, compare the trained policy with these on held-out plants "
        "(comma-separated, '' for none; default: %(default)s)",
    )  # fmt: skip
    parser.add_argument(
        "--eval-seeds", default="100000:200", metavar="START:COUNT",
        help="held-out plants of that comparison (default: %(default)s)",
    )  # fmt: skip
    return parser


def main(argv: list[str] | None = None, prog: str = "massprops train") -> int:
    parser = build_parser(prog)
    args = parser.parse_args(argv)
    overrides: dict[str, Any] = {}
    for key, flag in (
        ("total_timesteps", "total_timesteps"),
        ("seed", "seed"),
        ("n_envs", "n_envs"),
        ("env_id", "env_id"),
    ):
        if getattr(args, flag) is not None:
            overrides[key] = getattr(args, flag)
    if args.env_kwarg:
        overrides["env_kwargs"] = dict(args.env_kwarg)
    try:
        config = load_train_config(args.config, overrides)
    except ValueError as error:
        parser.error(str(error))
    from agents.evaluate import parse_policy_list, parse_seeds

    try:
        seeds = parse_seeds(args.eval_seeds)
        compare = parse_policy_list(args.evaluate)
    except ValueError as error:
        parser.error(str(error))
    if args.resume is not None and not args.resume.exists():
        parser.error(f"--resume {str(args.resume)!r} does not exist")
    stamp = dt.datetime.now().strftime("%Y%m%d-%H%M%S")
    run_dir = args.output or RUNS_DIR / f"{Path(args.config).stem}-{stamp}"
    command = shlex.join(
        [prog.split()[0], *prog.split()[1:], *(argv if argv is not None else sys.argv[1:])]
    )
    if args.trainer == "sb3" and (args.env_runners or args.address):
        parser.error("--env-runners and --address are RLlib options: add --trainer rllib")
    if args.trainer == "rllib" and args.resume is not None:
        parser.error("--resume: not supported with --trainer rllib")
    try:
        if args.trainer == "rllib":
            from agents.rllib_trainer import train_rllib

            train_rllib(config, run_dir, command, args.env_runners, args.address)
        else:
            train(
                config, run_dir, command=command, resume=args.resume,
                progress_bar=not args.no_progress,
            )  # fmt: skip
    except ValueError as error:
        parser.error(str(error))
    summary = json.loads((run_dir / "summary.json").read_text())
    print(
        f"trained {summary['timesteps']} steps in {summary['wall_seconds']} s "
        f"({summary['steps_per_second']} steps/s); run folder: {run_dir}"
    )
    if compare:
        from agents.evaluate import evaluate_and_report

        evaluate_and_report(
            [str(run_dir), *compare],
            config.env_id,
            config.env_kwargs,
            seeds,
            out_dir=run_dir / "evaluation",
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
