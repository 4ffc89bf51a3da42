"""The benchmark's library: held-out seeds no other part of the repository flies, the worlds a
policy can act in, the figures and the score, the committed cards' reproduction, the
references and the leaderboard they give."""

from __future__ import annotations

import importlib
import itertools
import json
import re
from pathlib import Path

import numpy as np
import pytest
import yaml

from agents.benchmark import (
    BENCHMARK_EPISODES,
    BENCHMARK_SEEDS,
    REFERENCES_FILE,
    Job,
    bootstrap_medians,
    card_stem,
    derive_references,
    fly,
    leaderboard_markdown,
    load_cards,
    load_references,
    normalized_score,
    parse_worlds,
    plan_jobs,
    policy_worlds,
    reproduce_commands,
    rescored,
    score_card,
    world_refusal,
)
from agents.dataset import default_seeds
from massprops_env.worlds import (
    FULL_ENV_ID,
    INERTIA_CREW_ID,
    INERTIA_ENV_ID,
    INERTIA_FLIGHT_ID,
    WORLDS,
)

ROOT = Path(__file__).resolve().parents[2]
CARDS = ROOT / "results" / "benchmark"
INERTIA_WORLDS = tuple(i for i, w in WORLDS.items() if not w.estimate_com)
FULL_WORLDS = tuple(i for i, w in WORLDS.items() if w.estimate_com)


# ----------------------------------------------------------------------------------------------
# The held-out seeds
# ----------------------------------------------------------------------------------------------


def _train_config_ranges(path: Path, n_more: int = 0) -> list[tuple[int, int, str]]:
    """A training config's seed ranges [first, stop): its training envs flown consecutively
    (``n_more`` more for a sweep's seeds) and its validation plants."""
    from agents.config import load_train_config

    config = load_train_config(path)
    return [
        (config.seed, config.seed + n_more + config.n_envs, f"{path.name} training envs"),
        (
            config.eval.seed,
            config.eval.seed + config.eval.n_episodes,
            f"{path.name} validation plants",
        ),
    ]


def _command_ranges() -> list[tuple[int, int, str]]:
    """The seed ranges every command's defaults fly: each ``--seeds``-like flag's default and
    every module's ``DEFAULT_SEEDS``."""
    from massprops.arguments import parse_seed_range, seed_range
    from massprops.cli import SUBCOMMANDS

    found = []
    for name in SUBCOMMANDS:
        module = importlib.import_module(f"massprops.commands.{name}")
        for action in module.build_parser(f"massprops {name}")._actions:
            if action.type is seed_range and isinstance(action.default, tuple):
                first, count = action.default
                found.append((first, first + count, f"massprops {name} {action.dest}"))
        default = getattr(module, "DEFAULT_SEEDS", None)
        if default is not None:
            first, count = parse_seed_range(str(default))
            found.append((first, first + count, f"massprops.commands.{name}.DEFAULT_SEEDS"))
    from massprops import reproduce

    found.append((0, reproduce.DEFAULT_SEEDS, "massprops.reproduce.DEFAULT_SEEDS"))
    return found


def _written_ranges() -> list[tuple[int, int, str]]:
    """Seed ranges written as START:COUNT strings, or as ``EPISODES, FIRST_SEED = N, S``, in
    the scripts and the command line."""
    found = []
    for path in sorted([*(ROOT / "scripts").glob("*.py"), *(ROOT / "massprops").rglob("*.py")]):
        text = path.read_text()
        for first, count in re.findall(r"[\"'](\d{4,}):(\d+)[\"']", text):
            found.append((int(first), int(first) + int(count), str(path.relative_to(ROOT))))
        for count, first in re.findall(r"EPISODES, FIRST_SEED = ([\d_]+), ([\d_]+)", text):
            first_seed = int(first.replace("_", ""))
            stop = first_seed + int(count.replace("_", ""))
            found.append((first_seed, stop, str(path.relative_to(ROOT))))
    return found


