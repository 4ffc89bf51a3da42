"""``massprops dataset``: a policy's episodes in a registered world as a Minari dataset, for
offline RL and imitation (`agents.dataset`; its module docstring gives the layout and the
reference scores)."""

from __future__ import annotations

import argparse
import json

from massprops.arguments import (
    add_json,
    add_quiet,
    check_output_file,
    positive_int,
    seed_range,
)
from massprops.progress import Progress


def world_id(text: str) -> str:
    """argparse type of ``--world``: a registered world's id (`massprops_env.worlds.world`)."""
    from massprops_env.worlds import world

    try:
        return world(text).env_id
    except ValueError as error:
        raise argparse.ArgumentTypeError(str(error)) from None


def build_parser(prog: str) -> argparse.ArgumentParser:
    from agents.dataset import DEFAULT_REF_MAX, DEFAULT_REF_MIN
    from agents.evaluate import KNOWN_NAMES
    from massprops_env.worlds import WORLDS

    parser = argparse.ArgumentParser(
        prog=prog,
        description="Write a policy's episodes in a registered world as a Minari dataset "
        "(offline RL, imitation): one episode per seed, the observations, actions, rewards, "
        "terminations, truncations and the cost of every step, and each episode's seed, "
        "final eps(I) and true plant. Its reference scores are mean returns on the same "
        f"seeds: ref_min_score the {DEFAULT_REF_MIN} spin-up's, ref_max_score --ref-max's.",
    )
    parser.add_argument(
        "policy",
        metavar="POLICY",
        help=f"{', '.join(KNOWN_NAMES)}, or any other policy massprops evaluate takes (a model "
        ".zip or run folder, an openloop plan .json, a TorchScript file, a Python callable)",
    )
    parser.add_argument(
        "--world",
        type=world_id,
        required=True,
        metavar="ID",
        help=f"the registered world the episodes fly: {', '.join(WORLDS)}",
    )
    parser.add_argument(
        "--seeds",
        type=seed_range,
        metavar="START:COUNT",
        help="the episodes' seeds START .. START+COUNT-1, one episode each; a bare COUNT means "
        "0:COUNT (default: the world's dataset seeds, a block of their own beside the "
        "benchmark's held-out seeds)",
    )
    parser.add_argument(
        "--episodes",
        type=positive_int,
        metavar="N",
        help="the first N seeds of --seeds only (default: all of them)",
    )
    parser.add_argument(
        "--ref-max",
        metavar="POLICY",
        help="the policy whose mean return is ref_max_score (default: "
        f"{DEFAULT_REF_MAX['crlb']} in the worlds whose limit is the Cramér-Rao bound, the ideal "
        f"and crew worlds; {DEFAULT_REF_MAX['posterior']} in those of the posterior bound, the "
        "flight worlds)",
    )
    parser.add_argument(
        "--dataset-id",
        metavar="NAMESPACE/NAME-vN",
        help="the Minari dataset id (default: massprops/<world>/<policy>-v<world version>, "
        "e.g. massprops/saferinertia/triple-v0)",
    )
    parser.add_argument(
        "--out",
        metavar="DIR",
        help="the datasets' folder; the dataset goes into DIR/<dataset id>, which must not "
        "exist (default: MINARI_DATASETS_PATH, else ~/.minari/datasets)",
    )
    parser.add_argument(
        "--trust-pickle",
        action="store_true",
        help="also load the policy files only unpickling can load (as massprops evaluate "
        "--trust-pickle); unpickling runs whatever code a file carries: give it only for files "
        "you trust",
    )
    add_json(parser, "also write the dataset's summary (id, folder, steps, scores) as JSON")
    add_quiet(parser)
    return parser


def main(argv: list[str] | None = None, prog: str = "massprops dataset") -> int:
    parser = build_parser(prog)
    args = parser.parse_args(argv)
    check_output_file(parser, args.json, "--json")
    from agents.dataset import (
        DEFAULT_REF_MIN,
        DatasetRequest,
        build_dataset,
        check_request,
        default_seeds,
    )

    start, count = args.seeds if args.seeds is not None else default_seeds(args.world)
    if args.episodes is not None:
        if args.episodes > count:
            parser.error(
                f"--episodes {args.episodes}: more than the {count} seeds of --seeds "
                f"{start}:{count}"
            )
        count = args.episodes
    request = DatasetRequest(
        policy=args.policy,
        env_id=args.world,
        seeds=(start, count),
        ref_max=args.ref_max,
        dataset_id=args.dataset_id,
        root=args.out,
        trust_pickle=args.trust_pickle,
    )
    try:
        request = check_request(request)
    except (ValueError, ImportError) as error:
        parser.error(str(error))
    try:
        with Progress("dataset", "rollouts", quiet=args.quiet) as progress:
            summary = build_dataset(request, progress=progress)
    except ValueError as error:  # a policy file refused as it loads, before its rollout
        parser.error(str(error))
    print(
        f"wrote {summary.dataset_id}: {summary.total_episodes} episodes, "
        f"{summary.total_steps} steps, in {request.path}\n"
        f"mean return {summary.mean_return:.6g}; ref_min_score {summary.ref_min_score:.6g} "
        f"({DEFAULT_REF_MIN}), ref_max_score {summary.ref_max_score:.6g} ({summary.ref_max})\n"
        f"load it: MINARI_DATASETS_PATH={summary.root} and "
        f"minari.load_dataset({summary.dataset_id!r})"
    )
    if args.json is not None:
        args.json.write_text(json.dumps(summary.as_dict(), indent=2, allow_nan=False) + "\n")
    return 0
