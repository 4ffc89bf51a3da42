"""``massprops train``: a PPO excitation policy from a YAML config (`agents.train`; ``--trainer
rllib``: RLlib's PPO, `agents.rllib_trainer`), then the trained policy beside the paper's
maneuvers and the baselines on held-out plants (`agents.evaluate`)."""

from __future__ import annotations

import argparse
import datetime as dt
import json
from pathlib import Path
from typing import Any

from massprops.arguments import (
    add_deprecated,
    add_deprecated_switch,
    add_env_arguments,
    add_json,
    add_out,
    add_processes,
    add_quiet,
    add_seeds,
    check_output_file,
    command_line,
    non_negative_int,
    positive_int,
    ray_address,
    resolve_env,
)
from massprops.progress import Progress

RUNS_DIR = Path("runs")
DEFAULT_COMPARISON = "triple,single,thrusting,random,coast,openloop,greedy,oracle"


def build_parser(prog: str) -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog=prog,
        description="Train a PPO excitation policy on a SAFER env from a YAML config, then "
        "compare it with the paper's triple spin-up and the other baselines on held-out plants.",
    )
    parser.add_argument(
        "config",
        nargs="?",
        default="default",
        help="training YAML (default: default, i.e. configs/train/default.yaml; a bare name "
        "is one of configs/train/)",
    )
    parser.add_argument("--total-timesteps", type=positive_int, help="override total_timesteps")
    parser.add_argument("--seed", type=non_negative_int, help="override seed")
    parser.add_argument("--n-envs", type=positive_int, help="override n_envs")
    add_env_arguments(parser, "the config's env_id")
    add_out(parser, "the run folder (default: runs/<config>-<time>)")
    parser.add_argument(
        "--resume",
        type=Path,
        metavar="PATH",
        help="continue from a model .zip or a run folder (its final model, else its newest "
        "checkpoint): its validation history and best model carry over",
    )
    parser.add_argument(
        "--trainer",
        choices=("sb3", "rllib"),
        default="sb3",
        help="stable-baselines3's PPO (default) or RLlib's (needs the rllib extra, in its own "
        "virtual environment)",
    )
    parser.add_argument(
        "--env-runners",
        type=non_negative_int,
        default=0,
        metavar="N",
        help="RLlib only: remote env runners sampling in parallel (default 0: sample in this "
        "process)",
    )
    parser.add_argument(
        "--address",
        type=ray_address,
        metavar="HOST:PORT",
        help="RLlib only: the Ray cluster to train on (default: RAY_ADDRESS, else local Ray)",
    )
    parser.add_argument(
        "--evaluate",
        default=DEFAULT_COMPARISON,
        metavar="POLICIES",
        help="after training, compare the trained policy with these on held-out plants "
        "(comma-separated, '' for none; default: %(default)s)",
    )
    add_seeds(parser, "100000:200", "held-out plants of that comparison", flag="--eval-seeds")
    add_processes(parser, "run that comparison")
    add_json(parser, "also write the training summary and the comparison's as JSON")
    add_quiet(parser)
    add_deprecated(parser, "--output", "--out", dest="out", type=Path, metavar="DIR")
    add_deprecated_switch(parser, "--no-progress", "--quiet", dest="quiet")
    return parser


def _config(parser: argparse.ArgumentParser, args: argparse.Namespace):
    """The training config: the YAML, the overrides, the env flags."""
    from agents.config import load_train_config

    overrides: dict[str, Any] = {
        key: getattr(args, key)
        for key in ("total_timesteps", "seed", "n_envs")
        if getattr(args, key) is not None
    }
    try:
        config = load_train_config(args.config, overrides)
    except ValueError as error:
        parser.error(str(error))
    env_id, env_kwargs = resolve_env(parser, args, config.env_id, config.env_kwargs)
    try:
        return load_train_config(
            args.config, {**overrides, "env_id": env_id, "env_kwargs": env_kwargs}
        )
    except ValueError as error:
        parser.error(str(error))


