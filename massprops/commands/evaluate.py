"""``massprops evaluate``: any mix of policies on the same held-out plants and gyro noise
(`agents.evaluate`; its module docstring lists the policies)."""

from __future__ import annotations

import argparse
import json

from massprops.arguments import (
    add_env_arguments,
    add_json,
    add_out,
    add_plant_arguments,
    add_priors,
    add_processes,
    add_quiet,
    add_ray,
    add_seeds,
    check_output_dir,
    check_output_file,
    check_priors,
    check_ray,
    resolve_env,
    split_legacy_ray_address,
)
from massprops.progress import Progress

DEFAULT_SEEDS = "100000:200"
"""The held-out test plants (training validates on 500000+, never on these)."""


def build_parser(prog: str) -> argparse.ArgumentParser:
    from agents.evaluate import KNOWN_NAMES

    parser = argparse.ArgumentParser(
        prog=prog,
        description="Compare policies on the same held-out plants and gyro noise: every "
        "policy flies one episode per seed, and every median eps(I) is reported as a ratio to "
        "the paper's triple spin-up (always evaluated).",
    )
    parser.add_argument(
        "policies",
        nargs="+",
        help=f"{', '.join(KNOWN_NAMES)}; a stable-baselines3 model .zip or run folder (an RLlib "
        "run folder needs --trust-pickle); an openloop plan .json; a TorchScript .pt or .ts file "
        "(float32 observations (N, obs_dim) to logits or actions); or a Python callable "
        "module:function or path/to/file.py:function (a batch of observations to a batch of "
        "actions; module:attribute for an object with reset and act)",
    )
    add_env_arguments(parser, "the trained model's, else the inertia env")
    add_plant_arguments(parser)
    add_seeds(parser, DEFAULT_SEEDS, "held-out plants and noise")
    add_json(parser, "also write the summary as JSON")
    add_out(parser, "write evaluation.json/.csv/.md and the plots into DIR")
    add_processes(parser, "evaluate the policies")
    add_ray(parser, "every policy")
    parser.add_argument(
        "--estimators",
        metavar="NAMES",
        help="also estimate every episode from its recorded gyro data with these estimators "
        "(comma-separated: lse, bias_compensated, ml) and report each beside the episodes' "
        "Cramér-Rao bounds (default: the env's own LSE only)",
    )
    add_priors(parser)
    parser.add_argument(
        "--trust-pickle",
        action="store_true",
        help="also load the policy files only unpickling can load: RLlib checkpoints, "
        "VecNormalize statistics saved only as a .pkl, SB3 model zips whose architecture only "
        "their pickled fields give (loaded by SB3 itself). Unpickling runs whatever code a file "
        "carries: give it only for files you trust (the runs massprops train writes with SB3 "
        "load without it)",
    )
    add_quiet(parser)
    return parser


def main(argv: list[str] | None = None, prog: str = "massprops evaluate") -> int:
    import sys

    parser = build_parser(prog)
    argv = split_legacy_ray_address(parser, sys.argv[1:] if argv is None else argv)
    args = parser.parse_args(argv)
    check_output_file(parser, args.json, "--json")
    check_output_dir(parser, args.out, "--out")
    from agents.estimators import parse_estimators
    from agents.evaluate import check_policy_spec, evaluate_and_report, format_table, run_env_config
    from massprops_env.config import INERTIA_ENV_ID

    try:
        for spec in args.policies:
            check_policy_spec(spec)
        estimators = () if args.estimators is None else parse_estimators(args.estimators)
    except ValueError as error:
        parser.error(str(error))
    trained = next((c for c in map(run_env_config, args.policies) if c is not None), None)
    env_id, env_kwargs = resolve_env(
        parser, args, trained[0] if trained else INERTIA_ENV_ID, trained[1] if trained else None
    )
    check_priors(parser, args.priors)
    ray_address = check_ray(parser, args)
    try:
        with Progress("evaluate", "policies", quiet=args.quiet) as progress:
            summary = evaluate_and_report(
                args.policies,
                env_id,
                env_kwargs,
                args.seeds,
                out_dir=args.out,
                processes=args.processes,
                estimators=estimators,
                ray_address=ray_address,
                progress=progress,
                priors=args.priors,
                trust_pickle=args.trust_pickle,
            )
    except ValueError as error:
        parser.error(str(error))
    print(format_table(summary))
    if args.out is not None:
        extra = ", estimators.csv, eps_vs_crlb.png, episodes.npz" if estimators else ""
        print(f"wrote {args.out}/evaluation.json, .csv, .md, eps_box.png, episode.png{extra}")
    if args.json is not None:
        args.json.write_text(json.dumps(summary, indent=2, allow_nan=False) + "\n")
    return 0
