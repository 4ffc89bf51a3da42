"""``massprops robustness``: which maneuver and estimator survive the real jetpack's errors
(`agents.robustness`): every policy in every error world, every estimator on each episode.

Each finished job (a policy in a world) is saved in the run folder (``--out``) as it ends;
``--resume DIR`` continues an interrupted run there without redoing them.
"""

from __future__ import annotations

import argparse
import datetime as dt
import json
import sys
from pathlib import Path

from massprops.arguments import (
    add_deprecated,
    add_env_arguments,
    add_json,
    add_out,
    add_plant_arguments,
    add_priors,
    add_processes,
    add_quiet,
    add_ray,
    check_output_dir,
    check_output_file,
    check_priors,
    check_ray,
    resolve_env,
    seed_range,
    split_legacy_ray_address,
)
from massprops.progress import Progress

DEFAULT_SEEDS = "100000:200"
RUNS_DIR = Path("runs")


def build_parser(prog: str) -> argparse.ArgumentParser:
    from agents.robustness import DEFAULT_ESTIMATORS, DEFAULT_POLICIES, SOURCES

    parser = argparse.ArgumentParser(
        prog=prog,
        description="Fly every policy on the same held-out plants in each error world (the "
        "paper's clean one, each jet, gyro and environment error alone at its flight magnitude, "
        "and all of them), estimate every episode with every estimator, and tabulate how far "
        "each pair degrades.",
    )
    parser.add_argument(
        "policies",
        nargs="*",
        help=f"policies (default: {', '.join(DEFAULT_POLICIES)}); names as for 'massprops "
        "evaluate', model .zip or run folders",
    )
    add_env_arguments(parser, "the trained policies', else the inertia env")
    add_plant_arguments(parser)
    parser.add_argument(
        "--sources",
        metavar="NAMES",
        help=f"error worlds, comma-separated (default: all: {', '.join(SOURCES)})",
    )
    parser.add_argument(
        "--estimators",
        metavar="NAMES",
        help=f"estimators, comma-separated (default: {', '.join(DEFAULT_ESTIMATORS)})",
    )
    parser.add_argument(
        "--seeds",
        type=seed_range,
        metavar="START:COUNT",
        help="held-out plants, noise and error seeds START .. START+COUNT-1; a bare COUNT "
        f"means 0:COUNT (default: {DEFAULT_SEEDS})",
    )
    add_out(
        parser,
        "the run folder: every finished job as it ends, then robustness.json, robustness.md "
        "and heatmap.png (default: runs/robustness-<time>)",
    )
    parser.add_argument(
        "--resume",
        type=Path,
        metavar="DIR",
        help="continue the interrupted run in DIR with its settings, skipping finished jobs",
    )
    add_json(parser, "also write the summary (the rows) as JSON here")
    add_priors(parser)
    add_processes(parser, "run the jobs")
    add_ray(parser, "every job (a policy in a world)")
    parser.add_argument(
        "--from-json",
        type=Path,
        metavar="PATH",
        help="print the tables of a saved summary (--json, or a run's robustness.json) "
        "instead of running (with --out: write its outputs there)",
    )
    parser.add_argument(
        "--pairs",
        metavar="POLICY:ESTIMATOR,...",
        help="print only these policy x estimator rows (default: all)",
    )
    add_quiet(parser)
    add_deprecated(parser, "--markdown", "--out DIR (DIR/robustness.md)", "markdown", type=Path)
    add_deprecated(parser, "--plot", "--out DIR (DIR/heatmap.png)", "plot", type=Path)
    return parser


def _settings(parser, args, stored: dict | None):
    """(specs, env_id, env_kwargs, sources, estimators, seeds): as given, else the resumed
    run's, else the defaults."""
    from agents.estimators import parse_estimators
    from agents.evaluate import parse_policy_list, run_env_config
    from agents.robustness import DEFAULT_ESTIMATORS, DEFAULT_POLICIES, SOURCES, parse_sources
    from massprops_env.config import INERTIA_ENV_ID

    try:
        if args.policies:
            specs = parse_policy_list(",".join(args.policies))
        else:
            specs = list(stored["policies"] if stored else DEFAULT_POLICIES)
        if args.sources is not None:
            sources = parse_sources(args.sources)
        else:
            sources = tuple(stored["sources"]) if stored else SOURCES
        if args.estimators is not None:
            estimators = parse_estimators(args.estimators)
        else:
            estimators = tuple(stored["estimators"]) if stored else DEFAULT_ESTIMATORS
    except ValueError as error:
        parser.error(str(error))
    if args.seeds is not None:
        seeds = args.seeds
    else:
        seeds = tuple(stored["seeds"]) if stored else seed_range(DEFAULT_SEEDS)
    env_given = (
        args.env_id is not None
        or args.env_config is not None
        or args.env_kwarg
        or args.plants is not None
        or args.rate_shield is not None
    )
    if stored is not None and not env_given:
        env_id, env_kwargs = stored["env_id"], stored["env_kwargs"]
    else:
        trained = next((c for c in map(run_env_config, specs) if c is not None), None)
        env_id, env_kwargs = resolve_env(
            parser,
            args,
            trained[0] if trained else INERTIA_ENV_ID,
            trained[1] if trained else None,
        )
    return specs, env_id, env_kwargs, sources, estimators, seeds