def repository_seed_ranges() -> list[tuple[int, int, str]]:
    """Every seed range [first, stop) the repository's configs and defaults fly, with where."""
    from agents.openloop import TRAINING_SEED_BASE, OpenLoopSettings
    from agents.oracle import ORACLE_SEED_BASE, OracleSettings, noise_seeds
    from agents.train import TRAINING_SEED_OFFSET

    ranges = []
    for path in sorted((ROOT / "configs" / "train").glob("*.yaml")):
        ranges += _train_config_ranges(path)
    for path in sorted((ROOT / "configs" / "sweep").glob("*.yaml")):
        data = yaml.safe_load(path.read_text())
        base = data["base"]
        base_path = ROOT / "configs" / "train" / f"{base}.yaml" if "/" not in base else ROOT / base
        ranges += _train_config_ranges(base_path, n_more=int(data.get("seeds", 1)))
    ranges += _command_ranges() + _written_ranges()
    plants = OpenLoopSettings().n_plants
    ranges.append((TRAINING_SEED_BASE, TRAINING_SEED_BASE + plants, "open-loop training plants"))
    draws = noise_seeds(BENCHMARK_EPISODES, OracleSettings().draws)
    ranges.append((ORACLE_SEED_BASE, int(draws.max()) + 1, "the oracle's noise draws"))
    ranges.append((TRAINING_SEED_OFFSET, 2 * TRAINING_SEED_OFFSET, "training envs (sequence)"))
    return ranges


def test_the_held_out_seeds_are_disjoint_from_every_seed_the_repository_flies():
    ranges = repository_seed_ranges()
    where = {label for *_, label in ranges}
    # the scan sees the configs, the commands' defaults and the libraries' constants
    assert any("default.yaml" in w for w in where) and "massprops evaluate seeds" in where
    assert {"open-loop training plants", "the oracle's noise draws"} <= where
    assert (100_000, 100_200, "massprops evaluate seeds") in ranges
    blocks = sorted(BENCHMARK_SEEDS.values())
    assert set(BENCHMARK_SEEDS) == set(WORLDS)
    for (first, count), (next_first, _) in itertools.pairwise(blocks):
        assert first + count <= next_first  # the worlds' blocks do not overlap
    for first, count in blocks:
        for low, stop, label in ranges:
            assert first + count <= low or stop <= first, f"seeds {first}+{count} meet {label}"
    # the datasets' seeds: a block of their own per world, beside the benchmark's
    datasets = [(*default_seeds(env_id), env_id) for env_id in WORLDS]
    for first, count, env_id in datasets:
        for low, stop, label in [*ranges, *((f, f + c, "benchmark") for f, c in blocks)]:
            assert first + count <= low or stop <= first, f"{env_id} dataset meets {label}"


# ----------------------------------------------------------------------------------------------
# Worlds and policies
# ----------------------------------------------------------------------------------------------


def test_worlds_parse_from_repeated_and_comma_lists_and_an_unknown_one_is_named():
    assert parse_worlds([f"{INERTIA_ENV_ID},{FULL_ENV_ID}", INERTIA_ENV_ID]) == (
        INERTIA_ENV_ID,
        FULL_ENV_ID,
    )
    with pytest.raises(ValueError, match="unknown world id 'MassProps/SaferInertia-v9'"):
        parse_worlds(["MassProps/SaferInertia-v9"])


def test_a_learned_policy_acts_in_the_worlds_whose_spaces_match_its_runs():
    assert policy_worlds("triple") == tuple(WORLDS)
    assert policy_worlds(str(ROOT / "results" / "inertia")) == INERTIA_WORLDS
    assert policy_worlds(str(ROOT / "results" / "full")) == FULL_WORLDS
    why = world_refusal(str(ROOT / "results" / "inertia"), FULL_ENV_ID)
    assert why is not None and "observations (21,)" in why
    assert INERTIA_FLIGHT_ID not in policy_worlds("oracle")


