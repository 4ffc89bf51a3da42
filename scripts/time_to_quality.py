"""Time to quality: held-out median eps(I) against wall-clock seconds for PPO run folders,
the CEM open-loop timeline, and the triple spin-up, greedy and oracle levels
(`agents.time_to_quality`). Writes time_to_quality.json, .md and .png into --out and prints
the table.

    python scripts/time_to_quality.py results/default_seeds/seed0 results/default_seeds/seed1 \
        results/default_seeds/seed2 --out results/default_seeds/time_to_quality
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from agents.time_to_quality import (
    DEFAULT_GENERATIONS,
    DEFAULT_LEVELS,
    format_table,
    time_to_quality,
    write_outputs,
)
from massprops.arguments import add_seeds
from massprops.progress import Progress


def main(argv: list[str] | None = None) -> int:
    description = __doc__.split("\n\n")[0]
    parser = argparse.ArgumentParser(prog="time_to_quality.py", description=description)
    parser.add_argument("runs", nargs="+", type=Path, help="PPO run folders (with checkpoints)")
    add_seeds(parser, "100000:200", "held-out plants and noise")
    parser.add_argument("--out", type=Path, required=True, help="folder for the outputs")
    parser.add_argument(
        "--levels",
        default=",".join(DEFAULT_LEVELS),
        help=f"policies drawn as levels (default: {','.join(DEFAULT_LEVELS)})",
    )
    parser.add_argument(
        "--generations",
        default=",".join(map(str, DEFAULT_GENERATIONS)),
        help="the open-loop curve's generation counts (default: %(default)s)",
    )
    args = parser.parse_args(argv)
    try:
        generations = tuple(int(g) for g in args.generations.split(","))
        if min(generations) < 1:
            raise ValueError
    except ValueError:
        parser.error(f"--generations {args.generations!r}: expected positive integers, a,b,c")
    levels = tuple(name for name in args.levels.split(",") if name)
    try:
        with Progress("time to quality", "parts") as progress:
            summary = time_to_quality(args.runs, args.seeds, levels, generations, progress)
    except ValueError as error:
        parser.error(str(error))
    write_outputs(summary, args.out)
    print(format_table(summary))
    return 0


if __name__ == "__main__":
    sys.exit(main())
