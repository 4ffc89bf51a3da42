"""``massprops benchmark``: score cards of policies in the registered worlds, the references
they are scored against, and the leaderboard (`agents.benchmark`)."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from massprops.arguments import (
    add_json,
    add_processes,
    add_quiet,
    add_ray,
    check_output_dir,
    check_output_file,
    check_ray,
    positive_int,
)
from massprops.progress import Progress

DEFAULT_CARDS = Path("results/benchmark")
"""The committed score cards and their references (relative to the working directory)."""
DEFAULT_LEADERBOARD = Path("docs/leaderboard.md")
"""Where ``--leaderboard`` writes the page by default."""


def build_parser(prog: str) -> argparse.ArgumentParser:
    from agents.evaluate import KNOWN_NAMES

    parser = argparse.ArgumentParser(
        prog=prog,
        description="Score policies in the registered worlds: each flies the world's held-out "
        "seeds, the world's own estimator judges every episode, and the score card gives the "
        "median eps(I) with a bootstrap interval, the bound, the violations, the propellant "
        "and the normalized score (0: the triple spin-up, 1: the world's information limit). "
        "--references derives the limits from the cards, --leaderboard renders the page.",
    )
    parser.add_argument(
        "policies",
        nargs="*",
        metavar="POLICY",
        help=f"{', '.join(KNOWN_NAMES)}, a model .zip or run folder, a plan .json, a "
        "TorchScript .pt / .ts file, or a Python callable module:function",
    )
    parser.add_argument(
        "--world",
        action="append",
        metavar="ID",
        help="a registered world id (repeatable, or a comma list); default: every world the "
        "policy can act in",
    )
    parser.add_argument(
        "--episodes",
        type=positive_int,
        metavar="N",
        help="fly only the first N of each world's held-out seeds (a subset card, left out of "
        "the references and the leaderboard); default: all of them",
    )
    parser.add_argument(
        "--out",
        type=Path,
        metavar="DIR",
        help="write one card per policy and world into DIR (<policy>__<world>.json and .md); "
        f"with --references / --leaderboard: the cards' folder (default {DEFAULT_CARDS})",
    )
    parser.add_argument(
        "--name",
        action="append",
        metavar="NAME",
        help="report a POLICY under NAME (repeatable: one per POLICY, in order; default: "
        "its folder or file name, or the planner's name)",
    )
    add_json(parser, "also write every card of this run into one JSON file")
    parser.add_argument(
        "--force", action="store_true", help="overwrite cards and files that exist already"
    )
    parser.add_argument(
        "--references-file",
        type=Path,
        metavar="PATH",
        help="the references the cards are scored against (default: references.json in the "
        f"cards' folder, else {DEFAULT_CARDS}/references.json; none: unscored cards)",
    )
    parser.add_argument(
        "--references",
        action="store_true",
        help="after scoring: derive the references (e_triple, e_limit) from the cards in the "
        "folder, write its references.json and rescore every card there",
    )
    parser.add_argument(
        "--leaderboard",
        nargs="?",
        const=DEFAULT_LEADERBOARD,
        type=Path,
        metavar="PATH",
        help="last: render the leaderboard from the folder's cards into PATH (default "
        f"{DEFAULT_LEADERBOARD})",
    )
    add_processes(parser, "score the cards")
    add_ray(parser, "every card")
    parser.add_argument(
        "--trust-pickle",
        action="store_true",
        help="load models whose files hold pickled Python objects (run only files you trust)",
    )
    add_quiet(parser)
    return parser


def _references_path(args: argparse.Namespace, cards: Path) -> Path:
    if args.references_file is not None:
        return args.references_file
    own = cards / "references.json"
    return own if own.is_file() else DEFAULT_CARDS / "references.json"


def _check_outputs(parser: argparse.ArgumentParser, args: argparse.Namespace, jobs) -> None:
    """Argparse errors, before any work, for an output that exists (without --force)."""
    from agents.benchmark import card_paths

    check_output_file(parser, args.json, "--json")
    check_output_dir(parser, args.out, "--out")
    if args.out is not None:
        for job in jobs:
            _check_same_policy(parser, args.out, job)
    if args.force:
        return
    if args.json is not None and args.json.exists():
        parser.error(f"--json {args.json}: exists already (add --force to overwrite it)")
    if args.out is not None:
        for job in jobs:
            for path in card_paths(args.out, job):
                if path.exists():
                    parser.error(
                        f"--out {args.out}: {path.name} exists already (add --force to "
                        "overwrite it)"
                    )


def _check_same_policy(parser: argparse.ArgumentParser, out: Path, job) -> None:
    """Argparse error for a card in ``out`` that ``job`` would replace although it scores
    another policy under the same name (even with --force)."""
    from agents.benchmark import card_paths
    from agents.run_folder import portable_path

    json_path = card_paths(out, job)[0]
    if not json_path.is_file():
        return
    try:
        held = json.loads(json_path.read_text())["policy"]["spec"]
    except (ValueError, KeyError, TypeError):
        return  # not a card this command wrote: --force decides
    if held != portable_path(job.spec):
        parser.error(
            f"--out {out}: {json_path.name} holds the card of {held!r}, not of {job.spec!r}: "
            "report this policy under another name (--name)"
        )


def main(argv: list[str] | None = None, prog: str = "massprops benchmark") -> int:
    import sys

    parser = build_parser(prog)
    args = parser.parse_args(sys.argv[1:] if argv is None else argv)
    from agents.benchmark import (
        card_paths,
        fly_all,
        format_card,
        load_references,
        plan_jobs,
        score_card,
        write_card,
    )

    if not args.policies and not args.references and args.leaderboard is None:
        parser.error("name a POLICY to score, or ask for --references or --leaderboard")
    cards_dir = args.out if args.out is not None else DEFAULT_CARDS
    if args.references_file is not None and not args.references_file.is_file():
        parser.error(f"--references-file {args.references_file}: no such file")
    try:
        jobs = (
            plan_jobs(args.policies, args.world, args.episodes, args.trust_pickle, args.name)
            if args.policies
            else []
        )
        references = load_references(_references_path(args, cards_dir)) if jobs else None
    except ValueError as error:
        parser.error(str(error))
    _check_outputs(parser, args, jobs)
    if (args.references or args.leaderboard is not None) and not cards_dir.is_dir():
        parser.error(f"--out {cards_dir}: no such folder of score cards")
    if args.leaderboard is not None:
        check_output_file(parser, args.leaderboard, "--leaderboard")
    ray_address = check_ray(parser, args)
    scored: dict = {}

    def keep(job, episodes) -> None:  # each card as soon as its job is done
        scored[job] = card = score_card(job, episodes, references)
        if args.out is not None:
            write_card(card, args.out)

    if jobs:
        try:
            with Progress("benchmark", "cards", quiet=args.quiet) as progress:
                fly_all(
                    jobs,
                    processes=args.processes,
                    ray_address=ray_address,
                    progress=progress,
                    trust_pickle=args.trust_pickle,
                    on_result=keep,
                )
        except ValueError as error:
            parser.error(str(error))
        cards = [scored[job] for job in jobs]
        for job, card in zip(jobs, cards, strict=True):
            print(format_card(card) + "\n")
            if args.out is not None:
                json_path, md_path = card_paths(args.out, job)
                print(f"wrote {json_path} and {md_path.name}\n")
        if args.json is not None:
            args.json.write_text(json.dumps({"cards": cards}, indent=1, allow_nan=False) + "\n")
    _references_and_leaderboard(parser, args, cards_dir)
    return 0


def _references_and_leaderboard(
    parser: argparse.ArgumentParser, args: argparse.Namespace, cards_dir: Path
) -> None:
    """``--references``, then ``--leaderboard``, from the cards in ``cards_dir``."""
    from agents.benchmark import write_leaderboard, write_references

    if args.references:
        try:
            found = write_references(cards_dir)
        except ValueError as error:
            parser.error(str(error))
        for env_id, entry in found["worlds"].items():
            limit = entry["e_limit"]
            print(
                f"{env_id}: e_triple {entry['e_triple']:.4g} %, e_limit "
                + ("none" if limit is None else f"{limit:.4g} % ({entry['limit_design']})")
            )
        print(f"wrote {cards_dir / 'references.json'} and rescored the cards there")
    if args.leaderboard is not None:
        try:
            write_leaderboard(cards_dir, args.leaderboard)
        except ValueError as error:
            parser.error(str(error))
        print(f"wrote {args.leaderboard}")