def _check_pairs(parser, text: str, specs: list[str], estimators: tuple[str, ...]) -> None:
    """Before a run: every ``POLICY:ESTIMATOR`` of ``--pairs`` is one the run will have."""
    from agents.evaluate import policy_name

    names = {policy_name(spec) for spec in specs}
    for part in (p.strip() for p in str(text).split(",") if p.strip()):
        policy, _, estimator = part.rpartition(":")
        if policy not in names or estimator not in estimators:
            parser.error(
                f"--pairs: {part!r} is not a pair of this run (policies: {', '.join(sorted(names))}"
                f"; estimators: {', '.join(estimators)})"
            )


def _resumed_settings(parser, args) -> tuple[Path, dict]:
    from agents.run_folder import read_manifest

    folder = args.resume
    if not folder.is_dir():
        parser.error(f"--resume {folder}: no such folder (a robustness run folder, see --out)")
    try:
        manifest = read_manifest(folder)
    except ValueError as error:
        parser.error(f"--resume: {error}")
    if manifest is None:
        parser.error(f"--resume {folder}: not a run folder of 'massprops robustness' (no manifest)")
    if manifest["command"] != "robustness":
        parser.error(
            f"--resume {folder}: a folder of 'massprops {manifest['command']}', not of "
            "'massprops robustness'"
        )
    if args.out is not None and args.out.resolve() != folder.resolve():
        parser.error(f"--out {args.out} and --resume {folder}: a run resumes in its own folder")
    return folder, manifest["settings"]


def main(argv: list[str] | None = None, prog: str = "massprops robustness") -> int:
    parser = build_parser(prog)
    argv = split_legacy_ray_address(parser, sys.argv[1:] if argv is None else argv)
    args = parser.parse_args(argv)
    for path, flag in ((args.json, "--json"), (args.markdown, "--markdown"), (args.plot, "--plot")):
        check_output_file(parser, path, flag)
    from agents.robustness import (
        format_tables,
        load_summary,
        markdown_report,
        run_robustness,
        select_pairs,
        target_lines,
        write_heatmap,
        write_outputs,
    )

    out = args.out
    if args.from_json is not None:
        try:
            summary = load_summary(args.from_json)
        except ValueError as error:
            parser.error(str(error))
    else:
        stored = None
        if args.resume is not None:
            out, stored = _resumed_settings(parser, args)
        elif out is None:
            out = RUNS_DIR / f"robustness-{dt.datetime.now().strftime('%Y%m%d-%H%M%S')}"
        check_output_dir(parser, out, "--out")
        specs, env_id, env_kwargs, sources, estimators, seeds = _settings(parser, args, stored)
        if args.pairs is not None:
            _check_pairs(parser, args.pairs, specs, estimators)
        check_priors(parser, args.priors)
        priors = args.priors if args.priors is not None else (stored or {}).get("priors")
        ray_address = check_ray(parser, args)
        with Progress("robustness", "jobs", quiet=args.quiet) as progress:
            progress.note(f"run folder {out} (an interrupted run continues with --resume {out})")
            try:
                summary = run_robustness(
                    specs,
                    env_id,
                    sources,
                    estimators,
                    seeds,
                    args.processes,
                    env_kwargs=env_kwargs,
                    out_dir=out,
                    resume=args.resume is not None,
                    ray_address=ray_address,
                    progress=progress,
                    note=progress.note,
                    priors=priors,
                )
            except ValueError as error:
                parser.error(str(error))
            except KeyboardInterrupt:
                print(f"{prog}: interrupted; continue with --resume {out}", file=sys.stderr)
                return 130
    shown = summary
    if args.pairs is not None:
        try:
            shown = select_pairs(summary, args.pairs)
        except ValueError as error:
            parser.error(str(error))
    written = write_outputs(summary, out) if out is not None else []  # every row
    print(format_tables(shown))
    for line in target_lines(shown):
        print(line)
    if written:
        print(f"wrote {', '.join(str(p) for p in written)}")
    if args.json is not None:
        args.json.write_text(json.dumps(shown, indent=2, allow_nan=False) + "\n")
    if args.markdown is not None:
        args.markdown.write_text(markdown_report(shown))
    if args.plot is not None:
        write_heatmap(shown, args.plot)
    return 0
