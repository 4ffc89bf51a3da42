"""The Minari datasets of every registered world: the paper's triple spin-up, the world's
reference design (``oed``, or ``oed_posterior`` in the flight worlds: `DEFAULT_REF_MAX` of
`agents.dataset`) and the best committed learned policy of the world where there is one
(`best_learned`: the highest score among the learned policies' committed score cards),
each on the world's dataset seeds (`agents.dataset.default_seeds`, beside the benchmark's
held-out block), written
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

from agents.benchmark import load_cards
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
    WORLDS,
    world,
)

REPO = Path(__file__).resolve().parent.parent
CARDS = REPO / "results" / "benchmark"
LEARNED_NAME = "ppo"
"""The learned policies' dataset name (``massprops/<world>/ppo-v<version>``)."""


def best_learned(env_id: str, cards_dir: Path = CARDS) -> str | None:
    """The run folder (spec) of the learned policy with the highest score on ``env_id``'s
    leaderboard (the committed score cards in ``cards_dir``), or None if none was scored."""
    learned = [
        card
        for card in load_cards(cards_dir)
        if card["world"]["env_id"] == env_id
        and card["held_out"]
        and card["score"] is not None
        and (REPO / card["policy"]["spec"]).is_dir()
        and model_in_run(REPO / card["policy"]["spec"]) is not None
    ]
    if not learned:
        return None
    return max(learned, key=lambda card: card["score"])["policy"]["spec"]


def requests(out: Path, worlds: list[str], episodes: int | None) -> list[DatasetRequest]:
    """Every dataset to build, in `WORLDS` order, checked (ValueError naming the first
    problem)."""
    planned = []
    for env_id in worlds:
        start, count = default_seeds(env_id)
        seeds = (start, count if episodes is None else min(episodes, count))
        policies = [("triple", None), (default_ref_max(env_id), None)]
        learned = best_learned(env_id)
        if learned is not None:
            policies.append((str(REPO / learned), dataset_id_for(env_id, LEARNED_NAME)))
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
        "--episodes", type=int, metavar="N", help="the first N dataset seeds only (default all)"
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
