"""``massprops sweep SWEEP``: training points x seeds on Ray Tune (`agents.sweep`; its module
docstring describes the sweep file)."""

from __future__ import annotations

import argparse
import dataclasses
import json
from pathlib import Path

from massprops.arguments import (
    add_deprecated,
    add_json,
    add_out,
    add_quiet,
    check_output_file,
    ray_address,
    warn,
)
from massprops.progress import Progress

BARE_RESUME = object()
"""``--resume`` given without a folder (the old switch)."""


def build_parser(prog: str) -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog=prog,
        description="Train every point of a sweep file with each of its seeds on Ray Tune "
        "and summarize them: per point the final validation median eps(I) over the seeds "
        "(mean, SD, min, max) and its ratio to the triple spin-up's.",
    )
    parser.add_argument(
        "sweep",
        nargs="?",
        help="sweep YAML (a bare name such as smoke or seeds is one of configs/sweep/); "
        "with --resume DIR, the sweep that folder holds",
    )
    add_out(parser, "the sweep folder (default: runs/sweeps/<the sweep's name>)")
    parser.add_argument(
        "--resume",
        nargs="?",
        const=BARE_RESUME,
        type=Path,
        metavar="DIR",
        help="continue the interrupted sweep in DIR: finished trials stay, interrupted ones "
        "continue from their last checkpoint",
    )
    parser.add_argument(
        "--address",
        type=ray_address,
        metavar="HOST:PORT",
        help="a running Ray cluster to join (default: RAY_ADDRESS, else a local Ray)",
    )
    parser.add_argument(
        "--cpus-per-trial",
        type=float,
        help="Ray CPUs reserved per trial (default: the sweep file's cpus_per_trial, else 1; "
        "each trial trains with the config's torch_threads and env_threads)",
    )
    add_json(parser, "also write the summary as JSON")
    add_quiet(parser)
    add_deprecated(parser, "--storage", "--out DIR (the sweep folder itself)", "storage", type=Path)
    return parser


def _folder_and_sweep(parser, args):
    """(the sweep folder, the sweep, resume?) from the arguments."""
    from agents.sweep import DEFAULT_STORAGE, load_sweep, stored_sweep

    resume = args.resume
    if resume is BARE_RESUME:
        warn(parser, "--resume without a folder is deprecated; use --resume DIR")
    elif resume is not None and not resume.is_dir() and args.sweep is None:
        # The old spelling "--resume SWEEP": a switch, then the sweep file.
        try:
            load_sweep(resume)
        except ValueError:
            parser.error(f"--resume {resume}: no such folder (a sweep folder, see --out)")
        warn(parser, "--resume is now --resume DIR (the sweep folder)")
        args.sweep, resume = str(resume), BARE_RESUME
    sweep = None
    if args.sweep is not None:
        try:
            sweep = load_sweep(args.sweep)
        except ValueError as error:
            parser.error(str(error))
    if resume is not None and resume is not BARE_RESUME:
        folder = resume
        if args.out is not None and args.out.resolve() != folder.resolve():
            parser.error(f"--out {args.out} and --resume {folder}: a sweep resumes in its folder")
    elif args.out is not None:
        folder = args.out
    elif args.storage is not None:
        if sweep is None:
            parser.error("--storage: name the sweep file too")
        folder = args.storage / sweep.name
    elif sweep is not None:
        folder = DEFAULT_STORAGE / sweep.name
    else:
        parser.error("name a sweep file (e.g. smoke), or --resume DIR")
    if resume is not None:
        if not folder.is_dir():
            parser.error(f"--resume {folder}: no such folder (a sweep folder, see --out)")
        try:
            stored = stored_sweep(folder)
        except ValueError as error:
            parser.error(str(error))
        if stored is None and sweep is None:
            parser.error(f"--resume {folder}: name its sweep file too (the folder holds none)")
        if stored is not None and sweep is not None and stored != sweep:
            parser.error(f"--resume {folder}: that sweep differs from {args.sweep}; omit it")
        sweep = stored or sweep
    return folder, sweep, resume is not None


def main(argv: list[str] | None = None, prog: str = "massprops sweep") -> int:
    parser = build_parser(prog)
    args = parser.parse_args(argv)
    check_output_file(parser, args.json, "--json")
    from agents.sweep import expand_points, format_table, run_sweep

    folder, sweep, resume = _folder_and_sweep(parser, args)
    if args.cpus_per_trial is not None:
        if not args.cpus_per_trial > 0:
            parser.error(f"--cpus-per-trial {args.cpus_per_trial}: must be positive")
        sweep = dataclasses.replace(sweep, cpus_per_trial=args.cpus_per_trial)
    try:
        with Progress("sweep", "trials", quiet=args.quiet, interval=30.0) as progress:
            summary = run_sweep(sweep, args.address, folder, resume, progress)
    except ValueError as error:
        parser.error(str(error))
    print(format_table(summary))
    missing = len(expand_points(sweep)) * sweep.seeds - len(summary["trials"])
    stopped = sum(t["stopped_early"] for t in summary["trials"])
    if stopped:
        print(f"{stopped} trials were stopped early by the scheduler (not in the statistics)")
    if summary["interrupted_trials"] or missing:
        print(
            f"{summary['interrupted_trials'] or missing} trials did not finish; "
            f"continue with --resume {folder}"
        )
    print(
        f"wrote {folder}/results.json, .csv, .md, curves.png"
        + (", best.yaml" if summary["best_point"] is not None else "")
    )
    if args.json is not None:
        args.json.write_text(json.dumps(summary, indent=2, allow_nan=False) + "\n")
    return 0
