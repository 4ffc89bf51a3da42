"""``massprops bench``: how fast the env, the vector env, the estimators and PPO on them run
(`massprops.bench.suite`)."""

from __future__ import annotations

import argparse
import json
import sys

from massprops.arguments import add_json, add_quiet, check_output_file


def build_parser(prog: str) -> argparse.ArgumentParser:
    from massprops.bench.envs import MEMORY_ENVS

    parser = argparse.ArgumentParser(
        prog=prog,
        description=(
            "Measure the single env, the native vector env (N = 1, 16, 256, 1024, and the "
            f"memory of N = {MEMORY_ENVS}), the estimator update, a plain scipy/numpy "
            "reference, the compiled floor and the env's share of a short PPO run; print a "
            "table with the targets (PASS/MISS) and where the time goes."
        ),
    )
    add_json(parser, "also write the results as JSON")
    parser.add_argument(
        "--quick", action="store_true", help="tiny sizes (seconds; for tests, not for figures)"
    )
    parser.add_argument("--skip-ppo", action="store_true", help="leave out the PPO measurement")
    parser.add_argument(
        "--train-config",
        metavar="NAME|FILE",
        help="the training config whose recipe the PPO measurement runs: a name of "
        "configs/train/ or a YAML file (default: default)",
    )
    parser.add_argument(
        "--seed", type=int, default=0, help="seed of actions and plants (default 0)"
    )
    parser.add_argument(
        "--strict", action="store_true", help="exit with status 1 if a target is missed"
    )
    add_quiet(parser)
    return parser


def main(argv: list[str] | None = None, prog: str = "massprops bench") -> int:
    """Run the benchmark and print the report.

    Returns:
        the exit code: 0; 1 if writing the JSON fails or, with ``--strict``, a target is
        missed (bad arguments exit with 2).
    """
    parser = build_parser(prog)
    args = parser.parse_args(argv)
    # Check the output location before the run, so that a bad path costs no time.
    check_output_file(parser, args.json, "--json")
    if args.train_config is not None:
        from agents.config import load_train_config

        try:
            load_train_config(args.train_config)
        except ValueError as error:
            parser.error(f"--train-config: {error}")
    from massprops.bench.suite import format_report, run_bench

    results = run_bench(
        quick=args.quick,
        skip_ppo=args.skip_ppo,
        seed=args.seed,
        quiet=args.quiet,
        train_config=args.train_config,
    )
    print(format_report(results))
    if args.json is not None:
        try:
            args.json.write_text(json.dumps(results, indent=2, allow_nan=False) + "\n")
        except OSError as error:
            print(f"{prog}: error: {error}", file=sys.stderr)
            return 1
        print(f"wrote {args.json}")
    missed = any(t["applies"] and t["met"] is False for t in results["targets"].values())
    return 1 if args.strict and missed else 0