def test_bad_jobs_are_named_before_any_work():
    with pytest.raises(ValueError, match="unknown policy 'tripel'"):
        plan_jobs(["tripel"])
    with pytest.raises(ValueError, match="unknown world id"):
        plan_jobs(["triple"], ["MassProps/Nowhere-v0"])
    with pytest.raises(ValueError, match=f"cannot act in {re.escape(FULL_ENV_ID)}"):
        plan_jobs([str(ROOT / "results" / "inertia")], [FULL_ENV_ID])
    with pytest.raises(ValueError, match="episodes=0"):
        plan_jobs(["triple"], episodes=0)
    jobs = plan_jobs(["triple", "single"], [INERTIA_ENV_ID], episodes=3)
    first = BENCHMARK_SEEDS[INERTIA_ENV_ID][0]
    assert [(j.name, j.seeds) for j in jobs] == [("triple", (first, 3)), ("single", (first, 3))]
    assert card_stem("openloop:oed", INERTIA_CREW_ID) == "openloop-oed__SaferInertiaCrew-v0"
    named = plan_jobs(["triple", "single"], [INERTIA_ENV_ID], 3, names=["a", "b"])
    assert [j.name for j in named] == ["a", "b"]
    with pytest.raises(ValueError, match="would both be reported as 'a'"):
        plan_jobs(["triple", "single"], [INERTIA_ENV_ID], 3, names=["a", "a"])


def test_the_leaderboards_commands_rescore_named_and_trusted_cards_as_they_were_scored():
    policies = [
        {"name": "seed0", "spec": "results/default_seeds/seed0"},
        {"name": "lambda_seed0", "spec": "results/default_seeds_lambda095/seed0"},
        {"name": "rllib", "spec": "results/rllib", "trust_pickle": True},
        {"name": "triple", "spec": "triple"},
    ]
    assert reproduce_commands(policies, INERTIA_ENV_ID) == [
        f"massprops benchmark results/default_seeds/seed0 triple --world {INERTIA_ENV_ID} "
        "--out results/benchmark",
        f"massprops benchmark results/rllib --world {INERTIA_ENV_ID} --out results/benchmark "
        "--trust-pickle",
        "massprops benchmark results/default_seeds_lambda095/seed0 --name lambda_seed0 "
        f"--world {INERTIA_ENV_ID} --out results/benchmark",
    ]


# ----------------------------------------------------------------------------------------------
# Figures and score
# ----------------------------------------------------------------------------------------------


def test_the_score_is_0_at_the_triple_1_at_the_limit_and_logarithmic_between():
    assert normalized_score(0.3, 0.3, 0.003) == 0.0
    assert normalized_score(0.003, 0.3, 0.003) == pytest.approx(1.0)
    assert normalized_score(0.03, 0.3, 0.003) == pytest.approx(0.5)
    assert normalized_score(0.001, 0.3, 0.003) > 1.0
    assert normalized_score(3.0, 0.3, 0.003) < 0.0
    with pytest.raises(ValueError, match="e_triple > e_limit"):
        normalized_score(0.1, 0.01, 0.1)


def test_the_bootstrap_is_seeded_and_brackets_the_median():
    values = np.random.default_rng(1).lognormal(size=200)
    medians = bootstrap_medians(values)
    assert np.array_equal(medians, bootstrap_medians(values))
    assert not np.array_equal(medians, bootstrap_medians(values, seed=1))
    low, high = np.percentile(medians, [2.5, 97.5])
    assert low < np.median(values) < high


def test_a_card_gives_the_figures_of_its_episodes_and_the_triple_scores_zero():
    job = Job("triple", INERTIA_ENV_ID, (BENCHMARK_SEEDS[INERTIA_ENV_ID][0], 4))
    episodes = fly(job)
    unscored = score_card(job, episodes)
    assert unscored["score"] is None and unscored["held_out"] is False
    assert unscored["eps_I_median"] == float(np.median(episodes.eps_I))
    low, high = unscored["eps_I_interval"]
    assert low <= unscored["eps_I_median"] <= high
    assert unscored["bound_I_median"] < unscored["eps_I_median"]  # the LSE is no efficient one
    assert unscored["eps_R_median"] is None and unscored["shielded_actions"] is None
    assert unscored["episodes"]["eps_I"] == [float(e) for e in episodes.eps_I]
    references = {
        "worlds": {
            INERTIA_ENV_ID: {
                "e_triple": unscored["eps_I_median"],
                "e_limit": unscored["bound_I_median"],
                "limit_design": "triple",
            }
        }
    }
    card = rescored(unscored, references)
    assert card["score"] == 0.0
    assert card["score_interval"][0] < 0.0 < card["score_interval"][1]
    json.dumps(card, allow_nan=False)


