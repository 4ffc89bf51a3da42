"""The Minari datasets of every registered world: the paper's triple spin-up, the world's
reference design (``oed``, or ``oed_posterior`` in the flight worlds: `DEFAULT_REF_MAX` of
`agents.dataset`) and the best committed learned policy of the world where there is one
(`LEARNED`), each on the world's held-out seeds of the benchmark (`default_seeds`), written
under OUT as ``massprops/<world>/<policy>-v<version>`` (the learned policy's as
``massprops/<world>/ppo-v<version>``).

    python scripts/build_datasets.py OUT [--worlds ID,...] [--episodes N] [--quiet]

Every dataset is checked before the first one is built (an unknown world, a run folder
without a model, a dataset that exists already under OUT); then they are built one after
the other, each computing its reference scores by its own rollouts (`build_dataset`). Load
one with ``MINARI_DATASETS_PATH=OUT`` and
``minari.load_dataset("massprops/saferinertia/triple-v0")``.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from agents.dataset import (
    DatasetRequest,
    build_dataset,
    check_request,
    dataset_id_for,
    default_ref_max,
    default_seeds,
)
from agents.evaluate import model_in_run
from massprops.progress import Progress
from massprops_env.worlds import (
    FULL_ENV_ID,
    INERTIA_CREW_ID,
    INERTIA_ENV_ID,
    INERTIA_FLIGHT_ID,
    WORLDS,
    world,
)

LEARNED = {
    # the committed ideal-world runs' lowest held-out median eps(I)
    # (results/default_seeds/heldout/evaluation.md; results/inertia is an earlier run)
    INERTIA_ENV_ID: "results/default_seeds/seed3",
    FULL_ENV_ID: "results/full",
    INERTIA_CREW_ID: "results/population_large_batch",
    INERTIA_FLIGHT_ID: "results/flight_information",
}
"""The best committed learned policy (a run folder) of each world that has one."""
REPO = Path(__file__).resolve().parent.parent
LEARNED_NAME = "ppo"
"""The learned policies' dataset name (``massprops/<world>/ppo-v<version>``)."""


def requests(out: Path, worlds: list[str], episodes: int | None) -> list[DatasetRequest]:
    """Every dataset to build, in `WORLDS` order, checked (ValueError naming the first
    problem)."""
    planned = []
    for env_id in worlds:
        start, count = default_seeds(env_id)
        seeds = (start, count if episodes is None else min(episodes, count))
        policies = [("triple", None), (default_ref_max(env_id), None)]
        if env_id in LEARNED:
            run = REPO / LEARNED[env_id]
            if model_in_run(run) is None:
                raise ValueError(f"{LEARNED[env_id]}: no best_model.zip or final_model.zip")
            policies.append((str(run), dataset_id_for(env_id, LEARNED_NAME)))
        for spec, dataset_id in policies:
            request = DatasetRequest(spec, env_id, seeds, dataset_id=dataset_id, root=out)
            planned.append(check_request(request))
    return planned


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("out", type=Path, metavar="OUT", help="the datasets' folder")
    parser.add_argument(
        "--worlds",
        default=",".join(WORLDS),
        metavar="ID,...",
        help="the worlds (comma-separated; default: every registered world)",
    )
    parser.add_argument(
        "--episodes", type=int, metavar="N", help="the first N held-out seeds only (default all)"
    )
    parser.add_argument("--quiet", action="store_true", help="no progress on stderr")
    args = parser.parse_args(argv)
    if args.episodes is not None and args.episodes < 1:
        parser.error(f"--episodes {args.episodes}: must be a positive integer")
    try:
        worlds = [world(w.strip()).env_id for w in args.worlds.split(",") if w.strip()]
        planned = requests(args.out, worlds, args.episodes)
    except (ValueError, ImportError) as error:
        parser.error(str(error))
    for k, request in enumerate(planned, 1):
        title = f"dataset {k}/{len(planned)} {request.dataset_id}"
        with Progress(title, "rollouts", quiet=args.quiet) as progress:
            summary = build_dataset(request, progress=progress)
        print(
            f"{summary.dataset_id}: {summary.total_episodes} episodes, {summary.total_steps} "
            f"steps, mean return {summary.mean_return:.6g} (ref_min_score "
            f"{summary.ref_min_score:.6g}, ref_max_score {summary.ref_max_score:.6g})"
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