def _comparison(parser: argparse.ArgumentParser, args: argparse.Namespace, config) -> list[str]:
    """The policies of ``--evaluate``, checked before training. The oracle refuses a world
    whose errors each episode draws (`agents.oracle.check_oracle_world`): asked for by
    ``--evaluate``, that is an error; in the default list, the comparison leaves it out and
    says so on stderr."""
    import sys

    from agents.evaluate import ORACLES, parse_policy_list

    try:
        compare = parse_policy_list(args.evaluate)
    except ValueError as error:
        parser.error(str(error))
    if not set(compare) & set(ORACLES):
        return compare
    from agents.openloop import resolve_env_kwargs
    from agents.oracle import check_oracle_world

    try:
        check_oracle_world(resolve_env_kwargs(config.env_id, config.env_kwargs))
    except ValueError as error:
        if args.evaluate != DEFAULT_COMPARISON:
            parser.error(f"--evaluate: {error}")
        print(f"the comparison leaves out the oracle: {error}", file=sys.stderr)
        return [spec for spec in compare if spec not in ORACLES]
    return compare


def main(argv: list[str] | None = None, prog: str = "massprops train") -> int:
    parser = build_parser(prog)
    args = parser.parse_args(argv)
    check_output_file(parser, args.json, "--json")
    config = _config(parser, args)
    compare = _comparison(parser, args, config)
    if args.trainer == "sb3" and (args.env_runners or args.address):
        parser.error("--env-runners and --address are RLlib options: add --trainer rllib")
    if args.trainer == "rllib" and args.resume is not None:
        parser.error("--resume: not supported with --trainer rllib")
    if args.resume is not None:
        from agents.run_folder import check_folder_command
        from agents.train import resume_dir, resume_model

        if not args.resume.exists():
            parser.error(f"--resume {str(args.resume)!r} does not exist")
        try:
            check_folder_command(resume_dir(args.resume), "train")
            resume_model(args.resume)
        except ValueError as error:
            parser.error(str(error))
    stamp = dt.datetime.now().strftime("%Y%m%d-%H%M%S")
    run_dir = args.out or RUNS_DIR / f"{Path(args.config).stem}-{stamp}"
    command = command_line(prog, argv)
    try:
        if args.trainer == "rllib":
            from agents.rllib_trainer import train_rllib

            train_rllib(config, run_dir, command, args.env_runners, args.address)
            summary = json.loads((run_dir / "summary.json").read_text())
        else:
            from agents.train import train

            limit = 60.0 * config.time_limit_minutes if config.time_limit_minutes > 0 else None
            with Progress("train", "steps", quiet=args.quiet, time_limit=limit) as progress:
                summary = train(
                    config, run_dir, command=command, resume=args.resume, progress=progress
                )
    except ValueError as error:
        parser.error(str(error))
    print(
        f"trained {summary['timesteps']} steps in {summary['wall_seconds']} s "
        f"({summary['steps_per_second']} steps/s); run folder: {run_dir}"
    )
    evaluation = None
    if compare:
        from agents.evaluate import evaluate_and_report, format_table

        with Progress("evaluate", "policies", quiet=args.quiet) as progress:
            evaluation = evaluate_and_report(
                [str(run_dir), *compare],
                config.env_id,
                config.env_kwargs,
                args.eval_seeds,
                out_dir=run_dir / "evaluation",
                processes=args.processes,
                progress=progress,
                # the run this command just wrote: an RLlib checkpoint is a pickle, but ours
                trust_pickle=args.trainer == "rllib",
            )
        print(format_table(evaluation))
        folder = run_dir / "evaluation"
        print(f"wrote {folder}/evaluation.json, .csv, .md, eps_box.png, episode.png")
    if args.json is not None:
        record = {"training": summary, "evaluation": evaluation}
        args.json.write_text(json.dumps(record, indent=2, allow_nan=False) + "\n")
    return 0
