"""Does a run degrade? For each run folder, from its validation history (evaluations.npz):
the validation score's best and last values as a ratio of the scored quantity (the score is
the median of log10 of eps(I), the Cramér–Rao bound or the posterior bound, by the run's
reward: agents.validation.Validator), where the best was, and final / best = 10^(last -
best). A final model within 1.1x of its best has not drifted (docs/training.md).

    python scripts/validation_drift.py results/default_seeds/seed*/ results/population_information
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np
import yaml
from run_folders import require_files

SCORED = {
    None: "eps(I)",
    "lse": "eps(I)",
    "information": "Cramér-Rao bound",  # the earlier name of "crlb"
    "crlb": "Cramér-Rao bound",
    "posterior": "posterior bound",
}


def drift(run: Path) -> dict[str, float | int | str]:
    """The run's best and last validation (steps, score as the scored quantity) and their
    ratio."""
    history = np.load(run / "evaluations.npz")
    config = yaml.safe_load((run / "config.yaml").read_text())
    score, steps = history["score"], history["timesteps"]
    best = int(np.argmin(score))
    return {
        "scored": SCORED[config.get("env_kwargs", {}).get("reward_mode")],
        "validations": len(score),
        "best steps": int(steps[best]),
        "best": float(10 ** score[best]),
        "last steps": int(steps[-1]),
        "last": float(10 ** score[-1]),
        "final / best": float(10 ** (score[-1] - score[best])),
    }


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("runs", nargs="+", type=Path, help="run folders with evaluations.npz")
    args = parser.parse_args(argv)
    require_files(parser, args.runs, "evaluations.npz", "config.yaml")
    for run in args.runs:
        row = drift(run)
        print(
            f"{run}: {row['validations']} validations of the median {row['scored']}: best "
            f"{row['best']:.4g} at {row['best steps']:,} steps, last {row['last']:.4g} at "
            f"{row['last steps']:,}; final / best {row['final / best']:.3f}"
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