def test_the_crew_world_judges_by_maximum_likelihood_with_the_shield_on():
    job = Job("triple", INERTIA_CREW_ID, (BENCHMARK_SEEDS[INERTIA_CREW_ID][0], 2))
    episodes = fly(job)
    assert episodes.converged is not None and episodes.shielded_actions is not None
    card = score_card(job, episodes)
    assert card["world"]["estimator"] == "ml" and card["shielded_actions"] is not None
    # the ML is efficient: its error sits near the episode's own bound, far below the LSE's
    assert np.all(episodes.eps_I < 10 * episodes.bound_I)


# ----------------------------------------------------------------------------------------------
# The committed cards, references and leaderboard
# ----------------------------------------------------------------------------------------------


def _committed():
    cards = load_cards(CARDS)
    if not cards:
        pytest.fail("results/benchmark holds no score cards")
    return cards, load_references(CARDS / REFERENCES_FILE)


def test_the_committed_triple_card_reproduces_digit_for_digit_on_its_first_seeds():
    """The full reproduction: ``massprops benchmark triple --world MassProps/SaferInertia-v0``
    (docs/leaderboard.md); here its first 4 episodes against the committed card's."""
    cards, _ = _committed()
    card = next(
        c
        for c in cards
        if c["policy"]["name"] == "triple" and c["world"]["env_id"] == INERTIA_ENV_ID
    )
    first, _ = card["seeds"]
    episodes = fly(Job("triple", INERTIA_ENV_ID, (first, 4)))
    for key, values in (
        ("eps_I", episodes.eps_I),
        ("bound_I", episodes.bound_I),
        ("jet_seconds", episodes.jet_seconds),
    ):
        assert [float(v) for v in values] == card["episodes"][key][:4], key


def test_every_committed_card_is_its_episodes_scored_against_the_committed_references():
    cards, references = _committed()
    assert references is not None
    for card in cards:
        eps = np.asarray(card["episodes"]["eps_I"])
        assert card["eps_I_median"] == float(np.median(eps)), card["policy"]
        assert len(eps) == card["seeds"][1]
        assert rescored(card, references) == card, card["policy"]
    for env_id, entry in references["worlds"].items():
        triple = next(
            c for c in cards if c["policy"]["name"] == "triple" and c["world"]["env_id"] == env_id
        )
        assert triple["score"] == 0.0 and triple["eps_I_median"] == entry["e_triple"]
        scripted = [
            c["bound_I_median"]
            for c in cards
            if c["world"]["env_id"] == env_id
            and c["policy"]["name"] in ("triple", "single", "thrusting")
            and c["bound_I_median"] is not None
        ]
        assert scripted and entry["bound_limit"] <= min(scripted)
        assert entry["bound_triple"] == triple["bound_I_median"]
        # the limit's error is the triple's scaled by the information the best design adds
        if entry["bound_triple"] is not None:
            ratio = entry["bound_limit"] / entry["bound_triple"]
            assert entry["e_limit"] == pytest.approx(entry["e_triple"] * ratio, rel=1e-12)
        else:  # the triple leaves the c.m. unobservable: the best design's bound itself
            assert entry["e_limit"] == entry["bound_limit"]


def test_the_committed_references_are_what_the_cards_give():
    cards, references = _committed()
    derived = derive_references(cards)
    assert derived == references
    assert set(derived["worlds"]) == set(WORLDS)


def test_the_leaderboard_page_is_what_the_committed_cards_give():
    cards, references = _committed()
    page = (ROOT / "docs" / "leaderboard.md").read_text()
    assert leaderboard_markdown(cards, references) == page
    for env_id in WORLDS:
        assert f"`{env_id}`" in page
